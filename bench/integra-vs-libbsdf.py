#!/usr/bin/env python3
"""Cross-check of gonio's Integra DDR and SSDD readers and writers (issue 14) against libbsdf.

Two directions, on random direction pairs (uniform on the upper hemisphere, seeded):

1. gonio writes: tables (the shared Zemax file, a generated blinn table, a generated
   anisotropic GGX table) go through `gonio convert T out.ddr` (and `out.ssdd`, text and
   `--binary`); libbsdf reads the file and evaluates it; gonio evaluates the same file. No resampling is involved: the median relative
   difference must be ≤ 1e-4.
2. libbsdf writes: its DDR and SSDD writers convert the shared Zemax file (`libbsdf-tool
   convert`); gonio reads libbsdf's files and evaluates them beside libbsdf's own evaluation.
3. SDR/SDT: a specular reflectance and a transmittance per incidence (an RGB and a spectral
   file), written by gonio (`convert --specular`, then `.sdr`/`.sdt`) and by libbsdf's
   SdrWriter, evaluated by both at random incidences within the knots (`gonio eval
   --specular`, `libbsdf-tool specular`).
4. Tilted lobe axes: a made-up off-specular `.ddr` and a refracting `.ddt` with `sigmaT`, read by
   both, written by gonio as .ddr/.ddt and .ssdd (PARAM4_LIST) for libbsdf, and by libbsdf as
   .ssdd for gonio; the .ddt rows compare BTDF values (wo below the horizon).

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


SDR_RGB = """;; a clear coat (made-up numbers)
Source Measured
TypeColorModel RGB
sigma 7
 0 10 25 40 55 70 85
red def 0.04 0.0401 0.041 0.047 0.07 0.18 0.61 enddef
gre def 0.042 0.0421 0.043 0.049 0.072 0.185 0.62 enddef
blu def 0.05 0.0501 0.051 0.057 0.08 0.19 0.63 enddef
"""

SDT_SPECTRAL = """;; a tinted pane (made-up numbers)
Source Measured
TypeColorModel spectral 3
sigma 5
 0 20 45 70 89
