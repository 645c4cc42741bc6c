# SPDX-License-Identifier: Apache-2.0
"""Desired end-effector paths w_d(t) for the motion-planning task (paper section 4.2, eq. 21).

A :class:`DesiredPath` gives, at a time t [s], the desired flange position w_d (3,) [m], its
velocity w_d_dot (3,) [m/s] and acceleration w_d_ddot (3,) [m/s^2] in the base frame.  The
velocity-level task is ``b = w_d_dot + k (w_d - w)``; its rate ``b_dot`` needs ``w_d_ddot``.

All paths start at rest at ``p0`` and hold ``p0`` (zero velocity and acceleration) for t < 0.

* :class:`CloverPath` -- the four-leaf rhodonea of ZNN cyclic-motion papers (robot fact sheet).
* :class:`CirclePath` -- a circle through ``p0`` with the same smooth time warp.
* :class:`PointToPointPath` -- a minimum-jerk (quintic) move from ``p0`` to ``p1``, then hold.

Time warp of the cyclic paths: phi(t) = Phi sin^2(pi t / (2 T)) on one cycle t in [0, T], so
phi_dot(0) = phi_dot(T) = 0 and the path starts and ends each cycle at rest at p0.  Beyond T the
cyclic paths repeat with period T (t is taken modulo T; t = k T counts as the end of cycle k).
Position and velocity are continuous across cycle boundaries; the acceleration is not
(phi_ddot jumps from -Phi pi^2/(2 T^2) to +Phi pi^2/(2 T^2)), a property of this warp as used in
the literature.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._kernels import AVAILABLE as _COMPILED
from ._kernels import bind_overload
from ._path_kernels import planar_sample_at

Array = NDArray[np.float64]

__all__ = [
    "PATH_KINDS",
    "CirclePath",
    "CloverPath",
    "CompiledForm",
    "DesiredPath",
    "EndlessPath",
    "PathSample",
    "PointToPointPath",
    "RetimedPath",
    "make_path",
    "path_sample_of_rows",
    "tilted_plane_axes",
]


class PathSample(NamedTuple):
    """Desired flange motion at one instant, base frame: position [m], velocity [m/s] and
    acceleration [m/s^2], each shape (3,)."""

    position: Array
    velocity: Array
    acceleration: Array


def _point(values: ArrayLike, name: str) -> Array:
    """``values`` as a finite float64 array of shape (3,), else ``ValueError``."""
    point = np.array(values, dtype=np.float64)
    if point.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got {point.shape}")
    if not np.isfinite(point).all():
        raise ValueError(f"{name} must be finite, got {point}")
    return point


def _positive(value: float, name: str) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {value}")
    return value


def _time(t: float) -> float:
    t = float(t)
    if not math.isfinite(t):
        raise ValueError(f"t must be finite, got {t}")
    return t


def tilted_plane_axes(tilt: float) -> tuple[Array, Array]:
    """In-plane unit axes (e1, e2), each (3,), of the base x-axis plane rotated by ``tilt`` [rad]
    about x: e1 = (1, 0, 0), e2 = (0, cos tilt, sin tilt)."""
    return np.array([1.0, 0.0, 0.0]), np.array([0.0, math.cos(tilt), math.sin(tilt)])


def _sin2_warp(t_in_cycle: float, period: float, total_angle: float) -> tuple[float, float, float]:
    """phi, phi_dot, phi_ddot of phi(t) = Phi sin^2(pi t / (2 T)) = Phi (1 - cos(pi t / T)) / 2.

    Args:
        t_in_cycle: time in [0, T] [s]; period: T [s]; total_angle: Phi [rad].

    Returns:
        (phi [rad], phi_dot [rad/s], phi_ddot [rad/s^2]).
    """
    rate = math.pi / period
    phi = 0.5 * total_angle * (1.0 - math.cos(rate * t_in_cycle))
    phi_dot = 0.5 * total_angle * rate * math.sin(rate * t_in_cycle)
    phi_ddot = 0.5 * total_angle * rate * rate * math.cos(rate * t_in_cycle)
    return phi, phi_dot, phi_ddot


def path_sample_of_rows(rows: Array) -> PathSample:
    """The path sample whose position, velocity and acceleration are the rows of rows (3, 3)
    (views: a kernel's (3, 3) output read as a sample)."""
    return PathSample(rows[0], rows[1], rows[2])


class CompiledForm(NamedTuple):
    """The compiled closed form of a path (:func:`._path_kernels.path_sample_at`): the path's
    sample at t [s] is ``path_sample_at(t - shift, period, kind, size, frame, out)``.

    kind: 0 clover, 1 circle (period T [s]; size [m] iota, r; frame (3, 3) rows e1, e2, p0),
    2 a live target's current piece (frame the piece array, rewritten in place once per tick:
    :class:`.targets.TargetReference`; period and size unused); shift [s].
    """

    kind: int
    period: float
    size: float
    frame: Array
    shift: float

    def retimed(self, shift: float) -> CompiledForm | None:
        """This form sampled at t - shift [s]; None when it is re-timed already (one
        re-timing only: a second would round t - a - b differently from the path's own)."""
        return None if self.shift != 0.0 else self._replace(shift=shift)


class DesiredPath(ABC):
    """A desired flange path w_d(t) (base frame) with its first two time derivatives.

    Attributes:
        p0: start position [m], shape (3,).
    """

    p0: Array

    @property
    @abstractmethod
    def duration(self) -> float:
        """Length of one cycle (cyclic paths) or of the motion (point-to-point) [s]."""

    @property
    def is_cyclic(self) -> bool:
        """True if the path returns to p0 at ``duration`` and repeats with that period (False
        unless a cyclic path says so)."""
        return False

    @property
    def period(self) -> float:
        """Alias of :attr:`duration` [s]."""
        return self.duration

    @abstractmethod
    def sample(self, t: float) -> PathSample:
        """Desired position (3,) [m], velocity (3,) [m/s], acceleration (3,) [m/s^2] at t [s]."""

    def _at_rest(self, position: Array) -> PathSample:
        return PathSample(position.copy(), np.zeros(3), np.zeros(3))

    def compiled_form(self) -> CompiledForm | None:
        """The compiled closed form of this path's samples, where it has one (the clover and
        the circle with numba, also re-timed once; a live target's piece); None otherwise."""
        return None


class EndlessPath(DesiredPath):
    """A path without an end (a live or recorded target stream): duration inf, not cyclic."""

    @property
    def duration(self) -> float:
        return math.inf


class _CyclicPlanarPath(DesiredPath):
    """A closed curve p0 + c1(phi) e1 + c2(phi) e2, phi in [0, 2 pi], warped by sin^2.

    Args:
        p0: start (and end) position [m], shape (3,).
        size: the curve's size parameter [m] (> 0; clover iota, circle r), default 0.10.
        period: T [s] (> 0), default 10.
        tilt: plane tilt about the base x-axis [rad], default pi/6.
    """

    #: the name of ``size`` in the subclass's signature (error messages)
    _size_name = "size"

    def __init__(
        self, p0: ArrayLike, size: float = 0.10, period: float = 10.0, tilt: float = math.pi / 6
    ) -> None:
        self.p0 = _point(p0, "p0")
        self._period = _positive(period, "period")
        if not math.isfinite(float(tilt)):
            raise ValueError(f"tilt must be finite, got {tilt}")
        self.tilt = float(tilt)
        self.size = _positive(size, self._size_name)
        self._e1, self._e2 = tilted_plane_axes(self.tilt)
        self._e1_t = tuple(float(v) for v in self._e1)
        self._e2_t = tuple(float(v) for v in self._e2)
        self._p0_t = tuple(float(v) for v in self.p0)
        self._frame = np.array((self._e1, self._e2, self.p0))  # rows e1, e2, p0 (compiled path)
        self._bind()

    def _bind(self) -> None:
        """The compiled sample bound to its argument types once (a sample per control tick)."""
        self._sample_call = (
            bind_overload(
                planar_sample_at,
                0.0,
                self._period,
                self._kind,
                self.size,
                self._frame,
                np.empty((3, 3)),
            )
            if self._kind is not None and _COMPILED
            else None
        )

    def __getstate__(self) -> dict:
        # the bound machine code does not pickle (experiment runs return their path from a
        # worker process): it is bound again on unpickling
        state = self.__dict__.copy()
        del state["_sample_call"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind()

    #: curve code of the compiled sample (:func:`._path_kernels.planar_sample`): 0 clover, 1
    #: circle; None for curves that only have :meth:`_curve`
    _kind: int | None = None

    def compiled_form(self) -> CompiledForm | None:
        if self._sample_call is None:
            return None
        assert self._kind is not None
        return CompiledForm(self._kind, self._period, self.size, self._frame, 0.0)

    @property
    def duration(self) -> float:
        return self._period

    @property
    def is_cyclic(self) -> bool:
        return True

    @abstractmethod
    def _curve(self, phi: float) -> tuple[tuple[float, float], ...]:
        """In-plane coordinates and their phi-derivatives: ((c1, c2), (c1', c2'), (c1'', c2''))."""

    def sample(self, t: float) -> PathSample:
        t = _time(t)
        call = self._sample_call
        if call is not None:  # one (3, 3) array, rows viewed (the cycle logic below, compiled)
            out = np.empty((3, 3))
            call(t, self._period, self._kind, self.size, self._frame, out)
            return path_sample_of_rows(out)
        if t < 0.0:
            return self._at_rest(self.p0)
        # cycle k covers (k T, (k + 1) T]; t = k T is the END of cycle k - 1 (at p0, at rest)
        t_in_cycle = math.fmod(t, self._period)
        if t_in_cycle == 0.0 and t > 0.0:
            t_in_cycle = self._period
        phi, phi_dot, phi_ddot = _sin2_warp(t_in_cycle, self._period, 2.0 * math.pi)
        (c1, c2), (d1, d2), (dd1, dd2) = self._curve(phi)
        # w = p0 + c1 e1 + c2 e2, w' = phi_dot (d1 e1 + d2 e2),
        # w'' = phi_dot^2 (dd1 e1 + dd2 e2) + phi_ddot (d1 e1 + d2 e2); scalar arithmetic per
        # component (this runs every control tick: no temporaries of shape (3,))
        (ax, ay, az), (bx, by, bz), (px, py, pz) = self._e1_t, self._e2_t, self._p0_t
        ta, tb = phi_dot * d1, phi_dot * d2
        sq = phi_dot * phi_dot
        qa, qb = sq * dd1 + phi_ddot * d1, sq * dd2 + phi_ddot * d2
        return PathSample(
            np.array((px + c1 * ax + c2 * bx, py + c1 * ay + c2 * by, pz + c1 * az + c2 * bz)),
            np.array((ta * ax + tb * bx, ta * ay + tb * by, ta * az + tb * bz)),
            np.array((qa * ax + qb * bx, qa * ay + qb * by, qa * az + qb * bz)),
        )


class CloverPath(_CyclicPlanarPath):
    """Four-leaf rose (rhodonea) of the fact sheet, in a plane tilted about the base x-axis.

        x_d = iota cos(2 phi) cos(phi) - iota + x0
        [y_d, z_d] = [y0, z0] + iota cos(2 phi) sin(phi) [cos(tilt), sin(tilt)]
        phi(t) = 2 pi sin^2(pi t / (2 T))

    Extent 2 iota along x; path length about 9.69 iota.

    Args:
        p0: start (and end) position [m], shape (3,); e.g. the flange at the ROS initial pose.
        size: iota [m] (default 0.10).
        period: T [s] (default 10).
        tilt: plane tilt about x [rad] (default pi/6).
    """

    _kind = 0

    def _curve(self, phi: float) -> tuple[tuple[float, float], ...]:
        iota = self.size
        c2p, s2p, cp, sp = math.cos(2 * phi), math.sin(2 * phi), math.cos(phi), math.sin(phi)
        return (
            (iota * (c2p * cp - 1.0), iota * c2p * sp),
            (iota * (-2 * s2p * cp - c2p * sp), iota * (-2 * s2p * sp + c2p * cp)),
            (iota * (-5 * c2p * cp + 4 * s2p * sp), iota * (-5 * c2p * sp - 4 * s2p * cp)),
        )


class CirclePath(_CyclicPlanarPath):
    """Circle through p0 in a plane tilted about the base x-axis, one turn per period.

        w_d = p0 + r (cos(phi) - 1) e1 + r sin(phi) e2,   phi(t) = 2 pi sin^2(pi t / (2 T))

    with e1 = x, e2 = (0, cos tilt, sin tilt); the centre is p0 - r e1.

    Args:
        p0: start (and end) position on the circle [m], shape (3,).
        radius: r [m] (default 0.10).
        period: T [s] (default 10).
        tilt: plane tilt about x [rad] (default pi/6).
    """

    def __init__(
        self, p0: ArrayLike, radius: float = 0.10, period: float = 10.0, tilt: float = math.pi / 6
    ) -> None:
        super().__init__(p0, radius, period, tilt)

    _kind = 1
    _size_name = "radius"

    @property
    def radius(self) -> float:
        """r [m] (the curve's ``size``)."""
        return self.size

    def _curve(self, phi: float) -> tuple[tuple[float, float], ...]:
        r, cp, sp = self.radius, math.cos(phi), math.sin(phi)
        return ((r * (cp - 1.0), r * sp), (-r * sp, r * cp), (-r * cp, -r * sp))


class PointToPointPath(DesiredPath):
    """Minimum-jerk straight line from p0 to p1 in ``duration`` seconds, then hold p1.

        w_d = p0 + (p1 - p0) s(tau),  s = 10 tau^3 - 15 tau^4 + 6 tau^5,  tau = t / D

    Velocity and acceleration are zero at both ends.

    Args:
        p0: start position [m], shape (3,).
        p1: goal position [m], shape (3,).
        duration: D [s] (> 0).
    """

    def __init__(self, p0: ArrayLike, p1: ArrayLike, duration: float) -> None:
        self.p0 = _point(p0, "p0")
        self.p1 = _point(p1, "p1")
        self._duration = _positive(duration, "duration")
        self._delta = self.p1 - self.p0

    @property
    def duration(self) -> float:
        return self._duration

    def sample(self, t: float) -> PathSample:
        t = _time(t)
        if t <= 0.0:
            return self._at_rest(self.p0)
        if t >= self._duration:
            return self._at_rest(self.p1)
        big_d = self._duration
        tau = t / big_d
        s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
        s_dot = 30.0 * tau**2 * (1.0 - tau) ** 2 / big_d
        s_ddot = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / big_d**2
        return PathSample(self.p0 + s * self._delta, s_dot * self._delta, s_ddot * self._delta)


#: The path kinds :func:`make_path` builds.
PATH_KINDS: tuple[str, ...] = ("clover", "circle", "p2p")


def make_path(
    kind: str,
    p0: ArrayLike,
    size: float,
    period: float,
    tilt: float,
    goal: ArrayLike | None = None,
) -> DesiredPath:
    """A desired path by name, starting at p0 [m] (3,).

    ``clover``: :class:`CloverPath` of size iota; ``circle``: :class:`CirclePath` of radius
    ``size``; both with ``period`` [s] and plane ``tilt`` [rad] about x.  ``p2p``:
    :class:`PointToPointPath` to ``goal`` [m] (3,) (default p0 + (size, 0, 0)) in ``period``
    seconds.  Raises ValueError for an unknown kind or bad values.
    """
    if kind == "clover":
        return CloverPath(p0, size=size, period=period, tilt=tilt)
    if kind == "circle":
        return CirclePath(p0, radius=size, period=period, tilt=tilt)
    if kind == "p2p":
        start = _point(p0, "p0")
        end = _point(goal, "goal") if goal is not None else start + np.array([size, 0.0, 0.0])
        return PointToPointPath(start, end, duration=period)
    raise ValueError(f"path kind must be one of {', '.join(PATH_KINDS)}, got {kind!r}")


class RetimedPath(DesiredPath):
    """``inner`` sampled at path time t - shift [s] (the planner re-times a path on a period
    change, so the desired position stays continuous).

    Args:
        inner: the path; shift: time offset [s].
    """

    def __init__(self, inner: DesiredPath, shift: float) -> None:
        self.inner, self.shift, self.p0 = inner, float(shift), inner.p0

    @property
    def duration(self) -> float:
        return self.inner.duration

    @property
    def is_cyclic(self) -> bool:
        return self.inner.is_cyclic

    def sample(self, t: float) -> PathSample:
        return self.inner.sample(t - self.shift)

    def compiled_form(self) -> CompiledForm | None:
        form = self.inner.compiled_form()
        return None if form is None else form.retimed(self.shift)
