#!/usr/bin/env python3
"""Reference values of Mitsuba 3's `measured` BSDF `sample`, `pdf` and `eval` on the RGL files.

Not part of the product: a peer for checking gonio's importance sampling. Needs
`pip install mitsuba==3.9.1 drjit==1.5.0 numpy` (the scalar variant needs no LLVM). For each RGL
file (default: every ../shared/data/rgl/*.bsdf) it loads `{'type': 'measured', 'filename': path}`
with the `scalar_rgb` variant and, for 9 fixed incident directions (θi = 20°, 55°, 80° from the
normal × φi = 0°, 37°, 200°):

- `cases`: for each of 8 fixed 2D samples u, `bsdf.sample(ctx, si, 0.5, u)` → bs.wo, bs.pdf and the
  returned weight, then `bsdf.pdf(ctx, si, bs.wo)` and `bsdf.eval(ctx, si, bs.wo)` at that wo;
- `pdf_points`: `bsdf.pdf` and `bsdf.eval` at 7 fixed wo (mirror, near-mirror, normal, retro = wi,
  and three fixed directions), so a pdf can be compared without going through sampling. At the
  exact mirror direction the half vector is the normal, where Mitsuba's pdf is 0 (the table's
  density in its u-parametrization vanishes at θm = 0); near-mirror (θo = θi + 1° opposite wi)
  is the usable peak value.

Conventions (the same as bench/rgl-vs-mitsuba.py, whose eval cross-check against gonio passes):
everything is in the local shading frame, z = normal; gonio's wi (towards the light, the table's
incident direction) is Mitsuba's si.wi, gonio's wo (towards the viewer) is Mitsuba's wo / bs.wo.
si.sh_frame is set to the identity (s = x, t = y, n = z), so local = world; the plugin reads si.wi
and wo as local vectors anyway. Mitsuba's eval is f·cos θo and the sample weight is
f·cos θo / pdf, as returned; pdf is per unit solid angle of wo. scalar_rgb computes in float32:
the inputs written out (wi, u, wo) are the exact float32 values that were passed, and every number
is the exact float32 result printed as a Python double (repr).

Usage: bench/rgl-sample-golden.py [--json bench/results/rgl-sample-golden.json] [files...]
"""

import argparse
import glob
import json
import math
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
DATA = os.path.join(ROOT, "..", "shared", "data", "rgl")
VARIANT = "scalar_rgb"

THETA_I_DEG = [20.0, 55.0, 80.0]
PHI_I_DEG = [0.0, 37.0, 200.0]
U_LIST = [(0.1, 0.2), (0.5, 0.5), (0.9, 0.05), (0.33, 0.77), (0.999, 0.999), (0.001, 0.5), (0.6, 0.3),
          (0.25, 0.95)]
SAMPLE1 = 0.5  # unused by `measured`
# pdf_points besides mirror, normal and retro: fixed absolute directions (θo, φo) in degrees.
FIXED_WO_DEG = [(30.0, 90.0), (60.0, 250.0), (75.0, 10.0)]


def f32(x):
    """The float32 value of x, as a Python float (exact)."""
    return float(np.float32(x))


def sph(theta_deg, phi_deg):
    t, p = math.radians(theta_deg), math.radians(phi_deg)
    return [f32(math.sin(t) * math.cos(p)), f32(math.sin(t) * math.sin(p)), f32(math.cos(t))]


def num(x):
    """JSON has no NaN/inf: write them as strings so they stay visible."""
    x = float(x)
    return x if math.isfinite(x) else repr(x)


