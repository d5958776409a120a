#!/usr/bin/env python3
"""Render the same scenes with gonio and Mitsuba 3: render time and image agreement.

Not part of the product: needs `pip install mitsuba==3.9.1 drjit==1.5.0 numpy` and, for the
LLVM variant (default `llvm_ad_rgb`), Debian's libllvm19 (found automatically, or set
DRJIT_LIBLLVM_PATH). The Mitsuba scene is built from the gonio TOML file itself (tomllib), for
what these scenes use: camera, sphere, quad, `lambert` and RGL `table` materials, point lights,
an envmap. The geometry is the same work in both: each gonio sphere becomes a PLY icosphere with
gonio's triangles (an icosahedron subdivided `subdivisions` times, vertices projected to the
sphere, vertex normals the exact sphere normals; `--analytic-spheres` uses Mitsuba's analytic
`sphere` instead), each quad a two-triangle PLY. Camera: `perspective`, `fov_axis = "y"`,
`to_world` = look_at(position, look_at, up), `hdrfilm` with a `box` filter, sampler
`independent` (Mitsuba jitters within the pixel; gonio's spp 1 is the pixel centre).
Materials: gonio `lambert` → `diffuse`, RGL file → `measured` (both one-sided; gonio shades
back faces too, which the camera never sees in these scenes). The envmap's `to_world` has the
columns x' = up × c', y' = up, z' = c' (c' = `center` made orthogonal to `up`), gonio's frame.

Modes:
- `whitted`: bench/scenes/rgl-whitted.toml (1280×1024, direct light from two point lights).
  gonio's Whitted integrator at spp 1 (pixel centres) against Mitsuba `direct` at 1 spp
  (defaults emitter_samples = bsdf_samples = 1: one light picked at random, plus one traced
  BSDF sample), and `direct_emitter_only`: Mitsuba `direct` with emitter_samples = n = the
  number of lights, bsdf_samples = 0 (the same rays as gonio: one camera ray and n shadow rays
  per pixel, each to a light Mitsuba picks at random). Mitsuba 3.9.1 gives a delta light's
  sample the weight 1, not 1/emitter_samples (measured: that image is n times too bright), so
  this image is multiplied by 1/n before it is compared; its timing is as rendered. References:
  Mitsuba `direct` at 256 spp and at the pixel centres (below).
- `path`: examples/rgl-envmap.toml at 320×256, 64 spp, max_depth 5, rr_depth 5: gonio
  `--integrator path` against Mitsuba `path`. Reference: Mitsuba `path` at 4096 spp.

Timing (render only, no scene loading), at 1 and 2 threads:
- Mitsuba: `mi.render` + `dr.eval` + `dr.sync_thread` wall time, `dr.set_thread_count(T)`
  (T = 1 runs everything on the calling thread), after one warm-up render at the same size and
  spp (the LLVM kernel is compiled and cached; each timed run uses a new seed, and the kernel
  history confirms it is a cache hit); `--runs` timed runs (≥ 5) in each of `--rounds`
  rounds that take every renderer and thread count in turn; medians (and minima) over all
  the runs, each round's median kept in the JSON. Also the kernels' own
  execution time from Dr.Jit's kernel history (without Python tracing of the integrator).
- gonio: `gonio render ... --threads T --seed S --stats-json F`, its "seconds" (render time
  without loading), after one warm-up run (seed 0, the image compared); runs as for Mitsuba.
- The machine may be shared: before each timing the script waits for idle CPUs, and a run
  during which other processes used more than `--max-others` cores (from /proc/stat, less this
  process's and its children's CPU time) is redone; the JSON keeps, per run, the wall time, the
  CPU time and the other processes' share.

Image agreement against the converged reference `ref` (all pixels and channels):
- relative RMSE = sqrt(mean((img − ref)²)) / mean(ref), means over pixels × channels (the
  reference's own noise adds to it: about sqrt(1 + spp/ref_spp), < 1 % here);
- per channel, (mean(img) − mean(ref)) / mean(ref), and gonio's against Mitsuba's at equal spp.
- `whitted` also has an exact pixel-centre Mitsuba image (the sum over lights of one-light
  `direct` renders with a non-jittered `stratified` sampler at 1 spp: the same camera rays as
  gonio's, and no random numbers left): gonio against it pixel by pixel is the renderers'
  agreement without sampling noise. The converged `whitted` reference is also a sum of one-light
  renders (256 spp each), so that Mitsuba's random choice of a light adds no noise to it.
References are cached in bench/results/ (path-vs-mitsuba-ref-*.exr, with a .json beside each
saying how it was made; remade when the scene (its content, not comments or exposure, and the
files it reads) or the settings change, or with
`--refresh-ref`), rendered in passes of `--ref-pass-spp` samples with distinct seeds.

Usage:
  bench/path-vs-mitsuba.py [--mode whitted|path|both] [--gonio target/release/gonio]
      [--mitsuba-only] [--runs 5] [--threads 1,2] [--json bench/results/path-vs-mitsuba.json]
      [--png-dir /tmp/pvm] [--ref-spp N] [--refresh-ref] [--analytic-spheres]
      [--incidence light|viewer]

`--incidence viewer` renders gonio's side from a copy of the scene whose materials carry
`incidence = "viewer"`: the measured files read as Mitsuba reads them (wi := the camera's
side), so both renderers converge to the same image.
"""

import argparse
import contextlib
import datetime
import glob
import hashlib
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RESULTS = os.path.join(HERE, "results")

