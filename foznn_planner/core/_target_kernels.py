# SPDX-License-Identifier: Apache-2.0
"""Compiled reference filter of the live target (numba; pure core).

:class:`~.targets.TargetReference` integrates its filter once per tick and is sampled a few
times per tick (the data at t_k+1, the desired point at t_k).  In numpy and Pinocchio each
3-vector expression and each SO(3) map is a call of its own; here one call does a piece
(:func:`advance_piece`).  Its samples (:func:`._path_kernels.piece_sample`,
:func:`._path_kernels.piece_orientation`, re-exported here) live with the other paths' closed
forms, which the compiled solver step samples inside its call.  The piece is one array, rows as
:mod:`._path_kernels` lays them out.  The maths is the module docstring's of :mod:`.targets`,
in the same order; the SO(3) maps are :func:`exp3_into` (Rodrigues) and
:func:`._problem_kernels.log3_of_product`.

Without numba (``_kernels.AVAILABLE`` False) the same functions run as plain Python.
"""

from __future__ import annotations

import math

from ._kernels import kernel
from ._path_kernels import (
    ALPHA,
    INPUT,
    PIECE_ROWS,
    R_START,
    T_START,
    A,
    P,
    V,
    W,
    exp3_into,
    piece_orientation,
    piece_sample,
    rotate_into,
)
from ._problem_kernels import log3_of_product

__all__ = [
    "ALPHA",
    "INPUT",
    "PIECE_ROWS",
    "ROTATION",
    "R_START",
    "SETTINGS",
    "TARGET_ROWS",
    "T_START",
    "A",
    "P",
    "V",
    "W",
    "advance_piece",
    "advance_target",
    "exp3_into",
    "piece_orientation",
    "piece_sample",
    "target_distance",
]

# the TargetFlag bits (targets.py), as the kernels return them
_FRESH, _STALE, _OUT_OF_REACH, _LIMITED = 1, 2, 4, 8
#: entries of ``settings``: the TargetConfig fields the filter reads
SETTINGS = (
    "max_velocity",
    "max_acceleration",
    "max_angular_velocity",
    "max_angular_acceleration",
    "bandwidth",
    "reach_min",
    "reach_max",
    "leash",
    "angular_leash",
    "timeout",
    "extrapolation",
)
_TIMEOUT, _EXTRAPOLATION = SETTINGS.index("timeout"), SETTINGS.index("extrapolation")
#: rows of ``target`` (advance_target): the latest target's position, velocity estimate,
#: angular velocity estimate, then its orientation (rows ROTATION..ROTATION+2)
TARGET_ROWS, ROTATION = 6, 3


@kernel
def _norm3(x):  # pragma: no cover - numba
    return math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])


@kernel
def _clip_norm(x, bound):  # pragma: no cover - numba
    """x scaled to norm ``bound`` when it is longer, in place."""
    norm = _norm3(x)
    if norm > bound:
        scale = bound / norm
        for i in range(3):
            x[i] = x[i] * scale


@kernel
def _filter_acceleration(e, v, v_t, v_max, a_max, lam, h, out):  # pragma: no cover - numba
    """The filter law (targets.py's module docstring) into out (3,): the acceleration from
    the error e, the filter velocity v and the target velocity v_t, for a piece of h [s]."""
    dist = _norm3(e)
    for i in range(3):
        out[i] = v_t[i]  # v_ref
    if dist > 0.0:
        speed = min(v_max, 0.5 * lam * dist, math.sqrt(a_max * dist))  # a_brake = a_max / 2
        for i in range(3):
            out[i] = v_t[i] + (speed / dist) * e[i]
    _clip_norm(out, v_max)
    gain = min(2.0 * lam, 1.0 / h)  # gain h <= 1: v stays between v and v_ref
    for i in range(3):
        out[i] = gain * (out[i] - v[i])
    _clip_norm(out, a_max)


