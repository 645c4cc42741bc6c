# SPDX-License-Identifier: Apache-2.0
"""Compiled closed forms of the paths (:mod:`.paths`, :mod:`.targets`): the clover, the circle
and the live target's current piece.

One module for the kernels that both the paths' own ``sample`` (:class:`.paths.CloverPath`,
:class:`.paths.CirclePath`, :class:`.targets.TargetReference`) and the compiled solver step
(:func:`._problem_kernels.arm_box_step`, which samples the path inside the call) use, so a path
sample is the same bits either way.  Without numba they run as plain Python.

The piece of a live target (:class:`.targets.TargetReference`) is one (PIECE_ROWS, 3) array:
rows P, V, A (w_d, w_d_dot, w_d_ddot at the piece's start), W, ALPHA (omega_d and its rate),
INPUT (the filter input), R_START..R_START+2 (R_d at the start), row T_START entry 0 (the
start time [s]) and SCRATCH..SCRATCH+3 (a matrix and a vector the orientation sample writes).
"""

from __future__ import annotations

import math

import numpy as np

from ._kernels import kernel

__all__ = [
    "CIRCLE",
    "CLOVER",
    "PIECE",
    "PIECE_POSE",
    "PIECE_ROWS",
    "exp3_into",
    "path_sample_at",
    "piece_orientation",
    "piece_pose_at",
    "piece_sample",
    "planar_sample",
    "planar_sample_at",
]

#: path kinds of a compiled form (:class:`.paths.CompiledForm`): the planar curves, a target
#: piece, and a target piece whose orientation the solver step samples too (the pose task)
CLOVER, CIRCLE, PIECE, PIECE_POSE = 0, 1, 2, 3
#: rows of a piece (module docstring)
P, V, A, W, ALPHA, INPUT = range(6)
R_START, T_START, SCRATCH = 6, 9, 10
PIECE_ROWS = 14
#: below this angle [rad] exp3 takes the Taylor series of sin(t)/t and (1 - cos t)/t^2
_EXP3_TAYLOR = 1e-4


@kernel
def planar_sample(t_in_cycle, period, kind, size, frame, out):  # pragma: no cover - numba
    """Closed form of a planar path's sample for one t in [0, T] of a cycle of period T [s].

    kind 0: clover (size = iota [m]), 1: circle (size = r [m]); frame (3, 3) rows e1, e2, p0;
    out (3, 3) rows position [m], velocity [m/s], acceleration [m/s^2].  The arithmetic is
    :meth:`.paths._CyclicPlanarPath.sample`'s Python path, term by term and in the same order
    (same libm cos/sin), so the values are bit for bit the same.
    """
    total_angle = 2.0 * math.pi
    rate = math.pi / period
    phi = 0.5 * total_angle * (1.0 - math.cos(rate * t_in_cycle))
    phi_dot = 0.5 * total_angle * rate * math.sin(rate * t_in_cycle)
    phi_ddot = 0.5 * total_angle * rate * rate * math.cos(rate * t_in_cycle)
    if kind == 0:
        iota = size
        c2p, s2p, cp, sp = math.cos(2 * phi), math.sin(2 * phi), math.cos(phi), math.sin(phi)
        c1, c2 = iota * (c2p * cp - 1.0), iota * c2p * sp
        d1, d2 = iota * (-2 * s2p * cp - c2p * sp), iota * (-2 * s2p * sp + c2p * cp)
        dd1 = iota * (-5 * c2p * cp + 4 * s2p * sp)
        dd2 = iota * (-5 * c2p * sp - 4 * s2p * cp)
    else:
        r, cp, sp = size, math.cos(phi), math.sin(phi)
        c1, c2, d1, d2, dd1, dd2 = r * (cp - 1.0), r * sp, -r * sp, r * cp, -r * cp, -r * sp
    ta, tb = phi_dot * d1, phi_dot * d2
    sq = phi_dot * phi_dot
    qa, qb = sq * dd1 + phi_ddot * d1, sq * dd2 + phi_ddot * d2
    for i in range(3):
        a, b, p = frame[0, i], frame[1, i], frame[2, i]
        out[0, i] = p + c1 * a + c2 * b
        out[1, i] = ta * a + tb * b
        out[2, i] = qa * a + qb * b