MODES = {
    "whitted": {"scene": os.path.join(HERE, "scenes", "rgl-whitted.toml"), "width": None,
                "height": None, "spp": 1, "integrator": "whitted", "max_depth": None,
                "ref_spp": 256},
    "path": {"scene": os.path.join(ROOT, "examples", "rgl-envmap.toml"), "width": 320,
             "height": 256, "spp": 64, "integrator": "path", "max_depth": 5, "rr_depth": 5,
             "ref_spp": 4096},
}


def find_llvm():
    if os.environ.get("DRJIT_LIBLLVM_PATH"):
        return os.environ["DRJIT_LIBLLVM_PATH"]
    for pat in ["/usr/lib/x86_64-linux-gnu/libLLVM-19.so", "/usr/lib/x86_64-linux-gnu/libLLVM.so.19*",
                "/usr/lib/x86_64-linux-gnu/libLLVM*.so*", "/usr/lib/llvm-*/lib/libLLVM*.so*"]:
        hits = sorted(glob.glob(pat))
        if hits:
            os.environ["DRJIT_LIBLLVM_PATH"] = hits[-1]
            return hits[-1]
    return None


# ---------------------------------------------------------------------------------------------
# gonio scene → Mitsuba scene


def resolve(scene_path, doc, f):
    """A file path as gonio resolves it (docs/scene.md: paths and $GONIO_SHARED_DATA)."""
    base = os.path.dirname(os.path.abspath(scene_path))
    pre = "$GONIO_SHARED_DATA/"
    if f.startswith(pre):
        env = os.environ.get("GONIO_SHARED_DATA")
        if env:
            return os.path.join(env, f[len(pre):])
        if "shared_data" not in doc:
            raise SystemExit(f"{scene_path}: {f} needs GONIO_SHARED_DATA or shared_data")
        return os.path.normpath(os.path.join(base, doc["shared_data"], f[len(pre):]))
    return os.path.normpath(os.path.join(base, f))


def icosphere(level):
    """Unit icosphere as gonio builds it (geometry.rs Mesh::icosphere): the same vertices in the
    same order, the same faces; positions on the unit sphere, so they are also the normals."""
    t = (1.0 + 5 ** 0.5) / 2.0
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t),
         (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    v = [np.array(p, dtype=np.float64) / np.linalg.norm(p) for p in v]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
         (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9),
         (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    for _ in range(level):
        mid = {}

        def m(a, b):
            k = (min(a, b), max(a, b))
            if k not in mid:
                p = (v[a] + v[b]) * 0.5
                v.append(p / np.linalg.norm(p))
                mid[k] = len(v) - 1
            return mid[k]

        nf = []
        for a, b, c in f:
            ab, bc, ca = m(a, b), m(b, c), m(c, a)
            nf += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        f = nf
    return np.array(v), np.array(f, dtype=np.int32)


def write_ply(path, pos, nrm, faces):
    """Binary little-endian PLY: float x y z nx ny nz, uchar-counted int vertex_indices."""
    head = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(pos)}\n"
            "property float x\nproperty float y\nproperty float z\n"
            "property float nx\nproperty float ny\nproperty float nz\n"
            f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n")
    vert = np.hstack([pos, nrm]).astype("<f4")
    face = np.zeros(len(faces), dtype=[("n", "u1"), ("i", "<i4", 3)])
    face["n"] = 3
    face["i"] = faces
    with open(path, "wb") as fh:
        fh.write(head.encode("ascii"))
        fh.write(vert.tobytes())
        fh.write(face.tobytes())


def look_at_matrix(origin, target, up):
    """Mitsuba's look_at convention (camera +z forward, +y up, +x left), built here by hand."""
    o, t, u = (np.asarray(x, dtype=np.float64) for x in (origin, target, up))
    d = t - o
    d /= np.linalg.norm(d)
    left = np.cross(u, d)
    left /= np.linalg.norm(left)
    new_up = np.cross(d, left)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = left, new_up, d, o
    return m


def envmap_matrix(up, center):
    """Columns x', y', z' (local → world): y' = up, z' = center orthogonalised, x' = y' × z'."""
    y = np.asarray(up, dtype=np.float64)
    y /= np.linalg.norm(y)
    z = np.asarray(center, dtype=np.float64)
    z = z - y * np.dot(z, y)
    z /= np.linalg.norm(z)
    x = np.cross(y, z)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = x, y, z
    return m


def mitsuba_scene_dict(mi, scene_path, doc, width, height, integrator, tmp, analytic_spheres=False,
                       only_light=None, sampler=None):
    """The Mitsuba scene dictionary for a gonio scene; `integrator` is a Mitsuba integrator dict,
    `sampler` one to use instead of `independent`, `only_light` the index of the one light to
    keep (None: all). Anything these benchmarks do not translate faithfully is refused rather
    than approximated."""
    r = doc.get("render", {})
    cam = doc["camera"]
    T = mi.ScalarTransform4f
    d = {"type": "scene", "integrator": integrator}
    d["sensor"] = {
        "type": "perspective", "fov_axis": "y", "fov": float(cam.get("fov", 40.0)),
        "near_clip": 1e-3, "far_clip": 1e5,
        "to_world": T(look_at_matrix(cam["position"], cam["look_at"], cam.get("up", [0, 0, 1])).tolist()),
        "sampler": sampler or {"type": "independent", "sample_count": 1},
        "film": {"type": "hdrfilm", "width": width, "height": height, "pixel_format": "rgb",
                 "rfilter": {"type": "box"}},
    }
    mats = {}
    for m in doc.get("material", []):
        for k in ("mirror", "transmission"):
            if any(x != 0 for x in m.get(k, [0, 0, 0])):
                raise SystemExit(f"material {m['name']}: {k} is not translated to Mitsuba here")
        if any(x != 1 for x in m.get("tint", [1, 1, 1])):
            raise SystemExit(f"material {m['name']}: tint is not translated to Mitsuba here")
        b = m["brdf"]
        if b["type"] == "lambert":
            mats[m["name"]] = {"type": "diffuse", "reflectance": {"type": "rgb", "value": list(b["albedo"])}}
        elif b["type"] == "table" and b["file"].endswith(".bsdf") and not b.get("resample", False):
            mats[m["name"]] = {"type": "measured", "filename": resolve(scene_path, doc, b["file"])}
        else:
            raise SystemExit(f"material {m['name']}: brdf {b} is not translated to Mitsuba here")
    meshes = {"triangles": 0}
    for i, o in enumerate(doc.get("object", [])):
        bsdf = mats[o["material"]]
        if o["type"] == "sphere":
            c, rad, lev = np.asarray(o["center"], float), float(o["radius"]), int(o.get("subdivisions", 5))
            if analytic_spheres:
                d[f"obj{i}"] = {"type": "sphere", "center": c.tolist(), "radius": rad, "bsdf": bsdf}
                continue
            v, f = icosphere(lev)
            path = os.path.join(tmp, f"sphere{i}-s{lev}.ply")
            write_ply(path, c + v * rad, v, f)
        elif o["type"] == "quad":
            c, u, w = (np.asarray(o[k], float) for k in ("corner", "u", "v"))
            n = np.cross(u, w)
            n /= np.linalg.norm(n)
            path = os.path.join(tmp, f"quad{i}.ply")
            f = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int32)
            write_ply(path, np.array([c, c + u, c + u + w, c + w]), np.tile(n, (4, 1)), f)
        else:
            raise SystemExit(f"object {i + 1}: type {o['type']} is not translated to Mitsuba here")
        meshes["triangles"] += len(f)
        d[f"obj{i}"] = {"type": "ply", "filename": path, "face_normals": False, "bsdf": bsdf}
    has_env = False
    for i, li in enumerate(doc.get("light", [])):
        if only_light is not None and i != only_light:
            continue
        if li["type"] == "point":
            d[f"light{i}"] = {"type": "point", "position": list(map(float, li["position"])),
                              "intensity": {"type": "rgb", "value": list(map(float, li["intensity"]))}}
        elif li["type"] == "envmap":
            has_env = True
            d[f"light{i}"] = {"type": "envmap", "filename": resolve(scene_path, doc, li["file"]),
                              "scale": float(li.get("scale", 1.0)),
                              "to_world": T(envmap_matrix(li.get("up", [0, 0, 1]),
                                                          li.get("center", [0, 1, 0])).tolist())}
        else:
            raise SystemExit(f"light {i + 1}: type {li['type']} is not translated to Mitsuba here")
    bg = r.get("background", [0.02, 0.025, 0.035])
    notes = []
    if not has_env and any(x != 0 for x in bg):
        notes.append(f"gonio background {bg} is not lit in Mitsuba (missed pixels differ)")
    return d, meshes["triangles"], notes


