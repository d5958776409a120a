#!/usr/bin/env bash
# The output stage of `gonio render` (`write_seconds` of --stats-json: encoding and the atomic
# write with its fsync) of two binaries, alternated: the Whitted frame (1280 × 1024) as EXR and
# as PNG at 1 and 2 threads, ROUNDS rounds (default 6). Prints one line per run, then per case
# the medians and the median of the per-round ratios new/old, and whether the files agreed in
# every run.
# Usage: bench/write-ab.sh OLD_GONIO NEW_GONIO [ROUNDS]
set -euo pipefail
old=$1 new=$2 rounds=${3:-6}
cd "$(dirname "$0")/.."
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for r in $(seq 1 "$rounds"); do
    for f in exr png; do
        for t in 1 2; do
            # The order alternates too (old first in odd rounds), so neither binary always
            # runs right after the other's write-back.
            order="old new"; [ $((r % 2)) = 0 ] && order="new old"
            for b in $order; do
                bin=$old; [ $b = new ] && bin=$new
                "$bin" render bench/scenes/rgl-whitted.toml --threads $t -o "$out/$b.$f" \
                    --stats-json "$out/s.json" >/dev/null 2>&1
                python3 -c "import json,sys; print('$r $f $t $b', json.load(open(sys.argv[1]))['write_seconds'])" "$out/s.json"
            done
            cmp -s "$out/old.$f" "$out/new.$f" || echo "$r $f $t files differ" >> "$out/differ.txt"
        done
    done
done | tee "$out/runs.txt"
python3 - "$out/runs.txt" <<'PY'
import collections, statistics, sys
d = collections.defaultdict(list)
for line in open(sys.argv[1]):
    r, f, t, b, v = line.split()
    d[(f, t, b)].append(float(v))
for f in ("exr", "png"):
    for t in ("1", "2"):
        o, n = d[(f, t, "old")], d[(f, t, "new")]
        q = [b / a for a, b in zip(o, n)]
        print(f"{f} {t} thread(s): old {1e3 * statistics.median(o):.1f} ms, new "
              f"{1e3 * statistics.median(n):.1f} ms, ratio {statistics.median(q):.2f} "
              f"({min(q):.2f}-{max(q):.2f})")
PY
if [ -s "$out/differ.txt" ]; then cat "$out/differ.txt"; else echo "the two binaries' files are identical in every run"; fi
