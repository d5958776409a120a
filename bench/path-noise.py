#!/usr/bin/env python3
"""Noise of the path-traced frame over many seeds: gonio (one or more binaries) and Mitsuba 3.

`bench/path-vs-mitsuba.py` compares one 64-spp image of each renderer with a reference. On
this frame (examples/rgl-envmap.toml at 320×256, 64 spp, max_depth 5) the error of one image
is heavy-tailed (a few caustic paths through the glossy spheres to the sun), so one seed says
little. This script renders `--seeds` images per renderer and reports, against a converged
image:
- `rmse`: sqrt of the mean over the seeds of mean((img − ref)²), over mean(ref);
- `median_rmse`: the median over the seeds of each image's relative RMSE;
- `clipped_rmse`: as `rmse` with each error clipped to ±5·mean(ref) (the fireflies' share
  removed: what is left is the noise of the bulk of the pixels);
- `median_abs`: the mean over the seeds of the median |img − ref|, over mean(ref).

References: Mitsuba's 4096-spp image cached by path-vs-mitsuba.py, and gonio's own converged
image (`--gonio-ref`, rendered at `--gonio-ref-spp` with the first binary when missing, and
reused while the file exists: delete it when the renderer's image changes); gonio
evaluates the measurements in their own orientation, so it converges to its own image
(DESIGN.md 1), and each renderer is compared with its own. With `--incidence viewer` gonio
renders a copy of the scene whose materials read their files as Mitsuba does (the material
key `incidence = "viewer"`), so both renderers converge to the same image and gonio's
`vs_mitsuba_ref` figures compare like with like.

Not part of the product: needs mitsuba==3.9.1, drjit==1.5.0, numpy (see path-vs-mitsuba.py).

Usage:
  bench/path-noise.py --gonio target/release/gonio [--gonio /tmp/other] [--seeds 8]
      [--threads 2] [--incidence light|viewer] [--json bench/results/path-noise.json]
"""

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import tomllib

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location("pvm", os.path.join(HERE, "path-vs-mitsuba.py"))
pvm = importlib.util.module_from_spec(spec)
spec.loader.exec_module(pvm)


def metrics(imgs, ref):
    m = float(np.mean(ref))
    mse = [float(np.mean((i - ref) ** 2)) for i in imgs]
    clipped = [float(np.mean(np.clip(i - ref, -5 * m, 5 * m) ** 2)) for i in imgs]
    return {
        "rmse": float(np.sqrt(np.mean(mse)) / m),
        "median_rmse": float(np.median(np.sqrt(mse)) / m),
        "clipped_rmse": float(np.sqrt(np.mean(clipped)) / m),
        "median_abs": float(np.mean([np.median(np.abs(i - ref)) for i in imgs]) / m),
        "per_seed_rmse": [float(np.sqrt(x) / m) for x in mse],
    }


def gonio_image(mi, binary, cfg, spp, seed, threads, out):
    cmd = [binary, "render", cfg["scene"], "--width", str(cfg["width"]), "--height",
           str(cfg["height"]), "--spp", str(spp), "--max-depth", str(cfg["max_depth"]),
           "--seed", str(seed), "--threads", str(threads), "-q", "-o", out]
    subprocess.run(cmd, check=True, capture_output=True)
    return pvm.read_exr(mi, out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--gonio", action="append", required=True, help="a gonio binary (repeatable)")
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--incidence", choices=["light", "viewer"], default="light",
                    help="how gonio's materials read their files (the scene key)")
    ap.add_argument("--gonio-ref", help="gonio's converged image (default: one per reading in /tmp)")
    ap.add_argument("--gonio-ref-spp", type=int, default=2048)
    ap.add_argument("--json")
    a = ap.parse_args()
    if a.gonio_ref is None:
        a.gonio_ref = "/tmp/gonio-path-noise-ref" + ("" if a.incidence == "light" else "-viewer") + ".exr"
    pvm.find_llvm()
    import drjit as dr
    import mitsuba as mi
    mi.set_variant("llvm_ad_rgb")
    cfg = dict(pvm.MODES["path"])
    mitsuba_scene = cfg["scene"]
    cfg["scene"], made = pvm.scene_reading(mitsuba_scene, a.incidence)
    try:
        run(a, cfg, mitsuba_scene, dr, mi)
    finally:
        if made:
            os.remove(made)


def run(a, cfg, mitsuba_scene, dr, mi):
    w, h = cfg["width"], cfg["height"]
    with open(mitsuba_scene, "rb") as fh:
        doc = tomllib.load(fh)
    tag = f"path-{w}x{h}-{cfg['ref_spp']}spp-d{cfg['max_depth']}"
    mref = pvm.read_exr(mi, os.path.join(pvm.RESULTS, f"path-vs-mitsuba-ref-{tag}.exr"))
    tmp = tempfile.mkdtemp(prefix="noise-")
    if not os.path.exists(a.gonio_ref):
        print(f"rendering gonio's reference ({a.gonio_ref_spp} spp) ...", flush=True)
        gonio_image(mi, a.gonio[0], cfg, a.gonio_ref_spp, 123457, a.threads, a.gonio_ref)
    gref = pvm.read_exr(mi, a.gonio_ref)
    integ = {"type": "path", "max_depth": cfg["max_depth"], "rr_depth": cfg["rr_depth"]}
    d, _, _ = pvm.mitsuba_scene_dict(mi, mitsuba_scene, doc, w, h, integ, tmp)
    scene = mi.load_dict(d)
    dr.set_thread_count(a.threads)
    report = {"scene": os.path.relpath(mitsuba_scene, pvm.ROOT), "incidence": a.incidence,
              "width": w, "height": h,
              "spp": cfg["spp"], "seeds": a.seeds, "machine": pvm.machine(), "renderers": {}}
    mimgs = [np.array(pvm.mitsuba_render(mi, dr, scene, cfg["spp"], 1 + s), dtype=np.float64)[..., :3]
             for s in range(a.seeds)]
    report["renderers"]["mitsuba"] = {"vs_own": metrics(mimgs, mref), "vs_mitsuba_ref": metrics(mimgs, mref)}
    for b in a.gonio:
        imgs = [gonio_image(mi, b, cfg, cfg["spp"], s, a.threads, os.path.join(tmp, f"g{s}.exr"))
                for s in range(a.seeds)]
        report["renderers"][b] = {"vs_own": metrics(imgs, gref), "vs_mitsuba_ref": metrics(imgs, mref)}
    print(f"{'renderer':32s} {'against':8s} {'rmse':>7s} {'median':>7s} {'clipped':>7s} {'med|e|':>7s}")
    for name, r in report["renderers"].items():
        for k in ("vs_own", "vs_mitsuba_ref"):
            x = r[k]
            print(f"{name[-32:]:32s} {k[3:]:8s} {x['rmse']:7.4f} {x['median_rmse']:7.4f} "
                  f"{x['clipped_rmse']:7.4f} {x['median_abs']:7.4f}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(report, fh, indent=1)


if __name__ == "__main__":
    sys.exit(main())
