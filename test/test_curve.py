# SPDX-License-Identifier: Apache-2.0
"""Distance to the densely sampled curve (experiments/curve.py)."""

from __future__ import annotations

import numpy as np

from foznn_planner.core.paths import CirclePath, CloverPath
from foznn_planner.experiments.curve import curve_distance, sample_curve

P0 = np.array([0.5, 0.0, 0.6])


def test_points_on_the_curve_and_off_it() -> None:
    for path in (CloverPath(P0, 0.1, 10.0), CirclePath(P0, 0.1, 10.0)):
        verts = sample_curve(path, 5000)
        ts = np.linspace(0.0, 10.0, 1777)
        on = np.array([path.sample(t).position for t in ts])
        assert np.nanmax(curve_distance(on, verts)) < 1e-6  # incl. the clover's crossings
        normal = np.array([0.0, -0.5, np.sqrt(3) / 2])  # the plane normal (tilt 30 deg)
        off = on + 2e-3 * normal
        np.testing.assert_allclose(curve_distance(off, verts), 2e-3, rtol=1e-6)


def test_a_lagging_point_on_the_curve_is_at_zero_distance() -> None:
    # the time-indexed error of a point half a second behind is large; its distance is not
    path = CloverPath(P0, 0.1, 10.0)
    behind = np.array([path.sample(t - 0.5).position for t in (3.0, 5.0, 7.0)])
    ahead = np.array([path.sample(t).position for t in (3.0, 5.0, 7.0)])
    assert np.linalg.norm(behind - ahead, axis=1).min() > 1e-2
    assert curve_distance(behind, path).max() < 1e-6
    assert np.isnan(curve_distance(np.full((1, 3), np.nan), path)[0])
