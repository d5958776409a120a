"""gonio.dask: a render as shard tasks on a Dask cluster, and a function over many files.

Needs the optional dependency: ``pip install './python[dask]'``. The workers need gonio
installed and, for a scene given by path, the scene and the files it names at the same paths
(a shared file system); a scene given as a dict travels with the tasks.

>>> from distributed import Client, LocalCluster                     # doctest: +SKIP
>>> client = Client(LocalCluster(n_workers=2, threads_per_worker=1))  # doctest: +SKIP
>>> img = gonio.dask.render("examples/rgl-envmap.toml", client, tiles=4, spp_chunks=2,
...                         spp=64, integrator="path")                # doctest: +SKIP

On a Slurm cluster the same call takes a ``dask_jobqueue.SLURMCluster`` client, on Kubernetes a
``dask_kubernetes`` one (docs/python.md); the CLI route is in docs/sharding.md.
"""

import json
import os

from . import GonioError, _gonio, load

__all__ = ["render", "map_files"]


def _where(scene):
    return {"json": json.dumps(scene)} if isinstance(scene, dict) else {"path": os.fspath(scene)}


def _shard(where, overrides, tile, spp_range):
    """One task: the EXR bytes `gonio render --tile I/N --spp-range A..B` writes."""
    return _gonio.render(**where, mode="exr", tile=tile, spp_range=spp_range, **overrides)


def _chunks(n, k):
    """`k` contiguous, non-empty ranges covering 0..n (fewer when n < k)."""
    k = max(1, min(k, n))
    cuts = [n * i // k for i in range(k + 1)]
    return [(a, b) for a, b in zip(cuts, cuts[1:]) if a < b]


def render(scene, client, tiles=1, spp_chunks=1, progress=False, **overrides):
    """Render ``scene`` as ``tiles`` × ``spp_chunks`` shard tasks on ``client`` (a
    ``distributed.Client``) and merge them exactly as ``gonio merge`` does: the same image as
    :func:`gonio.render` with the same overrides (to float rounding).

    ``tiles`` horizontal bands of rows, ``spp_chunks`` ranges of each pixel's sample indices;
    ``progress=True`` shows Dask's progress bar while the tasks run.
    """
    import distributed

    where = _where(scene)
    for k in ("tile", "crop", "spp_range"):
        if k in overrides:
            raise GonioError(f"gonio.dask.render splits the work itself: no {k}= here")
    info = _gonio.render(**where, mode="info", **overrides)
    if not 1 <= tiles <= info["height"]:
        raise GonioError(f"tiles={tiles}: between 1 and the image's {info['height']} rows")
    if spp_chunks < 1:
        raise GonioError(f"spp_chunks={spp_chunks}: at least 1")
    jobs = [
        ((i, tiles), r)
        for i in range(1, tiles + 1)
        for r in _chunks(info["samples"], spp_chunks)
    ]
    futures = [
        client.submit(_shard, where, overrides, t, r, pure=False, key=f"gonio-tile-{t[0]}of{t[1]}-spp-{r[0]}-{r[1]}-{os.urandom(4).hex()}")
        for t, r in jobs
    ]
    if progress:
        distributed.progress(futures)
    parts = client.gather(futures)
    names = [f"tile {t[0]}/{t[1]}, samples {r[0]}..{r[1]}" for t, r in jobs]
    img, _ = _gonio.merge_exr(list(zip(names, parts)))
    return img


def _apply(fn, path, simd):
    return fn(load(path, simd=simd))


def map_files(fn, paths, client, simd=None):
    """``[fn(gonio.load(p)) for p in paths]``, each load and call a task on ``client``, in the
    order of ``paths`` (an error in one is raised here, naming its file)."""
    paths = [os.fspath(p) for p in paths]
    futures = client.map(_apply, [fn] * len(paths), paths, [simd] * len(paths), pure=False)
    return client.gather(futures)
