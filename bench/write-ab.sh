#!/usr/bin/env bash
# The output stage of `gonio render` (`write_seconds` of --stats-json: encoding and the atomic
# write with its fsync) of two binaries, alternated (bench/ab.sh): the Whitted frame
# (1280 × 1024) as EXR and as PNG at 1 and 2 threads, ROUNDS rounds (default 6).
# Usage: bench/write-ab.sh OLD_GONIO NEW_GONIO [ROUNDS]
set -euo pipefail
w=bench/scenes/rgl-whitted.toml
exec "$(dirname "$0")/ab.sh" "$1" "$2" write_seconds "${3:-6}" \
    "$w:exr:1" "$w:exr:2" "$w:png:1" "$w:png:2"
