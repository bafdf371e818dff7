#!/usr/bin/env bash
# Reading speed, tetray against VTK 9.7.1's readers (bench/read.py --help; bench/README.md, "Reading"):
# the venv bench/.venv with vtk and numpy from PyPI (shared with run.sh; reused when it has them), the
# release build of tetray-io's read_time example, then bench/read.py with the arguments given here.
#
#   bench/read.sh                     # 4.85 M tets, VTU zlib and raw, legacy binary, best of 5
#   bench/read.sh --n 60 --reps 3     # a quick one (1 M tets)
#   BENCH_SKIP_BUILD=1 bench/read.sh  # use target/release/examples/read_time as it is
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(dirname "$HERE")"
VENV="$HERE/.venv"
PYTHON="${PYTHON:-python3}"
VTK_VERSION="9.7.1"

log() { printf '[bench/read.sh] %s\n' "$*" >&2; }

if [[ "${BENCH_FRESH_VENV:-0}" == 1 ]]; then
    rm -rf "$VENV"
fi
if ! "$VENV/bin/python" -c "import numpy, vtkmodules.vtkCommonCore as c; assert c.vtkVersion.GetVTKVersion() == '$VTK_VERSION'" 2>/dev/null; then
    log "creating $VENV (vtk==$VTK_VERSION, numpy)"
    rm -rf "$VENV"
    "$PYTHON" -m venv "$VENV"
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "vtk==$VTK_VERSION" numpy
fi

if [[ "${BENCH_SKIP_BUILD:-0}" != 1 ]]; then
    log "cargo build --release -p tetray-io --example read_time"
    (cd "$ROOT" && cargo build --release -p tetray-io --example read_time --quiet)
fi
READ_TIME="$ROOT/target/release/examples/read_time"
[[ -x "$READ_TIME" ]] || { log "$READ_TIME is missing"; exit 1; }

exec "$VENV/bin/python" "$HERE/read.py" --read-time "$READ_TIME" "$@"
