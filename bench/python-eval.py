#!/usr/bin/env python3
"""Time gonio's Python eval on 10^6 random pairs from numpy against the Rust batch call on the
same pairs (issue 13: within 1.5x), and beside it Mitsuba 3's `measured` eval from Python.

Not part of the product: needs the package (`pip install ./python`) and, for the Mitsuba
column, `pip install mitsuba==3.9.1 drjit==1.5.0` with Debian's libllvm19 (DRJIT_LIBLLVM_PATH).
Single thread: gonio's eval runs on the calling thread; Dr.Jit gets `set_thread_count(1)`.
Medians of --runs after a warm-up; all three on the same pairs (uniform on the upper
hemisphere, seeded, float32), in one process.

Usage: bench/python-eval.py [--n 1000000] [--runs 7] [--json out.json]
"""

import argparse
import glob
import json
import os
import platform
import statistics
import time

import numpy as np

from pairs import hemisphere


def hemisphere32(rng, n):
    return hemisphere(rng, n).astype(np.float32)

import gonio

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, "..", "shared", "data", "rgl")



def median_time(f, runs):
    f()  # warm-up
    ts = []
    for _ in range(runs):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def mitsuba_times(path, wi, wo, runs):
    try:
        if not os.environ.get("DRJIT_LIBLLVM_PATH"):
            hits = sorted(glob.glob("/usr/lib/x86_64-linux-gnu/libLLVM-19.so"))
            if hits:
                os.environ["DRJIT_LIBLLVM_PATH"] = hits[0]
        import drjit as dr
        import mitsuba as mi
    except ImportError:
        return None
    mi.set_variant("llvm_ad_rgb")
    dr.set_thread_count(1)
    bsdf = mi.load_dict({"type": "measured", "filename": path})
    ctx = mi.BSDFContext()

    def from_numpy():
        si = dr.zeros(mi.SurfaceInteraction3f, len(wi))
        si.wi = mi.Vector3f(wi[:, 0], wi[:, 1], wi[:, 2])
        v = bsdf.eval(ctx, si, mi.Vector3f(wo[:, 0], wo[:, 1], wo[:, 2]))
        return np.array(v)

    si = dr.zeros(mi.SurfaceInteraction3f, len(wi))
    si.wi = mi.Vector3f(wi[:, 0], wi[:, 1], wi[:, 2])
    w = mi.Vector3f(wo[:, 0], wo[:, 1], wo[:, 2])
    dr.eval(si, w)
    dr.sync_thread()

    def kernel():
        v = bsdf.eval(ctx, si, w)
        dr.eval(v)
        dr.sync_thread()

    return median_time(from_numpy, runs), median_time(kernel, runs)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--json")
    a = ap.parse_args()
    rng = np.random.default_rng(13)
    wi, wo = hemisphere32(rng, a.n), hemisphere32(rng, a.n)
    rows = []
    for path in sorted(glob.glob(os.path.join(DATA, "*.bsdf"))):
        b = gonio.load(path)
        py = median_time(lambda: b.eval(wi, wo), a.runs)
        rust = statistics.median(b._b._time_eval_batch(wi, wo, a.runs))
        m = mitsuba_times(path, wi, wo, a.runs)
        row = {"file": os.path.basename(path), "simd": b.info["simd"], "n": a.n,
               "python_eval_s": py, "rust_batch_s": rust, "ratio": py / rust}
        if m:
            row["mitsuba_from_numpy_s"], row["mitsuba_kernel_s"] = m
        rows.append(row)
        ms = f"   Mitsuba {m[0]:.3f} s from numpy ({m[1]:.3f} s kernel)" if m else ""
        print(f"{row['file']:32s} gonio.eval {py:.3f} s   Rust batch {rust:.3f} s   ratio {py / rust:.2f}{ms}")
    if a.json:
        meta = {"machine": platform.processor() or platform.machine(), "date": time.strftime("%Y-%m-%dT%H:%M:%S"),
                "method": __doc__}
        with open(a.json, "w") as f:
            json.dump({"meta": meta, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
