# SPDX-License-Identifier: Apache-2.0
"""Joint-angle limits folded into smooth joint-velocity bounds (paper section 4.2, after eq. 21).

Problem (21) asks for theta^- <= theta <= theta^+ and theta_dot^- <= theta_dot <= theta_dot^+.
At the velocity level both are met with the bounds d^- <= theta_dot <= d^+, where

    d^- = theta_dot^-                       if theta in [eta1, theta^+]
        = theta_dot^- (1 - f1(theta))       if theta in [theta^-, eta1]
    d^+ = theta_dot^+                       if theta in [theta^-, eta2]
        = theta_dot^+ (1 - f2(theta))       if theta in [eta2, theta^+]

    f1 = sin^2(pi/2 sin^2(pi/2 (theta - eta1) / eta3)),  f2 = same with (eta2, eta4)
    eta1 = kappa1 theta^-, eta2 = kappa2 theta^+, eta3 = theta^- - eta1, eta4 = theta^+ - eta2

with 0 < kappa1, kappa2 < 1.  Writing s1 = (theta - eta1)/eta3, s2 = (theta - eta2)/eta4, the
blend variable s runs from 0 at the start of the buffer (eta) to 1 at the limit, where
f = 1 and the bound is exactly 0.  f(0) = 0, f(1) = 1 and f'(0) = f'(1) = 0, so d is C^1 in
theta.  In the TVQP (eq. 2) C = [I; -I] and d = [d^+; -d^-]; the rate is d_dot = (dd/dtheta)
theta_dot with the diagonal slopes returned here.

Deviations from the printed formula (the intended behaviour is kept):

* Reference angle.  The printed eta's measure the buffer from theta = 0, which only works if
  theta^- < 0 < theta^+ (for theta^- >= 0 the interval [theta^-, eta1] is empty and d^- never
  reaches 0; for theta^- = 0, eta3 = 0).  Here the buffer is measured from a reference angle
  theta_c: eta1 = theta_c + kappa1 (theta^- - theta_c), eta2 = theta_c + kappa2 (theta^+ -
  theta_c).  theta_c = 0 when the limits straddle 0 -- identical to the paper, and the case of
  every Rizon joint -- and the mid-range angle otherwise.
* Outside the limits.  s is clipped to [0, 1]: at or beyond theta^+ d^+ = 0 (and beyond theta^-
  d^- = 0), never of the opposite sign, and the slopes are 0 there.  The joint may still move
  back into the range.  (Unclipped, f would oscillate past the limit.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _problem_kernels as _pk
from .robot import RIZON4

Array = NDArray[np.float64]

__all__ = [
    "DEFAULT_KAPPA",
    "PAPER_LOWER_LIMITS",
    "PAPER_UPPER_LIMITS",
    "PAPER_VELOCITY_LOWER",
    "PAPER_VELOCITY_UPPER",
    "JointVelocityBounds",
    "SmoothedBounds",
    "blend",
    "blend_slope",
    "smoothed_velocity_bounds",
]

#: The paper's joint-angle limits [rad] and joint-velocity bounds [rad/s], shape (7,), from the
#: one robot-facts table (:mod:`.robot`).
PAPER_LOWER_LIMITS: Array = np.array(RIZON4.paper_lower)
PAPER_UPPER_LIMITS: Array = np.array(RIZON4.paper_upper)
PAPER_VELOCITY_LOWER: Array = np.full(RIZON4.n, -RIZON4.paper_velocity_bound)
PAPER_VELOCITY_UPPER: Array = np.full(RIZON4.n, RIZON4.paper_velocity_bound)
#: Default kappa1 = kappa2 (the paper gives no value): the buffer is the outer 10 % of the
#: distance from the reference angle to each limit.
DEFAULT_KAPPA = 0.9

_HALF_PI = 0.5 * math.pi


def blend(s: Array) -> Array:
    """f(s) = sin^2(pi/2 sin^2(pi/2 s)) for s in [0, 1] (the f1/f2 of the paper), any shape."""
    inner = np.sin(_HALF_PI * s) ** 2
    return np.sin(_HALF_PI * inner) ** 2


def blend_slope(s: Array) -> Array:
    """df/ds = (pi^2 / 4) sin(pi g) sin(pi s), g = sin^2(pi/2 s); zero at s = 0 and s = 1."""
    inner = np.sin(_HALF_PI * s) ** 2
    return (_HALF_PI * _HALF_PI) * np.sin(math.pi * inner) * np.sin(math.pi * s)


@dataclass(frozen=True)
class SmoothedBounds:
    """Smoothed joint-velocity bounds at one configuration.

    Attributes:
        lower: d^- [rad/s], shape (7,), in [theta_dot^-, 0].
        upper: d^+ [rad/s], shape (7,), in [0, theta_dot^+].
        lower_slope: d(d^-)/d(theta) [1/s], shape (7,) (diagonal of the Jacobian).
        upper_slope: d(d^+)/d(theta) [1/s], shape (7,).
    """

    lower: Array
    upper: Array
    lower_slope: Array
    upper_slope: Array


def _vector(values: ArrayLike, size: int | None, name: str) -> Array:
    vector = np.array(values, dtype=np.float64)
    if vector.ndim == 0 and size is not None:
        vector = np.full(size, float(vector))
    if vector.ndim != 1 or (size is not None and vector.shape[0] != size):
        raise ValueError(f"{name} must have shape ({size},), got {vector.shape}")
    if not np.isfinite(vector).all():
        raise ValueError(f"{name} must be finite, got {vector}")
    return vector


class JointVelocityBounds:
    """The paper's smoothed velocity bounds d^-(theta), d^+(theta), with precomputed eta's.

    Args:
        theta_lower, theta_upper: joint-angle limits theta^-, theta^+ [rad], shape (n,).
        velocity_lower, velocity_upper: theta_dot^- <= 0 <= theta_dot^+ [rad/s], shape (n,) or
            scalars.
        kappa1, kappa2: buffer parameters in (0, 1), scalars or (n,) (default 0.9).
        reference: angle theta_c [rad] the buffers are measured from, shape (n,); ``None``
            chooses 0 where theta^- < 0 < theta^+ (the paper) and the mid-range elsewhere.

    Attributes:
        eta1, eta2: buffer starts [rad]; eta3 = theta^- - eta1, eta4 = theta^+ - eta2 [rad].
    """

    def __init__(
        self,
        theta_lower: ArrayLike = PAPER_LOWER_LIMITS,
        theta_upper: ArrayLike = PAPER_UPPER_LIMITS,
        velocity_lower: ArrayLike = PAPER_VELOCITY_LOWER,
        velocity_upper: ArrayLike = PAPER_VELOCITY_UPPER,
        kappa1: ArrayLike = DEFAULT_KAPPA,
        kappa2: ArrayLike = DEFAULT_KAPPA,
        reference: ArrayLike | None = None,
    ) -> None:
        self.theta_lower = _vector(theta_lower, None, "theta_lower")
        n = self.n = self.theta_lower.shape[0]
        self.theta_upper = _vector(theta_upper, n, "theta_upper")
        self.velocity_lower = _vector(velocity_lower, n, "velocity_lower")
        self.velocity_upper = _vector(velocity_upper, n, "velocity_upper")
        self.kappa1 = _vector(kappa1, n, "kappa1")
        self.kappa2 = _vector(kappa2, n, "kappa2")
        if not np.all(self.theta_lower < self.theta_upper):
            raise ValueError("theta_lower must be < theta_upper for every joint")
        if not (np.all(self.velocity_lower <= 0.0) and np.all(self.velocity_upper >= 0.0)):
            raise ValueError("velocity bounds must satisfy velocity_lower <= 0 <= velocity_upper")
        for name, kappa in (("kappa1", self.kappa1), ("kappa2", self.kappa2)):
            if not np.all((kappa > 0.0) & (kappa < 1.0)):
                raise ValueError(f"{name} must lie in (0, 1), got {kappa}")
        if reference is None:
            straddles = (self.theta_lower < 0.0) & (self.theta_upper > 0.0)
            self.reference = np.where(straddles, 0.0, 0.5 * (self.theta_lower + self.theta_upper))
        else:
            self.reference = _vector(reference, n, "reference")
            inside = (self.reference > self.theta_lower) & (self.reference < self.theta_upper)
            if not np.all(inside):
                raise ValueError("reference must lie strictly inside (theta_lower, theta_upper)")
        centre = self.reference
        self.eta1 = centre + self.kappa1 * (self.theta_lower - centre)  # = kappa1 theta^- (c = 0)
        self.eta2 = centre + self.kappa2 * (self.theta_upper - centre)  # = kappa2 theta^+ (c = 0)
        self.eta3 = self.theta_lower - self.eta1  # < 0
        self.eta4 = self.theta_upper - self.eta2  # > 0
        self._buffer_start = np.vstack((self.eta1, self.eta2))  # (2, n)
        self._buffer_width = np.vstack((self.eta3, self.eta4))
        self._velocity = np.vstack((self.velocity_lower, self.velocity_upper))

    def is_flat(self, theta: ArrayLike) -> bool:
        """True when every joint of ``theta`` [rad] (n,) lies outside both buffers
        (eta1 <= theta <= eta2): there d^- = theta_dot^-, d^+ = theta_dot^+ and the slopes are
        0.  False for a mis-shaped or non-finite theta (NaN fails the comparisons)."""
        q = np.asarray(theta, dtype=np.float64)
        return q.shape == (self.n,) and bool((q >= self.eta1).all() and (q <= self.eta2).all())

    def evaluate(self, theta: ArrayLike) -> SmoothedBounds:
        """d^-, d^+ and their slopes with respect to theta at joint angles ``theta`` [rad] (n,).

        Finite theta outside the limits is allowed: the bound on that side is then 0.
        """
        if self.is_flat(theta):
            return SmoothedBounds(
                self.velocity_lower.copy(),
                self.velocity_upper.copy(),
                np.zeros(self.n),
                np.zeros(self.n),
            )
        theta = _vector(theta, self.n, "theta")
        # row 0: lower side (eta1, eta3, theta_dot^-), row 1: upper side (eta2, eta4, theta_dot^+)
        s_raw = (theta - self._buffer_start) / self._buffer_width  # 0 at eta, 1 at the limit
        s = np.clip(s_raw, 0.0, 1.0)  # at/beyond the limit: bound 0, never sign-flipped
        half = _HALF_PI * s
        sin_half, cos_half = np.sin(half), np.cos(half)
        outer = _HALF_PI * (sin_half * sin_half)
        sin_outer, cos_outer = np.sin(outer), np.cos(outer)
        f = sin_outer * sin_outer  # f1 (row 0), f2 (row 1)
        # df/ds = (pi^2/4) sin(pi g) sin(pi s) = pi^2 sin_o cos_o sin_h cos_h; 0 outside (0, 1)
        df_ds = (math.pi * math.pi) * sin_outer * cos_outer * sin_half * cos_half
        df_ds *= (s_raw > 0.0) & (s_raw < 1.0)
        bound = self._velocity * (1.0 - f)
        slope = -self._velocity * df_ds / self._buffer_width
        return SmoothedBounds(bound[0], bound[1], slope[0], slope[1])

    def compiled_operands(self) -> tuple[Array, Array, Array]:
        """The arrays :func:`._problem_kernels.smoothed_rows` takes for these bounds, each
        (2, n): the buffer starts (eta1; eta2) [rad], their widths (eta3; eta4) [rad] and the
        velocity bounds (theta_dot^-; theta_dot^+) [rad/s] (read-only use)."""
        return self._buffer_start, self._buffer_width, self._velocity

    def rows_into(self, theta: Array, d: Array, slope: Array) -> int:
        """The compiled inequality rows at joint angles theta [rad], float64 (n,): d = [d^+;
        -d^-] [rad/s] and dd/dtheta [1/s] (each (2n,)) written into ``d`` and ``slope``;
        returns ``_problem_kernels.ROWS_FILLED``, ``ROWS_FLAT`` (nothing written: every joint
        outside both buffers) or ``ROWS_NONFINITE`` (nothing written).  Needs numba
        (``_problem_kernels.AVAILABLE``); equal to :meth:`evaluate`'s rows to the last bit of
        sin and cos (``test/test_problem_kernels.py``)."""
        return int(
            _pk.smoothed_rows(
                theta, self._buffer_start, self._buffer_width, self._velocity, d, slope
            )
        )

    def box_into(self, theta: Array, lower: Array, upper: Array) -> int:
        """The compiled d^- and d^+ [rad/s] at joint angles theta [rad], float64 (n,), written
        into ``lower`` and ``upper`` (each (n,)); returns ``_problem_kernels.ROWS_FILLED`` or
        ``ROWS_FLAT`` (written either way) or ``ROWS_NONFINITE`` (nothing written).  Needs
        numba (``_problem_kernels.AVAILABLE``)."""
        return int(
            _pk.smoothed_box(
                theta, self._buffer_start, self._buffer_width, self._velocity, lower, upper
            )
        )

    def inequality_rhs(self, theta: ArrayLike, theta_dot: ArrayLike) -> tuple[Array, Array]:
        """Right-hand side d = [d^+; -d^-] of C y <= d with C = [I; -I] (eq. 2/21) and its rate.

        Args:
            theta: joint angles [rad], shape (n,).
            theta_dot: joint velocities [rad/s], shape (n,).

        Returns:
            (d, d_dot), each shape (2 n,), [rad/s] and [rad/s^2]; d_dot = (dd/dtheta) theta_dot.
        """
        theta_dot = _vector(theta_dot, self.n, "theta_dot")
        bounds = self.evaluate(theta)
        d = np.concatenate((bounds.upper, -bounds.lower))
        d_dot = np.concatenate((bounds.upper_slope * theta_dot, -bounds.lower_slope * theta_dot))
        return d, d_dot


def smoothed_velocity_bounds(theta: ArrayLike, **limits: ArrayLike) -> SmoothedBounds:
    """One-shot form of :meth:`JointVelocityBounds.evaluate` at joint angles theta [rad] (n,):
    ``limits`` are the :class:`JointVelocityBounds` arguments (theta_lower, theta_upper,
    velocity_lower, velocity_upper, kappa1, kappa2, reference; default: the paper's numbers).

    Returns:
        :class:`SmoothedBounds` with d^-, d^+ (n,) [rad/s] and their theta-slopes (n,) [1/s].
    """
    return JointVelocityBounds(**limits).evaluate(theta)
