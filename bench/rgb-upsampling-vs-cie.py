#!/usr/bin/env python3
"""How faithful is `gonio convert SRC out.bsdf --to rgl --spectra` in colour (the RGB → spectrum
upsampling that pbrt-v4 files need), checked against the CIE tables rather than gonio's own
colour model (an analytic fit of the CIE 1931 matching functions, a 6504 K black body).

The test colours are the 24 ColorChecker patches (BabelColor average reflectances) as linear
sRGB under D65 (CIE 1931 2°), plus the sRGB primaries and greys. For each: `gonio generate
lambert --rho R,G,B`, `gonio convert … --to rgl --spectra`, `gonio eval` of the file at normal
incidence and exitance (π f(λ) is the spectrum's reflectance, as the file interpolates it); that
spectrum, linear between its samples and constant past 380/780 nm as pbrt-v4 interpolates it,
goes back to linear sRGB under D65 with the CIE tables (colour-science), and is compared with
R,G,B. Not part of the product: needs `pip install colour-science numpy` and a release build.
Usage: bench/rgb-upsampling-vs-cie.py [--gonio target/release/gonio] [--json F]
"""

import argparse
import io
import json
import os
import subprocess
import tempfile
import warnings

import numpy as np

warnings.filterwarnings("ignore")
import colour  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run(args):
    return subprocess.run(args, check=True, capture_output=True, text=True).stdout


def srgb_of(nm, refl):
    """Linear sRGB under D65 (CIE 1931 2°) of a reflectance sampled at `nm`."""
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    d65 = colour.SDS_ILLUMINANTS["D65"]
    grid = np.arange(360, 831)
    r = np.interp(grid, nm, refl)  # linear inside, constant past the ends
    x = cmfs.copy().align(colour.SpectralShape(360, 830, 1)).values
    e = d65.copy().align(colour.SpectralShape(360, 830, 1)).values
    xyz = (r[:, None] * e[:, None] * x).sum(0) / (e * x[:, 1]).sum()
    return colour.XYZ_to_RGB(xyz, colour.RGB_COLOURSPACES["sRGB"], apply_cctf_encoding=False)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--gonio", default=os.path.join(ROOT, "target/release/gonio"))
    ap.add_argument("--json")
    a = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="gonio-upsample-")
    patches = colour.SDS_COLOURCHECKERS["BabelColor Average"]
    colours = {}
    for name, sd in patches.items():
        s = sd.copy().align(colour.SpectralShape(360, 830, 1))
        colours[name] = np.clip(srgb_of(s.wavelengths, s.values), 0.0, 1.0)
    for name, c in [("sRGB red", [1, 0, 0]), ("sRGB green", [0, 1, 0]),
                    ("sRGB blue", [0, 0, 1]), ("white", [1, 1, 1]), ("grey 18 %", [0.18] * 3)]:
        colours[name] = np.array(c, float)
    rows = []
    for name, c in colours.items():
        src, out = os.path.join(tmp, "l.gonio"), os.path.join(tmp, "l.bsdf")
        rho = ",".join(f"{v:.6f}" for v in c)
        run([a.gonio, "generate", "lambert", "--rho", rho, "-o", src])
        run([a.gonio, "convert", src, out, "--to", "rgl", "--spectra", "-q"])
        text = subprocess.run([a.gonio, "eval", out], input="0,0,1,0,0,1\n", check=True,
                              capture_output=True, text=True).stdout
        head, vals = text.strip().splitlines()
        nm = [float(h[2:]) for h in head.split(",")]
        refl = np.pi * np.array([float(v) for v in vals.split(",")])
        back = srgb_of(np.array(nm), refl)
        err = float(np.abs(back - c).max())
        rows.append({"colour": name, "rgb": c.tolist(), "back": back.tolist(), "max_abs": err,
                     "min_reflectance": float(refl.min()), "max_reflectance": float(refl.max())})
        print(f"{name:18s} rgb {np.round(c, 4)} → {np.round(back, 4)}  max |Δ| {err:.4f}")
    errs = np.array([r["max_abs"] for r in rows[:24]])
    print(f"ColorChecker: median max|Δ| {np.median(errs):.4f}, worst {errs.max():.4f}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"colour_science": colour.__version__, "rows": rows,
                       "colorchecker_median": float(np.median(errs)),
                       "colorchecker_worst": float(errs.max())}, f, indent=1)


if __name__ == "__main__":
    main()
