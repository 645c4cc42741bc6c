# SPDX-License-Identifier: Apache-2.0
"""The rows of eq. 21, one small object each, composed by :class:`.cyclic_motion.CyclicMotionTVQP`.

As in mink and pink, every object returns its own constraint rows and their time derivatives from
the kinematic state it is handed; none reads or writes another's internals.

* :class:`FlangePositionTask` -- the m = 3 equality rows  J(theta) y = w_dot  with the
  velocity-level task  w_dot = w_d_dot + k (w_d - w)  (b of eq. 21) and their rates
  A_dot = J_dot(theta, y),  b_dot = w_d_ddot + k (w_d_dot - J y).
* :class:`JointVelocityLimit` -- the l = 2 n inequality rows  C y <= d,  C = [I; -I],
  d = [d^+; -d^-]  with the paper's smoothed bounds d^-(theta) <= y <= d^+(theta)
  (:mod:`.joint_bounds`), and their rates C_dot = 0,  d_dot = (dd/dtheta) y.
"""

from __future__ import annotations

import math

import numpy as np

from . import _problem_kernels as _pk
from .joint_bounds import JointVelocityBounds
from .paths import DesiredPath, PathSample
from .problem import Array, readonly

__all__ = ["FlangePositionTask", "JointVelocityLimit"]


class FlangePositionTask:
    """Track a desired flange position w_d(t) [m] (base frame) at the velocity level.

    Args:
        path: the desired path w_d(t) with its first two derivatives.
        gain: position feedback gain k >= 0 [1/s] of w_dot = w_d_dot + k (w_d - w).

    Attributes:
        m: number of equality rows (3).
    """

    m = 3

    def __init__(self, path: DesiredPath, gain: float) -> None:
        self.path = path
        self._gain = 0.0
        self.set_gain(gain)

    @property
    def gain(self) -> float:
        """The feedback gain k [1/s] in use."""
        return self._gain

    def set_gain(self, gain: float) -> None:
        """Use feedback gain k [1/s] from the next evaluation (ValueError unless finite >= 0)."""
        gain = float(gain)
        if not (math.isfinite(gain) and gain >= 0.0):
            raise ValueError(f"task_gain must be finite and >= 0, got {gain}")
        self._gain = gain

    def equality(self, w: Array, J: Array, ref: PathSample) -> tuple[Array, Array]:
        """(A, b) = (J (3, n), w_d_dot + k (w_d - w) (3,)) at flange position w [m] (3,)."""
        return J, ref.velocity + self._gain * (ref.position - w)

    def equality_rate(
        self, J: Array, J_dot: Array, ref: PathSample, y: Array
    ) -> tuple[Array, Array]:
        """(A_dot, b_dot) = (J_dot (3, n), w_d_ddot + k (w_d_dot - J y) (3,)) along y [rad/s]."""
        return J_dot, ref.acceleration + self._gain * (ref.velocity - J @ y)


class JointVelocityLimit:
    """Joint-angle and joint-velocity limits as the box d^-(theta) <= y <= d^+(theta).

    Args:
        bounds: the smoothed velocity bounds of the joint limits (n joints).

    Attributes:
        n: joints; l: inequality rows (2 n); bounds: the :class:`JointVelocityBounds`.
    """

    def __init__(self, bounds: JointVelocityBounds) -> None:
        self.bounds = bounds
        n = self.n = bounds.n
        self.l = 2 * n
        self.C = readonly(np.vstack((np.eye(n), -np.eye(n))))  # C = [I; -I]
        self.C_dot = readonly(np.zeros((2 * n, n)))
        self._zero = readonly(np.zeros(2 * n))
        self._d_flat = readonly(np.concatenate((bounds.velocity_upper, -bounds.velocity_lower)))
        # the compiled rows' buffers: copied out only when filled (the flat case allocates none)
        self._rows_scratch = (np.empty(2 * n), np.empty(2 * n))

    def flat_rows(self) -> tuple[Array, Array]:
        """(d, dd/dtheta) (2n,) away from every limit buffer: the shared read-only flat bounds
        and zero slopes that :meth:`inequality` returns there."""
        return self._d_flat, self._zero

    def inequality(self, theta: Array) -> tuple[Array, Array]:
        """(d (2n,) [rad/s], dd/dtheta (2n,) [1/s]) at joint angles theta [rad] (n,).

        Away from every limit buffer both are shared read-only constants (the flat bounds and
        zero slopes); :meth:`inequality_rate` recognises the zero slope by identity.  Within
        a buffer they are fresh arrays, read-only too: the compiled kernels that take them
        see one array type wherever the arm is (each flag is a signature of its own, loaded
        or compiled at its first call, which would come inside the real-time loop).
        """
        if (
            _pk.AVAILABLE
            and isinstance(theta, np.ndarray)
            and theta.dtype == np.float64
            and theta.shape == (self.n,)
        ):
            d, slope = self._rows_scratch
            filled = self.bounds.rows_into(theta, d, slope)
            if filled == _pk.ROWS_FILLED:  # a slot keeps them: fresh arrays
                return readonly(d.copy()), readonly(slope.copy())
            if filled == _pk.ROWS_FLAT:
                return self.flat_rows()
            # non-finite: evaluate below names the problem
        if self.bounds.is_flat(theta):
            return self.flat_rows()
        sb = self.bounds.evaluate(theta)
        d = np.concatenate((sb.upper, -sb.lower))  # d = [d^+; -d^-]
        slope = np.concatenate((sb.upper_slope, -sb.lower_slope))  # diagonal of dd/dtheta
        return readonly(d), readonly(slope)

    def inequality_rate(self, slope: Array, y: Array) -> Array:
        """d_dot = (dd/dtheta) y (2n,) [rad/s^2] along the joint velocity y [rad/s] (n,)."""
        if slope is self._zero:
            return self._zero
        return readonly(slope * np.concatenate((y, y)))

    def box(self, d: Array) -> tuple[Array, Array]:
        """(d^-, d^+) [rad/s], each (n,), of an inequality right-hand side d (2n,)."""
        return -d[self.n :], d[: self.n].copy()
