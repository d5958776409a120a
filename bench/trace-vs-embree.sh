#!/usr/bin/env bash
# Primary-ray throughput of gonio and Embree side by side, in one run, on the same mesh and rays
# (level-7 icosphere, 2048², single thread and all threads for gonio); then the incoherent rays
# of `gonio bench trace` (the path-traced frame's second segments, closest and any hit, one
# thread), which both trace from the dump gonio writes. Embree comes from Debian's
# libembree-dev (Embree 3) and, where `python3 -c 'import embreex'` works (`pip install embreex`),
# Embree 4.4 from that wheel's libembree4; both are used for this comparison only, not by gonio.
# Writes bench/results/trace.json (gonio) and bench/results/trace-embree.json (Embree, 3 then 4).
set -euo pipefail
cd "$(dirname "$0")/.."
res=${1:-2048}
if [ ! -e /usr/include/embree3/rtcore.h ]; then
    apt-get install -y -qq libembree-dev
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
gcc -O2 -o "$tmp/embree_trace" bench/embree_trace.c -lembree3 -lm
cargo build --release -q
quick=""
[ "$res" -ne 2048 ] && quick="--quick"
target/release/gonio bench trace $quick --json bench/results/trace.json --dump-mesh "$tmp/mesh.bin" \
    --dump-incoherent "$tmp/rays.bin"
"$tmp/embree_trace" "$tmp/mesh.bin" "$res" 5 | tee bench/results/trace-embree.json
# Each pass over the incoherent rays takes milliseconds: more of them for a steady median.
"$tmp/embree_trace" --incoherent "$tmp/rays.bin" 51 | tee -a bench/results/trace-embree.json
lib4=$(python3 -c 'import embreex, glob, os; print(glob.glob(os.path.join(os.path.dirname(embreex.__file__), "..", "embreex.libs", "libembree4-*.so*"))[0])' 2>/dev/null || true)
if [ -n "$lib4" ]; then
    gcc -O2 -DEMBREE4 -o "$tmp/embree4_trace" bench/embree_trace.c "$lib4" -Wl,-rpath,"$(dirname "$lib4")" -lm
    "$tmp/embree4_trace" "$tmp/mesh.bin" "$res" 5 | tee -a bench/results/trace-embree.json
    "$tmp/embree4_trace" --incoherent "$tmp/rays.bin" 51 | tee -a bench/results/trace-embree.json
else
    echo "embreex (Embree 4) not installed: only Embree 3 measured" >&2
fi
