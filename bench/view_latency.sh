#!/usr/bin/env bash
# tetray view's latency against tetray render, set up from scratch: a venv (bench/.venv-view) with
# `websockets` from PyPI, the release CLI; then bench/view_latency.py with the arguments given here
# (bench/view_latency.py --help; bench/README.md, "Viewer latency").
#
#   bench/view_latency.sh                                  # Blunt Fin (else the default dataset), 512² and 1024²
#   bench/view_latency.sh --sizes 512 --coarse-reps 20     # a quick one
#   BENCH_FRESH_VENV=1 bench/view_latency.sh               # rebuild the venv first
#   BENCH_SKIP_BUILD=1 bench/view_latency.sh               # use target/release/tetray as it is
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(dirname "$HERE")"
VENV="$HERE/.venv-view"
PYTHON="${PYTHON:-python3}"
start=$(date +%s.%N)

log() { printf '[bench/view_latency.sh] %s\n' "$*" >&2; }

# 1. The venv: websockets (its synchronous client) from PyPI.
if [[ "${BENCH_FRESH_VENV:-0}" == 1 ]]; then
    rm -rf "$VENV"
fi
if ! "$VENV/bin/python" -c "import websockets.sync.client" 2>/dev/null; then
    log "creating $VENV (websockets)"
    rm -rf "$VENV"
    "$PYTHON" -m venv "$VENV"
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check websockets
else
    log "reusing $VENV (websockets $("$VENV/bin/python" -c 'import websockets; print(websockets.__version__)'))"
fi

# 2. The CLI, release build: it serves (`tetray view`) and renders the reference frames (`tetray render`).
if [[ "${BENCH_SKIP_BUILD:-0}" != 1 ]]; then
    log "cargo build --release -p tetray-cli"
    (cd "$ROOT" && cargo build --release -p tetray-cli --quiet)
fi
TETRAY="$ROOT/target/release/tetray"
[[ -x "$TETRAY" ]] || { log "$TETRAY is missing"; exit 1; }

setup=$(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }')
log "setup took ${setup} s"

# 3. The benchmark.
exec "$VENV/bin/python" "$HERE/view_latency.py" --tetray "$TETRAY" --setup-seconds "$setup" "$@"
