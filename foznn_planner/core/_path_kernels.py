# SPDX-License-Identifier: Apache-2.0
"""Compiled closed forms of the built-in planar paths (:mod:`.paths`): the clover and the circle.

One module for the kernels that both :class:`.paths.CloverPath` / :class:`.paths.CirclePath`
(their ``sample``) and the compiled solver step (:func:`._problem_kernels.arm_box_step`, which
samples the path inside the call) use, so a path sample is the same bits either way.  Without
numba they run as plain Python.
"""

from __future__ import annotations

import math

import numpy as np

from ._kernels import njit

__all__ = ["planar_sample", "planar_sample_at"]


@njit(cache=True, fastmath=False)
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


@njit(cache=True, fastmath=False)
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
