#!/usr/bin/env bash
# Per-ray instruction and cache-miss counts of incoherent traversal, gonio beside Embree 3, on
# the same rays (the path frame's second segments at 160 × 128, 4 per pixel: `gonio bench
# trace --quick --dump-incoherent`), under valgrind's callgrind with its cache simulation: a
# 32 KB 8-way L1 and, as the last level, a 512 KB 8-way cache (this Zen 3 core's L2). Counts
# repeat exactly from run to run, so they compare what wall-clock time on a shared VM cannot.
# gonio: `crates/render/examples/trace.rs 1 160 0 [any] bounce [one]`, its one pass alone
# (`--toggle-collect` of the function that runs it; the caches warm from the setup, as they
# are in a render). Embree: `rtcIntersect1` / `rtcOccluded1` inclusive, over the warm-up and
# the one timed pass of `bench/embree_trace.c --incoherent RAYS 1`. (Counting a pass as the
# difference of two whole runs does not do for the misses: the simulated L2's misses move
# with where the allocations land, from run to run.)
# Usage: bench/trace-counts.sh [OUT.txt] (Embree's build quality: BUILD_QUALITY=MEDIUM).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-/dev/stdout}
command -v valgrind >/dev/null || apt-get install -y -qq valgrind
[ -e /usr/include/embree3/rtcore.h ] || apt-get install -y -qq libembree-dev
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cargo build --release -q --example trace -p gonio-render
cargo build --release -q
gcc -O2 -DBUILD_QUALITY="RTC_BUILD_QUALITY_${BUILD_QUALITY:-HIGH}" -o "$tmp/embree_trace" \
    bench/embree_trace.c -lembree3 -lm
target/release/gonio bench trace --quick --dump-mesh "$tmp/mesh.bin" \
    --dump-incoherent "$tmp/rays.bin" >/dev/null 2>&1
rays=$(python3 -c "import struct,sys; print(struct.unpack('<II', open(sys.argv[1],'rb').read(8))[1])" "$tmp/rays.bin")
sim=(--tool=callgrind --cache-sim=yes --D1=32768,8,64 --LL=524288,8,64)
# Ir, L1 data read misses, last-level data read misses of gonio's traced pass.
pass_totals() {
    valgrind "${sim[@]}" --toggle-collect='*counted_pass*' --callgrind-out-file=/dev/null "$@" 2>&1 |
        awk '/Collected/ {print $4, $8, $11}'
}
per_ray() { python3 -c "import sys; a, b, n = sys.argv[1].split(), sys.argv[2].split(), int(sys.argv[3]); print('%7.0f Ir %6.2f L1 misses %6.2f L2 misses per ray' % tuple((int(x) - int(y)) / n for x, y in zip(a, b)))" "$1" "$2" "$3"; }
{
    echo "rays: $rays in the dump, $(target/release/examples/trace 1 160 0 bounce setup) in trace.rs (the path frame's second segments);$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2)"
    n=$(target/release/examples/trace 1 160 0 bounce setup | cut -d' ' -f1)
    for mode in "" "any" "one" "any one"; do
        # shellcheck disable=SC2086
        a=$(pass_totals target/release/examples/trace 1 160 0 $mode bounce)
        printf 'gonio %-12s %s\n' "${mode:-closest}" "$(per_ray "$a" "0 0 0" "$n")"
    done
    valgrind "${sim[@]}" --callgrind-out-file="$tmp/embree.out" "$tmp/embree_trace" --incoherent "$tmp/rays.bin" 1 >/dev/null 2>&1
    for fn in rtcIntersect1 rtcOccluded1; do
        c=$(callgrind_annotate --inclusive=yes --show=Ir,D1mr,DLmr "$tmp/embree.out" | awk -v f="$fn" '!done && $0 ~ "\\?\\?\\?:" f " " {gsub(",", ""); gsub(/\([^)]*\)/, ""); print $1, $2, $3; done = 1}')
        printf 'embree3 %-10s %s\n' "$fn" "$(per_ray "$c" "0 0 0" $((2 * rays)))"
    done
} | tee "$out"