@kernel
def planar_sample_at(t, period, kind, size, frame, out):  # pragma: no cover - numba
    """The planar path's sample at path time t [s] (finite) into out (3, 3) (rows position,
    velocity, acceleration): at rest at p0 = frame[2] for t < 0; cycle k covers (k T, (k + 1)
    T] and t = k T is the END of cycle k - 1 (at p0, at rest), as
    :meth:`.paths._CyclicPlanarPath.sample`; otherwise :func:`planar_sample`."""
    if t < 0.0:
        for i in range(3):
            out[0, i] = frame[2, i]
            out[1, i] = 0.0
            out[2, i] = 0.0
        return
    t_in_cycle = np.fmod(t, period)  # C fmod, as math.fmod (which numba does not type)
    if t_in_cycle == 0.0 and t > 0.0:
        t_in_cycle = period
    planar_sample(t_in_cycle, period, kind, size, frame, out)


@kernel
def exp3_into(x, out):  # pragma: no cover - numba
    """The rotation matrix exp3(x) (3, 3) of a rotation vector x [rad] (3,) into out."""
    t2 = x[0] * x[0] + x[1] * x[1] + x[2] * x[2]
    t = math.sqrt(t2)
    if t < _EXP3_TAYLOR:
        a = 1.0 - t2 / 6.0  # sin(t) / t
        b = 0.5 - t2 / 24.0  # (1 - cos t) / t^2
    else:
        a = math.sin(t) / t
        b = (1.0 - math.cos(t)) / t2
    c = 1.0 - b * t2  # cos(t)
    for r in range(3):
        for k in range(3):
            out[r, k] = b * x[r] * x[k]
        out[r, r] += c
    out[0, 1] -= a * x[2]
    out[0, 2] += a * x[1]
    out[1, 0] += a * x[2]
    out[1, 2] -= a * x[0]
    out[2, 0] -= a * x[1]
    out[2, 1] += a * x[0]


@kernel
def rotate_into(M, R, out):  # pragma: no cover - numba
    """out = M R for (3, 3) matrices (out must not alias R or M)."""
    for r in range(3):
        for k in range(3):
            out[r, k] = M[r, 0] * R[0, k] + M[r, 1] * R[1, k] + M[r, 2] * R[2, k]


@kernel
def piece_sample(s, state, out):  # pragma: no cover - numba
    """w_d, w_d_dot, w_d_ddot at s [s] >= 0 into the current piece (``state`` rows P, V, A)
    into out (3, 3) rows position, velocity, acceleration."""
    half = 0.5 * s * s
    for i in range(3):
        out[0, i] = state[P, i] + s * state[V, i] + half * state[A, i]
        out[1, i] = state[V, i] + s * state[A, i]
        out[2, i] = state[A, i]


@kernel
def piece_orientation(s, state, R, tmp, x, rotation, omega, alpha):  # pragma: no cover - numba
    """R_d = exp3(omega s + alpha s^2 / 2) R into rotation (3, 3), omega_d = omega + alpha s
    into omega (3,) and alpha into alpha (3,), at s [s] >= 0 into the piece (``state`` rows W,
    ALPHA; R (3, 3) its start orientation; tmp (3, 3) and x (3,) scratch)."""
    half = 0.5 * s * s
    for i in range(3):
        x[i] = s * state[W, i] + half * state[ALPHA, i]
        omega[i] = state[W, i] + s * state[ALPHA, i]
        alpha[i] = state[ALPHA, i]
    if s == 0.0:
        for r in range(3):
            for k in range(3):
                rotation[r, k] = R[r, k]
        return
    exp3_into(x, tmp)
    rotate_into(tmp, R, rotation)


@kernel
def piece_pose_at(t, piece, rotation, omega, alpha):  # pragma: no cover - numba
    """R_d (3, 3), omega_d (3,) [rad/s], omega_d_dot (3,) [rad/s^2] of the target piece
    ``piece`` (PIECE_ROWS, 3) at planner time t [s] (before its start: its start), into
    rotation, omega and alpha (its SCRATCH rows written)."""
    s = max(t - piece[T_START, 0], 0.0)
    R, tmp, x = piece[R_START : R_START + 3], piece[SCRATCH : SCRATCH + 3], piece[SCRATCH + 3]
    piece_orientation(s, piece, R, tmp, x, rotation, omega, alpha)


@kernel
def path_sample_at(t, period, kind, size, frame, out):  # pragma: no cover - numba
    """The sample at path time t [s] (finite) of a compiled form into out (3, 3) (rows
    position, velocity, acceleration): kind CLOVER / CIRCLE :func:`planar_sample_at` (frame
    (3, 3), period, size), PIECE / PIECE_POSE the target piece ``frame`` (PIECE_ROWS, 3) at
    s = max(t - its start, 0) (:func:`piece_sample`; period and size unused)."""
    if kind >= PIECE:
        piece_sample(max(t - frame[T_START, 0], 0.0), frame, out)
    else:
        planar_sample_at(t, period, kind, size, frame, out)