def vec(v):
    return [num(v[i]) for i in range(3)]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", default=os.path.join(HERE, "results", "rgl-sample-golden.json"))
    ap.add_argument("files", nargs="*")
    a = ap.parse_args()
    files = a.files or sorted(glob.glob(os.path.join(DATA, "*.bsdf")))
    import drjit as dr
    import mitsuba as mi
    mi.set_variant(VARIANT)
    ctx = mi.BSDFContext()

    def make_si(wi):
        si = dr.zeros(mi.SurfaceInteraction3f)
        si.sh_frame = mi.Frame3f(mi.Vector3f(1, 0, 0), mi.Vector3f(0, 1, 0), mi.Vector3f(0, 0, 1))
        si.n = mi.Normal3f(0, 0, 1)
        si.wi = mi.Vector3f(*wi)
        assert list(si.to_local(mi.Vector3f(*wi))) == list(si.wi)  # identity frame: local = world
        return si

    report = {
        "meta": {
            "script": "bench/rgl-sample-golden.py",
            "mitsuba": mi.__version__, "drjit": dr.__version__, "variant": VARIANT,
            "precision": "float32 (scalar_rgb); inputs are the float32 values passed, outputs the "
                         "float32 results, both written as exact Python doubles",
            "frame": "local shading frame, z = normal; si.sh_frame = identity so local = world",
            "convention": "wi = Mitsuba si.wi = gonio wi (towards the light, the table's incident "
                          "direction); wo = Mitsuba wo / bs.wo = gonio wo (towards the viewer)",
            "sample": "bs, weight = bsdf.sample(BSDFContext(), si, sample1, Point2f(u[0], u[1])); "
                      "the plugin swaps the components internally (it warps (u[1], u[0]))",
            "weight": "weight = f·cosθo/pdf as returned by Mitsuba (0 where bs.wo.z <= 0; bs.wo and "
                      "bs.pdf are reported as returned even then)",
            "eval": "bsdf.eval = f·cosθo as returned by Mitsuba (not f)",
            "pdf": "bsdf.pdf and bs.pdf: density per unit solid angle of wo",
            "sample1": SAMPLE1,
            "u_list": [[f32(x), f32(y)] for x, y in U_LIST],
            "theta_i_deg": THETA_I_DEG, "phi_i_deg": PHI_I_DEG,
            "pdf_point_labels": ["mirror (-wi.x, -wi.y, wi.z): Mitsuba's pdf is 0 there (half vector = "
                                 "normal, where the plugin's u-space density vanishes); eval is not",
                                 "near_mirror (theta_o = theta_i + 1 deg, phi_o = phi_i + 180 deg)",
                                 "normal (0, 0, 1)", "retro (= wi)"]
                                + [f"fixed theta_o={t:g} phi_o={p:g} deg" for t, p in FIXED_WO_DEG],
        },
        "files": {},
    }
    for path in files:
        name = os.path.basename(path)
        bsdf = mi.load_dict({"type": "measured", "filename": path})
        cases, points = [], []
        # Does the plugin fold wi into a reduced azimuth range (anisotropic files only)? With the
        # fold, eval at (wi, wo) and at both mirrored in y is bit-identical; without, it is not.
        rng = np.random.default_rng(5)
        same = 0
        for _ in range(64):
            wi_, wo_ = [sph(rng.uniform(5, 85), rng.uniform(0, 360)) for _ in range(2)]
            e1 = list(bsdf.eval(ctx, make_si(wi_), mi.Vector3f(*wo_)))
            e2 = list(bsdf.eval(ctx, make_si([wi_[0], -wi_[1], wi_[2]]), mi.Vector3f(wo_[0], -wo_[1], wo_[2])))
            same += e1 == e2
        probe = (f"{same}/64 y-mirrored (wi, wo) pairs give bit-identical eval (64/64 would mean the plugin "
                 "folds the azimuth; files with a single phi_i are isotropic and are not folded)")
        for th in THETA_I_DEG:
            for ph in PHI_I_DEG:
                wi = sph(th, ph)
                si = make_si(wi)
                for u in U_LIST:
                    uu = [f32(u[0]), f32(u[1])]
                    bs, w = bsdf.sample(ctx, si, SAMPLE1, mi.Point2f(*uu))
                    cases.append({
                        "theta_i_deg": th, "phi_i_deg": ph, "wi": wi, "u": uu,
                        "wo": vec(bs.wo), "pdf": num(bs.pdf), "weight": vec(w),
                        "pdf_at_wo": num(bsdf.pdf(ctx, si, bs.wo)),
                        "eval_at_wo": vec(bsdf.eval(ctx, si, bs.wo)),
                    })
                wos = [("mirror", [-wi[0], -wi[1], wi[2]]), ("near_mirror", sph(th + 1.0, ph + 180.0)),
                       ("normal", [0.0, 0.0, 1.0]), ("retro", list(wi))]
                wos += [(f"fixed {t:g} {p:g}", sph(t, p)) for t, p in FIXED_WO_DEG]
                for label, wo in wos:
                    v = mi.Vector3f(*wo)
                    points.append({"theta_i_deg": th, "phi_i_deg": ph, "wi": wi, "label": label, "wo": wo,
                                   "pdf": num(bsdf.pdf(ctx, si, v)), "eval": vec(bsdf.eval(ctx, si, v))})
        report["files"][name] = {"azimuth_reduction_probe": probe, "cases": cases, "pdf_points": points}

        # Sanity summary (printed only).
        ok = [c for c in cases if isinstance(c["pdf"], float) and c["pdf"] > 0 and c["wo"][2] > 0]
        fin = all(isinstance(x, float) for c in cases for x in c["weight"])
        rel = [abs(c["pdf_at_wo"] - c["pdf"]) / c["pdf"] for c in ok]
        wrel = [abs(c["weight"][k] - c["eval_at_wo"][k] / c["pdf_at_wo"]) / abs(c["weight"][k])
                for c in ok for k in range(3) if c["weight"][k] != 0 and c["pdf_at_wo"] > 0]
        neg = sum(1 for c in cases for x in c["weight"] if isinstance(x, float) and x < 0)
        print(f"{name}: {len(cases)} samples, {len(ok)} with pdf > 0 and wo above the horizon; weights "
              f"finite: {fin}; negative weight channels: {neg}; |pdf(wo) - bs.pdf|/bs.pdf max "
              f"{max(rel):.2e}; |weight - eval/pdf|/|weight| max {max(wrel):.2e}; "
              f"{sum(1 for p in points if p['pdf'] > 0)}/{len(points)} pdf_points > 0; {probe}", flush=True)
    os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
    with open(a.json, "w") as f:
        json.dump(report, f, indent=1)
    print("wrote", a.json)


if __name__ == "__main__":
    sys.exit(main())
