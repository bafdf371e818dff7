#!/usr/bin/env bash
# Runs the README's examples against a loopback copy of the datasets, so that they cannot rot.
#
# The examples are README.md's fenced code blocks whose info string is `sh example` or `python example`
# (GitHub highlights them as sh / python and shows nothing of the second word). Each `sh example` block
# runs as one bash script (set -euo pipefail) with the `tetray` just built first on PATH; each `python
# example` block runs with a Python that has the package installed. Every block runs in a fresh folder.
#
# The datasets come from `python3 -m http.server` over ../shared/data on 127.0.0.1 (a free port), which
# TETRAY_DATA_URL points at, into a throwaway TETRAY_DATA_DIR: `example:NAME` and tetray.examples fetch
# exactly as they do from the upstream repositories, sha256 checks included, but never from the internet.
#
# Usage: scripts/readme_examples.sh [README]   (default README.md)
# Environment: TETRAY_EXAMPLES_PYTHON (a python with `tetray` installed; else $TETRAY_PY_VENV/bin/python;
# without either the python blocks are skipped with a message), CARGO_TARGET_DIR (as cargo's).
# Skips everything, with a message, when ../shared/data is absent. Finding no example block is a failure.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
readme=$(realpath "${1:-README.md}")
data="$root/../shared/data"
python=python3

say() { printf 'readme_examples.sh: %s\n' "$*"; }

if [[ ! -d "$data" ]]; then
    say "skipping: $data is absent (the shared datasets live beside the repository)"
    exit 0
fi

scratch=$(mktemp -d "${TMPDIR:-/tmp}/tetray-readme.XXXXXX")
server_pid=
cleanup() {
    local status=$?
    if [[ -n "$server_pid" ]]; then
        kill "$server_pid" 2>/dev/null || true
        wait "$server_pid" 2>/dev/null || true
    fi
    rm -rf "$scratch"
    exit "$status"
}
trap cleanup EXIT

# Split the README into one file per example block: NNN.sh / NNN.py.
"$python" - "$readme" "$scratch/blocks" <<'EOF'
import pathlib, re, sys
readme, out = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
out.mkdir()
fence = re.compile(r"^(`{3,}|~{3,})\s*(\S*)\s*(\S*)\s*$")
n, block, kind, opener = 0, None, None, None
for number, line in enumerate(readme.read_text().splitlines(), 1):
    if block is None:
        m = fence.match(line)
        if m and m.group(3) == "example" and m.group(2) in ("sh", "python"):
            block, kind, opener, start = [], m.group(2), m.group(1), number
    elif line.strip() == opener:
        n += 1
        suffix = "sh" if kind == "sh" else "py"
        (out / f"{n:03d}.{suffix}").write_text(f"# {readme.name}, line {start}\n" + "\n".join(block) + "\n")
        block = None
    else:
        block.append(line)
if block is not None:
    sys.exit(f"{readme}: line {start}: the example block is never closed")
EOF
shopt -s nullglob
blocks=("$scratch"/blocks/*)
if [[ ${#blocks[@]} -eq 0 ]]; then
    say "$readme has no example blocks (\`\`\`sh example or \`\`\`python example): that is a failure" >&2
    exit 1
fi

say "cargo build --release -p tetray-cli"
cargo build --release -p tetray-cli
target=${CARGO_TARGET_DIR:-$root/target}
[[ "$target" = /* ]] || target="$root/$target"
export PATH="$target/release:$PATH"

# The loopback server: port 0 picks a free one; http.server prints it.
"$python" -u -m http.server --bind 127.0.0.1 --directory "$data" 0 >"$scratch/server.log" 2>&1 &
server_pid=$!
port=
for _ in $(seq 100); do
    port=$(sed -n 's/^Serving HTTP on .* port \([0-9]*\).*/\1/p' "$scratch/server.log")
    [[ -n "$port" ]] && break
    sleep 0.1
done
if [[ -z "$port" ]]; then
    say "the loopback server did not start:" >&2
    cat "$scratch/server.log" >&2
    exit 1
fi
export TETRAY_DATA_URL="http://127.0.0.1:$port"
export TETRAY_DATA_DIR="$scratch/cache"
unset TETRAY_DATA_REGISTRY
export MPLBACKEND=Agg
say "datasets served from $data at $TETRAY_DATA_URL, cache $TETRAY_DATA_DIR"

example_python=${TETRAY_EXAMPLES_PYTHON:-}
if [[ -z "$example_python" && -n "${TETRAY_PY_VENV:-}" ]]; then
    example_python=$TETRAY_PY_VENV/bin/python
fi
if [[ -n "$example_python" ]] && ! "$example_python" -c "import tetray.examples" 2>/dev/null; then
    say "$example_python cannot import tetray.examples" >&2
    exit 1
fi

ran=0 skipped=0
for block in "${blocks[@]}"; do
    name=$(basename "$block")
    where=$(head -1 "$block" | sed 's/^# //')
    work="$scratch/work-$name"
    mkdir "$work"
    case "$block" in
        *.sh)
            say "running the sh example at $where"
            (cd "$work" && bash -euo pipefail -x "$block") || { say "the example at $where failed" >&2; exit 1; }
            ;;
        *.py)
            if [[ -z "$example_python" ]]; then
                say "skipping the python example at $where: no python with tetray (set TETRAY_EXAMPLES_PYTHON or TETRAY_PY_VENV)"
                skipped=$((skipped + 1))
                continue
            fi
            say "running the python example at $where"
            (cd "$work" && "$example_python" "$block") || { say "the example at $where failed" >&2; exit 1; }
            ;;
    esac
    ran=$((ran + 1))
done
say "$ran passed, 0 failed, $skipped skipped"
