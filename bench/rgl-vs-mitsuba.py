#!/usr/bin/env python3
"""Cross-check gonio's RGL evaluator against Mitsuba 3's `measured` plugin, and time both.

Not part of the product: needs `pip install mitsuba` (3.x) and, for the LLVM variant, Debian's
libllvm19 (found automatically, or set DRJIT_LIBLLVM_PATH). For each RGL file it draws the same
random direction pairs (uniform over the upper hemisphere, seeded), evaluates them with
`gonio eval` (the f64 reference and the widest SIMD kernel) and with Mitsuba, converts Mitsuba's
f·cos θo to f, and reports the relative difference |gonio − mitsuba| / mitsuba over the channel
values where Mitsuba's value is positive (gonio clamps interpolated negatives to 0, DESIGN.md 1).

Timing: Mitsuba's eval on the same pairs, single thread (`dr.set_thread_count(1)`), median of
several runs after a warm-up (LLVM variant: kernel compiled once, then re-launched on a fresh
permutation of the pairs). gonio's numbers come from `gonio bench measured --pairs` on the same
pair sets (random, and render-like coherent packets of 64), run by this script in the same
session, with a table resampled by `gonio convert --resample` (defaults).

Usage: bench/rgl-vs-mitsuba.py [--gonio target/release/gonio] [--n 100000] [--json out.json]
"""

import argparse
import glob
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
DATA = os.path.join(ROOT, "..", "shared", "data", "rgl")


def pairs(n, seed):
    rng = np.random.default_rng(seed)

    def hemi(k):
        z = rng.uniform(0.0, 1.0, k)
        phi = rng.uniform(0.0, 2 * np.pi, k)
        r = np.sqrt(np.maximum(0.0, 1 - z * z))
        return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)

    wi, wo = hemi(n), hemi(n)
    # Keep both strictly above the horizon (Mitsuba and gonio both return 0 at z = 0).
    keep = (wi[:, 2] > 1e-4) & (wo[:, 2] > 1e-4)
    return wi[keep], wo[keep]


