# SPDX-License-Identifier: Apache-2.0
"""Follow a live target: the target slot, its checks and the reference filter (pure: numpy,
Pinocchio's SO(3) maps in the slot, no rclpy; the filter's piece and samples are compiled in
:mod:`._target_kernels`).

A target is a flange position p_t [m] (3,) and optionally an orientation R_t (3, 3), base frame,
streamed at any rate (a ROS topic, a recorded CSV).  The planner does not feed it to the TVQP
directly: a jump of the target would be a jump of w_d and so an unbounded w_d_dot.  Instead

    target stream --(TargetSlot: checks, latest value, velocity estimate)--> tick
        --(TargetReference: workspace projection, leash, reference filter)--> w_d, w_d_dot,
          w_d_ddot (and R_d, omega_d, omega_d_dot) --> the same FOZNN TVQP (eq. 21)

:class:`TargetSlot` -- a lock-protected latest-value slot.  The ROS callback (another thread)
calls :meth:`TargetSlot.offer`; the checks run there (frame id, finite values, a unit
quaternion): a bad message is counted and never stored, so it never reaches the solver.  The
tick reads the newest :class:`Target` with :meth:`TargetSlot.latest` (one lock, no copy: a
Target is immutable).  Two accepted targets less than ``timeout`` apart give the target's
velocity estimate (finite difference of their header stamps); an estimate above the filter's
velocity bound is a jump, not a motion, and is dropped (zero).

:class:`TargetReference` -- the :class:`~.paths.DesiredPath` of ``path_kind: target``.  Once per
tick (:meth:`TargetReference.advance`, before the solver step over [tau, tau + h]) it forms the
filter input and integrates the filter by one piece of constant acceleration, so that on the
piece

    w_d(tau + s) = p + v s + a s^2 / 2,   w_d_dot = v + a s,   w_d_ddot = a      (s in [0, h])

holds exactly (position, velocity and acceleration are consistent: each is the derivative of
the one before); w_d and w_d_dot are continuous from piece to piece, w_d_ddot is piecewise
constant and bounded.

The filter (per task space, translation and rotation alike, vector form: a jump moves along a
straight line / one rotation axis) is a velocity-and-acceleration-saturated second-order
tracker with target-velocity feed-forward:

    e = x_t - x_d                     (rotation: e = log3(R_t R_d^T), world frame)
    s(|e|) = min(v_max, lambda / 2 |e|, sqrt(2 a_brake |e|))     a_brake = a_max / 2
    v_ref = clip_{v_max}(v_t + s(|e|) e / |e|)
    a = clip_{a_max}(2 lambda (v_ref - v_d))

Near the target (|e| < 8 a_brake / lambda^2) it is linear: e'' + 2 lambda e' + lambda^2 e = 0,
critically damped (a double pole at -lambda, no overshoot); farther away the speed follows the
braking curve sqrt(2 a_brake |e|) (the largest speed from which the half acceleration stops at
the target, the other half is the velocity loop's margin) and v_max.  Why this and not a plain
saturated critically damped filter: saturating the acceleration of a linear filter on a large
jump winds up its velocity and overshoots; the braking curve makes the approach time-optimal
up to the factor 2 margin and overshoot-free.  With the gain 2 lambda h <= 1 (enforced) each
velocity update is a convex combination of v_d and v_ref, so |v_d| <= v_max holds exactly, and
|v_d(k+1) - v_d(k)| <= a_max h: no velocity step.  With the feed-forward v_t a target moving at
a constant velocity is followed without lag (the error equation above has no input).

Rotation: R_d(tau + s) = exp3(omega s + alpha s^2 / 2) R_d, omega_d = omega + alpha s; exact
when omega and alpha are parallel (a jump, a rotation about a fixed axis), otherwise the
relation omega_d = the angular velocity of R_d holds to O(s^2 |omega x alpha|) on a piece
(1e-9 rad/s at 1 kHz for the bounds' values).

Between two messages the target is extrapolated over its age with its velocity estimate
(p_t + age v_t, R_t turned by age omega_t), for at most ``extrapolation`` seconds: a stream that
pauses or ends leaves its last value held, so the reference stops there (after the filter's
braking distance |v|^2 / (2 a_max)) instead of running on with the last velocity.

Safety shaping of the filter input (flags in the status, :data:`TARGET_FLAGS`): a target
outside the workspace shell (``reach_min`` <= |p - shoulder| <= ``reach_max``) is projected onto
it (``out_of_reach``); the input is kept within ``leash`` of the measured flange position
(``limited``: the arm cannot follow -- a joint limit or velocity bound -- so the reference waits
for it instead of running away into a tracking fault), and within ``angular_leash`` of its
orientation; a target older than ``timeout`` is held (``stale``: its last position, zero
velocity).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from . import _kernels
from . import _path_kernels as _pathk
from . import _target_kernels as _tk
from ._kernels import bind_overload
from .paths import CompiledForm, EndlessPath, PathSample, path_sample_of_rows
from .problem import Array

__all__ = [
    "BASE_FRAME",
    "TARGET_FLAGS",
    "OrientationSample",
    "Target",
    "TargetConfig",
    "TargetFlag",
    "TargetReference",
    "TargetSlot",
    "describe_flags",
    "quaternion_matrix",
    "read_stream_csv",
]

#: The only frame a target may be given in (the planner's flange frame id; no tf here).
BASE_FRAME = "base_link"
_QUAT_TOL = 1e-2  # | |q| - 1 | above this: not a rotation (a zero quaternion among them)


class TargetFlag:
    """Bits of the ``target_flags`` status field."""

    FRESH = 1  # a target newer than the timeout is in use
    STALE = 2  # the last target is older than the timeout: held
    OUT_OF_REACH = 4  # projected onto the workspace shell
    LIMITED = 8  # the leash holds the reference near the arm (it cannot follow)


#: Names of the flag bits, in bit order.
TARGET_FLAGS: tuple[str, ...] = ("fresh", "stale", "out_of_reach", "limited")


def describe_flags(flags: int) -> str:
    """The set flag names comma-joined ('' for none)."""
    return ",".join(name for i, name in enumerate(TARGET_FLAGS) if int(flags) >> i & 1)


def _positive(name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {value}")


@dataclass(frozen=True)
class TargetConfig:
    """The target stream and its reference filter.

    max_velocity [m/s], max_acceleration [m/s^2], max_angular_velocity [rad/s],
    max_angular_acceleration [rad/s^2]: the filter's bounds (> 0); bandwidth lambda [1/s] (> 0):
    the double pole of the linear region; extrapolation [s]: a target is extrapolated with its
    velocity estimate over at most this age, older its last value is held; timeout [s]: an
    older target is stale (held, flagged); reach_min <
    reach_max [m]: the workspace shell about the shoulder (joint 2); leash [m] and
    angular_leash [rad]: how far the filter input may lead the measured flange.
    """

    max_velocity: float = 0.25
    max_acceleration: float = 1.0
    max_angular_velocity: float = 0.6
    max_angular_acceleration: float = 3.0
    bandwidth: float = 20.0
    extrapolation: float = 0.05
    timeout: float = 0.5
    reach_min: float = 0.2
    reach_max: float = 0.85
    leash: float = 0.05
    angular_leash: float = 0.3

    def __post_init__(self) -> None:
        for field in fields(self):  # every setting is a finite number > 0
            _positive(f"target_{field.name}", getattr(self, field.name))
        if self.reach_min >= self.reach_max:
            raise ValueError("target_reach_min must be < target_reach_max")


class Target(NamedTuple):
    """One accepted target (immutable).

    seq: 1, 2, ... in arrival order; received: planner-clock time of arrival [s]; stamp: header
    stamp [s]; position (3,) [m]; rotation (3, 3) or None (a point target); velocity (3,)
    [m/s] and angular_velocity (3,) [rad/s]: the estimates (zeros without one).
    """

    seq: int
    received: float
    stamp: float
    position: Array
    rotation: Array | None
    velocity: Array
    angular_velocity: Array


def quaternion_matrix(q: ArrayLike) -> Array:
    """Rotation matrix (3, 3) of a unit quaternion (x, y, z, w) (ROS order).  ValueError for a
    non-finite or non-unit (| |q| - 1 | > 0.01, e.g. zero) quaternion; a near-unit one is
    normalised."""
    q = np.asarray(q, dtype=float)
    if q.shape != (4,) or not np.isfinite(q).all():
        raise ValueError("the quaternion must be 4 finite numbers")
    norm = _norm(q)
    if abs(norm - 1.0) > _QUAT_TOL:
        raise ValueError(f"the quaternion is not a unit quaternion (norm {norm:.3g})")
    x, y, z, w = q / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


class TargetSlot:
    """Lock-protected latest-value slot between the target callback and the tick.

    Args:
        frame_id: the only accepted frame id (default ``base_link``).
        max_velocity, max_angular_velocity: velocity estimates above these are jumps (zeroed)
            [m/s], [rad/s].
        timeout: two targets further apart than this [s] give no velocity estimate.

    Attributes:
        accepted, rejected: counts; last_reject: the reason of the last rejection ('' if none).
    """

    def __init__(
        self,
        frame_id: str = BASE_FRAME,
        max_velocity: float = TargetConfig.max_velocity,
        max_angular_velocity: float = TargetConfig.max_angular_velocity,
        timeout: float = TargetConfig.timeout,
    ) -> None:
        self._lock = threading.Lock()
        self.frame_id = frame_id
        self._limits = (float(max_velocity), float(max_angular_velocity), float(timeout))
        self._latest: Target | None = None
        self.accepted = 0
        self.rejected = 0
        self.last_reject = ""

    def configure(self, config: TargetConfig) -> None:
        """Use the velocity bounds and the timeout of ``config`` for the next estimates."""
        with self._lock:
            self._limits = (
                config.max_velocity,
                config.max_angular_velocity,
                config.timeout,
            )

    def clear(self) -> None:
        """Forget the latest target (the counts stay)."""
        with self._lock:
            self._latest = None

    def _reject(self, reason: str) -> str:
        with self._lock:
            self.rejected += 1
            self.last_reject = reason
        return reason

    def offer(
        self,
        received: float,
        stamp: float,
        frame_id: str,
        position: ArrayLike,
        quaternion: ArrayLike | None = None,
    ) -> str | None:
        """Check and store one target message; returns None, or the reason of a rejection.

        Args:
            received: arrival time on the planner's clock [s]; stamp: header stamp [s] (0 = none:
                the arrival time is used); frame_id: the header's frame (must be the slot's);
            position: (3,) [m]; quaternion: (x, y, z, w) or None for a point target.
        """
        if frame_id != self.frame_id:
            return self._reject(
                f"frame {frame_id!r} is not {self.frame_id!r} (no tf: give targets in the base)"
            )
        p = np.array(position, dtype=float)
        if p.shape != (3,) or not np.isfinite(p).all():
            return self._reject("non-finite or mis-shaped target position")
        received, stamp = float(received), float(stamp)
        if not (math.isfinite(received) and math.isfinite(stamp)):
            return self._reject("non-finite target time")
        rotation = None
        if quaternion is not None:
            try:
                rotation = quaternion_matrix(quaternion)
            except ValueError as err:
                return self._reject(str(err))
        if stamp <= 0.0:
            stamp = received
        p.flags.writeable = False
        with self._lock:
            prev = self._latest
            v_max, w_max, timeout = self._limits
            velocity, omega = _ZERO3, _ZERO3
            if prev is not None:
                dt = stamp - prev.stamp
                if 0.0 < dt <= timeout:
                    v = (p - prev.position) / dt
                    if _norm(v) <= v_max:
                        velocity = v
                    if rotation is not None and prev.rotation is not None:
                        w = pin.log3(rotation @ prev.rotation.T) / dt  # world frame
                        if _norm(w) <= w_max:
                            omega = w
            self.accepted += 1
            self._latest = Target(self.accepted, received, stamp, p, rotation, velocity, omega)
        return None

    def latest(self) -> Target | None:
        """The newest accepted target (None before the first)."""
        with self._lock:
            return self._latest


_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False


class OrientationSample(NamedTuple):
    """Desired flange orientation at one instant, base frame: rotation (3, 3), angular velocity
    omega_d [rad/s] (3,) and angular acceleration [rad/s^2] (3,), world frame."""

    rotation: Array
    angular_velocity: Array
    angular_acceleration: Array


def _norm(x: Array) -> float:
    """Euclidean norm of a vector (math.sqrt of the dot: a third of np.linalg.norm's cost)."""
    return math.sqrt(float(x @ x))


class TargetReference(EndlessPath):
    """The desired flange pose of ``path_kind: target`` (see the module docstring).

    Args:
        p0: start position [m] (3,) (the flange at the start pose); R0: start orientation (3, 3).
        config: the filter's bounds and the input shaping.
        shoulder: centre of the workspace shell [m] (3,).

    Attributes:
        flags: :class:`TargetFlag` bits of the last :meth:`advance`; target: the Target in use
        (None before the first); target_position (3,): the filter input of the last advance.
    """

    def __init__(
        self, p0: ArrayLike, R0: ArrayLike, config: TargetConfig, shoulder: ArrayLike
    ) -> None:
        self.p0 = np.array(p0, dtype=float)
        self.shoulder = np.array(shoulder, dtype=float)
        # the current piece (_path_kernels' layout): rows position, velocity, acceleration,
        # omega, alpha, the filter input, its start orientation, its start time, scratch
        self._piece = np.zeros((_tk.PIECE_ROWS, 3))
        self._piece[_tk.P] = self.p0
        self._piece[_tk.INPUT] = self.p0
        self._piece[_tk.R_START : _tk.R_START + 3] = R0
        # the latest target's rows (_target_kernels.advance_target): the start pose's
        # position and orientation before the first, the held input
        self._target_rows = np.zeros((_tk.TARGET_ROWS, 3))
        self._target_rows[0] = self.p0
        self._target_rows[_tk.ROTATION :] = R0
        # the kernels' inputs (p_t, v_t, w_t, w_meas), (R_t, R_meas) and scratch
        self._inputs = np.zeros((4, 3))
        self._rotations = np.zeros((2, 3, 3))
        self._work = np.zeros((5, 3, 3))
        self.configure(config)
        self.flags = 0
        self.target: Target | None = None
        self._bind()

    _BOUND = ("_advance_call", "_sample_call", "_orientation_call", "_distance_call")

    def _bind(self) -> None:
        """The per-tick kernels bound to these arrays' types once (_kernels.bind_overload:
        float64, C-ordered, the reference's own for good; a sample's out is made here)."""
        self._advance_call = bind_overload(
            _tk.advance_target, 0.0, 0.0, True, True, self._piece, self._target_rows,
            self._inputs, self._rotations, True, True, self._settings, self.shoulder, 1e-3,
            self._work,
        )  # fmt: skip
        self._sample_call = bind_overload(
            _pathk.path_sample_at, 0.0, 1.0, _pathk.PIECE, 0.0, self._piece, np.empty((3, 3))
        )
        self._orientation_call = bind_overload(
            _pathk.piece_pose_at, 0.0, self._piece, np.empty((3, 3)), np.empty(3), np.empty(3)
        )
        self._distance_call = bind_overload(_tk.target_distance, self._target_rows, np.empty(3))

    def __getstate__(self) -> dict:
        # the bound machine code does not pickle: bound again on unpickling
        return {k: v for k, v in self.__dict__.items() if k not in self._BOUND}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind()

    def compiled_form(self) -> CompiledForm | None:
        """The compiled form of the samples (kind PIECE: the piece array itself, which
        :meth:`advance` rewrites in place, so that the solver step samples the current piece
        inside its call); None without numba."""
        if not _kernels.AVAILABLE:
            return None
        return CompiledForm(_pathk.PIECE, 1.0, 0.0, self._piece, 0.0)

    def compiled_orientation(self) -> CompiledForm | None:
        """The compiled form of :meth:`orientation`: the same as :meth:`compiled_form` (the
        pose task's compiled step samples R_d, omega_d, omega_d_dot of its piece in the call,
        :func:`._path_kernels.piece_pose_at`); None without numba."""
        return self.compiled_form()

    @property
    def target_position(self) -> Array:
        """The filter input of the last :meth:`advance` [m] (3,) (a copy)."""
        return self._piece[_tk.INPUT].copy()

    def target_distance(self, w: Array) -> float:
        """|p_target - w| [m] of the latest target's position (the start position before
        the first) to a point w [m] (3,) (the compiled tick's formula,
        :func:`._target_kernels.target_distance`)."""
        return float(self._distance_call(self._target_rows, np.ascontiguousarray(w, dtype=float)))

    def configure(self, config: TargetConfig) -> None:
        """New bounds from the next :meth:`advance` (the state stays; written into the same
        settings array, which :meth:`compiled_operands` hands out)."""
        self.config = config
        settings = np.array([float(getattr(config, name)) for name in _tk.SETTINGS])
        if getattr(self, "_settings", None) is None:
            self._settings = settings
        else:
            np.copyto(self._settings, settings)

    def compiled_operands(self) -> tuple[Array, ...]:
        """The arrays of :func:`._target_kernels.advance_target` for a compiled caller
        (``_planner_kernels.planner_target_tick``): the piece (PIECE_ROWS, 3), the target
        rows (TARGET_ROWS, 3), the inputs (4, 3), the rotations (2, 3, 3), the settings, the
        shoulder (3,) and the scratch (5, 3, 3); the reference's own (allocated once), which
        the caller writes as :meth:`advance` does: inputs[3] = w_meas, rotations[1] = R_meas.
        Its target rows come from :meth:`take`, its flags go to :meth:`took`."""
        return (
            self._piece,
            self._target_rows,
            self._inputs,
            self._rotations,
            self._settings,
            self.shoulder,
            self._work,
        )

    def sample(self, t: float) -> PathSample:
        """w_d, w_d_dot, w_d_ddot at planner time t [s] on the current piece (before it: its
        start; after it: extrapolated with its acceleration)."""
        out = np.empty((3, 3))
        self._sample_call(float(t), 1.0, _pathk.PIECE, 0.0, self._piece, out)
        return path_sample_of_rows(out)

    def orientation(self, t: float) -> OrientationSample:
        """R_d, omega_d, omega_d_dot at planner time t [s] on the current piece."""
        rotation, omega, alpha = np.empty((3, 3)), np.empty(3), np.empty(3)
        self._orientation_call(float(t), self._piece, rotation, omega, alpha)
        return OrientationSample(rotation, omega, alpha)

    def advance(
        self,
        tau: float,
        h: float,
        now: float,
        target: Target | None,
        w_meas: Array | None = None,
        R_meas: Array | None = None,
    ) -> int:
        """Define the piece [tau, tau + h] from the newest target; returns :attr:`flags`.

        Args:
            tau: planner time of the piece's start [s] (the solver's t); h: its length [s];
            now: the clock time of the tick [s] (the target's age is now - received);
            target: the newest accepted target or None;
            w_meas, R_meas: the measured flange position (3,) and orientation (3, 3) for the
                leash (None: no leash).
        """
        h = max(float(h), 1e-9)
        age, has_rotation = self.take(target, now)
        inputs, rotations = self._inputs, self._rotations
        use_leash, use_angular_leash = w_meas is not None, R_meas is not None
        if use_leash:
            inputs[3] = w_meas
        if use_angular_leash:
            rotations[1] = R_meas
        flags = self._advance_call(
            float(tau),
            age,
            target is not None,
            has_rotation,
            self._piece,
            self._target_rows,
            inputs,
            rotations,
            use_leash,
            use_angular_leash,
            self._settings,
            self.shoulder,
            h,
            self._work,
        )
        self.flags = flags
        return flags

    def take(self, target: Target | None, now: float) -> tuple[float, bool]:
        """The first part of :meth:`advance`: a new target's rows into the target rows (once
        per target); returns (its age now - received [s], it has an orientation), (0, False)
        for None."""
        if target is None:
            return 0.0, False
        if target is not self.target:  # a new one: its rows, once
            rows = self._target_rows
            rows[0], rows[1] = target.position, target.velocity
            rows[2] = target.angular_velocity
            if target.rotation is not None:  # (a point target keeps the last orientation)
                rows[_tk.ROTATION :] = target.rotation
            self.target = target
        return float(now) - target.received, target.rotation is not None

    def took(self, flags: int) -> None:
        """The last part of :meth:`advance`, after a compiled caller ran its kernel: the
        flags it answered."""
        self.flags = flags


def read_stream_csv(path: str) -> Array:
    """A recorded target stream: rows t [s], x, y, z [m] (base frame) and optionally qx, qy,
    qz, qw; a header line (non-numeric) and '#' comments are skipped.  Returns (N, 4) or (N, 8)
    sorted by t; ValueError for a ragged or empty file, non-finite values or decreasing t."""
    rows: list[list[float]] = []
    with open(path, encoding="utf-8") as f:
        for number, line in enumerate(f, 1):
            text = line.split("#", 1)[0].strip()
            if not text:
                continue
            try:
                rows.append([float(v) for v in text.replace(";", ",").split(",")])
            except ValueError:
                if rows:
                    raise ValueError(f"{path}:{number}: not numbers: {text!r}") from None
                continue  # the header
    if not rows:
        raise ValueError(f"{path}: no target rows")
    width = len(rows[0])
    if width not in (4, 8) or any(len(r) != width for r in rows):
        raise ValueError(f"{path}: every row must be t,x,y,z or t,x,y,z,qx,qy,qz,qw")
    data = np.array(rows)
    if not np.isfinite(data).all():
        raise ValueError(f"{path}: non-finite values")
    if np.any(np.diff(data[:, 0]) < 0.0):
        raise ValueError(f"{path}: t must not decrease")
    return data
