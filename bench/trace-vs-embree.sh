#!/usr/bin/env bash
# Primary-ray throughput of gonio and Embree side by side, in one run, on the same mesh and rays
# (level-7 icosphere, 2048², single thread and all threads for gonio). Embree comes from Debian's
# libembree-dev (Embree 3) and is used for this comparison only; it is not a dependency of gonio.
# Writes bench/results/trace.json (gonio) and bench/results/trace-embree.json (Embree).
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
target/release/gonio bench trace $quick --json bench/results/trace.json --dump-mesh "$tmp/mesh.bin"
"$tmp/embree_trace" "$tmp/mesh.bin" "$res" 5 | tee bench/results/trace-embree.json
