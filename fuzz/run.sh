#!/usr/bin/env bash
# Fuzzes every reader of tetray-io (and the cell splitter) with cargo-fuzz for a bounded time each.
#
#   fuzz/run.sh            # every target, 60 s each
#   fuzz/run.sh 300 msh    # only `msh`, 5 minutes
#
# Needs a nightly toolchain (libFuzzer's instrumentation) and cargo-fuzz, which it installs when missing.
# The corpora start from the hostile test files (crates/tetray-io/tests/hostile) and, when present, the
# small files of ../shared/data; what the fuzzer finds is kept in fuzz/corpus/ and crashes in
# fuzz/artifacts/ (both ignored by git). Not run in CI.
set -euo pipefail
cd "$(dirname "$0")"
SECONDS_EACH="${1:-60}"
shift || true
TARGETS=("$@")
[ ${#TARGETS[@]} -gt 0 ] || TARGETS=(vtk_legacy vtu plot3d off msh tetgen cells)

if ! rustup toolchain list 2>/dev/null | grep -q '^nightly'; then
    echo "fuzz/run.sh: cargo-fuzz needs a nightly Rust toolchain, and none is installed." >&2
    echo "  Install one with 'rustup toolchain install nightly' (this needs the network), then run this again." >&2
    echo "  Offline, the fuzz targets cannot be built; the readers' robustness tests (cargo test -p tetray-io)" >&2
    echo "  still run the hostile corpus and thousands of truncated and mutated files." >&2
    exit 2
fi
if ! cargo +nightly fuzz --help >/dev/null 2>&1; then
    echo "fuzz/run.sh: installing cargo-fuzz ..."
    if ! cargo install cargo-fuzz --locked; then
        echo "fuzz/run.sh: could not install cargo-fuzz ('cargo install cargo-fuzz' needs crates.io)." >&2
        exit 2
    fi
fi

# Seed corpora (idempotent: files are named after their source).
HOSTILE=../crates/tetray-io/tests/hostile
SHARED=../../shared/data
le32() {
    local n=$1
    printf "$(printf '\\x%02x\\x%02x\\x%02x\\x%02x' $((n & 255)) $(((n >> 8) & 255)) $(((n >> 16) & 255)) $(((n >> 24) & 255)))"
}
seed() { # seed TARGET NAME < bytes
    mkdir -p "corpus/$1"
    cat > "corpus/$1/seed-$2"
}
for f in "$HOSTILE"/*; do
    name=$(basename "$f")
    case "$name" in
        *.vtk) seed vtk_legacy "$name" < "$f" ;;
        *.vtu) seed vtu "$name" < "$f" ;;
        *.off) seed off "$name" < "$f" ;;
        *.msh) seed msh "$name" < "$f" ;;
        *.ele) { cat "${f%.ele}.node"; printf '\0'; cat "$f"; } | seed tetgen "$name" ;;
        *.x)
            q="${f%.x}.q"
            {
                le32 "$(wc -c < "$f")"
                cat "$f"
                if [ -f "$q" ]; then cat "$q"; fi
            } | seed plot3d "$name"
            ;;
    esac
done
for small in vtk_small_tets/tetraMesh.vtk vtk_post_pressure_tets/post.vtk vtk_cylinder_tets/CylinderLinear.vtk; do
    if [ -f "$SHARED/$small" ]; then seed vtk_legacy "$(basename "$small")" < "$SHARED/$small"; fi
done
if [ -f "$SHARED/vtk_small_tets/Tetrahedron.vtu" ]; then
    seed vtu Tetrahedron.vtu < "$SHARED/vtk_small_tets/Tetrahedron.vtu"
fi
printf '\x0c\x08\x00\x01\x03\x02\x04\x05\x07\x06\x0d\x06\x00\x02\x01\x03\x05\x04\x0e\x05\x00\x01\x02\x03\x04' | seed cells mixed

status=0
for target in "${TARGETS[@]}"; do
    echo "== $target: ${SECONDS_EACH} s"
    mkdir -p "corpus/$target"
    if ! cargo +nightly fuzz run "$target" "corpus/$target" -- \
        -max_total_time="$SECONDS_EACH" -timeout=10 -rss_limit_mb=4096 -max_len=65536 -print_final_stats=1; then
        echo "fuzz/run.sh: $target found a failure; see fuzz/artifacts/$target/" >&2
        status=1
    fi
done
exit $status