# ---------------------------------------------------------------------------------------------
# Images


def read_exr(mi, path):
    with exr_threads():
        a = np.array(mi.Bitmap(path), dtype=np.float64)
    return a[..., :3]


@contextlib.contextmanager
def exr_threads():
    """Mitsuba 3.9.1's OpenEXR reader and writer deadlock when Dr.Jit's pool has one thread
    (measured: a hang, and an empty file when writing), so the pool gets two while they run."""
    import drjit as dr
    threads = dr.thread_count()
    dr.set_thread_count(max(2, threads))
    try:
        yield
    finally:
        dr.set_thread_count(threads)


def write_exr(mi, path, img):
    """Write `img` as OpenEXR, atomically (a killed run leaves no truncated reference behind)."""
    tmp = f"{path}.tmp.exr"
    with exr_threads():
        mi.Bitmap(np.ascontiguousarray(img, dtype=np.float32)).write(tmp)
    os.replace(tmp, path)


def write_png(mi, path, img, exposure=1.0):
    b = mi.Bitmap(np.ascontiguousarray(img * exposure, dtype=np.float32))
    b.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.UInt8, srgb_gamma=True).write(path)


def agreement(img, ref):
    """Relative RMSE (see the docstring) and per-channel mean differences against `ref`."""
    err = img - ref
    mref = ref.reshape(-1, 3).mean(axis=0)
    mimg = img.reshape(-1, 3).mean(axis=0)
    return {
        "rel_rmse": float(np.sqrt(np.mean(err ** 2)) / np.mean(ref)),
        "rel_rmse_per_channel": (np.sqrt(np.mean(err.reshape(-1, 3) ** 2, axis=0)) / mref).tolist(),
        "mean": mimg.tolist(),
        "mean_rel_diff_per_channel": ((mimg - mref) / mref).tolist(),
        "max_abs_mean_rel_diff": float(np.max(np.abs((mimg - mref) / mref))),
    }


def means_diff(a, b):
    ma, mb = a.reshape(-1, 3).mean(axis=0), b.reshape(-1, 3).mean(axis=0)
    return ((ma - mb) / mb).tolist()


# ---------------------------------------------------------------------------------------------
# Timing


def mitsuba_render(mi, dr, scene, spp, seed):
    img = mi.render(scene, spp=spp, seed=seed)
    dr.eval(img)
    dr.sync_thread()
    return img


