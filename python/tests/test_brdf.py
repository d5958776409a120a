"""gonio.load and Brdf: shapes, dtypes, equality with the CLI, sampling, pickling, errors."""

import csv
import io
import pickle

import numpy as np
import pytest

import gonio


def random_dirs(rng, n, upper=True):
    v = rng.normal(size=(n, 3))
    if upper:
        v[:, 2] = np.abs(v[:, 2]) + 0.05
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_eval_shapes_broadcast_and_dtypes(rgl):
    b = gonio.load(rgl)
    assert b.channels == 3 and b.info["format"] == "RGL tensor file"
    rng = np.random.default_rng(1)
    wi, wo = random_dirs(rng, 6), random_dirs(rng, 6)
    f = b.eval(wi, wo)
    assert f.shape == (6, 3) and f.dtype == np.float64
    f32 = b.eval(wi.astype(np.float32), wo.astype(np.float32))
    assert f32.dtype == np.float32
    np.testing.assert_allclose(f32, f, rtol=1e-6)
    # One incidence against a (2, 3) grid of views broadcasts to (2, 3, C).
    grid = b.eval(wi[0], wo.reshape(2, 3, 3))
    assert grid.shape == (2, 3, 3)
    np.testing.assert_allclose(grid.reshape(6, 3), b.eval(np.broadcast_to(wi[0], (6, 3)), wo))
    assert b.eval([0, 0, 1], [0, 0, 1]).shape == (3,)
    # Lists of ints work; cos=True is Mitsuba's f·cos θo.
    c = b.eval([0, 0, 1], wo, cos=True)
    np.testing.assert_allclose(c, b.eval([0, 0, 1], wo) * wo[:, 2:3], rtol=1e-6)


def test_eval_equals_the_cli(rgl, zemax, cli, tmp_path):
    rng = np.random.default_rng(2)
    wi, wo = random_dirs(rng, 40), random_dirs(rng, 40)
    pairs = tmp_path / "pairs.csv"
    with open(pairs, "w") as f:
        f.write("wi_x,wi_y,wi_z,wo_x,wo_y,wo_z\n")
        for a, b in zip(wi, wo):
            f.write(",".join(f"{x:.9g}" for x in [*a, *b]) + "\n")
    for path in (rgl, zemax):
        for simd in ("reference", "auto"):
            out = cli("eval", path, "-i", pairs, "--simd", simd).stdout
            rows = list(csv.reader(io.StringIO(out)))
            want = np.array([[float(x) for x in r] for r in rows[1:]])
            got = gonio.load(path, simd=simd).eval(wi, wo)
            np.testing.assert_allclose(got, want, rtol=2e-6, atol=1e-9, err_msg=f"{path} {simd}")


def test_every_level_agrees(rgl):
    rng = np.random.default_rng(3)
    wi, wo = random_dirs(rng, 100), random_dirs(rng, 100)
    ref = gonio.load(rgl, simd="reference").eval(wi, wo)
    for level in ("scalar", "auto"):
        np.testing.assert_allclose(gonio.load(rgl, simd=level).eval(wi, wo), ref, rtol=2e-3, atol=1e-6)


def test_sample_matches_pdf_and_eval(rgl):
    b = gonio.load(rgl)
    rng = np.random.default_rng(4)
    wi = random_dirs(rng, 500)
    u = rng.random((500, 2))
    wo, weight, pdf = b.sample(wi, u)
    assert wo.shape == (500, 3) and weight.shape == (500, 3) and pdf.shape == (500,)
    ok = pdf > 0
    assert ok.mean() > 0.9
    np.testing.assert_allclose(np.linalg.norm(wo[ok], axis=1), 1, atol=1e-5)
    np.testing.assert_allclose(b.pdf(wi[ok], wo[ok]), pdf[ok], rtol=2e-3)
    want = b.eval(wi[ok], wo[ok], cos=True) / pdf[ok][:, None]
    np.testing.assert_allclose(weight[ok], want, rtol=5e-3, atol=1e-6)
    # The albedo is the mean weight.
    a = b.albedo([0, 0, 1])
    w1 = b.sample(np.broadcast_to([0, 0, 1.0], (20000, 3)), rng.random((20000, 2)))[1]
    np.testing.assert_allclose(w1.mean(axis=0), a, rtol=0.03)


def test_sample_wi_draws_the_light_side_as_measured(rgl):
    b = gonio.load(rgl)
    rng = np.random.default_rng(5)
    wo = random_dirs(rng, 500)
    wi, weight, pdf = b.sample_wi(wo, rng.random((500, 2)))
    ok = pdf > 0
    assert ok.mean() > 0.9
    np.testing.assert_allclose(b.pdf_wi(wi[ok], wo[ok]), pdf[ok], rtol=2e-3)
    want = b.eval(wi[ok], wo[ok]) * (wi[ok, 2] / pdf[ok])[:, None]
    np.testing.assert_allclose(weight[ok], want, rtol=5e-3, atol=1e-6)
    # Both ways estimate the same ∫ f(wi, wo) cos θi dωi for a fixed viewer.
    v = np.broadcast_to([0.5, 0.0, 0.8], (40000, 3))
    fwd_wo, _, fwd_pdf = b.sample(v, rng.random((40000, 2)))
    keep = fwd_pdf > 0
    recip = b.eval(fwd_wo[keep], v[keep]) * (fwd_wo[keep, 2] / fwd_pdf[keep])[:, None]
    adj = b.sample_wi(v, rng.random((40000, 2)))[1]
    # About 0.5 % standard error each.
    np.testing.assert_allclose(adj.mean(axis=0), recip.sum(axis=0) / 40000, rtol=0.02)