wl 450 def 0.8 0.79 0.75 0.5 0.05 enddef
wl 550 def 0.85 0.84 0.8 0.55 0.06 enddef
wl 650 def 0.7 0.69 0.66 0.45 0.04 enddef
"""


def sdr_rows(a, tmp, rng):
    """SDR and SDT values of gonio and libbsdf at random incidences inside the knots."""
    rows = []
    lam = os.path.join(tmp, "black.gonio")
    for name, text, rho in [("coat.sdr", SDR_RGB, "0,0,0"), ("pane.sdt", SDT_SPECTRAL, None)]:
        src = os.path.join(tmp, name)
        with open(src, "w") as f:
            f.write(text)
        lo, hi = (0.0, 85.0) if name.endswith(".sdr") else (0.0, 89.0)
        sig = np.sort(rng.uniform(lo, hi, 2000))
        kind = "reflectance" if name.endswith(".sdr") else "transmittance"

        def gonio_at(f):
            rad = np.radians(sig)
            wi = np.stack([np.sin(rad), np.zeros_like(rad), np.cos(rad)], axis=1)
            p = os.path.join(tmp, "sigma-pairs.csv")
            np.savetxt(p, np.hstack([wi, np.tile([0.0, 0.0, 1.0], (len(sig), 1))]), delimiter=",",
                       fmt="%.12f", header="wi_x,wi_y,wi_z,wo_x,wo_y,wo_z", comments="")
            v = csv_values(run([a.gonio, "eval", f, "-i", p, "--specular"]))
            c = v.shape[1] // 3  # f, then R and T per channel
            return v[:, c:2 * c] if kind == "reflectance" else v[:, 2 * c:]

        def lb_at(f):
            out = run([a.tool, "-q", "specular", f, *[f"{x:.12f}" for x in sig]])
            lines = [l.split(",") for l in out.strip().splitlines()[1:] if l.startswith(kind)]
            return np.array([[float(x) for x in l[2:]] for l in lines])

        # gonio writes: the file attached to a table, then written alone as .sdr/.sdt.
        table = os.path.join(tmp, name + ".gonio")
        if rho is not None:
            run([a.gonio, "generate", "lambert", "--rho", rho, "-o", lam])
            run([a.gonio, "convert", lam, table, "--specular", src])
        else:
            run([a.gonio, "convert", src, table])
        # ... and as SSDD specular_* blocks (.ssdd).
        for ext in [name[-4:], ".ssdd"]:
            out = os.path.join(tmp, "by-gonio-" + name + ext)
            run([a.gonio, "convert", table, out])
            med, p99, mx = compare(gonio_at(src), lb_at(out))
            rows.append({"direction": "gonio writes, libbsdf reads", "format": ext,
                         "source": name, "median_rel": med, "p99_rel": p99, "max_rel": mx})
        # libbsdf writes (its SdrWriter, its SsddWriter), gonio reads.
        for ext in [name[-4:], ".ssdd"]:
            out = os.path.join(tmp, "by-libbsdf-" + name + ext)
            run([a.tool, "-q", "convert", src, out])
            med, p99, mx = compare(lb_at(out), gonio_at(out))
            rows.append({"direction": "libbsdf writes, gonio reads", "format": ext,
                         "source": name, "median_rel": med, "p99_rel": p99, "max_rel": mx})
    return rows


def tilted_text(transmission):
    """A DDR (or DDT) file whose lobe axis is tilted per incidence (sigmaT): off-specular
    reflection (the axis 10 % further from the normal than the mirror direction, made-up) or
    refraction into glass (n = 1.5). Smooth made-up RGB lobes, plane-symmetric. The σ knots
    stop short of 0° (DDR) and 90° (DDT), so that the offsets are extrapolated past the end
    knots (both programs extend the end cells)."""
    sig = [0, 15, 30, 45, 60, 80] if transmission else [5, 20, 35, 50, 65, 80, 90]
    if transmission:
        axis = [np.degrees(np.arcsin(np.sin(np.radians(x)) / 1.5)) for x in sig]
    else:
        axis = [min(1.1 * x, 90.0) for x in sig]
    phi = list(range(0, 181, 15))
    theta = [0, 1, 2, 4, 7, 11, 16, 22, 30, 40, 55, 70, 90, 120, 150, 180]
    out = [f";; a {'refracting pane' if transmission else 'off-specular coat'} (made-up numbers)",
           "Source Generated", "TypeSym PlaneSymmetrical", "TypeColorModel RGB",
           "TypeData Luminance Absolute",
           f"sigma {len(sig)}", " ".join(map(str, sig)), "sigmaT", " ".join(f"{x:.9g}" for x in axis),
           f"phi {len(phi)}", " ".join(map(str, phi)), f"theta {len(theta)}", " ".join(map(str, theta))]
    for ch, (kd, w) in zip(["red", "gre", "blu"], [(0.02, 20.0), (0.015, 30.0), (0.01, 40.0)]):
        out += [ch, "def"]
        for s in sig:
            for f in phi:
                row = [np.pi * (kd + 3.0 * (1 + s / 180) * np.exp(-(t / (w + s / 20)) ** 2)
                                * (1 + 0.2 * np.cos(np.radians(f)))) for t in theta]
                out.append(" ".join(f"{v:.9g}" for v in row))
        out.append("enddef")
    return "\n".join(out) + "\n"


def tilted_rows(a, tmp, g, lb, pairs):
    """Tilted lobe axes (DDR/DDT sigmaT, SSDD PARAM4_LIST): a hand-written file read by both,
    gonio's .ddr/.ddt and .ssdd read by libbsdf, libbsdf's SSDD read by gonio. Transmission
    pairs are the reflection pairs with wo mirrored below the horizon."""
    tpairs = os.path.join(tmp, "pairs-below.csv")
    p = np.loadtxt(pairs, delimiter=",", skiprows=1)
    p[:, 5] = -p[:, 5]
    np.savetxt(tpairs, p, delimiter=",", fmt="%.9f", header="wi_x,wi_y,wi_z,wo_x,wo_y,wo_z",
               comments="")
    rows = []
    for ext in [".ddr", ".ddt"]:
        pp = tpairs if ext == ".ddt" else pairs
        gv = lambda f: csv_values(run([a.gonio, "eval", f, "-i", pp, "--simd", "reference"]))
        lv = lambda f: csv_values(run([a.tool, "-q", "eval", f, pp, "--clamp-angles", "--nonneg"]))
        src = os.path.join(tmp, "tilted" + ext)
        with open(src, "w") as f:
            f.write(tilted_text(ext == ".ddt"))
        name = os.path.basename(src)
        med, p99, mx = compare(lv(src), gv(src))
        rows.append({"direction": "both read", "format": ext + " sigmaT", "source": name,
                     "median_rel": med, "p99_rel": p99, "max_rel": mx})
        for out_ext in [ext, ".ssdd"]:
            out = os.path.join(tmp, "tilted-by-gonio" + ext + out_ext)
            run([a.gonio, "convert", src, out])
            med, p99, mx = compare(gv(src), lv(out))
            rows.append({"direction": "gonio writes, libbsdf reads", "source": name,
                         "format": out_ext + (" sigmaT" if out_ext != ".ssdd" else " PARAM4"),
                         "median_rel": med, "p99_rel": p99, "max_rel": mx})
        out = os.path.join(tmp, "tilted-by-libbsdf" + ext + ".ssdd")
        run([a.tool, "-q", "convert", src, out])
        med, p99, mx = compare(lv(out), gv(out))
        rows.append({"direction": "libbsdf writes, gonio reads", "format": ".ssdd PARAM4",
                     "source": name, "median_rel": med, "p99_rel": p99, "max_rel": mx})
    return rows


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
    rows += sdr_rows(a, tmp, rng)
    rows += tilted_rows(a, tmp, g, lb, pairs)
    for r in rows:
        print(f"{r['direction']:28s} {r['format']:13s} {r['source']:26s} median {r['median_rel']:.1e}  "
              f"p99 {r['p99_rel']:.1e}  max {r['max_rel']:.1e}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"pairs": a.n, "libbsdf": "0.11.1 (eb62dc16)", "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
