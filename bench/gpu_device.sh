#!/usr/bin/env bash
# The GPU back end on a real GPU, in one short run (issue 16): the lavapipe test suite (the same tests,
# on whatever adapter wgpu finds there) and bench/gpu.sh's table, written to $OUT.
#
# The device machine reaches nothing outside it (no crates registry), so the binaries are built here and
# carried, with the NASA grids, in target/gpu-device (about 30 MB, under the device tool's 64 MiB):
#
#   bash bench/gpu_device.sh build                 # here: release binaries, stripped, and the grids
#   run(command="bash bench/gpu_device.sh run", carry=["target/gpu-device"], timeout_s=540)
#
# `run` stops each part at its share of BENCH_GPU_DEVICE_SECONDS (default 480) and writes
# $OUT/gpu-device.txt: the adapter, the tests' summary and fallback lines, and the table (512² and 1024²;
# the NASA grids and 10 M generated tets by default, BENCH_GPU_TETS=10000000,100000000 for more).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
DIR="$ROOT/target/gpu-device"
case "${1:-}" in
build)
    cd "$ROOT"
    cargo build --release -q -p tetray-gpu --example bench
    cargo test --release -q -p tetray-gpu --test lavapipe --no-run 2>&1 | tail -1
    tests=$(cargo test --release -q -p tetray-gpu --test lavapipe --no-run --message-format=json 2>/dev/null |
        sed -n 's/.*"executable":"\([^"]*\)".*/\1/p' | tail -1)
    rm -rf "$DIR" && mkdir -p "$DIR/data"
    strip -o "$DIR/bench" target/release/examples/bench
    strip -o "$DIR/lavapipe" "$tests"
    if [ -d "$ROOT/../shared/data" ]; then
        for grid in blunt_fin combustion_chamber lox_post; do
            cp -r "$ROOT/../shared/data/$grid" "$DIR/data/"
        done
    fi
    du -sh "$DIR"
    ;;
run)
    OUT="${OUT:-$DIR/out}"
    mkdir -p "$OUT"
    report="$OUT/gpu-device.txt"
    budget="${BENCH_GPU_DEVICE_SECONDS:-480}"
    export TETRAY_SHARED_DATA="$DIR/data" XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp}"
    {
        echo "# $(date -u) on $(hostname)"
        nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader 2>/dev/null || true
        echo "## tests (tests/lavapipe.rs on this adapter)"
        timeout $((budget / 4)) "$DIR/lavapipe" --test-threads 1 --nocapture 2>&1 |
            grep -E "certified rays|sides certified|test result|panicked|FAILED" || echo "tests: exit $?"
        echo "## bench (best of 3 frames; exact integrator)"
        timeout $((budget * 3 / 4)) "$DIR/bench" --sizes 512,1024 --reps 3 \
            --tets "${BENCH_GPU_TETS:-10000000}" --integrator exact 2>&1 || echo "bench: exit $?"
    } 2>&1 | tee "$report"
    ;;
*)
    echo "usage: bash bench/gpu_device.sh build|run" >&2
    exit 2
    ;;
esac
