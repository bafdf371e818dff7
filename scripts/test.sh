#!/usr/bin/env bash
# The whole test suite: the Rust workspace (engine, readers, CLI), then the Python package in a
# throwaway virtual environment. Needs only the Rust and Python toolchains; fetches the rest.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --workspace --release
bash python/run_tests.sh
