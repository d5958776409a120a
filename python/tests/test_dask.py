"""gonio.dask on a LocalCluster of two worker processes: the shards merge into gonio.render's
image, and map_files evaluates several files."""

import numpy as np
import pytest

import gonio
import gonio.dask

from conftest import ROOT

distributed = pytest.importorskip("distributed")

SCENE = ROOT / "examples" / "rgl-envmap.toml"


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_dask_render_equals_the_whole_render(shared, client):
    args = dict(width=24, height=18, spp=5, integrator="path", seed=3, max_depth=3)
    whole = gonio.render(SCENE, **args)
    img = gonio.dask.render(SCENE, client, tiles=3, spp_chunks=2, **args)
    assert img.shape == whole.shape
    np.testing.assert_allclose(img, whole, rtol=1e-5, atol=1e-6)
    # More chunks than samples, one band: still the whole render (with Dask's progress bar).
    img = gonio.dask.render(SCENE, client, tiles=1, spp_chunks=9, progress=True, **args)
    np.testing.assert_allclose(img, whole, rtol=1e-5, atol=1e-6)
    with pytest.raises(gonio.GonioError, match="tiles=99"):
        gonio.dask.render(SCENE, client, tiles=99, **args)
    with pytest.raises(gonio.GonioError, match="no tile="):
        gonio.dask.render(SCENE, client, tile=(1, 2), **args)


def test_map_files(shared, rgl, zemax, client):
    # A lambda travels by value (the workers cannot import this test module).
    _albedo = lambda b: b.albedo([0, 0, 1])  # noqa: E731
    paths = [rgl, zemax, rgl]
    got = gonio.dask.map_files(_albedo, paths, client)
    assert len(got) == 3
    for p, a in zip(paths, got):
        np.testing.assert_allclose(a, gonio.load(p).albedo([0, 0, 1]), rtol=1e-6)
    with pytest.raises(gonio.GonioError, match="missing.bsdf"):
        gonio.dask.map_files(_albedo, [shared / "missing.bsdf"], client)
