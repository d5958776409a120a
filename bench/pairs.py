"""Shared by the bench scripts: random direction pairs."""

import numpy as np


def hemisphere(rng, n):
    """n unit directions uniform on the upper hemisphere (z ≥ 0), float64."""
    v = rng.normal(size=(n, 3))
    v[:, 2] = np.abs(v[:, 2])
    return v / np.linalg.norm(v, axis=1, keepdims=True)
