# SPDX-License-Identifier: Apache-2.0
"""Replay a recorded target stream through the planner's tick (``--path stream --stream FILE``).

The stream (CSV rows t, x, y, z[, qx, qy, qz, qw], :func:`~..core.targets.read_stream_csv`;
t = 0 is the start of the run) is offered to the planner's target slot
(:attr:`~..core.planner.Planner.targets`) row by row when the plant time reaches the row's t,
exactly as the node's callback would (stamp = t, frame ``base_link``).  :class:`StreamFeeder`
also gives the stream's own target at any t (the last row at or before t, or the linear
interpolation between rows) for the figures of merit against the target itself.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..core.problem import Array
from ..core.status import Status
from ..core.targets import BASE_FRAME, TargetSlot, quaternion_matrix

__all__ = ["StreamFeeder", "StreamLog", "jump_overshoot", "stream_summary"]


class StreamFeeder:
    """Offer the rows of a stream (N, 4) or (N, 8) to a target slot as time passes."""

    def __init__(self, rows: Array) -> None:
        self.rows = np.asarray(rows, dtype=float)
        self.has_orientation = self.rows.shape[1] == 8
        self._next = 0

    @property
    def end_time(self) -> float:
        """t of the last row [s]."""
        return float(self.rows[-1, 0])

    def feed(self, slot: TargetSlot, t: float) -> int:
        """Offer every row with row t <= t [s] not offered yet; returns how many."""
        rows, count = self.rows, 0
        while self._next < len(rows) and rows[self._next, 0] <= t + 1e-12:
            r = rows[self._next]
            slot.offer(t, r[0], BASE_FRAME, r[1:4], r[4:8] if self.has_orientation else None)
            self._next += 1
            count += 1
        return count

    def position(self, t: float) -> Array:
        """The stream's target at t [s], linearly interpolated between rows (3,) [m]."""
        rows = self.rows
        return np.array([np.interp(t, rows[:, 0], rows[:, 1 + i]) for i in range(3)])

    def rotation(self, t: float) -> Array | None:
        """The stream's orientation at t [s] (geodesic interpolation between rows), or None."""
        if not self.has_orientation:
            return None
        rows = self.rows
        i = int(np.searchsorted(rows[:, 0], t, side="right")) - 1
        i = min(max(i, 0), len(rows) - 1)
        R0 = quaternion_matrix(rows[i, 4:8])
        if i + 1 >= len(rows) or rows[i + 1, 0] <= rows[i, 0]:
            return R0
        R1 = quaternion_matrix(rows[i + 1, 4:8])
        s = (t - rows[i, 0]) / (rows[i + 1, 0] - rows[i, 0])
        return pin.exp3(min(max(s, 0.0), 1.0) * pin.log3(R1 @ R0.T)) @ R0


class StreamLog:
    """Per-tick samples of a stream run: the stream's target (K, 3), the flange error to it
    (K,) [m], the orientation error to the filter's R_d (K,) [rad], the orientation error to the
    stream's R (K,) [rad], the desired velocity (K, 3) [m/s] and the target flags (K,)."""

    def __init__(self, count: int) -> None:
        self.target = np.full((count, 3), math.nan)
        self.target_error = np.full(count, math.nan)
        self.orientation_error = np.full(count, math.nan)
        self.orientation_target_error = np.full(count, math.nan)
        self.desired_velocity = np.full((count, 3), math.nan)
        self.flags = np.zeros(count)

    def record(
        self,
        k: int,
        feeder: StreamFeeder,
        t: float,
        flange: Array,
        rotation: Array | None,
        desired_velocity: Array,
        status: Array,
    ) -> None:
        """Sample k at time t [s]: flange position (3,), measured orientation (3, 3) or None."""
        p = feeder.position(t)
        self.target[k] = p
        self.target_error[k] = float(np.linalg.norm(flange - p))
        self.orientation_error[k] = status[Status.ORIENTATION_ERROR]
        R = feeder.rotation(t)
        if R is not None and rotation is not None:
            self.orientation_target_error[k] = float(np.linalg.norm(pin.log3(R @ rotation.T)))
        self.desired_velocity[k] = desired_velocity
        self.flags[k] = status[Status.TARGET_FLAGS]


def jump_overshoot(feeder: StreamFeeder, t: Array, flange: Array, jump: float = 0.01) -> float:
    """The largest overshoot [m] over the stream's jumps (consecutive rows more than ``jump``
    [m] apart): max over the time to the next jump of (w - p_new) . u, u the unit jump
    direction, at least 0; NaN without jumps.  t (K,) [s], flange (K, 3) [m]."""
    rows = feeder.rows
    step = np.linalg.norm(np.diff(rows[:, 1:4], axis=0), axis=1)
    starts = np.flatnonzero(step > jump) + 1
    if starts.size == 0:
        return math.nan
    worst = 0.0
    for n, i in enumerate(starts):
        t_end = rows[starts[n + 1], 0] if n + 1 < starts.size else math.inf
        u = (rows[i, 1:4] - rows[i - 1, 1:4]) / step[i - 1]
        during = (t >= rows[i, 0]) & (t < t_end)
        if during.any():
            worst = max(worst, float(np.max((flange[during] - rows[i, 1:4]) @ u)))
    return worst


def stream_summary(
    log: StreamLog,
    feeder: StreamFeeder,
    t: Array,
    flange: Array,
    period: float,
    settle: float,
) -> dict:
    """Figures of merit of a stream run; ``settle`` [s]: samples before it are not 'steady';
    flange (K, 3) [m] the measured positions at t (K,) [s]."""
    steady = t >= settle
    dv = np.linalg.norm(np.diff(log.desired_velocity, axis=0), axis=1) / period
    flange_v = np.diff(flange, axis=0) / period
    flange_a = np.linalg.norm(np.diff(flange_v, axis=0), axis=1) / period

    def _max(a: Array) -> float | None:
        a = a[np.isfinite(a)]
        return float(np.max(a)) if a.size else None

    return {
        "stream_settle_s": settle,
        "max_error_to_target_steady_m": _max(log.target_error[steady]),
        "final_error_to_target_m": float(log.target_error[-1]),
        "max_orientation_error_steady_rad": _max(log.orientation_error[steady]),
        "max_orientation_error_to_target_steady_rad": _max(log.orientation_target_error[steady]),
        "max_desired_speed_m_s": _max(np.linalg.norm(log.desired_velocity, axis=1)),
        "max_desired_acceleration_m_s2": _max(dv),
        "max_flange_speed_m_s": _max(np.linalg.norm(flange_v, axis=1)),
        "max_flange_acceleration_m_s2": _max(flange_a),
        "max_jump_overshoot_m": jump_overshoot(feeder, t, flange),
        "ticks_out_of_reach": int(np.count_nonzero(log.flags.astype(int) & 4)),
        "ticks_limited": int(np.count_nonzero(log.flags.astype(int) & 8)),
    }
