# SPDX-License-Identifier: Apache-2.0
"""The ideal kinematic plant shared by the robot experiment, the benchmark and the tests.

theta(t_k+1) = theta(t_k) + (t_k+1 - t_k) v_k  with t_k+1 = t_k + h: an arm that applies each
joint-velocity command v_k [rad/s] exactly over one period.  The times accumulate as the
solver's own clock does (t + h), so the plant's next state is bit for bit the prediction the
planner's TVQP made for it (eq. 21 data at theta_meas + (t - t_meas) v).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .problem import Array

__all__ = ["KinematicPlant"]


class KinematicPlant:
    """Joint angles theta [rad] (n,) at time t [s], advanced by :meth:`step`.

    Args:
        theta0: start pose [rad] (n,); period: h [s] (> 0); t0: start time [s].
    """

    def __init__(self, theta0: ArrayLike, period: float, t0: float = 0.0) -> None:
        if not period > 0.0:
            raise ValueError(f"period must be > 0, got {period}")
        self.theta: Array = np.array(theta0, dtype=float)
        self.t = float(t0)
        self.h = float(period)

    def step(self, velocities: ArrayLike) -> Array:
        """Apply v [rad/s] (n,) for one period; returns the new theta (a fresh array)."""
        t1 = self.t + self.h
        self.theta = self.theta + (t1 - self.t) * np.asarray(velocities, dtype=float)
        self.t = t1
        return self.theta
