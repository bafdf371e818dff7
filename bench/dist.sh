#!/usr/bin/env bash
# Distributed frames (crates/tetray-dist) on this machine: strong scaling of `mpiexec -n 1|2 tetray-mpi` on
# the NASA grids and weak scaling on the default dataset grown with the ranks (wall time of the whole job,
# and each rank's render / exchange / composite times), then the compositing-traffic model for 64 to 4096
# ranks at 1920x1080 from fragments per pixel measured on real partitions (examples/traffic.rs).
# Needs OpenMPI or MPICH (apt-get install openmpi-bin libopenmpi-dev libclang-dev).
#
#   bench/dist.sh                 # everything (about 5 minutes here)
#   DIST_SIZE=256 bench/dist.sh   # smaller images
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
DATA="$ROOT/../shared/data"
SIZE="${DIST_SIZE:-512}"
cd "$ROOT"
command -v mpiexec >/dev/null || { echo "bench/dist.sh: mpiexec is missing (apt-get install openmpi-bin libopenmpi-dev libclang-dev)" >&2; exit 1; }
cargo build --release -q -p tetray-dist --features mpi --bin tetray-mpi --example traffic
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
# One thread per rank, so that 1 and 2 ranks compare one core against two.
export RAYON_NUM_THREADS=1
MPI="$ROOT/target/release/tetray-mpi"

# Best of three wall times of one job, and the slowest rank's render time in the last run.
job() {
    local ranks=$1; shift
    local best=""
    for _ in 1 2 3; do
        local t0 t1
        t0=$(date +%s.%N)
        mpiexec -n "$ranks" "$MPI" "$@" --stats 2>/tmp/tetray-dist-bench.log >/dev/null ||
            { cat /tmp/tetray-dist-bench.log >&2; exit 1; }
        t1=$(date +%s.%N)
        best=$(python3 -c "print(min(float('${best:-inf}'), $t1 - $t0))")
    done
    local render
    render=$(python3 -c "
import re
r=[float(m) for m in re.findall(r'render_s ([0-9.]+)', open('/tmp/tetray-dist-bench.log').read())]
print(f'{max(r):.3f}' if r else 'failed')")
    printf '%s %s\n' "$best" "$render"
}

echo "## strong scaling, ${SIZE}x${SIZE}, space-filling-curve partitions (wall s of the job; slowest rank's render s)"
printf '%-20s %10s %10s %10s %10s %8s\n' dataset "1 wall" "1 render" "2 wall" "2 render" speedup
for d in blunt_fin:bluntfinxyz.bin:bluntfinq.bin combustion_chamber:combxyz.bin:combq.bin lox_post:postxyz.bin:postq.bin; do
    IFS=: read -r name grid q <<<"$d"
    [[ -e "$DATA/$name/$grid" ]] || { echo "$name: absent, skipped"; continue; }
    read -r w1 r1 <<<"$(job 1 "$DATA/$name/$grid" --q "$DATA/$name/$q" --size "${SIZE}x${SIZE}")"
    read -r w2 r2 <<<"$(job 2 "$DATA/$name/$grid" --q "$DATA/$name/$q" --size "${SIZE}x${SIZE}")"
    printf '%-20s %10.3f %10s %10.3f %10s %8.2f\n' "$name" "$w1" "$r1" "$w2" "$r2" "$(python3 -c "print($w1/$w2)")"
done

echo
echo "## weak scaling, ${SIZE}x${SIZE}: the default dataset with cells in proportion to the ranks"
printf '%-8s %-12s %10s %10s\n' ranks grid wall render
for spec in "1 60,48,40" "2 76,60,50"; do
    read -r ranks grid <<<"$spec"
    read -r w r <<<"$(job "$ranks" --grid "$grid" --size "${SIZE}x${SIZE}")"
    printf '%-8s %-12s %10.3f %10s\n' "$ranks" "$grid" "$w" "$r"
done

echo
echo "## compositing traffic at 1920x1080 (ranks as threads; frame s is not a timing of N machines)"
if [[ -e "$DATA/blunt_fin/bluntfinxyz.bin" ]]; then
    "$ROOT/target/release/examples/traffic" "$DATA/blunt_fin/bluntfinxyz.bin" "$DATA/blunt_fin/bluntfinq.bin" --size 1920x1080
else
    "$ROOT/target/release/examples/traffic" --size 1920x1080
fi
