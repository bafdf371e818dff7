#!/usr/bin/env bash
# tetray on large generated meshes (crates/tetray/examples/scaling.rs): 1M and 10M tets, structured and
# randomly numbered, one 1024x1024 frame each; --100m adds 100M tets (about 11 GB; skipped politely when the
# machine has less available). Other arguments go to the example (--kind, --size). Writes bench/out/scaling.json.
#
#   bench/scaling.sh
#   bench/scaling.sh --100m
#   bench/scaling.sh --kind random --size 512
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(dirname "$HERE")"
sizes=(1M 10M)
rest=()
for a in "$@"; do
    case "$a" in
        --100m | --100M) sizes+=(100M) ;;
        *) rest+=("$a") ;;
    esac
done
mkdir -p "$HERE/out"
cd "$ROOT"
cargo build --release -p tetray --example scaling --quiet
exec "$ROOT/target/release/examples/scaling" "${sizes[@]}" --json "$HERE/out/scaling.json" ${rest[@]+"${rest[@]}"}