def cpu_busy(seconds=1.0):
    """Fraction of all CPUs busy over `seconds` (/proc/stat), while this process sleeps."""
    def snap():
        with open("/proc/stat") as fh:
            v = [int(x) for x in fh.readline().split()[1:]]
        return sum(v), v[3] + v[4]  # total, idle + iowait
    t0, i0 = snap()
    time.sleep(seconds)
    t1, i1 = snap()
    return 1.0 - (i1 - i0) / max(1, t1 - t0)


def wait_idle(a):
    """Wait (up to --idle-timeout s) until the other processes leave the CPUs idle (busy below
    --idle-busy): the machine is shared; returns the busy fraction last seen."""
    if a.idle_busy >= 1:
        return None
    t0 = time.time()
    while True:
        b = cpu_busy()
        if b < a.idle_busy or time.time() - t0 > a.idle_timeout:
            if b >= a.idle_busy:
                print(f"  warning: CPUs {b:.0%} busy with other work; timing anyway", flush=True)
            return b
        print(f"  waiting for idle CPUs ({b:.0%} busy) ...", end="\r", file=sys.stderr, flush=True)


class Meter:
    """CPU time other processes used during a run, in cores (busy time in /proc/stat minus this
    process's and its waited-for children's CPU time, over the wall time; 10 ms resolution)."""

    HZ = os.sysconf("SC_CLK_TCK")

    @staticmethod
    def _busy():
        with open("/proc/stat") as fh:
            v = [int(x) for x in fh.readline().split()[1:]]
        return (sum(v[:8]) - v[3] - v[4]) / Meter.HZ  # user .. steal, less idle and iowait

    @staticmethod
    def _own():
        import resource
        c = resource.getrusage(resource.RUSAGE_CHILDREN)
        return time.process_time() + c.ru_utime + c.ru_stime

    def __enter__(self):
        self.b, self.o, self.t = Meter._busy(), Meter._own(), time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.wall = time.perf_counter() - self.t
        self.cpu = Meter._own() - self.o
        self.others = max(0.0, (Meter._busy() - self.b) - self.cpu) / self.wall


def clean_runs(a, runs, once):
    """`runs` timed calls of once(i) → (seconds, extra): a run during which other processes used
    more than --max-others cores is discarded (after waiting for idle CPUs) and redone, at most
    --max-retries times in all; then the rest are kept as they are, and flagged."""
    kept, retries = [], 0
    while len(kept) < runs:
        with Meter() as m:
            secs, extra = once(len(kept) + retries)
        rec = {"seconds": secs, "wall": m.wall, "cpu": m.cpu, "others_cores": m.others, **extra}
        if m.others > a.max_others and retries < a.max_retries:
            retries += 1
            wait_idle(a)
            continue
        kept.append(rec)
    return kept, retries


def time_mitsuba(a, mi, dr, scene, spp, threads, seed0):
    dr.set_thread_count(threads)
    dr.kernel_history_clear()
    t0 = time.perf_counter()
    img = np.array(mitsuba_render(mi, dr, scene, spp, seed0), dtype=np.float64)  # warm-up
    warm = time.perf_counter() - t0
    warm_hist = dr.kernel_history()

    def once(i):
        dr.kernel_history_clear()
        t0 = time.perf_counter()
        mitsuba_render(mi, dr, scene, spp, seed0 + 1 + i)
        t = time.perf_counter() - t0
        h = dr.kernel_history()
        jit = [k for k in h if k.get("type") == dr.KernelType.JIT]
        return t, {"kernel_seconds": sum(k.get("execution_time", 0.0) for k in h) / 1e3,
                   "jit_kernels": len(jit),
                   "cache_hit": len(jit) > 0 and all(k.get("cache_hit", 0) for k in jit)}

    kept, retries = clean_runs(a, a.runs, once)
    wall = [r["seconds"] for r in kept]
    return img, {
        "threads": threads, "spp": spp, "seconds_median": statistics.median(wall),
        "seconds_min": min(wall), "seconds": wall,
        "kernel_seconds_median": statistics.median(r["kernel_seconds"] for r in kept),
        "cpu_over_wall_median": statistics.median(r["cpu"] / r["wall"] for r in kept),
        "others_cores_max": max(r["others_cores"] for r in kept), "runs_redone": retries,
        "all_cache_hits": all(r["cache_hit"] for r in kept), "runs": kept,
        "warmup_seconds": warm,
        "warmup_codegen_backend_seconds": sum(k.get("codegen_time", 0) + k.get("backend_time", 0)
                                              for k in warm_hist) / 1e3,
    }


def mitsuba_reference(mi, dr, scene, spp, pass_spp, seed0, threads):
    """Mean of passes of pass_spp samples (distinct seeds): bounded memory for large spp."""
    dr.set_thread_count(threads)
    acc, done, k = None, 0, 0
    t0 = time.perf_counter()
    while done < spp:
        n = min(pass_spp, spp - done)
        img = np.array(mitsuba_render(mi, dr, scene, n, seed0 + k), dtype=np.float64)
        acc = img * n if acc is None else acc + img * n
        done += n
        k += 1
        print(f"    reference: {done}/{spp} spp, {time.perf_counter() - t0:.0f} s", end="\r", file=sys.stderr,
              flush=True)
    print(file=sys.stderr)
    return acc / spp, time.perf_counter() - t0, k


def gonio_cmd(gonio, scene, w, h, spp, integrator, max_depth, threads, seed, out, stats):
    cmd = [gonio, "render", scene, "--spp", str(spp), "--threads", str(threads), "--integrator",
           integrator, "--seed", str(seed), "-o", out, "--stats-json", stats]
    if w:
        cmd += ["--width", str(w), "--height", str(h)]
    if max_depth is not None:
        cmd += ["--max-depth", str(max_depth)]
    return cmd


