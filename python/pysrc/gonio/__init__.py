"""gonio: measured BRDFs from Python.

Load any file gonio reads (gonio tables, Zemax tabular BSDF, RGL tensor files, MERL
``.binary``), evaluate, sample and integrate it on numpy arrays with gonio's SIMD kernels, and
render scenes. Directions are in the local frame (z = the surface normal); ``wi`` points to the
light, ``wo`` to the viewer, as in ``gonio eval`` (DESIGN.md 1).

>>> import gonio, numpy as np
>>> b = gonio.load("paper_white_rgb.bsdf")                       # doctest: +SKIP
>>> f = b.eval([0, 0, 1], np.array([[0.3, 0, 0.95], [0, 0.5, 0.8]]))  # doctest: +SKIP
>>> f.shape                                                      # doctest: +SKIP
(2, 3)

Errors raise :class:`GonioError` with gonio's message. The SIMD level is ``simd=`` or
``$GONIO_SIMD`` (``scalar``, ``sse4``, ``avx2``, ``avx512``, ``neon``, ``auto``; for
``load`` also ``reference``, the f64 scalar oracle of ``gonio eval``). Work releases the GIL.
"""

import json
import os

import numpy as np

from . import _gonio
from ._gonio import GonioError

__all__ = ["Brdf", "GonioError", "load", "render", "read_exr"]


def _vectors(a, what):
    """``a`` as a float array of shape (..., 3) (it may be a list)."""
    a = np.asarray(a)
    if a.dtype.kind not in "fiu":
        raise GonioError(f"{what}: an array of numbers, not {a.dtype}")
    if a.ndim == 0 or a.shape[-1] != 3:
        raise GonioError(f"{what}: shape {a.shape}, expected (..., 3)")
    return a


def _out_dtype(*arrays):
    """float64 when any input is float64, else float32 (gonio computes in float32)."""
    return np.float64 if any(np.asarray(a).dtype == np.float64 for a in arrays) else np.float32


def _flat(a, lead):
    """``a`` broadcast to ``lead + (k,)``, as a C-contiguous float32 (n, k) array."""
    a = np.broadcast_to(a, lead + a.shape[-1:])
    return np.ascontiguousarray(a.reshape(-1, a.shape[-1]), dtype=np.float32)


