#!/usr/bin/env python3
"""Cross-check of gonio's Integra DDR and SSDD readers and writers (issue 14) against libbsdf.

Two directions, on random direction pairs (uniform on the upper hemisphere, seeded):

1. gonio writes: tables (the shared Zemax file, a generated blinn table, a generated
   anisotropic GGX table) go through `gonio convert T out.ddr` (and `out.ssdd`, text and
   `--binary`); libbsdf reads the file and evaluates it; gonio evaluates the same file. No resampling is involved: the median relative
   difference must be ≤ 1e-4.
2. libbsdf writes: its DDR and SSDD writers convert the shared Zemax file (`libbsdf-tool
   convert`); gonio reads libbsdf's files and evaluates them beside libbsdf's own evaluation.

libbsdf extrapolates past the end knots and never clamps negative interpolated values;
`--clamp-angles --nonneg` makes it follow DESIGN.md's table rules (clamp, ≥ 0), which is
what gonio does. Needs libbsdf and bench/libbsdf-tool built (bench/libbsdf-tool/README.md).
Usage: bench/integra-vs-libbsdf.py [--gonio target/release/gonio]
       [--tool /work/peers/libbsdf/build/libbsdf-tool] [--n 20000] [--json F]
"""

import argparse
import io
import json
import os
import subprocess
import tempfile

import numpy as np

from pairs import hemisphere

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, "..", "shared", "data")



def csv_values(text):
    return np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, ndmin=2)


def run(args):
    return subprocess.run(args, check=True, capture_output=True, text=True).stdout


def compare(a, b):
    """Median and 99th percentile of |a − b| / max(|a|, 1e-3 max|a|), and the max."""
    scale = np.maximum(np.abs(a), 1e-3 * np.abs(a).max())
    d = np.abs(a - b) / scale
    return float(np.median(d)), float(np.quantile(d, 0.99)), float(d.max())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--gonio", default=os.path.join(ROOT, "target/release/gonio"))
    ap.add_argument("--tool", default="/work/peers/libbsdf/build/libbsdf-tool")
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--json")
    a = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="gonio-ddr-")
    rng = np.random.default_rng(11)
    pairs = os.path.join(tmp, "pairs.csv")
    np.savetxt(pairs, np.hstack([hemisphere(rng, a.n), hemisphere(rng, a.n)]), delimiter=",",
               fmt="%.9f", header="wi_x,wi_y,wi_z,wo_x,wo_y,wo_z", comments="")
    g = lambda f: csv_values(run([a.gonio, "eval", f, "-i", pairs, "--simd", "reference"]))
    lb = lambda f: csv_values(run([a.tool, "-q", "eval", f, pairs, "--clamp-angles", "--nonneg"]))

    blinn = os.path.join(tmp, "blinn.gonio")
    ggx = os.path.join(tmp, "ggx-aniso.gonio")
    run([a.gonio, "generate", "blinn", "-o", blinn])
    run([a.gonio, "generate", "ggx-aniso", "-o", ggx])
    rows = []
    outputs = [(".ddr", []), (".ssdd", []), (".binary.ssdd", ["--binary"])]
    for src in [os.path.join(DATA, "zemax", "brown-vinyl-is-sa.bsdf"), blinn, ggx]:
        for ext, flags in outputs:
            out = os.path.join(tmp, os.path.basename(src) + ext)
            run([a.gonio, "convert", src, out, *flags])
            med, p99, mx = compare(g(src), lb(out))
            gm, _, _ = compare(g(src), g(out))
            rows.append({"direction": "gonio writes, libbsdf reads", "format": ext,
                         "source": os.path.basename(src), "median_rel": med, "p99_rel": p99,
                         "max_rel": mx, "gonio_round_trip_median_rel": gm})
    # libbsdf writes the Zemax file as DDR and SSDD; gonio reads them.
    zemax = os.path.join(DATA, "zemax", "brown-vinyl-is-sa.bsdf")
    for ext, flags in outputs:
        out = os.path.join(tmp, "vinyl-by-libbsdf" + ext)
        run([a.tool, "-q", "convert", zemax, out, *flags])
        med, p99, mx = compare(lb(out), g(out))
        rows.append({"direction": "libbsdf writes, gonio reads", "format": ext,
                     "source": "brown-vinyl-is-sa.bsdf", "median_rel": med, "p99_rel": p99,
                     "max_rel": mx})
    for r in rows:
        print(f"{r['direction']:28s} {r['format']:13s} {r['source']:26s} median {r['median_rel']:.1e}  "
              f"p99 {r['p99_rel']:.1e}  max {r['max_rel']:.1e}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"pairs": a.n, "libbsdf": "0.11.1 (eb62dc16)", "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