def time_gonio(a, scene, w, h, spp, integrator, max_depth, threads, tmp):
    out = os.path.join(tmp, f"gonio-{integrator}-t{threads}.exr")

    def run(i, o):
        st = os.path.join(tmp, f"stats-{threads}-{i}.json")
        cmd = gonio_cmd(a.gonio, scene, w, h, spp, integrator, max_depth, threads, i, o, st)
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode != 0:
            raise SystemExit(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr}")
        with open(st) as fh:
            s = json.load(fh)
        return float(s["seconds"]), {"stats": s}

    run(0, out)  # warm-up (file cache), not timed; its image is the one compared (seed 0)
    kept, retries = clean_runs(a, a.runs, lambda i: run(1 + i, os.path.join(tmp, "scratch.exr")))
    secs = [r["seconds"] for r in kept]
    first = kept[0]["stats"]
    return out, {"threads": threads, "spp_requested": spp, "spp": first.get("spp"),
                 "seconds_median": statistics.median(secs), "seconds_min": min(secs), "seconds": secs,
                 "others_cores_max": max(r["others_cores"] for r in kept), "runs_redone": retries,
                 "stats_first_run": first,
                 "runs": [{k: v for k, v in r.items() if k != "stats"} for r in kept]}


# ---------------------------------------------------------------------------------------------


def machine():
    m = {"platform": platform.platform(), "python": platform.python_version()}
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        for line in out.splitlines():
            k, _, v = line.partition(":")
            if k.strip() in ("Model name", "CPU(s)", "Thread(s) per core", "Core(s) per socket",
                             "Socket(s)", "L2 cache", "L3 cache"):
                m[k.strip()] = v.strip()
    except OSError:
        pass
    try:
        m["gonio_git"] = subprocess.run(["git", "-C", ROOT, "rev-parse", "HEAD"], capture_output=True,
                                        text=True).stdout.strip()
        m["gonio_git_dirty"] = bool(subprocess.run(["git", "-C", ROOT, "status", "--porcelain",
                                                    "--untracked-files=no"], capture_output=True,
                                                   text=True).stdout.strip())
    except OSError:
        pass
    return m


def sha256(path):
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


def scene_key(scene_path, doc):
    """What a Mitsuba render of the scene depends on: the parsed scene without [render] (the
    modes set size, spp and depth themselves; exposure only scales PNGs) but its background,
    and the contents of every file it reads (BRDFs, the envmap). Comments and layout do not
    count."""
    d = {k: v for k, v in doc.items() if k != "render"}
    d["background"] = doc.get("render", {}).get("background")
    files = [m["brdf"]["file"] for m in doc.get("material", []) if "file" in m.get("brdf", {})]
    files += [x["file"] for x in doc.get("light", []) + doc.get("object", []) if "file" in x]
    d["file_sha256"] = {f: sha256(resolve(scene_path, doc, f)) for f in sorted(set(files))}
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


def cached_reference(mi, dr, a, scene_path, doc, w, h, tmp, tag, parts, threads):
    """The sum of Mitsuba renders `parts` = [(integrator, sampler or None, light index or None,
    spp)], cached in bench/results/path-vs-mitsuba-ref-{tag}.exr with a .json saying how it was
    made (tag None: not cached). Remade when the scene (scene_key) or any setting differs."""
    if tag and a.analytic_spheres:
        tag += "-analytic"
    meta = {"scene": os.path.relpath(scene_path, ROOT), "scene_key": scene_key(scene_path, doc),
            "width": w, "height": h, "variant": a.variant, "mitsuba": mi.__version__,
            "analytic_spheres": a.analytic_spheres,
            "parts": [{"integrator": i, "sampler": s or {"type": "independent"}, "only_light": l,
                       "spp": n} for i, s, l, n in parts],
            "pass_spp": a.ref_pass_spp}
    exr = os.path.join(RESULTS, f"path-vs-mitsuba-ref-{tag}.exr") if tag else None
    if exr and os.path.exists(exr) and os.path.exists(exr[:-4] + ".json") and not a.refresh_ref:
        with open(exr[:-4] + ".json") as fh:
            old = json.load(fh)
        if all(old.get(k) == v for k, v in meta.items()):
            print(f"  reference: cached {os.path.relpath(exr, ROOT)} ({old.get('seconds', 0):.0f} s "
                  "when made)", flush=True)
            return read_exr(mi, exr), dict(old, file=os.path.relpath(exr, ROOT), cached=True,
                                           mean=read_exr(mi, exr).reshape(-1, 3).mean(axis=0).tolist())
    total, secs, passes = None, 0.0, 0
    for k, (integ, sampler, light, spp) in enumerate(parts):
        d, _, _ = mitsuba_scene_dict(mi, scene_path, doc, w, h, integ, tmp, a.analytic_spheres,
                                     only_light=light, sampler=sampler)
        scene = mi.load_dict(d)
        what = f"{integ['type']}" + (f", light {light + 1} only" if light is not None else "")
        print(f"  reference part {k + 1}/{len(parts)}: Mitsuba {what}, {spp} spp", flush=True)
        img, t, n = mitsuba_reference(mi, dr, scene, spp, a.ref_pass_spp, 1_000_000 + 10_000 * k, threads)
        total = img if total is None else total + img
        secs += t
        passes += n
        del scene
    meta.update({"seconds": secs, "passes": passes, "threads": threads, "seed_base": 1_000_000,
                 "date": datetime.datetime.now().isoformat(timespec="seconds"),
                 "made_by": "bench/path-vs-mitsuba.py"})
    if exr:
        os.makedirs(RESULTS, exist_ok=True)
        write_exr(mi, exr, total)
        with open(exr[:-4] + ".json", "w") as fh:
            json.dump(meta, fh, indent=1)
        print(f"  reference: {secs:.0f} s, written to {os.path.relpath(exr, ROOT)}", flush=True)
        meta["file"] = os.path.relpath(exr, ROOT)
    meta["mean"] = total.reshape(-1, 3).mean(axis=0).tolist()
    return total, meta


