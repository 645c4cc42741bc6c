# SPDX-License-Identifier: Apache-2.0
"""Compiled per-tick loops of :class:`~.planner.Planner` (numba), over the n joints.

The robot tick's small vector work on (n,) arrays -- the state check and plausibility gate, the
reference integration, the command guards -- costs more in numpy's per-call overhead than in
arithmetic; each function here is one loop that does what the planner's numpy code did, with
the same floating-point operations in the same order (bit-identical results; no fastmath).

When numba is not installed, or ``FOZNN_PURE_NUMPY=1`` is set, ``AVAILABLE`` is False and the
same functions run as plain Python (the pattern of :mod:`._kernels`).
"""

from __future__ import annotations

import math

from ._kernels import AVAILABLE, njit
from ._problem_kernels import smoothed_box
from .kinematics import _chain_pass

__all__ = [
    "AVAILABLE",
    "GATE_NONFINITE",
    "GATE_OK",
    "GUARD_NONFINITE",
    "advance_and_measure",
    "advance_reference",
    "bound_and_guard",
    "count_below",
    "guard_command",
    "history_integral",
    "position_guard",
    "read_and_gate",
]

#: :func:`read_and_gate`: the reading is finite and plausible.
GATE_OK = -1
#: :func:`read_and_gate`: the reading has a non-finite entry (nothing was copied).
GATE_NONFINITE = -2
#: :func:`guard_command`: the solver's y has a non-finite entry (nothing was written).
GUARD_NONFINITE = -2


@njit(cache=True, fastmath=False)
def read_and_gate(q_in, qd_in, q_out, candidate, ref, lower, upper, vmax, check_jump, window):
    """Copy the reading q_in [rad] (n,) and check it against the plausibility gate.

    Returns :data:`GATE_NONFINITE` (nothing copied) for a non-finite entry of q_in or of the
    velocity reading qd_in [rad/s] (n,; empty: no velocities) or a qd_in of another length;
    otherwise copies q_in into q_out and candidate and returns :data:`GATE_OK`, or ``2 i``
    when joint i lies outside [lower_i, upper_i] [rad], or ``2 i + 1`` when (check_jump)
    |q_i - ref_i| exceeds window [s] x vmax_i [rad/s] (the first failing check of the lowest
    joint, in the order of the planner's message).
    """
    n = q_in.shape[0]
    for i in range(n):
        if not math.isfinite(q_in[i]):
            return GATE_NONFINITE
    m = qd_in.shape[0]
    if m != 0 and m != n:
        return GATE_NONFINITE
    for i in range(m):
        if not math.isfinite(qd_in[i]):
            return GATE_NONFINITE
    for i in range(n):
        q_out[i] = q_in[i]
        candidate[i] = q_in[i]
    for i in range(n):
        x = q_in[i]
        if not lower[i] <= x <= upper[i]:
            return 2 * i
        if check_jump and abs(x - ref[i]) > window * vmax[i]:
            return 2 * i + 1
    return GATE_OK


@njit(cache=True, fastmath=False)
def advance_reference(q_ref, dt, command):
    """q_ref += dt command in place: the integrated reference [rad] (n,) after dt [s] of the
    command [rad/s] (n,)."""
    for i in range(q_ref.shape[0]):
        q_ref[i] += dt * command[i]


@njit(cache=True, fastmath=False)
def advance_and_measure(
    q_ref, dt, command, q, chain, actual, rotation, no_jacobian, source, desired, difference
):  # pragma: no cover - numba
    """The tick's reference and tracking measurement in one call: :func:`advance_reference`
    (q_ref [rad] (n,) += dt [s] x command [rad/s] (n,)), the flange position at q [rad] (n,)
    into actual (3,) [m] (``kinematics._chain_pass`` with chain = its arguments from parent to
    op, position only; rotation (3, 3) and no_jacobian (0, 0) scratch), the desired position
    source (3,) [m] into desired (3,), difference = actual - desired (3,) [m]; returns
    |difference| [m]."""
    advance_reference(q_ref, dt, command)
    _chain_pass(q, *chain, actual, rotation, no_jacobian, no_jacobian, False)
    squares = 0.0
    for i in range(3):
        desired[i] = source[i]
        e = actual[i] - desired[i]
        difference[i] = e
        squares += e * e
    return math.sqrt(squares)