class Brdf:
    """A loaded BRDF (see :func:`load`). Objects pickle: they carry the file's bytes."""

    def __init__(self, inner):
        self._b = inner

    def _pair(self, wi, wo, what=("wi", "wo")):
        wi, wo = _vectors(wi, what[0]), _vectors(wo, what[1])
        try:
            lead = np.broadcast_shapes(wi.shape[:-1], wo.shape[:-1])
        except ValueError:
            raise GonioError(f"{what[0]} {wi.shape} and {what[1]} {wo.shape} do not broadcast") from None
        return lead, _flat(wi, lead), _flat(wo, lead)

    def eval(self, wi, wo, cos=False):
        """f in 1/sr at the pairs (broadcast, shape (..., 3) each): shape (..., C).

        ``cos=True`` multiplies by cos θo (wo's z over its length, 0 below the horizon):
        Mitsuba 3's convention for ``BSDF.eval``.
        """
        dtype = _out_dtype(wi, wo)
        lead, a, b = self._pair(wi, wo)
        f = self._b.eval(a, b)
        if cos:
            n = np.linalg.norm(b, axis=1)
            c = np.where(n > 0, b[:, 2] / np.where(n > 0, n, 1), 0)
            f = f * np.maximum(c, 0)[:, None]
        return f.reshape(lead + (f.shape[-1],)).astype(dtype, copy=False)

    def pdf(self, wi, wo):
        """Density per unit solid angle with which :meth:`sample` draws wo given wi: (...)."""
        dtype = _out_dtype(wi, wo)
        lead, a, b = self._pair(wi, wo)
        return self._b.pdf(a, b).reshape(lead).astype(dtype, copy=False)

    def pdf_wi(self, wi, wo):
        """Density per unit solid angle with which :meth:`sample_wi` draws wi given wo: (...)."""
        dtype = _out_dtype(wi, wo)
        lead, a, b = self._pair(wi, wo)
        return self._b.pdf(a, b, True).reshape(lead).astype(dtype, copy=False)

    def sample(self, wi, u):
        """Draw one wo per wi with the uniform numbers ``u`` (shape (..., 2)).

        Returns ``(wo, weight, pdf)``: wo of shape (..., 3) (unit), the estimator weight
        f·cos θo / pdf of shape (..., C), and the density (...). A failed sample has weight 0.
        """
        return self._draw(wi, u, "wi", False)

    def sample_wi(self, wo, u):
        """Draw one wi (towards the light) per viewer direction wo, as a renderer tracing from
        the camera does: in proportion to the measurement as measured, f(wi, wo)·cos θi (an
        RGL file by its adjoint warp, other sources by reciprocity).

        Returns ``(wi, weight, pdf)``: wi of shape (..., 3), the weight f·cos θi / pdf of
        shape (..., C), and the density (...), as :meth:`pdf_wi` gives it.
        """
        return self._draw(wo, u, "wo", True)

    def _draw(self, given, u, name, from_viewer):
        dtype = _out_dtype(given, u)
        given = _vectors(given, name)
        u = np.asarray(u)
        if u.ndim == 0 or u.shape[-1] != 2:
            raise GonioError(f"u: shape {u.shape}, expected (..., 2)")
        try:
            lead = np.broadcast_shapes(given.shape[:-1], u.shape[:-1])
        except ValueError:
            raise GonioError(f"{name} {given.shape} and u {u.shape} do not broadcast") from None
        d, w, p = self._b.sample(_flat(given, lead), _flat(u, lead), from_viewer)
        c = w.shape[-1]
        return (
            d.reshape(lead + (3,)).astype(dtype, copy=False),
            w.reshape(lead + (c,)).astype(dtype, copy=False),
            p.reshape(lead).astype(dtype, copy=False),
        )

    def albedo(self, wi):
        """Directional albedo per channel at each incidence (shape (..., 3)): (..., C)."""
        dtype = _out_dtype(wi)
        wi = _vectors(wi, "wi")
        lead = wi.shape[:-1]
        a = self._b.albedo(_flat(wi, lead))
        return a.reshape(lead + (a.shape[-1],)).astype(dtype, copy=False)

    def save(self, path):
        """Write a table (gonio or Zemax, as loaded) in the format of ``path``'s extension
        (.gonio, .bsdf Zemax, .binary MERL), as ``gonio convert`` does."""
        self._b.save(os.fspath(path))

    def resample(self, max_error=None, max_albedo_error=None, max_knots=None):
        """``gonio convert IN OUT.gonio --resample``: a specular table of this source (a new
        :class:`Brdf`) on knots refined to the targets, and the report (a dict: knots as
        (θ, σ, φ, ψ), rel_l2, rel_l2_85, median_rel, pairs, target_met). Defaults are the
        CLI's (0.01, 0.005, (160, 96, 64, 16))."""
        knots = None if max_knots is None else tuple(int(k) for k in max_knots)
        if knots is not None and len(knots) == 3:
            knots = knots + (16,)
        b, report = self._b.resample(max_error, max_albedo_error, knots)
        return Brdf(b), report

    @property
    def info(self):
        """A dict: file, format, kind, channels (names), channel_kind, wavelengths (spectral),
        isotropic, simd, and for tables the axes' knots in degrees (axes_deg)."""
        return self._b.info

    @property
    def channels(self):
        """Number of channels C (1, 3, or the wavelengths of a spectral file)."""
        return self._b.channels

    def __reduce__(self):
        return (Brdf, (self._b,))

    def __repr__(self):
        return repr(self._b)


def load(path, simd=None):
    """Load a BRDF file of any format gonio reads (recognised by content)."""
    return Brdf(_gonio.load(os.fspath(path), simd))


_RENDER_KEYS = {
    "width", "height", "spp", "integrator", "max_depth", "seed", "threads", "simd", "tile",
    "crop", "spp_range",
}


def render(scene, **overrides):
    """Render ``scene`` (a TOML file's path, or a dict in its schema) to a (H, W, 3) float32
    array of linear RGB, the pixels of the shard asked for.

    Overrides are the CLI's: width, height, spp, integrator ("whitted" or "path"),
    max_depth, seed, threads (0: all cores), simd, tile ((i, n): the i-th of n bands, from 1),
    crop ((x0, y0, x1, y1), half-open), spp_range ((a, b)). The result equals the CLI's EXR
    for the same arguments.
    """
    unknown = set(overrides) - _RENDER_KEYS
    if unknown:
        raise GonioError(f"render: unknown override(s) {sorted(unknown)} (known: {sorted(_RENDER_KEYS)})")
    if isinstance(scene, dict):
        where = {"json": json.dumps(scene)}
    else:
        where = {"path": os.fspath(scene)}
    for k in ("tile", "crop", "spp_range"):
        if overrides.get(k) is not None:
            overrides[k] = tuple(overrides[k])
    try:
        return _gonio.render(**where, mode="image", **overrides)
    except (TypeError, OverflowError) as e:
        raise GonioError(f"render: {e}") from None


def read_exr(path):
    """An OpenEXR file's first RGB layer as (H, W, 3) float32 and its text attributes (the
    shard information gonio records)."""
    return _gonio.read_exr(os.fspath(path))