def summarize(rounds, threads):
    """Per thread count: median and minimum over the runs of all rounds, and each round's median."""
    out = []
    for k, t in enumerate(threads):
        recs = [r[k] for r in rounds]
        secs = [x for r in recs for x in r["seconds"]]
        row = {"threads": t, "seconds_median": statistics.median(secs), "seconds_min": min(secs),
               "runs": len(secs), "round_medians": [r["seconds_median"] for r in recs],
               "runs_redone": sum(r["runs_redone"] for r in recs),
               "others_cores_max": max(r["others_cores_max"] for r in recs)}
        if "kernel_seconds_median" in recs[0]:
            row["kernel_seconds_median"] = statistics.median(
                x["kernel_seconds"] for r in recs for x in r["runs"])
            row["all_cache_hits"] = all(r["all_cache_hits"] for r in recs)
        out.append(row)
    return out


def scene_reading(scene, incidence):
    """The scene file gonio renders: `scene` itself, or for `viewer` a copy beside it (so its
    relative paths hold) whose every material has `incidence = "viewer"` (its measured files
    read as Mitsuba reads them); the caller removes the copy (the second value). The keyed
    text is parsed and refused unless every material got the key."""
    if incidence == "light":
        return scene, None
    with open(scene) as fh:
        text = fh.read()
    if any("incidence" in m for m in tomllib.loads(text).get("material", [])):
        raise SystemExit(f"{scene}: a material sets incidence already")
    keyed = text.replace("[[material]]\n", "[[material]]\nincidence = \"viewer\"\n")
    if not all(m.get("incidence") == "viewer" for m in tomllib.loads(keyed).get("material", [])):
        raise SystemExit(f"{scene}: could not add incidence = \"viewer\" to every material")
    stem = os.path.splitext(os.path.basename(scene))[0]
    copy = os.path.join(os.path.dirname(scene), f".{stem}.viewer.toml")
    with open(copy, "w") as fh:
        fh.write(keyed)
    return copy, copy


def run_mode(name, a, mi, dr, report):
    cfg = dict(MODES[name])
    scene_path = a.whitted_scene if name == "whitted" else a.path_scene
    scene_path = scene_path or cfg["scene"]
    for k in ("spp", "ref_spp"):
        if getattr(a, k) is not None:
            cfg[k] = getattr(a, k)
    with open(scene_path, "rb") as fh:
        doc = tomllib.load(fh)
    gonio_scene, made = scene_reading(scene_path, a.incidence)
    try:
        run_mode_on(name, a, mi, dr, report, cfg, scene_path, doc, gonio_scene)
    finally:
        if made:
            os.remove(made)


