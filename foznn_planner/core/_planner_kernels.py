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

from ._kernels import AVAILABLE, RecordType, kernel, njit
from ._path_kernels import piece_pose_at
from ._problem_kernels import log3_of_product, measured_step, smoothed_box
from ._target_kernels import advance_target, target_distance
from .kinematics import _chain_pass

__all__ = [
    "AVAILABLE",
    "GATE_NONFINITE",
    "GATE_OK",
    "GUARD_NONFINITE",
    "TICK_NONFINITE_COMMAND",
    "TICK_TRACKING",
    "TargetTickOperands",
    "TickOperands",
    "advance_and_measure",
    "advance_reference",
    "bound_and_guard",
    "count_below",
    "gate_measure_guard",
    "guard_command",
    "history_integral",
    "make_target_tick_operands",
    "make_tick_operands",
    "planner_target_tick",
    "planner_tick",
    "position_guard",
    "read_and_gate",
    "record_command",
]

#: :func:`read_and_gate`: the reading is finite and plausible.
GATE_OK = -1
#: :func:`read_and_gate`: the reading has a non-finite entry (nothing was copied).
GATE_NONFINITE = -2
#: :func:`guard_command`: the solver's y has a non-finite entry (nothing was written).
GUARD_NONFINITE = -2
#: :func:`gate_measure_guard`: the flange error is above the tracking limit (no guard ran).
TICK_TRACKING = -3
#: :func:`gate_measure_guard`: the solver's y has a non-finite entry (no guard output).
TICK_NONFINITE_COMMAND = -4
#: :func:`gate_measure_guard`'s feedback: theta = the measured q, plus (compensated) the
#: integral of the commands published over the state's age, or (reference) q_ref.
FEEDBACK_MEASURED, FEEDBACK_COMPENSATED, FEEDBACK_REFERENCE = 0, 1, 2