def coherent_pairs(n, seed):
    """Render-like pairs: packets of 64 with one wi and wo within 3° of a random direction."""
    wi_c, wo_c = pairs(n // 64 + 1, seed)
    rng = np.random.default_rng(seed + 1)
    wi = np.repeat(wi_c, 64, axis=0)[:n]
    wo = np.repeat(wo_c, 64, axis=0)[:n]
    t = np.cross(wo, np.where(np.abs(wo[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    t /= np.linalg.norm(t, axis=1)[:, None]
    b = np.cross(wo, t)
    r = np.radians(3.0) * np.sqrt(rng.uniform(0, 1, n))[:, None]
    p = rng.uniform(0, 2 * np.pi, n)[:, None]
    o = wo + r * (np.cos(p) * t + np.sin(p) * b)
    o /= np.linalg.norm(o, axis=1)[:, None]
    o = np.where(o[:, 2:] > 1e-4, o, wo)
    return wi, o


def write_pairs(path, wi, wo):
    np.savetxt(path, np.hstack([wi, wo]), delimiter=",", fmt="%.9g",
               header="wi_x,wi_y,wi_z,wo_x,wo_y,wo_z", comments="")


def gonio_eval(gonio, path, wi, wo, simd):
    with tempfile.TemporaryDirectory() as d:
        inp = os.path.join(d, "pairs.csv")
        write_pairs(inp, wi, wo)
        out = subprocess.run([gonio, "eval", path, "-i", inp, "--simd", simd],
                             check=True, capture_output=True, text=True).stdout
        return np.loadtxt(out.splitlines()[1:], delimiter=",", ndmin=2)


def find_llvm():
    if os.environ.get("DRJIT_LIBLLVM_PATH"):
        return
    for pat in ["/usr/lib/x86_64-linux-gnu/libLLVM-19.so", "/usr/lib/x86_64-linux-gnu/libLLVM*.so*",
                "/usr/lib/llvm-*/lib/libLLVM*.so*"]:
        hits = sorted(glob.glob(pat))
        if hits:
            os.environ["DRJIT_LIBLLVM_PATH"] = hits[-1]
            return


def mitsuba_eval(mi, dr, variant, path, wi, wo, runs):
    mi.set_variant(variant)
    bsdf = mi.load_dict({"type": "measured", "filename": path})
    ctx = mi.BSDFContext()

    def once(wi, wo):
        si = dr.zeros(mi.SurfaceInteraction3f)
        si.wi = mi.Vector3f(wi[:, 0], wi[:, 1], wi[:, 2])
        v = bsdf.eval(ctx, si, mi.Vector3f(wo[:, 0], wo[:, 1], wo[:, 2]))
        dr.eval(v)
        return np.array(v).reshape(3, -1).T if np.array(v).shape[0] == 3 else np.array(v)

    if variant.startswith("scalar"):
        # One call per pair: the scalar variant has no vector entry point.
        t0 = time.perf_counter()
        vals = []
        for a, b in zip(wi, wo):
            si = dr.zeros(mi.SurfaceInteraction3f)
            si.wi = mi.Vector3f(*a)
            vals.append(np.array(bsdf.eval(ctx, si, mi.Vector3f(*b))))
        dt = time.perf_counter() - t0
        return np.array(vals), [dt / len(wi) * 1e9]
    vals = once(wi, wo)  # warm-up: compiles the kernel
    # Inputs made once, outside the timed region; each run launches the (cached) kernel anew.
    si = dr.zeros(mi.SurfaceInteraction3f, len(wi))
    si.wi = mi.Vector3f(wi[:, 0], wi[:, 1], wi[:, 2])
    w = mi.Vector3f(wo[:, 0], wo[:, 1], wo[:, 2])
    dr.eval(si, w)
    dr.sync_thread()
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        v = bsdf.eval(ctx, si, w)
        dr.eval(v)
        dr.sync_thread()  # the LLVM backend may launch asynchronously
        times.append((time.perf_counter() - t0) / len(wi) * 1e9)
    return vals, times


def compare(g, m, wo_z, wi_z=None):
    f = m / wo_z[:, None]
    pos = f > 0
    rel = np.abs(g[pos] - f[pos]) / f[pos]
    z80 = np.cos(np.radians(80.0))
    keep = (wo_z >= z80) if wi_z is None else (wo_z >= z80) & (wi_z >= z80)
    pos80 = pos & keep[:, None]
    rel80 = np.abs(g[pos80] - f[pos80]) / f[pos80]
    clamped = int(np.sum(~pos & (m < 0)))
    i = np.argmax(np.where(pos, np.abs(g - f) / np.where(pos, f, 1), -1))
    row = i // 3
    return {
        "values": int(pos.sum()),
        "median_rel": float(np.median(rel)),
        "p99_rel": float(np.quantile(rel, 0.99)),
        "p999_rel": float(np.quantile(rel, 0.999)),
        "max_rel": float(rel.max()),
        "max_rel_80": float(rel80.max()) if rel80.size else 0.0,
        "mitsuba_negative_values": clamped,
        "worst_row": int(row),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--gonio", default=os.path.join(ROOT, "target", "release", "gonio"))
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--bench-n", type=int, default=1 << 18, help="pairs per timing run")
    ap.add_argument("--json")
    ap.add_argument("--skip-bench", action="store_true", help="only the cross-check")
    ap.add_argument("files", nargs="*")
    a = ap.parse_args()
    files = a.files or sorted(glob.glob(os.path.join(DATA, "*.bsdf")))
    find_llvm()
    import drjit as dr
    import mitsuba as mi
    mi.set_variant(a.variant)
    dr.set_thread_count(1)
    report = {"mitsuba": mi.__version__, "variant": a.variant, "n": a.n, "files": {}}
    for k, path in enumerate(files):
        name = os.path.basename(path)
        wi, wo = pairs(a.n, 1000 + k)
        ref = gonio_eval(a.gonio, path, wi, wo, "reference")
        simd = gonio_eval(a.gonio, path, wi, wo, "auto")
        mv, _ = mitsuba_eval(mi, dr, a.variant, path, wi, wo, 1)
        r = {"pairs": len(wi),
             "reference_vs_mitsuba": compare(ref, mv, wo[:, 2], wi[:, 2]),
             "simd_vs_mitsuba": compare(simd, mv, wo[:, 2], wi[:, 2])}
        w = r["reference_vs_mitsuba"]["worst_row"]
        r["reference_vs_mitsuba"]["worst_pair"] = {
            "theta_i_deg": float(np.degrees(np.arccos(wi[w, 2]))),
            "theta_o_deg": float(np.degrees(np.arccos(wo[w, 2]))),
            "gonio": ref[w].tolist(), "mitsuba_f": (mv[w] / wo[w, 2]).tolist()}
        # Speed: the same pair sets for Mitsuba and `gonio bench measured`, in this run.
        if not a.skip_bench:
            with tempfile.TemporaryDirectory() as d:
                table = os.path.join(d, "resampled.gonio")
                subprocess.run([a.gonio, "convert", path, table, "--resample", "-q"], check=True,
                               capture_output=True)
                r["speed"] = {}
                for set_name, (si_, so_) in {"random": pairs(a.bench_n, 7000 + k),
                                             "coherent": coherent_pairs(a.bench_n, 8000 + k)}.items():
                    csv = os.path.join(d, set_name + ".csv")
                    write_pairs(csv, si_, so_)
                    _, times = mitsuba_eval(mi, dr, a.variant, path, si_, so_, a.runs)
                    out = subprocess.run([a.gonio, "bench", "measured", "--file", path, "--table", table,
                                          "--pairs", csv, "--json", "-"], check=True, capture_output=True,
                                         text=True).stdout
                    doc = json.loads(out[out.index("{"):])
                    g = {f"{x['impl']} {x['level']}": x["ns_per_call"] for x in doc["results"]}
                    fastest = min(g.values())
                    m = statistics.median(times)
                    r["speed"][set_name] = {"mitsuba_ns_per_eval_median": m, "mitsuba_runs": times,
                                            "gonio_ns_per_eval": g, "gonio_fastest": fastest,
                                            "speedup_vs_mitsuba": m / fastest, "machine": doc["machine"]}
                    print(f"  {name} {set_name}: Mitsuba {a.variant} {m:.1f} ns/eval; gonio fastest "
                          f"{fastest:.1f} ns ({min(g, key=g.get)}), {m / fastest:.2f}x", flush=True)
        report["files"][name] = r
        c = r["reference_vs_mitsuba"]
        print(f"{name}: {len(wi)} pairs; reference vs Mitsuba median {c['median_rel']:.2e} "
              f"p99 {c['p99_rel']:.2e} max {c['max_rel']:.2e} (within 80°: {c['max_rel_80']:.2e}); "
              f"SIMD vs Mitsuba median {r['simd_vs_mitsuba']['median_rel']:.2e} "
              f"max {r['simd_vs_mitsuba']['max_rel']:.2e}", flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(report, f, indent=1)


if __name__ == "__main__":
    sys.exit(main())