def run_mode_on(name, a, mi, dr, report, cfg, scene_path, doc, gonio_scene):
    r = doc.get("render", {})
    w = a.width or cfg["width"] or r.get("width", 640)
    h = a.height or cfg["height"] or r.get("height", 480)
    spp = cfg["spp"]
    threads = [int(t) for t in a.threads.split(",")]
    res = {"scene": os.path.relpath(scene_path, ROOT), "scene_sha256": sha256(scene_path),
           "gonio_incidence": a.incidence,
           "scene_key": scene_key(scene_path, doc),
           "width": w, "height": h, "spp": spp, "gonio_integrator": cfg["integrator"],
           "max_depth": cfg["max_depth"], "mitsuba": {}, "gonio": {}, "agreement": {}}
    print(f"== {name}: {res['scene']} {w}x{h}, {spp} spp", flush=True)
    lights = [li for li in doc.get("light", []) if li["type"] == "point"]
    if name == "whitted":
        configs = {"direct": {"type": "direct"},
                   "direct_emitter_only": {"type": "direct", "emitter_samples": max(1, len(lights)),
                                           "bsdf_samples": 0}}
        if len(lights) != len(doc.get("light", [])):
            raise SystemExit("whitted mode: point lights only (direct_emitter_only's 1/n scaling)")
    tmp = tempfile.mkdtemp(prefix="pvm-")
    if name == "whitted":
        # Converged: the sum over lights of one-light renders (no light-selection noise; a BSDF
        # sample cannot hit a point light, so emitter sampling alone is the whole estimate).
        one = {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0}
        parts = [(one, None, i, cfg["ref_spp"]) for i in range(len(lights))]
        ref, res["reference"] = cached_reference(mi, dr, a, scene_path, doc, w, h, tmp,
                                                 f"{name}-{w}x{h}-{cfg['ref_spp']}spp-perlight", parts,
                                                 max(threads))
        # Pixel centres, exactly gonio's spp-1 rays: non-jittered stratified sampler at 1 spp.
        centre = {"type": "stratified", "sample_count": 1, "jitter": False}
        parts = [(one, centre, i, 1) for i in range(len(lights))]
        cref, res["reference_pixel_centres"] = cached_reference(
            mi, dr, a, scene_path, doc, w, h, tmp, None, parts, max(threads))
        res["agreement"]["mitsuba_pixel_centres_vs_ref"] = agreement(cref, ref)
    else:
        p = {"type": "path", "max_depth": cfg["max_depth"], "rr_depth": cfg["rr_depth"]}
        configs = {"path": p}
        ref, res["reference"] = cached_reference(mi, dr, a, scene_path, doc, w, h, tmp,
                                                 f"{name}-{w}x{h}-{cfg['ref_spp']}spp-d{cfg['max_depth']}",
                                                 [(p, None, None, cfg["ref_spp"])], max(threads))
        cref = None
    exposure = float(r.get("exposure", 1.0))
    if a.png_dir:
        os.makedirs(a.png_dir, exist_ok=True)
        write_png(mi, os.path.join(a.png_dir, f"{name}-reference.png"), ref, exposure)
        if cref is not None:
            write_png(mi, os.path.join(a.png_dir, f"{name}-reference-pixel-centres.png"), cref, exposure)
    # Timing in rounds: each (renderer, thread count) once per round, so that a slow drift of a
    # shared machine's speed falls on all of them alike; medians over all rounds' runs.
    scenes, scales, mimgs, gimg = {}, {}, {}, None
    for cname, integ in configs.items():
        d, tris, notes = mitsuba_scene_dict(mi, scene_path, doc, w, h, integ, tmp, a.analytic_spheres)
        t0 = time.perf_counter()
        scenes[cname] = mi.load_dict(d)
        load = time.perf_counter() - t0
        scales[cname] = 1.0
        if integ["type"] == "direct" and integ.get("bsdf_samples") == 0:
            scales[cname] = 1.0 / integ["emitter_samples"]  # delta lights weighted 1 per sample
        res["mitsuba"][cname] = {"integrator": integ, "load_seconds": load, "triangles": tris,
                                 "image_scale_for_comparison": scales[cname], "notes": notes,
                                 "rounds": []}
    if not a.mitsuba_only:
        res["gonio"] = {"binary": a.gonio, "rounds": []}
    for rnd in range(a.rounds):
        print(f"  round {rnd + 1}/{a.rounds}", flush=True)
        for cname in configs:
            per_t = []
            for t in threads:
                busy = wait_idle(a)
                img, tr = time_mitsuba(a, mi, dr, scenes[cname], spp, t, 1 + 1000 * t + 100 * rnd)
                tr["cpu_busy_before"] = busy
                tr["loadavg_after"] = os.getloadavg()
                per_t.append(tr)
                mimgs.setdefault(cname, img * scales[cname])
                print(f"    Mitsuba {cname}: {t} thread(s): {tr['seconds_median'] * 1e3:.1f} ms median "
                      f"(kernels {tr['kernel_seconds_median'] * 1e3:.1f} ms; cpu/wall "
                      f"{tr['cpu_over_wall_median']:.2f}; cache hits {tr['all_cache_hits']}; other "
                      f"processes ≤ {tr['others_cores_max']:.2f} cores, {tr['runs_redone']} runs redone)",
                      flush=True)
            res["mitsuba"][cname]["rounds"].append(per_t)
        if not a.mitsuba_only:
            per_t = []
            for t in threads:
                busy = wait_idle(a)
                out, tr = time_gonio(a, gonio_scene, a.width or cfg["width"], a.height or cfg["height"],
                                     spp, cfg["integrator"], cfg["max_depth"], t, tmp)
                tr["cpu_busy_before"] = busy
                tr["loadavg_after"] = os.getloadavg()
                per_t.append(tr)
                if gimg is None:
                    gimg = read_exr(mi, out)
                print(f"    gonio {cfg['integrator']}: {t} thread(s): {tr['seconds_median'] * 1e3:.1f} ms "
                      f"median (spp taken {tr['spp']}; other processes ≤ {tr['others_cores_max']:.2f} "
                      f"cores, {tr['runs_redone']} runs redone)", flush=True)
            res["gonio"]["rounds"].append(per_t)
    for m in list(res["mitsuba"].values()) + ([res["gonio"]] if not a.mitsuba_only else []):
        m["timing"] = summarize(m["rounds"], threads)
    for cname in configs:
        img = mimgs[cname]
        res["agreement"][f"mitsuba_{cname}_vs_ref"] = agreement(img, ref)
        if name == "path":
            # The reference's own noise in that RMSE (same estimator, ref_spp / spp times the samples).
            k = spp / cfg["ref_spp"]
            res["reference"]["noise_rel_rmse_estimate"] = \
                res["agreement"][f"mitsuba_{cname}_vs_ref"]["rel_rmse"] * (k / (1 + k)) ** 0.5
        if a.png_dir:
            write_png(mi, os.path.join(a.png_dir, f"{name}-mitsuba-{cname}.png"), img, exposure)
    scenes.clear()
    if not a.mitsuba_only:
        res["agreement"]["gonio_vs_ref"] = agreement(gimg, ref)
        if cref is not None:
            res["agreement"]["gonio_vs_mitsuba_pixel_centres"] = agreement(gimg, cref)
            diff = np.abs(gimg - cref)
            res["agreement"]["gonio_vs_mitsuba_pixel_centres"].update({
                "max_abs_diff": float(diff.max()),
                "pixels_rel_diff_over_1pct": int(np.sum(np.max(diff / np.maximum(cref, 1e-3), axis=2) > 0.01)),
                "pixels": int(w * h)})
        for cname, img in mimgs.items():
            res["agreement"][f"gonio_vs_mitsuba_{cname}_means"] = means_diff(gimg, img)
        if a.png_dir:
            write_png(mi, os.path.join(a.png_dir, f"{name}-gonio.png"), gimg, exposure)
    report["modes"][name] = res
    shutil.rmtree(tmp, ignore_errors=True)  # the PLY meshes and gonio's images
    return res


