"""gonio.render: the CLI's image for the same arguments, dict scenes, shards, errors."""

import numpy as np
import pytest

import gonio

from conftest import ROOT

SCENE = ROOT / "examples" / "rgl-envmap.toml"


def test_render_equals_the_cli_exr(shared, cli, tmp_path):
    args = dict(width=40, height=30, spp=3, integrator="path", seed=5, max_depth=4)
    exr = tmp_path / "cli.exr"
    flags = [x for k, v in args.items() for x in (f"--{k.replace('_', '-')}", v)]
    cli("render", SCENE, "-o", exr, "-q", *flags)
    want, attrs = gonio.read_exr(exr)
    got = gonio.render(SCENE, threads=1, **args)
    assert got.shape == (30, 40, 3) and got.dtype == np.float32
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-7)
    assert attrs  # the shard information the CLI records
    # A shard: the band and sample range of the CLI's flags.
    part = gonio.render(SCENE, tile=(2, 3), spp_range=(1, 3), **args)
    cli("render", SCENE, "-o", exr, "-q", "--tile", "2/3", "--spp-range", "1..3", *flags)
    np.testing.assert_allclose(part, gonio.read_exr(exr)[0], rtol=1e-6, atol=1e-7)
    assert part.shape == (10, 40, 3)


def test_render_a_dict_scene():
    scene = {
        "render": {"width": 16, "height": 12, "spp": 1, "background": [0.25, 0.5, 1.0]},
        "camera": {"position": [0, -4, 1], "look_at": [0, 0, 0], "up": [0, 0, 1], "fov": 40},
        "material": [{"name": "grey", "brdf": {"type": "lambert", "albedo": [0.5, 0.5, 0.5]}}],
        "object": [{"type": "sphere", "material": "grey", "center": [0, 0, 0], "radius": 1.0}],
        "light": [{"type": "point", "position": [0, -3, 3], "intensity": [10, 10, 10]}],
    }
    img = gonio.render(scene)
    assert img.shape == (12, 16, 3)
    np.testing.assert_allclose(img[0, 0], [0.25, 0.5, 1.0])  # a corner sees the background
    assert img[6, 8].max() > 0 and not np.allclose(img[6, 8], [0.25, 0.5, 1.0])


def test_render_errors_name_the_problem(tmp_path):
    with pytest.raises(gonio.GonioError, match="unknown override"):
        gonio.render(SCENE, colour="red")
    with pytest.raises(gonio.GonioError, match="integrator"):
        gonio.render(SCENE, integrator="bdpt")
    with pytest.raises(gonio.GonioError, match="missing.toml"):
        gonio.render(tmp_path / "missing.toml")
    with pytest.raises(gonio.GonioError, match="--tile"):
        gonio.render(SCENE, width=8, height=8, tile=(4, 3))
    bad = tmp_path / "bad.toml"
    bad.write_text("[render]\nwidth = -1\n")
    with pytest.raises(gonio.GonioError, match="bad.toml"):
        gonio.render(bad)