@kernel
def read_and_gate(q_in, qd_in, q_out, ref, lower, upper, vmax, check_jump, window):
    """Copy the reading q_in [rad] (n,) and check it against the plausibility gate.

    Returns :data:`GATE_NONFINITE` (nothing copied) for a non-finite entry of q_in or of the
    velocity reading qd_in [rad/s] (n,; empty: no velocities) or a qd_in of another length;
    otherwise copies q_in into q_out and returns :data:`GATE_OK` with q_in copied into ref
    too (a plausible reading is the gate's next reference), or ``2 i`` when joint i lies
    outside [lower_i, upper_i] [rad], or ``2 i + 1`` when (check_jump) |q_i - ref_i| exceeds
    window [s] x vmax_i [rad/s] (the first failing check of the lowest joint, in the order of
    the planner's message; ref unchanged).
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
    for i in range(n):
        x = q_in[i]
        if not lower[i] <= x <= upper[i]:
            return 2 * i
        if check_jump and abs(x - ref[i]) > window * vmax[i]:
            return 2 * i + 1
    for i in range(n):
        ref[i] = q_in[i]
    return GATE_OK


@kernel
def advance_reference(q_ref, dt, command):
    """q_ref += dt command in place: the integrated reference [rad] (n,) after dt [s] of the
    command [rad/s] (n,)."""
    for i in range(q_ref.shape[0]):
        q_ref[i] += dt * command[i]


@kernel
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


@kernel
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


# ------------------------------------------------------------------ the tick's planner part
if AVAILABLE:  # pragma: no cover - numba
    from numba.experimental import structref as _structref

    @_structref.register
    class _TickOperandsType(RecordType):
        pass

    class TickOperands(_structref.StructRefProxy):
        """The planner's fixed arrays of :func:`gate_measure_guard` in one native record
        (numba unboxes it as one pointer, not some twenty arrays), made where the planner
        (re)allocates them; it references the planner's arrays (the same memory).

        Fields: q (the tick's theta), ref (the gate's last plausible reading), lower, upper
        (the plausibility envelope), vmax (hardware velocity) (n,); q_ref, command (n,);
        chain (``kinematics._chain_pass``'s arguments), actual (3,), rotation (3, 3),
        no_jacobian (0, 0), desired, difference (3,) (:func:`advance_and_measure`); times,
        velocities, integral, newest (the command history's ring, output and newest index,
        :func:`history_integral`, :func:`record_command`); start, width, velocity (the
        smoothed bounds' operands), bounds (6, n) (the active command guard's), v,
        positions (n,) (:func:`bound_and_guard`); result (9,): [flange error [m], first
        joint the position guard clipped or -1, max |v - y| [rad/s], then
        :func:`planner_tick`'s s_dot, step code and path time [s], then
        :func:`planner_target_tick`'s target flags, orientation error [rad] and target
        distance [m]].
        """

    _TICK_FIELDS = [
        "q",
        "ref",
        "lower",
        "upper",
        "vmax",
        "q_ref",
        "command",
        "chain",
        "actual",
        "rotation",
        "no_jacobian",
        "desired",
        "difference",
        "times",
        "velocities",
        "integral",
        "newest",
        "start",
        "width",
        "velocity",
        "bounds",
        "v",
        "positions",
        "result",
    ]
    _structref.define_proxy(TickOperands, _TickOperandsType, _TICK_FIELDS)

    @njit(cache=True, fastmath=False)  # opens a record: needs numba's runtime
    def make_tick_operands(*fields):
        """A :class:`TickOperands` record of the arrays ``fields`` in the order of
        ``_TICK_FIELDS``, made in compiled code (cached on disk, as
        ``_problem_kernels.make_step_operands``)."""
        return TickOperands(*fields)

    @njit(cache=True, fastmath=False)  # opens a record: needs numba's runtime
    def gate_measure_guard(
        rec,
        q_in,
        qd_in,
        smoothed,
        check_jump,
        window,
        dt,
        source,
        feedback,
        t0,
        t1,
        limit,
        y,
        rate,
        h,
    ):
        """The planner's part of one commanding tick in one call, in the order of
        ``Planner._tick``: :func:`read_and_gate` (q_in, qd_in, window [s]); on a plausible
        reading :func:`advance_and_measure` (dt [s], the desired position source (3,) [m])
        into result[0]; theta for the TVQP (``feedback``: q, q + :func:`history_integral`
        over [t0, t1] [s] of the ring's entries up to its newest, or q_ref); the tracking
        limit [m] (<= 0: none); :func:`bound_and_guard` (``smoothed``: the smoothed bounds
        first, else rec.bounds as they are) on the solver's y with rate = 1 / H [1/s] and h
        [s] into result[1], result[2]; the guarded command v recorded at clock time t1 [s]
        in the history's ring (:func:`record_command`, as ``CommandHistory.record``).

        Returns the gate's code where it fails (nothing after it done), :data:`TICK_TRACKING`
        (measured, no guard), :data:`TICK_NONFINITE_COMMAND` (measured, guard output
        unwritten; neither records) or :data:`GATE_OK`.
        """
        code = read_and_gate(
            q_in, qd_in, rec.q, rec.ref, rec.lower, rec.upper, rec.vmax, check_jump, window
        )
        if code != GATE_OK:
            return code
        result = rec.result
        error = advance_and_measure(
            rec.q_ref,
            dt,
            rec.command,
            rec.q,
            rec.chain,
            rec.actual,
            rec.rotation,
            rec.no_jacobian,
            source,
            rec.desired,
            rec.difference,
        )
        result[0] = error
        q = rec.q
        if feedback == FEEDBACK_REFERENCE:
            for i in range(q.shape[0]):
                q[i] = rec.q_ref[i]
        elif feedback == FEEDBACK_COMPENSATED:
            moved = rec.integral
            history_integral(rec.times, rec.velocities, rec.newest[0], t0, t1, moved)
            for i in range(q.shape[0]):
                q[i] += moved[i]
        if limit > 0.0 and error > limit:
            return TICK_TRACKING
        first, correction = bound_and_guard(
            y,
            smoothed,
            rec.start,
            rec.width,
            rec.velocity,
            rec.bounds,
            q,
            rate,
            rec.v,
            rec.command,
            rec.q_ref,
            h,
            rec.positions,
        )
        if first == GUARD_NONFINITE:
            return TICK_NONFINITE_COMMAND
        result[1] = first
        result[2] = correction
        record_command(rec.times, rec.velocities, rec.newest, t1, rec.v)
        return GATE_OK

    @njit(cache=True, fastmath=False)  # opens a record: needs numba's runtime
    def planner_tick(tick, step, t_solver, scaled, phase, gain, scaled_below):
        """:func:`gate_measure_guard` on its arguments ``tick`` (a tuple: rec, q_in, ..., h),
        then, where it answers :data:`GATE_OK`, the rest of a commanding tick: the path rate
        s_dot from y's last entry (``scaled``; clipped to [0, 1], 1 at or above
        scaled_below; else 1) into result[3], and the solver's step of h [s] from t_solver
        [s] with the measurement theta, v at t_solver (phase [s], s_dot; the task gain
        [1/s]) by ``_problem_kernels.measured_step`` on its record ``step``: its code into
        result[4], the path time it sampled into result[5].  The same return values as
        :func:`gate_measure_guard`."""
        code = gate_measure_guard(*tick)
        if code != GATE_OK:
            return code
        rec, y, h = tick[0], tick[12], tick[14]
        s_dot = 1.0
        if scaled:
            s_dot = min(max(y[rec.q.shape[0]], 0.0), 1.0)
            if s_dot >= scaled_below:
                s_dot = 1.0
        _solver_step(rec, step, t_solver, h, phase, s_dot, gain)
        return GATE_OK

    @njit(cache=True, fastmath=False)  # opens a record: needs numba's runtime
    def _solver_step(rec, step, t_solver, h, phase, s_dot, gain):
        """The one-call tick's solver step: s_dot into result[3], then
        ``_problem_kernels.measured_step`` of h [s] from t_solver [s] with the tick's theta
        and command (rec.q, rec.v): its code into result[4], the path time into result[5]."""
        result = rec.result
        result[3] = s_dot
        result[4] = measured_step(
            step, rec.q, rec.v, t_solver, h, t_solver + h, phase, s_dot, gain, result[5:]
        )

    @_structref.register
    class _TargetTickOperandsType(RecordType):
        pass

    class TargetTickOperands(_structref.StructRefProxy):
        """A live target's arrays of :func:`planner_target_tick` in one native record, made
        by :class:`.follow.LiveTarget` (it references their arrays: the same memory).

        Fields: piece, target, inputs, rotations, settings, shoulder, work (the reference's,
        :meth:`.targets.TargetReference.compiled_operands`: :func:`._target_kernels
        .advance_target`'s arrays); rotation (3, 3) (the measured flange orientation,
        ``LiveTarget.rotation``); desired (3, 3), omega, alpha (3,) (R_d and its rates at
        the measurement) and product (3, 3), log (3,) (scratch) of the orientation error.
        """

    _TARGET_TICK_FIELDS = [
        "piece",
        "target",
        "inputs",
        "rotations",
        "settings",
        "shoulder",
        "work",
        "rotation",
        "desired",
        "omega",
        "alpha",
        "product",
        "log",
    ]
    _structref.define_proxy(TargetTickOperands, _TargetTickOperandsType, _TARGET_TICK_FIELDS)

    @njit(cache=True, fastmath=False)  # opens a record: needs numba's runtime
    def make_target_tick_operands(*fields):
        """A :class:`TargetTickOperands` record of the arrays ``fields`` in the order of
        ``_TARGET_TICK_FIELDS``, made in compiled code (cached on disk)."""
        return TargetTickOperands(*fields)

    @njit(cache=True, fastmath=False)  # opens a record: needs numba's runtime
    def planner_target_tick(
        tick, step, t_solver, phase, gain, live, tau, t_orientation, age, valid, has_rotation, pose
    ):
        """:func:`planner_tick` for a live target (no time scaling: s_dot = 1): where
        :func:`gate_measure_guard` (on ``tick``, as planner_tick's) answers :data:`GATE_OK`,
        the rest of the commanding tick in the order of ``Planner._command``, on the live
        target's record ``live``:

        * ``pose``: the measured orientation R (rec.rotation) into live.rotation, R_d at
          t_orientation [s] (``_path_kernels.piece_pose_at`` on the piece, before this
          tick's piece) and ||log3(R_d R^T)|| [rad] into result[7];
        * the reference's piece [tau, tau + h] (tau: the path time [s]) from the target
          (``_target_kernels.advance_target``: age [s], valid, has_rotation as
          ``TargetReference.advance`` gives them; the leash at the measured flange
          position rec.actual, the angular one at R where ``pose``): its flags into
          result[6], |p_target - w| [m] into result[8];
        * the solver's step (``_problem_kernels.measured_step``, as :func:`planner_tick`):
          result[3] = 1, its code into result[4], the path time into result[5].

        The same return values as :func:`gate_measure_guard` (nothing of the live target
        done where it does not answer GATE_OK).
        """
        code = gate_measure_guard(*tick)
        if code != GATE_OK:
            return code
        rec, h = tick[0], tick[14]
        result = rec.result
        inputs, rotations, measured = live.inputs, live.rotations, live.rotation
        if pose:  # R: LiveTarget.rotation, and R_meas of the angular leash
            for r in range(3):
                for k in range(3):
                    measured[r, k] = rotations[1, r, k] = rec.rotation[r, k]
            piece_pose_at(t_orientation, live.piece, live.desired, live.omega, live.alpha)
            result[7] = log3_of_product(live.desired, measured, live.product, live.log)
        w = rec.actual
        for i in range(3):
            inputs[3, i] = w[i]
        flags = advance_target(
            tau,
            age,
            valid,
            has_rotation,
            live.piece,
            live.target,
            inputs,
            rotations,
            True,
            pose,
            live.settings,
            live.shoulder,
            max(h, 1e-9),
            live.work,
        )
        result[6] = flags
        result[8] = target_distance(live.target, w)
        _solver_step(rec, step, t_solver, h, phase, 1.0, gain)
        return GATE_OK

else:  # pragma: no cover - exercised with FOZNN_PURE_NUMPY=1
    TickOperands = None
    make_tick_operands = None
    gate_measure_guard = None
    planner_tick = None
    TargetTickOperands = None
    make_target_tick_operands = None
    planner_target_tick = None


@kernel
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


@kernel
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


@kernel
def count_below(values, threshold):
    """How many of values (k,) are below threshold."""
    count = 0
    for i in range(values.shape[0]):
        if values[i] < threshold:
            count += 1
    return count


@kernel
def record_command(times, velocities, newest, t, v):  # pragma: no cover - numba
    """Record the command v [rad/s] (n,) published at clock time t [s] in a ring buffer
    (``times`` (size,) [s], ``velocities`` (size, n) [rad/s], ``newest`` (1,) int64: the
    newest entry's index, advanced): :meth:`.command_history.CommandHistory.record`'s loop,
    and the one-call tick's (:func:`gate_measure_guard`)."""
    i = (newest[0] + 1) % times.shape[0]
    newest[0] = i
    times[i] = t
    for j in range(v.shape[0]):
        velocities[i, j] = v[j]


@kernel
def history_integral(times, velocities, newest, t0, t1, out):  # pragma: no cover - numba
    """Integral over [t0, t1] [s] of the commands in a ring buffer (``times`` (size,) [s],
    -inf where empty; ``velocities`` (size, n) [rad/s]; ``newest`` the newest entry's index),
    each command holding until the next one, into ``out`` (n,) [rad]: the loop of
    :meth:`.command_history.CommandHistory.integral`, newest first.  Returns nothing: a
    kernel without numba's runtime must not hand an array back (:func:`._kernels.kernel`)."""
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