def table(report):
    lines = []
    for name, res in report["modes"].items():
        parts = res["reference"]["parts"]
        lines.append(f"\n{name}: {res['scene']} {res['width']}x{res['height']}, {res['spp']} spp; "
                     f"reference Mitsuba {parts[0]['integrator']['type']} {parts[0]['spp']} spp"
                     + (f" (sum of {len(parts)} one-light renders)" if len(parts) > 1 else ""))
        lines.append(f"  {'renderer':44s} {'threads':>7s} {'median s':>10s} {'min s':>10s} {'kernel s':>10s}")
        for cname, m in res["mitsuba"].items():
            for tr in m["timing"]:
                lines.append(f"  {'Mitsuba ' + cname:44s} {tr['threads']:7d} {tr['seconds_median']:10.4f} "
                             f"{tr['seconds_min']:10.4f} {tr['kernel_seconds_median']:10.4f}")
        for tr in res["gonio"].get("timing", []):
            lines.append(f"  {'gonio ' + res['gonio_integrator']:44s} {tr['threads']:7d} "
                         f"{tr['seconds_median']:10.4f} {tr['seconds_min']:10.4f}")
        lines.append(f"  {'image vs reference':44s} {'rel RMSE':>10s}  mean rel diff R G B")
        for k, ag in res["agreement"].items():
            if isinstance(ag, dict):
                lines.append(f"  {k:44s} {ag['rel_rmse']:10.4f}  "
                             + " ".join(f"{x:+.4f}" for x in ag["mean_rel_diff_per_channel"]))
            else:
                lines.append(f"  {k:44s} {'':>10s}  " + " ".join(f"{x:+.4f}" for x in ag))
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mode", choices=["whitted", "path", "both"], default="both")
    ap.add_argument("--gonio", default=os.path.join(ROOT, "target", "release", "gonio"))
    ap.add_argument("--mitsuba-only", action="store_true", help="skip gonio (time and compare Mitsuba only)")
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--runs", type=int, default=5, help="timed runs per thread count and round")
    ap.add_argument("--rounds", type=int, default=3,
                    help="rounds over all renderers and thread counts (medians over all runs)")
    ap.add_argument("--threads", default="1,2", help="thread counts, comma-separated")
    ap.add_argument("--whitted-scene")
    ap.add_argument("--path-scene")
    ap.add_argument("--width", type=int, help="override the mode's width (with --height)")
    ap.add_argument("--height", type=int)
    ap.add_argument("--spp", type=int, help="override the mode's spp")
    ap.add_argument("--ref-spp", type=int, help="override the reference's spp (256 / 4096)")
    ap.add_argument("--ref-pass-spp", type=int, default=64, help="samples per reference pass")
    ap.add_argument("--refresh-ref", action="store_true", help="re-render cached references")
    ap.add_argument("--analytic-spheres", action="store_true", help="Mitsuba's analytic sphere, not PLY")
    ap.add_argument("--idle-busy", type=float, default=0.2,
                    help="before each timing, wait until the CPUs are less busy than this (1: never wait)")
    ap.add_argument("--idle-timeout", type=float, default=900, help="seconds to wait for idle CPUs")
    ap.add_argument("--max-others", type=float, default=0.15,
                    help="redo a timed run if other processes used more CPU than this (cores)")
    ap.add_argument("--max-retries", type=int, default=30, help="most runs redone per timing")
    ap.add_argument("--incidence", choices=["light", "viewer"], default="light",
                    help="how gonio's materials read their files (the material key; `viewer` "
                         "is Mitsuba's reading, so both converge to the same image)")
    ap.add_argument("--png-dir", help="write sRGB PNG previews of every image here")
    ap.add_argument("--json", help="write the report (e.g. bench/results/path-vs-mitsuba.json)")
    a = ap.parse_args()
    if a.runs < 1:
        ap.error("--runs must be ≥ 1")
    if bool(a.width) != bool(a.height):
        ap.error("--width and --height go together")
    if not a.mitsuba_only and not os.path.exists(a.gonio):
        ap.error(f"{a.gonio} not found (build it, pass --gonio, or use --mitsuba-only)")
    llvm = find_llvm()
    import drjit as dr
    import mitsuba as mi
    mi.set_variant(a.variant)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    report = {"date": datetime.datetime.now().isoformat(timespec="seconds"), "machine": machine(),
              "mitsuba": mi.__version__, "drjit": dr.__version__, "variant": a.variant,
              "libllvm": llvm, "runs": a.runs, "rounds": a.rounds, "mitsuba_only": a.mitsuba_only,
              "command": " ".join(sys.argv), "analytic_spheres": a.analytic_spheres,
              "rel_rmse_definition": "sqrt(mean((img - ref)^2)) / mean(ref), over all pixels and channels",
              "modes": {}}
    if not a.mitsuba_only:
        v = subprocess.run([a.gonio, "--version"], capture_output=True, text=True)
        report["gonio_version"] = (v.stdout or v.stderr).strip()
    for name in (["whitted", "path"] if a.mode == "both" else [a.mode]):
        run_mode(name, a, mi, dr, report)
        if a.json:  # after each mode, so a long run leaves partial results
            with open(a.json, "w") as fh:
                json.dump(report, fh, indent=1)
    m = report["machine"]
    print(f"\n{m.get('Model name', '?')}, {m.get('CPU(s)', '?')} CPUs; Mitsuba {mi.__version__} "
          f"({a.variant}), Dr.Jit {dr.__version__}; {report['date']}")
    print(table(report))


if __name__ == "__main__":
    sys.exit(main())
