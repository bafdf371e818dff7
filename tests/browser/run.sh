#!/usr/bin/env bash
# The browser tests of `tetray view`, from a fresh clone with the toolchains and Debian's Chromium:
#   1. Chromium and its driver must be there (/usr/bin/chromium, /usr/bin/chromedriver, or TETRAY_CHROMIUM /
#      TETRAY_CHROMEDRIVER): `apt-get install chromium chromium-driver`; nothing is downloaded for them
#      (Selenium is given both paths and SE_OFFLINE=true keeps Selenium Manager from fetching anything),
#   2. a throwaway virtual environment with selenium pytest numpy pillow from PyPI,
#   3. the CLI (cargo build --release -p tetray-cli), which serves the page and renders the reference images,
#   4. pytest tests/browser; its exit code is this script's, and "no tests collected" (5) is a failure.
# Environment: PYTHON (default python3), TETRAY_BROWSER_VENV (a venv folder to use and keep instead of a
# throwaway one), TETRAY_SCREENSHOTS (where the screenshots go; default a new temporary folder, printed at
# the end), PYTEST_ARGS (extra pytest arguments), CARGO_TARGET_DIR (as cargo's), TETRAY_CLI (a built binary).
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/../.." && pwd)
cd "$root"
python=${PYTHON:-python3}
chromium=${TETRAY_CHROMIUM:-/usr/bin/chromium}
chromedriver=${TETRAY_CHROMEDRIVER:-/usr/bin/chromedriver}
start=$SECONDS

step() { printf '\n== tests/browser/run.sh [%3ds]: %s\n' "$((SECONDS - start))" "$*"; }

for program in "$chromium" "$chromedriver"; do
    if [[ ! -x $program ]]; then
        echo "tests/browser/run.sh: $program is missing: apt-get install chromium chromium-driver" >&2
        exit 1
    fi
done
step "$("$chromium" --version 2>/dev/null | head -n 1), $("$chromedriver" --version | head -n 1 | cut -d' ' -f1-2)"

if [[ -n "${TETRAY_BROWSER_VENV:-}" ]]; then
    venv=$TETRAY_BROWSER_VENV
else
    scratch=$(mktemp -d "${TMPDIR:-/tmp}/tetray-browser-tests.XXXXXX")
    trap 'rm -rf "$scratch"' EXIT
    venv=$scratch/venv
fi

step "virtual environment $venv ($($python --version 2>&1)): selenium pytest numpy pillow"
[[ -x "$venv/bin/python" ]] || "$python" -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check selenium pytest numpy pillow

if [[ -z "${TETRAY_CLI:-}" ]]; then
    step "cargo build --release -p tetray-cli (serves the page, renders the reference images)"
    cargo build --release -p tetray-cli
fi

step "pytest tests/browser"
export SE_OFFLINE=true TETRAY_CHROMIUM="$chromium" TETRAY_CHROMEDRIVER="$chromedriver"
set +e
# -p no:cacheprovider: no .pytest_cache in the source tree.
# shellcheck disable=SC2086
"$venv/bin/python" -m pytest "$here" -ra -p no:cacheprovider ${PYTEST_ARGS:-}
status=$?
set -e
if [[ $status -eq 5 ]]; then
    echo "tests/browser/run.sh: pytest collected no tests: that is a failure" >&2
    status=1
fi
step "done: pytest exit code $status"
exit $status
