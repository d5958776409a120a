#!/usr/bin/env bash
# One --stats-json figure of `gonio render` (STAT: seconds, write_seconds, scene_seconds, ...)
# for two binaries, alternated run by run and in order (old first in odd rounds, so neither
# always runs right after the other), ROUNDS rounds of every case. A case is
# SCENE:EXT:THREADS (SCENE `default` is the built-in scene; EXT the output's, exr or png).
# Prints one line per run, then per case the medians and the median (and range) of the
# per-round ratios new/old, and whether the two binaries' files agreed in every run.
# Usage: bench/ab.sh OLD_GONIO NEW_GONIO STAT ROUNDS CASE...
set -euo pipefail
# The binaries' paths are taken before the script moves to the checkout, whose root the
# scenes' paths are relative to.
old=$(realpath "$1") new=$(realpath "$2") stat=$3 rounds=$4
shift 4
cd "$(dirname "$0")/.."
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for r in $(seq 1 "$rounds"); do
    for case in "$@"; do
        IFS=: read -r scene ext t <<<"$case"
        args=(); [ "$scene" = default ] || args=("$scene")
        order="old new"; [ $((r % 2)) = 0 ] && order="new old"
        for b in $order; do
            bin=$old; [ $b = new ] && bin=$new
            "$bin" render ${args[@]+"${args[@]}"} --threads "$t" -o "$out/$b.$ext" \
                --stats-json "$out/s.json" >/dev/null 2>&1
            python3 -c "import json,sys; print('$r $case $b', json.load(open(sys.argv[1]))['$stat'])" "$out/s.json"
        done
        cmp -s "$out/old.$ext" "$out/new.$ext" || echo "$r $case files differ" >> "$out/differ.txt"
    done
done | tee "$out/runs.txt"
python3 - "$out/runs.txt" "$stat" "$@" <<'PY'
import collections, statistics, sys
d = collections.defaultdict(list)
for line in open(sys.argv[1]):
    r, case, b, v = line.split()
    d[(case, b)].append(float(v))
for case in sys.argv[3:]:
    o, n = d[(case, "old")], d[(case, "new")]
    q = [b / a for a, b in zip(o, n)]
    print(f"{case} {sys.argv[2]}: old {1e3 * statistics.median(o):.1f} ms, new "
          f"{1e3 * statistics.median(n):.1f} ms, ratio {statistics.median(q):.2f} "
          f"({min(q):.2f}-{max(q):.2f})")
PY
if [ -s "$out/differ.txt" ]; then cat "$out/differ.txt"; else echo "the two binaries' files are identical in every run"; fi
