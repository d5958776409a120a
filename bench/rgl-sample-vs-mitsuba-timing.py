#!/usr/bin/env python3
"""Time Mitsuba 3's `measured` BSDF `sample`, `pdf` and `eval` on the RGL files (the peer numbers).

Not part of the product: needs `pip install mitsuba==3.9.1 drjit==1.5.0 numpy` and, for the LLVM
variant, Debian's libllvm19 (found automatically, or set DRJIT_LIBLLVM_PATH). For each RGL file
(default: every ../shared/data/rgl/*.bsdf) it draws n (default 10^6) wi uniform over the upper
hemisphere (seeded), n uniform 2D samples u and n wo uniform over the upper hemisphere (all kept
strictly above the horizon, like bench/rgl-vs-mitsuba.py), and times, on one thread
(`dr.set_thread_count(1)`), the same way bench/rgl-vs-mitsuba.py times eval:

- `sample`: bsdf.sample(ctx, si, 0.5, u) with si.wi = wi (bs and weight both evaluated);
- `pdf`:    bsdf.pdf(ctx, si, wo) at the random wo;
- `eval`:   bsdf.eval(ctx, si, wo) at the random wo (for reference; f·cos θo);
- `pdf_at_sampled_wo`: bsdf.pdf at the wo that `sample` produced (render-like lookups).

Each is run once as a warm-up (the LLVM variant compiles its kernel then), then `--runs` times on
the same inputs (made once, outside the timed region); each run launches the cached kernel anew
and waits for it (dr.eval + dr.sync_thread). Reported: median ns per call over the runs.

With `--gonio BINARY` it also runs `gonio bench sampling --file F --n N` on each file in the
same session (the same kind of inputs: uniform wi, wo and u; gonio draws its own, seeded) and
prints gonio's widest SIMD level beside Mitsuba, with the ratios.

Usage: bench/rgl-sample-vs-mitsuba-timing.py [--n 1000000] [--runs 7] [--variant llvm_ad_rgb]
       [--gonio target/release/gonio] [--json bench/results/rgl-sample-mitsuba-timing.json]
       [files...]
"""

import argparse
import glob
import json
import os
import platform
import statistics
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
DATA = os.path.join(ROOT, "..", "shared", "data", "rgl")


def hemi(rng, k):
    z = rng.uniform(0.0, 1.0, k)
    phi = rng.uniform(0.0, 2 * np.pi, k)
    r = np.sqrt(np.maximum(0.0, 1 - z * z))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def inputs(n, seed):
    """n wi and wo uniform over the upper hemisphere (z > 1e-4, redrawn until n) and n u in [0,1)^2."""
    rng = np.random.default_rng(seed)
    wi = np.empty((0, 3))
    wo = np.empty((0, 3))
    while len(wi) < n:
        a, b = hemi(rng, n), hemi(rng, n)
        keep = (a[:, 2] > 1e-4) & (b[:, 2] > 1e-4)
        wi, wo = np.vstack([wi, a[keep]]), np.vstack([wo, b[keep]])
    u = rng.uniform(0.0, 1.0, (n, 2))
    return wi[:n], wo[:n], u


def find_llvm():
    if os.environ.get("DRJIT_LIBLLVM_PATH"):
        return
    for pat in ["/usr/lib/x86_64-linux-gnu/libLLVM-19.so", "/usr/lib/x86_64-linux-gnu/libLLVM*.so*",
                "/usr/lib/llvm-*/lib/libLLVM*.so*"]:
        hits = sorted(glob.glob(pat))
        if hits:
            os.environ["DRJIT_LIBLLVM_PATH"] = hits[-1]
            return