@kernel
def advance_piece(
    tau, piece, inputs, rotations, lead, use_leash, use_angular_leash, settings, shoulder, h, work
):  # pragma: no cover - numba
    """One tick of :meth:`.targets.TargetReference.advance` after the target's choice.

    tau [s]: the new piece's start (planner time; the piece so far is continued to it, none
    of it before its own start); piece (PIECE_ROWS, 3): rows P, V, A, W, ALPHA, INPUT (the
    filter input, written), the start orientation R and the start time (all moved to tau in
    place, then the new accelerations);
    inputs (4, 3): the target position p_t [m], its velocity v_t [m/s] and angular velocity
    w_t [rad/s], the measured flange position (use_leash); rotations (2, 3, 3): the target
    orientation R_t (turned by exp3(lead w_t) when lead > 0 [s]) and the measured flange
    orientation (use_angular_leash); settings (11,): :data:`SETTINGS`; shoulder (3,) [m];
    h [s] > 0 the piece's length; work (5, 3, 3) scratch.  Returns the OUT_OF_REACH and
    LIMITED flag bits it set.
    """
    v_max, a_max, w_max, alpha_max, lam = (
        settings[0],
        settings[1],
        settings[2],
        settings[3],
        settings[4],
    )
    reach_min, reach_max, leash, angular_leash = settings[5], settings[6], settings[7], settings[8]
    state, R = piece[: INPUT + 1], piece[R_START : R_START + 3]
    s = max(tau - piece[T_START, 0], 0.0)  # the piece so far: the state at tau continues it
    piece[T_START, 0] = tau
    p, v, w = state[P], state[V], state[W]
    p_t, v_t, w_t, w_meas = inputs[0], inputs[1], inputs[2], inputs[3]
    R_t, R_meas = rotations[0], rotations[1]
    tmp, vec = work[0], work[1]
    # the state at tau (continuous: the end of the previous piece)
    if s > 0.0:
        piece_sample(s, state, work[4])
        piece_orientation(s, state, R, work[2], work[3, 0], tmp, vec[0], vec[1])
        for i in range(3):
            p[i], v[i], w[i] = work[4, 0, i], work[4, 1, i], vec[0, i]
        for r in range(3):
            for k in range(3):
                R[r, k] = tmp[r, k]
    if lead > 0.0:  # a rotating target, extrapolated to now
        for i in range(3):
            vec[2, i] = lead * w_t[i]
        exp3_into(vec[2], tmp)
        rotate_into(tmp, R_t, work[2])
        for r in range(3):
            for k in range(3):
                R_t[r, k] = work[2, r, k]
    flags = 0
    # the workspace shell about the shoulder and the leash
    x = state[INPUT]
    for i in range(3):
        x[i] = p_t[i]
    r = vec[0]
    for i in range(3):
        r[i] = x[i] - shoulder[i]
    dist = _norm3(r)
    if dist > reach_max or dist < reach_min:
        flags |= _OUT_OF_REACH
        if dist < 1e-9:  # straight above the shoulder: push up
            r[0], r[1], r[2], dist = 0.0, 0.0, 1.0, 1.0
        scale = min(max(dist, reach_min), reach_max) / dist
        for i in range(3):
            x[i] = shoulder[i] + r[i] * scale
    if use_leash:
        lead_p = vec[1]
        for i in range(3):
            lead_p[i] = x[i] - w_meas[i]
        if _norm3(lead_p) > leash:
            for i in range(3):
                r[i] = p[i] - w_meas[i]
            # limited only when the reference itself is at the end of the leash
            if _norm3(r) > 0.5 * leash:
                flags |= _LIMITED
                _clip_norm(lead_p, leash)
                for i in range(3):
                    x[i] = w_meas[i] + lead_p[i]
    if flags != 0:
        for i in range(3):
            v_t[i] = 0.0
    e = vec[2]
    for i in range(3):
        e[i] = x[i] - p[i]
    _filter_acceleration(e, v, v_t, v_max, a_max, lam, h, state[A])
    log3_of_product(R_t, R, tmp, e)
    if use_angular_leash:
        lead_r = vec[1]
        log3_of_product(R_t, R_meas, tmp, lead_r)
        if _norm3(lead_r) > angular_leash:
            lag = log3_of_product(R, R_meas, tmp, r)
            if lag > 0.5 * angular_leash:
                flags |= _LIMITED
                _clip_norm(lead_r, angular_leash)
                exp3_into(lead_r, tmp)
                rotate_into(tmp, R_meas, R_t)
                log3_of_product(R_t, R, tmp, e)
                for i in range(3):
                    w_t[i] = 0.0
    _filter_acceleration(e, w, w_t, w_max, alpha_max, lam, h, state[ALPHA])
    return flags


@kernel
def target_distance(target, w):  # pragma: no cover - numba
    """|p_target - w| [m]: the target rows' position (target[0], (TARGET_ROWS, 3) rows as
    :func:`advance_target` takes them) to a point w [m] (3,)."""
    p = target[0]
    dx, dy, dz = p[0] - w[0], p[1] - w[1], p[2] - w[2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@kernel
def advance_target(
    tau,
    age,
    valid,
    has_rotation,
    piece,
    target,
    inputs,
    rotations,
    use_leash,
    use_angular_leash,
    settings,
    shoulder,
    h,
    work,
):  # pragma: no cover - numba
    """One tick of :meth:`.targets.TargetReference.advance`: the target's choice, then
    :func:`advance_piece`.  Returns the :class:`.targets.TargetFlag` bits.

    valid: a target was received, age [s] its age (now - received); has_rotation: it has an
    orientation; target (TARGET_ROWS, 3): its rows (position [m], velocity [m/s], angular
    velocity [rad/s], orientation), the position and orientation those of the start pose (the
    held input) before the first target, and the orientation the last pose target's after a
    point target.  A target no older than ``timeout`` is FRESH: no older than
    ``extrapolation`` (settings), extrapolated to now with its velocities (the position by age
    v, the orientation by exp3(age omega) in :func:`advance_piece`), older its position and
    orientation held (zero velocity); older than the timeout it is STALE, held.  inputs
    (rows 0-2 written; row 3 the measured flange position) and the rest: as advance_piece's.
    """
    flags = 0
    lead = 0.0
    for i in range(3):
        inputs[0, i] = target[0, i]
        inputs[1, i] = 0.0
        inputs[2, i] = 0.0
    for r in range(3):
        for k in range(3):
            rotations[0, r, k] = target[ROTATION + r, k]
    if valid:
        if age <= settings[_TIMEOUT]:
            flags |= _FRESH
            if age <= settings[_EXTRAPOLATION]:
                lead = max(age, 0.0)
                for i in range(3):
                    inputs[0, i] = target[0, i] + lead * target[1, i]
                    inputs[1, i] = target[1, i]
                    inputs[2, i] = target[2, i]
                if not has_rotation:
                    lead = 0.0  # (the held orientation does not turn)
        else:
            flags |= _STALE
    return flags | advance_piece(
        tau,
        piece,
        inputs,
        rotations,
        lead,
        use_leash,
        use_angular_leash,
        settings,
        shoulder,
        h,
        work,
    )
