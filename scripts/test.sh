#!/usr/bin/env bash
# The whole test suite: the Rust workspace (engine, readers, CLI, viewer server), tetray-dist over real
# MPI (mpiexec -n 1..4), the viewer page's JavaScript unit tests (node --test), the Python package in a throwaway virtual environment, the
# README's examples (scripts/readme_examples.sh), and the viewer in headless Chromium (tests/browser/run.sh). Needs the Rust and Python toolchains; fetches the
# crates and Python packages itself.
#
# Outside CI, what needs a program that is not installed is skipped with a message saying what to
# install: node for the page's unit tests, Debian's chromium and chromium-driver for the browser tests,
# openmpi-bin, libopenmpi-dev and libclang-dev for the MPI tests.
# With CI=true (as .ci/run sets, after installing them) both are required.
set -euo pipefail
cd "$(dirname "$0")/.."
ci=false
[[ "${CI:-}" == true ]] && ci=true
start=$SECONDS

section() { printf '\n=== scripts/test.sh [%4ds]: %s\n' "$((SECONDS - start))" "$*"; }
# Missing a program: a failure in CI, else a skip with the reason.
missing() {
    if $ci; then
        echo "scripts/test.sh: CI=true: $1 is required: $2" >&2
        exit 1
    fi
    echo "scripts/test.sh: skipping $3: $1 is missing ($2)" >&2
}

section "cargo test --workspace --release"
cargo test --workspace --release

section "cargo test -p tetray-dist --features mpi, -p tetray-cli --features mpi (mpiexec -n 1..4)"
if command -v mpiexec >/dev/null && command -v mpicc >/dev/null; then
    cargo test --release -p tetray-dist --features mpi --test mpi
    cargo test --release -p tetray-cli --features mpi --test distributed
else
    missing "mpiexec and mpicc" "apt-get install openmpi-bin libopenmpi-dev libclang-dev" "the MPI tests of tetray-dist"
fi

section "cargo test -p tetray-cli -p tetray-view --features gpu (tetray render and view --backend gpu on the machine's adapter: lavapipe in CI)"
cargo test --release -p tetray-cli --features gpu --test gpu
cargo test --release -p tetray-view --features gpu --test gpu_frames

web=crates/tetray-view/web
section "the viewer page's unit tests: node --test $web/tests/*.test.js"
if command -v node >/dev/null; then
    shopt -s nullglob
    js_tests=("$web"/tests/*.test.js "$web"/tests/*.test.mjs)
    shopt -u nullglob
    if [[ ${#js_tests[@]} -eq 0 ]]; then
        echo "scripts/test.sh: no $web/tests/*.test.js: that is a failure" >&2
        exit 1
    fi
    echo "node $(node --version), ${#js_tests[@]} files"
    # From web/, whose package.json makes its .js files ES modules.
    (cd "$web" && node --test "${js_tests[@]#"$web"/}")
else
    missing node "apt-get install nodejs" "the page's JavaScript unit tests"
fi

section "python/run_tests.sh"
# One virtual environment for the Python tests and the README's Python examples (kept if given).
if [[ -z "${TETRAY_PY_VENV:-}" ]]; then
    venv_scratch=$(mktemp -d "${TMPDIR:-/tmp}/tetray-test.XXXXXX")
    trap 'rm -rf "$venv_scratch"' EXIT
    export TETRAY_PY_VENV=$venv_scratch/venv
fi
bash python/run_tests.sh

section "scripts/readme_examples.sh (the README's examples, datasets from a loopback server)"
TETRAY_EXAMPLES_PYTHON="$TETRAY_PY_VENV/bin/python" bash scripts/readme_examples.sh

section "tests/browser/run.sh (tetray view in headless Chromium)"
if [[ -x "${TETRAY_CHROMIUM:-/usr/bin/chromium}" && -x "${TETRAY_CHROMEDRIVER:-/usr/bin/chromedriver}" ]] || $ci; then
    bash tests/browser/run.sh
else
    missing "chromium or chromedriver" "apt-get install chromium chromium-driver" "the browser tests"
fi
section "all passed"