def timed(dr, fn, n, runs):
    out = fn()  # warm-up: compiles (LLVM) and caches the kernel
    dr.eval(out)
    dr.sync_thread()
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        out = fn()
        dr.eval(out)
        dr.sync_thread()  # the LLVM backend may launch asynchronously
        times.append((time.perf_counter() - t0) / n * 1e9)
    return out, times


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--json", default=os.path.join(HERE, "results", "rgl-sample-mitsuba-timing.json"))
    ap.add_argument("--gonio", help="also time this gonio binary on the same files")
    ap.add_argument("files", nargs="*")
    a = ap.parse_args()
    if a.variant.startswith("scalar"):
        sys.exit("timing needs a vectorized variant (llvm_*): the scalar one has no batch entry point")
    files = a.files or sorted(glob.glob(os.path.join(DATA, "*.bsdf")))
    find_llvm()
    import drjit as dr
    import mitsuba as mi
    mi.set_variant(a.variant)
    dr.set_thread_count(1)
    ctx = mi.BSDFContext()
    report = {"script": "bench/rgl-sample-vs-mitsuba-timing.py", "mitsuba": mi.__version__,
              "drjit": dr.__version__, "variant": a.variant, "threads": 1, "n": a.n, "runs": a.runs,
              "libllvm": os.environ.get("DRJIT_LIBLLVM_PATH"), "cpu": cpu_name(),
              "python": platform.python_version(),
              "inputs": "wi, wo uniform over the upper hemisphere (z > 1e-4), u uniform in [0,1)^2; "
                        "seed 9000 + file index",
              "unit": "ns per call, median over runs (kernel launch and wait included)", "files": {}}
    rows = []
    for k, path in enumerate(files):
        name = os.path.basename(path)
        bsdf = mi.load_dict({"type": "measured", "filename": path})
        wi, wo, u = inputs(a.n, 9000 + k)
        si = dr.zeros(mi.SurfaceInteraction3f, a.n)
        si.wi = mi.Vector3f(wi[:, 0], wi[:, 1], wi[:, 2])
        vwo = mi.Vector3f(wo[:, 0], wo[:, 1], wo[:, 2])
        vu = mi.Point2f(u[:, 0], u[:, 1])
        s1 = dr.full(mi.Float, 0.5, a.n)
        dr.eval(si, vwo, vu, s1)
        dr.sync_thread()
        res = {}
        (bs, weight), res["sample"] = timed(dr, lambda: bsdf.sample(ctx, si, s1, vu), a.n, a.runs)
        swo = mi.Vector3f(bs.wo)
        dr.eval(swo)
        _, res["pdf"] = timed(dr, lambda: bsdf.pdf(ctx, si, vwo), a.n, a.runs)
        _, res["eval"] = timed(dr, lambda: bsdf.eval(ctx, si, vwo), a.n, a.runs)
        _, res["pdf_at_sampled_wo"] = timed(dr, lambda: bsdf.pdf(ctx, si, swo), a.n, a.runs)
        # Sanity of the sampled batch.
        pdf = np.array(bs.pdf)
        wz = np.array(bs.wo.z)
        w = np.array(weight)  # (3, n)
        assert w.shape == (3, a.n), w.shape
        ok = (pdf > 0) & (wz > 0)
        r = {op: {"median_ns": statistics.median(t), "runs_ns": t} for op, t in res.items()}
        r["sample_sanity"] = {"fraction_pdf_pos_and_wo_above": float(ok.mean()),
                              "fraction_weight_finite": float(np.isfinite(w).all(axis=0).mean()),
                              "mean_weight_rgb": w.mean(axis=1).tolist()}
        if a.gonio:
            r["gonio"] = gonio_timing(a.gonio, path, a.n)
        report["files"][name] = r
        rows.append((name, r))
        print(f"{name}: " + ", ".join(f"{op} {r[op]['median_ns']:.1f} ns" for op in res) +
              f"; valid samples {ok.mean():.4f}", flush=True)
    ops = ["sample", "pdf", "eval", "pdf_at_sampled_wo"]
    print(f"\nMitsuba {mi.__version__} {a.variant}, 1 thread, n = {a.n}, median of {a.runs} runs (ns/call)")
    print(f"{'file':30s}" + "".join(f"{op:>20s}" for op in ops))
    for name, r in rows:
        print(f"{name:30s}" + "".join(f"{r[op]['median_ns']:20.1f}" for op in ops))
    if a.gonio:
        print(f"\ngonio (widest SIMD level, 1 thread) vs Mitsuba, same session; ratio = Mitsuba / gonio")
        print(f"{'file':30s}" + "".join(f"{op + ' gonio':>14s}{'ratio':>8s}" for op in ["sample", "pdf", "eval"]))
        for name, r in rows:
            g = r["gonio"]
            print(f"{name:30s}" + "".join(f"{g[op]:14.1f}{r[op]['median_ns'] / g[op]:8.2f}"
                                          for op in ["sample", "pdf", "eval"]))
    os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
    with open(a.json, "w") as f:
        json.dump(report, f, indent=1)
    print("wrote", a.json)


def gonio_timing(gonio, path, n):
    """gonio bench sampling on one file: ns per call of its widest SIMD level, direct source."""
    import subprocess
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "g.json")
        subprocess.run([gonio, "bench", "sampling", "--file", path, "--n", str(min(n, 1 << 20)),
                        "--json", out], check=True, capture_output=True)
        with open(out) as f:
            doc = json.load(f)
    recs = [r for r in doc["results"] if r["source"].startswith(os.path.basename(path))
            and "resampled" not in r["source"] and r["impl"].startswith("SIMD")]
    top = max(r["lanes"] for r in recs)
    return {r["call"]: r["ns_per_call"] for r in recs if r["lanes"] == top} | {"lanes": top}


def cpu_name():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


if __name__ == "__main__":
    sys.exit(main())
