# SPDX-License-Identifier: Apache-2.0
"""The compiled clover/circle sample gives the Python closed form bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from foznn_planner.core import _kernels, paths
from foznn_planner.core.paths import CirclePath, CloverPath

pytestmark = pytest.mark.skipif(not _kernels.AVAILABLE, reason="numba not installed")


def _python_sample(path, t, monkeypatch):
    with monkeypatch.context() as mp:
        mp.setattr(paths, "_COMPILED", False)
        return path.sample(t)


@pytest.mark.parametrize(
    "path",
    [
        CloverPath([0.687, -0.113, 0.327]),
        CloverPath([0.5, 0.2, 0.4], size=0.13, period=7.3, tilt=-0.4),
        CirclePath([0.687, -0.113, 0.327]),
        CirclePath([0.1, -0.5, 0.9], radius=0.07, period=2.0, tilt=1.1),
    ],
)
def test_compiled_sample_is_the_python_closed_form(path, monkeypatch):
    rng = np.random.default_rng(0)
    T = path.period
    ts = np.concatenate(
        [rng.uniform(-1.0, 4.0 * T, 3000), [0.0, 1e-12, T, 2 * T, 0.5 * T, T - 1e-9, -1e-9]]
    )
    for t in ts:
        fast = path.sample(t)
        slow = _python_sample(path, t, monkeypatch)
        for name, a, b in zip(("position", "velocity", "acceleration"), fast, slow, strict=True):
            assert a.shape == (3,) and a.dtype == np.float64
            np.testing.assert_array_equal(a, b, err_msg=f"{name} at t={t!r}")


def test_samples_are_fresh_arrays():
    path = CloverPath([0.687, -0.113, 0.327])
    first = path.sample(1.0)
    kept = [a.copy() for a in first]
    path.sample(2.0)
    for a, b in zip(first, kept, strict=True):
        np.testing.assert_array_equal(a, b)
    assert not np.shares_memory(first.position, path.sample(1.0).position)
