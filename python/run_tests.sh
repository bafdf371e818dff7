#!/usr/bin/env bash
# The Python package's tests, from a fresh clone with only the toolchains (python3, cargo):
#   1. a throwaway virtual environment (python3 -m venv),
#   2. `pip install ./python` (pip runs maturin, which builds crates/tetray-py in release mode),
#   3. the test dependencies: pytest numpy meshio pyvista matplotlib tqdm anywidget,
#   4. the CLI binary (cargo build --release -p tetray-cli) for the bit-for-bit comparisons,
#   5. pytest python/tests; its exit code is this script's, and "no tests collected" (5) is a failure.
# Environment: PYTHON (default python3), TETRAY_PY_VENV (a venv folder to use and keep instead of a
# throwaway one), PYTEST_ARGS (extra pytest arguments), CARGO_TARGET_DIR (as cargo's).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
python=${PYTHON:-python3}
start=$SECONDS

step() { printf '\n== run_tests.sh [%3ds]: %s\n' "$((SECONDS - start))" "$*"; }

if [[ -n "${TETRAY_PY_VENV:-}" ]]; then
    venv=$TETRAY_PY_VENV
else
    scratch=$(mktemp -d "${TMPDIR:-/tmp}/tetray-py-tests.XXXXXX")
    trap 'rm -rf "$scratch"' EXIT
    venv=$scratch/venv
fi

step "creating the virtual environment $venv ($($python --version 2>&1))"
[[ -x "$venv/bin/python" ]] || "$python" -m venv "$venv"
pip=("$venv/bin/python" -m pip --disable-pip-version-check)

step "pip install ./python (maturin builds the native module tetray._tetray in release mode)"
"${pip[@]}" install --quiet "$root/python"

step "pip install pytest numpy meshio pyvista matplotlib tqdm anywidget"
"${pip[@]}" install --quiet pytest numpy meshio pyvista matplotlib tqdm anywidget

step "cargo build --release -p tetray-cli (the CLI the images are compared with)"
cargo build --release -p tetray-cli

step "pytest python/tests"
export MPLBACKEND=Agg
set +e
# shellcheck disable=SC2086
"$venv/bin/python" -m pytest "$root/python/tests" -ra ${PYTEST_ARGS:-}
status=$?
set -e
if [[ $status -eq 5 ]]; then
    echo "run_tests.sh: pytest collected no tests: that is a failure" >&2
    status=1
fi
step "done: pytest exit code $status"
exit $status
