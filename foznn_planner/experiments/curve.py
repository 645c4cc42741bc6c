# SPDX-License-Identifier: Apache-2.0
"""Distance from flange positions to a desired curve (not to the time-indexed target).

With time scaling the flange follows w_d(s) at a phase s that lags the clock, so the error to
w_d(t) says nothing about leaving the curve; the distance to the curve does.  The curve is one
cycle of the path sampled densely in path time, s_j = j T / N (N = ``samples``), as a closed or
open polyline; each point's distance is the smallest exact point-to-segment distance over all
segments (the nearest vertex alone can mislead near a self-crossing of the clover, where it may
lie on the other branch).  With N = 20000 on the package's 10 cm paths the chord is at most
about 0.1 mm and the polyline lies within 1e-7 m of the curve.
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
    """Vertices (about samples + 1, 3) [m] of one cycle (or the point-to-point move), spaced
    about evenly in arc length: 4 x ``samples`` points evenly in path time, thinned greedily to
    a spacing of at least (curve length) / samples (the sin^2 time warp bunches the time
    samples at the start and end, which would only slow :func:`curve_distance` down)."""
    if samples < 2:
        raise ValueError(f"samples must be >= 2, got {samples}")
    period, dense = path.duration, 4 * samples
    pts = np.array([path.sample(j * period / dense).position for j in range(dense + 1)])
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    spacing = float(steps.sum()) / samples
    keep, run = [0], 0.0
    for j, step in enumerate(steps, start=1):
        run += step
        if run >= spacing:
            keep.append(j)
            run = 0.0
    if keep[-1] != dense:
        keep.append(dense)  # the end point (closes a cyclic path)
    return pts[keep]


def curve_distance(
    points: ArrayLike, path: DesiredPath | Array, samples: int = CURVE_SAMPLES, chunk: int = 256
) -> Array:
    """Distance [m] (K,) of each point (K, 3) [m] to the curve of ``path`` (or to a polyline of
    vertices (N + 1, 3) from :func:`sample_curve`): the minimum exact point-to-segment distance
    over the segments that can hold the nearest point (an endpoint within d_v + L of the point,
    d_v its nearest vertex's distance, L the longest segment); NaN for non-finite points."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    verts = sample_curve(path, samples) if isinstance(path, DesiredPath) else np.asarray(path)
    last = len(verts) - 1  # segments 0..last-1
    seg = verts[1:] - verts[:-1]
    seg2 = np.maximum(np.einsum("ij,ij->i", seg, seg), 1e-300)
    longest = float(np.sqrt(seg2.max()))
    vv = np.einsum("ij,ij->i", verts, verts)
    out = np.full(len(pts), np.nan)
    idx_all = np.flatnonzero(np.isfinite(pts).all(axis=1))
    for start in range(0, len(idx_all), chunk):
        idx = idx_all[start : start + chunk]
        p = pts[idx]
        d2 = np.maximum((p * p).sum(axis=1)[:, None] - 2.0 * p @ verts.T + vv[None, :], 0.0)
        reach = (np.sqrt(d2.min(axis=1)) + longest) ** 2 + 1e-18
        rows, cols = np.nonzero(d2 <= reach[:, None])
        best = np.full(len(idx), np.inf)
        for shift in (-1, 0):  # the segments [i - 1, i] and [i, i + 1] of a candidate vertex i
            s_i = np.clip(cols + shift, 0, last - 1)
            pa = p[rows] - verts[s_i]
            u = np.clip(np.einsum("ij,ij->i", pa, seg[s_i]) / seg2[s_i], 0.0, 1.0)
            pa -= u[:, None] * seg[s_i]
            np.minimum.at(best, rows, np.sqrt(np.einsum("ij,ij->i", pa, pa)))
        out[idx] = best
    return out