def test_every_format_loads(rgl, zemax, cli, tmp_path):
    native, merl = tmp_path / "vinyl.gonio", tmp_path / "vinyl.binary"
    cli("convert", zemax, native)
    cli("convert", zemax, merl)
    every = (
        (rgl, "RGL tensor file"),
        (zemax, "Zemax tabular BSDF"),
        (native, "gonio native"),
        (merl, "MERL binary"),
    )
    for path, fmt in every:
        b = gonio.load(path)
        assert b.info["format"] == fmt
        assert np.all(np.isfinite(b.eval([0, 0, 1], [0.3, 0.1, 0.9])))
    z, n = gonio.load(zemax), gonio.load(native)
    assert "axes_deg" in z.info and len(z.info["axes_deg"]["theta"]) > 1
    np.testing.assert_allclose(z.eval([0.2, 0, 0.9], [0, 0.3, 0.9]), n.eval([0.2, 0, 0.9], [0, 0.3, 0.9]), rtol=1e-6)


def test_pickle_round_trip(rgl):
    b = gonio.load(rgl, simd="scalar")
    c = pickle.loads(pickle.dumps(b))
    assert c.info == b.info
    wi, wo = [0.1, 0.2, 0.9], [[0.3, 0, 0.95], [-0.2, 0.1, 0.9]]
    np.testing.assert_array_equal(c.eval(wi, wo), b.eval(wi, wo))


def test_bad_inputs_raise_gonio_errors(rgl, tmp_path):
    b = gonio.load(rgl)
    cases = [
        (lambda: b.eval([0, 0], [0, 0, 1]), "expected (..., 3)"),
        (lambda: b.eval(np.zeros((2, 3)), np.zeros((3, 3))), "do not broadcast"),
        (lambda: b.eval([0, 0, np.nan], [0, 0, 1]), "not finite"),
        (lambda: b.eval(["a", "b", "c"], [0, 0, 1]), "array of numbers"),
        (lambda: b.sample([0, 0, 1], [0.5]), "expected (..., 2)"),
        (lambda: b.sample([0, 0, 1], [0.5, np.inf]), "not finite"),
        (lambda: b.albedo([0, 0, 0]), "zero length"),
        (lambda: gonio.load(tmp_path / "missing.bsdf"), "missing.bsdf"),
        (lambda: gonio.load(rgl, simd="avx1024"), "avx1024"),
    ]
    (tmp_path / "junk.bsdf").write_bytes(b"\x00\x01\x02" * 100)
    cases.append((lambda: gonio.load(tmp_path / "junk.bsdf"), "junk.bsdf"))
    for call, words in cases:
        with pytest.raises(gonio.GonioError) as e:
            call()
        assert words in str(e.value), str(e.value)


def test_save_round_trips_a_table(zemax, rgl, tmp_path):
    z = gonio.load(zemax)
    out = tmp_path / "vinyl.gonio"
    z.save(out)
    n = gonio.load(out)
    assert n.info["format"] == "gonio native"
    wi, wo = [0.2, 0, 0.9], [[0, 0.3, 0.9], [0.4, -0.2, 0.8]]
    np.testing.assert_allclose(n.eval(wi, wo), z.eval(wi, wo), rtol=1e-6)
    with pytest.raises(gonio.GonioError, match="not a table"):
        gonio.load(rgl).save(tmp_path / "x.gonio")
    with pytest.raises(gonio.GonioError, match="extension"):
        z.save(tmp_path / "x.txt")


def test_resample_makes_a_table_within_its_report(rgl, tmp_path):
    b = gonio.load(rgl)
    t, rep = b.resample(max_error=0.05, max_knots=(32, 16, 16))
    assert t.info["format"] == "gonio native" and "axes_deg" in t.info
    assert set(rep) >= {"knots", "rel_l2", "median_rel", "pairs", "target_met"}
    assert rep["knots"][0] <= 32 and rep["knots"][1] <= 16 and rep["pairs"] > 0
    # The reported error holds on fresh pairs (f·cos θo, relative L2, generous for noise).
    rng = np.random.default_rng(9)
    wi, wo = random_dirs(rng, 4000), random_dirs(rng, 4000)
    a, c = t.eval(wi, wo, cos=True), b.eval(wi, wo, cos=True)
    err = np.sqrt(np.sum((a - c) ** 2) / np.sum(c ** 2))
    assert err <= 2 * rep["rel_l2"] + 0.02, (err, rep)
    # It saves and pickles like a loaded table.
    t.save(tmp_path / "t.gonio")
    np.testing.assert_allclose(gonio.load(tmp_path / "t.gonio").eval(wi[:5], wo[:5]), t.eval(wi[:5], wo[:5]))
    with pytest.raises(gonio.GonioError, match="max error -1"):
        b.resample(max_error=-1)
    with pytest.raises(gonio.GonioError, match="sigma knot limit 2"):
        b.resample(max_knots=(8, 2, 8))
