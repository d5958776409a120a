#!/usr/bin/env python3
"""Cross-check of gonio's RGL writer (issue 14) against Mitsuba 3's `measured` plugin.

For each source (the shared RGL files, the shared Zemax file, a generated anisotropic GGX
table), `gonio convert SRC out.bsdf --to rgl` writes an RGL material file; then on the same
random direction pairs (uniform on the upper hemisphere, seeded):

- Mitsuba 3.9 (scalar_rgb) loads the written file and evaluates it; that must equal gonio's
  evaluation of the written file (the file says the same thing to both readers), and
- Mitsuba's values must match gonio's evaluation of the *source* within the error the writer
  reported (relative L2 of f·cos θo, cos²θo-weighted as `gonio convert` reports it).

Not part of the product: needs `pip install mitsuba==3.9.1 drjit==1.5.0` and a release build.
Usage: bench/rgl-writer-vs-mitsuba.py [--gonio target/release/gonio] [--n 20000] [--json F]
"""

import argparse
import io
import json
import os
import platform
import re
import subprocess
import tempfile

import numpy as np

from pairs import hemisphere

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, "..", "shared", "data")



def gonio_eval(gonio, path, pairs_csv):
    out = subprocess.run(
        [gonio, "eval", path, "-i", pairs_csv, "--simd", "reference"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return np.loadtxt(io.StringIO(out), delimiter=",", skiprows=1, ndmin=2)


def mitsuba_eval(path, wi, wo):
    import drjit as dr
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    bsdf = mi.load_dict({"type": "measured", "filename": path})
    ctx = mi.BSDFContext()
    si = dr.zeros(mi.SurfaceInteraction3f)
    out = np.zeros((len(wi), 3))
    for k, (a, b) in enumerate(zip(wi, wo)):
        # Mitsuba's si.wi is the measurement's incidence (gonio's wi); eval returns f·cos θo.
        si.wi = mi.Vector3f(*a)
        v = bsdf.eval(ctx, si, mi.Vector3f(*b))
        out[k] = np.array([v[0], v[1], v[2]]) / b[2]
    return out


def rel_l2(ref, x, wo):
    w = wo[:, 2:3] ** 2
    return float(np.sqrt((w * (x - ref) ** 2).sum() / (w * ref**2).sum()))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--gonio", default=os.path.join(ROOT, "target/release/gonio"))
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--json")
    a = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="gonio-rgl-")
    aniso = os.path.join(tmp, "ggx-aniso.gonio")
    subprocess.run(
        [a.gonio, "generate", "ggx-aniso", "--alpha-x", "0.2", "--alpha-y", "0.4", "-o", aniso],
        check=True,
        capture_output=True,
    )
    sources = [
        os.path.join(DATA, "rgl", f)
        for f in sorted(os.listdir(os.path.join(DATA, "rgl")))
    ] + [os.path.join(DATA, "zemax", "brown-vinyl-is-sa.bsdf"), aniso]
    rng = np.random.default_rng(5)
    wi, wo = hemisphere(rng, a.n), hemisphere(rng, a.n)
    pairs = os.path.join(tmp, "pairs.csv")
    np.savetxt(pairs, np.hstack([wi, wo]), delimiter=",", fmt="%.9f",
               header="wi_x,wi_y,wi_z,wo_x,wo_y,wo_z", comments="")
    rows = []
    for src in sources:
        out = os.path.join(tmp, os.path.basename(src) + ".rgl.bsdf")
        log = subprocess.run(
            [a.gonio, "convert", src, out, "--to", "rgl"],
            check=True, capture_output=True, text=True,
        ).stderr
        reported = float(re.search(r"relative L2 error ([0-9.]+) %", log).group(1)) / 100
        g_src = gonio_eval(a.gonio, src, pairs)
        g_out = gonio_eval(a.gonio, out, pairs)
        if g_src.shape[1] == 1:
            g_src = np.repeat(g_src, 3, axis=1)
        m_out = mitsuba_eval(out, wi, wo)
        scale = np.maximum(np.abs(g_out), 1e-3 * np.abs(g_out).max())
        same = np.abs(m_out - g_out) / scale
        row = {
            "source": os.path.basename(src),
            "written_bytes": os.path.getsize(out),
            "gonio_reported_rel_l2": reported,
            "mitsuba_vs_gonio_same_file_median_rel": float(np.median(same)),
            "mitsuba_vs_gonio_same_file_p99_rel": float(np.quantile(same, 0.99)),
            "mitsuba_vs_source_rel_l2": rel_l2(g_src, m_out, wo),
            "gonio_vs_source_rel_l2": rel_l2(g_src, g_out, wo),
        }
        rows.append(row)
        print(
            f"{row['source']:32s} Mitsuba = gonio on the written file: median {row['mitsuba_vs_gonio_same_file_median_rel']:.1e}, "
            f"p99 {row['mitsuba_vs_gonio_same_file_p99_rel']:.1e}; vs source: Mitsuba {100 * row['mitsuba_vs_source_rel_l2']:.2f} %, "
            f"gonio {100 * row['gonio_vs_source_rel_l2']:.2f} % (reported {100 * reported:.2f} %)"
        )
    if a.json:
        meta = {"machine": platform.processor() or platform.machine(), "pairs": a.n,
                "mitsuba": "3.9.1 scalar_rgb"}
        with open(a.json, "w") as f:
            json.dump({"meta": meta, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
