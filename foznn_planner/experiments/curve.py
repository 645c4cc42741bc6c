# SPDX-License-Identifier: Apache-2.0
"""Distance from flange positions to a desired curve (not to the time-indexed target).

With time scaling the flange follows w_d(s) at a phase s that lags the clock, so the error to
w_d(t) says nothing about leaving the curve; the distance to the curve does.  The curve is one
cycle of the path sampled densely in path time, s_j = j T / N (N = ``samples``), as a closed or
open polyline; each point's distance is the distance to the nearest polyline segment next to its
nearest vertex (an exact point-to-segment projection: with N = 20000 on the package's 10 cm
paths the chord is about 50 um and the polyline lies within 1e-7 m of the curve).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..core.paths import DesiredPath
from ..core.problem import Array

__all__ = ["CURVE_SAMPLES", "curve_distance", "sample_curve"]

#: Polyline vertices per cycle.
CURVE_SAMPLES = 20000


def sample_curve(path: DesiredPath, samples: int = CURVE_SAMPLES) -> Array:
    """Vertices w_d(s_j) [m] (samples + 1, 3) at s_j = j T / samples, j = 0..samples, T = one
    cycle (or the point-to-point move)."""
    if samples < 2:
        raise ValueError(f"samples must be >= 2, got {samples}")
    period = path.duration
    return np.array([path.sample(j * period / samples).position for j in range(samples + 1)])


def curve_distance(
    points: ArrayLike, path: DesiredPath | Array, samples: int = CURVE_SAMPLES, chunk: int = 256
) -> Array:
    """Distance [m] (K,) of each point (K, 3) [m] to the curve of ``path`` (or to a polyline of
    vertices (N + 1, 3) from :func:`sample_curve`); NaN for non-finite points."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    verts = sample_curve(path, samples) if isinstance(path, DesiredPath) else np.asarray(path)
    out = np.full(len(pts), np.nan)
    finite = np.isfinite(pts).all(axis=1)
    idx_all = np.flatnonzero(finite)
    vv = np.einsum("ij,ij->i", verts, verts)
    last = len(verts) - 1
    for start in range(0, len(idx_all), chunk):
        idx = idx_all[start : start + chunk]
        p = pts[idx]
        d2 = (p * p).sum(axis=1)[:, None] - 2.0 * p @ verts.T + vv[None, :]
        nearest = np.argmin(d2, axis=1)
        best = np.full(len(idx), np.inf)
        for shift in (-1, 0):  # the segments [i - 1, i] and [i, i + 1]
            a_i = np.clip(nearest + shift, 0, last - 1)
            a, b = verts[a_i], verts[a_i + 1]
            ab = b - a
            denom = np.maximum((ab * ab).sum(axis=1), 1e-300)
            u = np.clip(((p - a) * ab).sum(axis=1) / denom, 0.0, 1.0)
            dist = np.linalg.norm(p - (a + u[:, None] * ab), axis=1)
            best = np.minimum(best, dist)
        out[idx] = best
    return out
