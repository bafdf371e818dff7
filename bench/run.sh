#!/usr/bin/env bash
# tetray against VTK 9.7.1, set up from scratch: a throwaway venv (bench/.venv) with vtk and numpy from PyPI,
# Debian's EGL/GL libraries when they are missing, the release CLI; then bench/bench.py with the arguments
# given here (bench/bench.py --help; bench/README.md).
#
#   bench/run.sh                                   # all datasets, 512 and 1024, 3 frames each
#   bench/run.sh --datasets blunt_fin --sizes 512  # a quick one
#   BENCH_FRESH_VENV=1 bench/run.sh                # rebuild the venv first
#   BENCH_SKIP_BUILD=1 bench/run.sh                # use target/release/tetray as it is
#   BENCH_BASELINE=f501688 bench/run.sh            # also that commit's CLI (built in bench/.baseline),
#                                                  # its exact and MIP rows and the ratios to it
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(dirname "$HERE")"
VENV="$HERE/.venv"
PYTHON="${PYTHON:-python3}"
VTK_VERSION="9.7.1"
start=$(date +%s.%N)

log() { printf '[bench/run.sh] %s\n' "$*" >&2; }

# 1. The venv: vtk==9.7.1 and numpy from PyPI.
if [[ "${BENCH_FRESH_VENV:-0}" == 1 ]]; then
    rm -rf "$VENV"
fi
if ! "$VENV/bin/python" -c "import numpy, vtkmodules.vtkCommonCore as c; assert c.vtkVersion.GetVTKVersion() == '$VTK_VERSION'" 2>/dev/null; then
    log "creating $VENV (vtk==$VTK_VERSION, numpy)"
    rm -rf "$VENV"
    "$PYTHON" -m venv "$VENV"
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "vtk==$VTK_VERSION" numpy
else
    log "reusing $VENV ($("$VENV/bin/python" -c 'import vtkmodules.vtkCommonCore as c, numpy; print("vtk", c.vtkVersion.GetVTKVersion(), "numpy", numpy.__version__)'))"
fi

# 2. Headless OpenGL: the VTK wheel opens libEGL / libGL at run time (Mesa's llvmpipe without a GPU).
have_lib() { ldconfig -p | grep -q "$1"; }
if ! have_lib 'libEGL.so.1' || ! have_lib 'libEGL_mesa.so.0' || ! have_lib 'libGL.so.1'; then
    log "installing Debian's EGL/GL libraries"
    if [[ $(id -u) -ne 0 ]]; then
        log "not root: install libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri yourself"
        exit 1
    fi
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri >/dev/null
fi
export VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow
if ! "$VENV/bin/python" - <<'EOF' 2>/dev/null
from vtkmodules.vtkRenderingCore import vtkRenderWindow
import vtkmodules.vtkRenderingOpenGL2  # noqa: F401
w = vtkRenderWindow()
w.SetOffScreenRendering(1)
w.SetSize(8, 8)
w.Render()
assert w.GetClassName() == "vtkEGLRenderWindow", w.GetClassName()
EOF
then
    log "VTK cannot open a headless EGL window (VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow)"
    exit 1
fi

# 3. The CLI, release build.
if [[ "${BENCH_SKIP_BUILD:-0}" != 1 ]]; then
    log "cargo build --release -p tetray-cli"
    (cd "$ROOT" && cargo build --release -p tetray-cli --quiet)
fi
TETRAY="$ROOT/target/release/tetray"
[[ -x "$TETRAY" ]] || { log "$TETRAY is missing"; exit 1; }

# 3b. A baseline: the CLI at another commit, built in a worktree of its own (kept for the next run).
baseline_args=()
if [[ -n "${BENCH_BASELINE:-}" ]]; then
    commit=$(cd "$ROOT" && git rev-parse --short=7 "${BENCH_BASELINE}^{commit}") || { log "no commit $BENCH_BASELINE"; exit 1; }
    tree="$HERE/.baseline/$commit"
    if [[ ! -x "$tree/target/release/tetray" ]]; then
        log "building the baseline CLI at $commit in $tree"
        rm -rf "$tree"
        (cd "$ROOT" && git worktree prune && git worktree add --detach --force "$tree" "$commit" >/dev/null)
        (cd "$tree" && CARGO_TARGET_DIR="$tree/target" cargo build --release -p tetray-cli --quiet)
    fi
    baseline_args=(--baseline "$tree/target/release/tetray" --baseline-label "$commit")
fi

setup=$(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }')
log "setup took ${setup} s"

# 4. The benchmark.
exec "$VENV/bin/python" "$HERE/bench.py" --tetray "$TETRAY" --setup-seconds "$setup" "${baseline_args[@]}" "$@"