@njit(cache=True, fastmath=False)
def bound_and_guard(
    y, smoothed, start, width, velocity, bounds, q, rate, v, command, q_ref, h, positions
):  # pragma: no cover - numba
    """:func:`guard_command` with the smoothed command guard's bounds evaluated first (when
    ``smoothed``): d^- and d^+ at q [rad] (n,) into bounds[0], bounds[1] by
    ``_problem_kernels.smoothed_box`` (start, width, velocity: the bounds' compiled operands),
    only once y is known finite; the same return values."""
    for i in range(y.shape[0]):
        if not math.isfinite(y[i]):
            return GUARD_NONFINITE, 0.0
    if smoothed:
        smoothed_box(q, start, width, velocity, bounds[0], bounds[1])
    return guard_command(y, bounds, q, rate, v, command, q_ref, h, positions)


@njit(cache=True, fastmath=False)
def position_guard(q, v, lower, upper, rate):
    """Clip v [rad/s] (n,) in place so that q + v / rate stays within [lower, upper] [rad]
    (rate = 1 / H [1/s]; a joint already outside may only move back); returns the first joint
    it clipped, or -1."""
    first = -1
    for i in range(q.shape[0]):
        x, vi = q[i], v[i]
        v_lo = min((lower[i] - x) * rate, 0.0)
        v_hi = max((upper[i] - x) * rate, 0.0)
        if vi < v_lo or vi > v_hi:
            v[i] = min(max(vi, v_lo), v_hi)
            if first < 0:
                first = i
    return first


@njit(cache=True, fastmath=False)
def guard_command(y, bounds, q, rate, v, command, q_ref, h, positions):
    """The command guards of one tick on the solver's joint command y [rad/s] (n,).

    bounds (6, n): the command guard's [low; high] [rad/s], the hardware limits [hw_low;
    hw_high] [rad/s] and the joint limits [lower; upper] [rad].  v = y clipped to [low, high],
    then to [hw_low, hw_high], then by :func:`position_guard` at q [rad] (n,) (rate = 1 / H
    [1/s]); command = v; positions = q_ref + h v [rad] (h [s]).  Returns (first joint the
    position guard clipped or -1, max |v - y| [rad/s]); (:data:`GUARD_NONFINITE`, 0) with
    nothing written for a non-finite y (all its entries are checked: with time scaling y
    holds s_dot as well).
    """
    n = v.shape[0]
    for i in range(y.shape[0]):
        if not math.isfinite(y[i]):
            return GUARD_NONFINITE, 0.0
    for i in range(n):
        vi = min(max(y[i], bounds[0, i]), bounds[1, i])
        v[i] = min(max(vi, bounds[2, i]), bounds[3, i])
    first = position_guard(q, v, bounds[4], bounds[5], rate)
    correction = 0.0
    for i in range(n):
        d = abs(v[i] - y[i])
        if d > correction:
            correction = d
        command[i] = v[i]
        positions[i] = q_ref[i] + h * v[i]
    return first, correction


@njit(cache=True, fastmath=False)
def count_below(values, threshold):
    """How many of values (k,) are below threshold."""
    count = 0
    for i in range(values.shape[0]):
        if values[i] < threshold:
            count += 1
    return count


@njit(cache=True, fastmath=False)
def history_integral(times, velocities, newest, t0, t1, out):  # pragma: no cover - numba
    """Integral over [t0, t1] [s] of the commands in a ring buffer (``times`` (size,) [s],
    -inf where empty; ``velocities`` (size, n) [rad/s]; ``newest`` the newest entry's index),
    each command holding until the next one, into ``out`` (n,) [rad]: the loop of
    :meth:`.command_history.CommandHistory.integral`, newest first."""
    size = times.shape[0]
    for j in range(out.shape[0]):
        out[j] = 0.0
    end = t1
    i = newest
    for _ in range(size):
        ti = times[i]
        if not math.isfinite(ti):
            break
        start = max(ti, t0)
        if end > start:
            w = end - start
            for j in range(out.shape[0]):
                out[j] += w * velocities[i, j]
        if ti <= t0:
            break
        end = min(end, ti)
        i = (i - 1) % size
    return out
