#!/usr/bin/env bash
# The GPU back end (crates/tetray-gpu) against the CPU engine in one run: the exact integrator
# (BENCH_GPU_INTEGRATOR=mip for maximum intensity projection) on the NASA grids (../shared/data) and the default dataset grown to BENCH_GPU_TETS cells, at 512² and
# 1024², best of 3 frames each: wall time per frame on each back end, GPU cell steps per second, the
# fraction of pixels handed back to the CPU. Needs a GPU adapter (on a CPU-only machine, Mesa's lavapipe:
# apt-get install mesa-vulkan-drivers; its figures say nothing of GPU speed).
#
#   bench/gpu.sh                          # 1 M generated tets
#   BENCH_GPU_TETS=10000000,100000000 bench/gpu.sh  # 10 M and 100 M
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
cargo build --release -q -p tetray-gpu --example bench
exec "$ROOT/target/release/examples/bench" --sizes "${BENCH_GPU_SIZES:-512,1024}" --reps 3 --tets "${BENCH_GPU_TETS:-1000000}" --integrator "${BENCH_GPU_INTEGRATOR:-exact}"
