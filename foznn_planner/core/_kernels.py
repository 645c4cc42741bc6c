# SPDX-License-Identifier: Apache-2.0
"""Compiled inner loop of the fixed-step solver (numba), with the same maths as kkt.py.

One call of :func:`exact_step` does the predictor solve, adds the extrapolated corrector fix,
and runs the damped Newton corrector at t_k+1 (steps 3-4 of solver.py's discretisation), all
without Python-level allocation; :func:`rates` fills Q z + rho.  The dense linear solves use an
LU factorisation with partial pivoting written here, so a (numerically) singular P is reported
to the caller, which then falls back to a least-squares solve.

When numba is not installed, or ``FOZNN_PURE_NUMPY=1`` is set, ``AVAILABLE`` is False and the
solver uses its numpy implementation; the tests check both give the same trajectory.
"""

from __future__ import annotations

import math
import os
from typing import Any, NamedTuple

import numpy as np

try:  # pragma: no cover - exercised through AVAILABLE
    if os.environ.get("FOZNN_PURE_NUMPY", "") not in ("", "0"):
        raise ImportError("disabled by FOZNN_PURE_NUMPY")
    from numba import njit
    from numba.extending import overload

    AVAILABLE = True
except ImportError:  # pragma: no cover
    AVAILABLE = False

    def njit(*args, **kwargs):  # type: ignore[no-redef]
        def wrap(fn):
            return fn

        return wrap if not args or not callable(args[0]) else args[0]

    def overload(function, **options):  # type: ignore[no-redef]
        def register(typed_implementation):  # without numba the Python function itself runs
            return typed_implementation

        return register


#: The compile options of the tick's kernels (:func:`kernel`, and the overloads below):
#: cached on disk, no fastmath, no numba runtime.
_NO_RUNTIME = {"cache": True, "fastmath": False, "_nrt": False}


def kernel(function: Any) -> Any:
    """Compile a kernel of the tick: numba's ``njit`` (cached on disk, no fastmath) without
    numba's runtime (NRT).

    Without the runtime a kernel counts no references: every array it reads or writes is
    borrowed from its caller for the call (they all belong to objects that outlive it), and
    views and tuples of arrays cost nothing.  With the runtime, each view, each array taken
    out of a tuple and each call with arrays paid an atomic increment and decrement; those
    were about 70 % of the compiled step's time (``perf``, 2026-12-25).  The same switch
    makes an allocation in a kernel (a new array, a slice assignment) a compile error, so
    the tick's kernels allocate nothing by construction.  Such a kernel must not return an
    array: a caller with the runtime would release a reference it was never given
    (test_solver_kernels.py checks every compiled signature).  Kernels that open a native
    record (:class:`RecordType`: its fields need the runtime) keep ``njit`` and call these.
    Without numba: the Python function itself.
    """
    if not AVAILABLE:
        return function
    return njit(**_NO_RUNTIME)(function)  # pragma: no cover - numba


__all__ = [
    "AVAILABLE",
    "RecordType",
    "bind_overload",
    "box_fill_P",
    "box_solve",
    "box_step",
    "evaluate",
    "evaluate_box",
    "exact_step",
    "kernel",
    "lu_solve",
    "plain_vector",
    "ptc_flow",
    "rates",
    "rates_box",
]

_PIVOT_TOL = 1e-300


def bind_overload(kernel: Any, *args: Any) -> Any:
    """The compiled ``kernel`` for exactly the types of ``args``, callable without numba's
    per-call type dispatch; ``kernel`` itself without numba or if that fails.

    A dispatcher types every argument of every call (about 2 us for a call with some fifty
    arrays here) before it runs the machine code; the real-time tick calls a few kernels with
    the same arrays every time, so it binds them once.  Only for arguments whose types never
    change: the same arrays (float64, their layout fixed at allocation), Python floats and ints
    where those were given; anything else must go through the dispatcher.
    """
    if not AVAILABLE:
        return kernel
    try:  # pragma: no cover - numba
        from numba import typeof

        return kernel.compile(tuple(typeof(a) for a in args))
    except Exception:  # pragma: no cover - an unexpected numba: the dispatcher still works
        return kernel


if AVAILABLE:  # pragma: no cover - numba
    from numba.core import types as _types

    class RecordType(_types.StructRef):
        """Base of the native records (numba structrefs) that carry a kernel's fixed arrays
        as one argument: numba unboxes a record as one pointer, where it unboxes the arrays
        of a tuple one by one (about 0.1 us each).  Subclasses are registered with
        ``numba.experimental.structref.register`` next to the kernels that take them."""

        def preprocess_fields(self, fields: tuple) -> tuple:
            return tuple((name, _types.unliteral(typ)) for name, typ in fields)

else:  # pragma: no cover - exercised with FOZNN_PURE_NUMPY=1
    RecordType = None


_FLOAT64 = np.dtype(np.float64)


def plain_vector(a: Any) -> bool:
    """True for a float64, one-dimensional, C-ordered array: the vector type the tick's calls
    are bound to (:func:`bind_overload`); an input of another owner is checked with this
    before a bound call, and anything else goes through numba's dispatch."""
    return a.dtype is _FLOAT64 and a.ndim == 1 and a.flags.c_contiguous


@kernel
def _equality_rows(A, b, z, n, m, out):
    """out[n + k] = A[k] y - b[k] for k < m, y = z[:n]: the equality rows of epsilon (eq. 5),
    or with (A_dot, b_dot) their part of Q z + rho (eq. 7)."""
    for k in range(m):
        s = -b[k]
        for j in range(n):
            s += A[k, j] * z[j]
        out[n + k] = s


@kernel
def evaluate(z, Om, p, A, b, C, d, eps_fb, n, m, l, eps, P, lam1, lam2):
    """epsilon (eq. 5) into eps and P (eq. 7) into P at z; lam1/lam2 get diag(Lambda_1/2)."""
    for i in range(n):
        s = p[i]
        for j in range(n):
            s += Om[i, j] * z[j]
            P[i, j] = Om[i, j]
        for k in range(m):
            s += A[k, i] * z[n + k]
            P[i, n + k] = A[k, i]
        for k in range(l):
            s += C[k, i] * z[n + m + k]
            P[i, n + m + k] = C[k, i]
        eps[i] = s
    _equality_rows(A, b, z, n, m, eps)
    for k in range(m):
        for j in range(n):
            P[n + k, j] = A[k, j]
    for k in range(l):
        s = d[k]
        for j in range(n):
            s -= C[k, j] * z[j]
        lam = z[n + m + k]
        root = math.sqrt(s * s + lam * lam + eps_fb)
        eps[n + m + k] = s + lam - root
        lam1[k] = s / root
        lam2[k] = lam / root
        row = n + m + k
        for j in range(n):
            P[row, j] = (lam1[k] - 1.0) * C[k, j]
        P[row, row] = 1.0 - lam2[k]


@kernel
def rates(z, dOm, dp, dA, db, dC, dd, n, m, l, lam1, out):
    """Q z + rho of eq. 7 at z (lam1 from the last :func:`evaluate` at the same z)."""
    for i in range(n):
        s = dp[i]
        for j in range(n):
            s += dOm[i, j] * z[j]
        for k in range(m):
            s += dA[k, i] * z[n + k]
        for k in range(l):
            s += dC[k, i] * z[n + m + k]
        out[i] = s
    _equality_rows(dA, db, z, n, m, out)
    for k in range(l):
        s = dd[k]
        for j in range(n):
            s -= dC[k, j] * z[j]
        out[n + m + k] = (1.0 - lam1[k]) * s


@kernel
def lu_solve(P, rhs, LU, piv, out):
    """Solve P out = rhs by LU with partial pivoting; False if a pivot is (near) zero."""
    N = P.shape[0]
    scale = 0.0
    for i in range(N):
        for j in range(N):
            LU[i, j] = P[i, j]
            a = abs(P[i, j])
            if a > scale:
                scale = a
        out[i] = rhs[i]
    tiny = 1e-13 * scale + _PIVOT_TOL
    for k in range(N):
        best, arg = abs(LU[k, k]), k
        for i in range(k + 1, N):
            a = abs(LU[i, k])
            if a > best:
                best, arg = a, i
        if best <= tiny:
            return False
        piv[k] = arg
        if arg != k:
            for j in range(N):
                tmp = LU[k, j]
                LU[k, j] = LU[arg, j]
                LU[arg, j] = tmp
            tmp = out[k]
            out[k] = out[arg]
            out[arg] = tmp
        inv = 1.0 / LU[k, k]
        for i in range(k + 1, N):
            f = LU[i, k] * inv
            if f != 0.0:
                LU[i, k] = f
                for j in range(k + 1, N):
                    LU[i, j] -= f * LU[k, j]
                out[i] -= f * out[k]
    for i in range(N - 1, -1, -1):
        s = out[i]
        for j in range(i + 1, N):
            s -= LU[i, j] * out[j]
        out[i] = s / LU[i, i]
    for i in range(N):  # noqa: SIM110 - a plain loop compiles under numba
        if not math.isfinite(out[i]):
            return False
    return True


@kernel
def _miss(eps, goal):
    worst = 0.0
    for i in range(eps.shape[0]):
        a = abs(eps[i] - goal[i])
        if not a <= worst:  # also catches NaN
            worst = a
    return worst


@kernel
def _singular(stats, stage):
    """Report a singular solve: stats[2] = 1 and stats[3] = the stage (1 predictor, 2
    corrector); the caller finishes the step with least squares."""
    stats[2] = 1.0
    stats[3] = stage


@kernel
def exact_step(
    z,
    P0,
    rhs,
    correction,
    Om,
    p,
    A,
    b,
    C,
    d,
    eps_fb,
    n,
    m,
    l,
    goal,
    iterations,
    tol,
    z_out,
    z_lin,
    eps,
    P,
    lam1,
    lam2,
    LU,
    piv,
    work,
    trial,
    eps_trial,
    P_trial,
    lam1_t,
    lam2_t,
    stats,
):
    """Predictor, extrapolated fix and damped Newton corrector of one step.

    Fills z_out (final z), z_lin (predictor), eps/P/lam1/lam2 at z_out.  stats[0] = miss
    |eps - goal|_inf, stats[1] = corrector iterations, stats[2] = 1 if a solve was singular
    (the caller redoes it with least squares), stats[3] = the failing stage (1 predictor, 2
    corrector).
    """
    N = z.shape[0]
    stats[2] = 0.0
    stats[3] = 0.0
    if not lu_solve(P0, rhs, LU, piv, work):
        _singular(stats, 1.0)
        return
    for i in range(N):
        z_lin[i] = z[i] + work[i]
        z_out[i] = z_lin[i] + correction[i]
    _damped_newton(
        z_out,
        goal,
        iterations,
        tol,
        work,
        work,
        trial,
        DenseLinearisation(Om, p, A, b, C, d, eps_fb, n, m, l, LU, piv),
        (eps, P, lam1, lam2),
        (eps_trial, P_trial, lam1_t, lam2_t),
        stats,
    )


# ---------------------------------------------------------------- the "box" structure
# Omega = diag(om), C = [I; -I] (l = 2n), see TVQP.structure.  With those, P dz = r (eq. 7) is
#   om o dy + A^T dmu + dlam_up - dlam_lo                      = r1
#   A dy                                                       = r2
#   (lam1_up - 1) o dy + (1 - lam2_up) o dlam_up               = r3_up
#   (1 - lam1_lo) o dy + (1 - lam2_lo) o dlam_lo               = r3_lo
# and the FB rows give dlam = D (r3 -+ (lam1 - 1) dy), D = 1 / (1 - lam2) (1 - lam2 > 0 for
# eps_fb > 0).  Substituted:  H dy + A^T dmu = g,  A dy = r2,  with the diagonal
#   H = om + D_up (1 - lam1_up) + D_lo (1 - lam1_lo),   g = r1 - D_up r3_up + D_lo r3_lo,
# solved through the m x m Schur complement S = A H^-1 A^T:  S dmu = A H^-1 g - r2.

#: Relative size below which a diagonal entry of H counts as cancelled (structured solve gives
#: up and the caller forms P).
_H_CANCEL = 1e-13


@kernel
def evaluate_box(z, om, p, A, b, d, eps_fb, n, m, eps, lam1, lam2):
    """epsilon (eq. 5), lam1, lam2 at z for Omega = diag(om) (n,), C = [I; -I]; P not formed.

    Same arithmetic (same order of the nonzero terms) as :func:`evaluate`.
    """
    o2 = n + m
    for i in range(n):
        s = p[i] + om[i] * z[i]
        for k in range(m):
            s += A[k, i] * z[n + k]
        s += z[o2 + i]
        s -= z[o2 + n + i]
        eps[i] = s
    _equality_rows(A, b, z, n, m, eps)
    for k in range(2 * n):
        s = d[k] - z[k] if k < n else d[k] + z[k - n]  # n(t) = d - C y of eq. 5
        lam = z[o2 + k]
        root = math.sqrt(s * s + lam * lam + eps_fb)
        eps[o2 + k] = s + lam - root
        lam1[k] = s / root
        lam2[k] = lam / root


@kernel
def rates_box(z, dOm, dp, dA, db, dd, n, m, lam1, out):
    """Q z + rho of eq. 7 for the box structure: Omega_dot diagonal (only the diagonal of dOm
    (n, n) is read) and C_dot = 0 (C = [I; -I] is constant)."""
    for i in range(n):
        s = dp[i] + dOm[i, i] * z[i]
        for k in range(m):
            s += dA[k, i] * z[n + k]
        out[i] = s
    _equality_rows(dA, db, z, n, m, out)
    o2 = n + m
    for k in range(2 * n):
        out[o2 + k] = (1.0 - lam1[k]) * dd[k]


@kernel
def box_solve(om, A, lam1, lam2, r, n, m, out, hd, S, LU, piv, sv, sw):
    """Solve P out = r (eq. 7) for the box structure without forming P (see above).

    Scratch: hd (2n,) [H^-1 | g], S and LU (m, m), piv (m,) int, sv and sw (m,).  Returns
    False (out undefined) when 1 - lam2 <= 0, H cancels or overflows, or S is (near) singular.
    """
    o2 = n + m
    for i in range(n):
        du = 1.0 - lam2[i]
        dl = 1.0 - lam2[n + i]
        if not (du > 0.0 and dl > 0.0):
            return False
        cu = (1.0 - lam1[i]) / du  # D_up (1 - lam1_up) >= 0
        cl = (1.0 - lam1[n + i]) / dl  # D_lo (1 - lam1_lo) >= 0
        h = om[i] + cu + cl
        if not (abs(h) > _H_CANCEL * (abs(om[i]) + cu + cl) and abs(h) < 1e300):
            return False
        hd[i] = 1.0 / h
        hd[n + i] = r[i] - r[o2 + i] / du + r[o2 + n + i] / dl  # g = r1 - C^T D r3
    # S = A H^-1 A^T and sv = A H^-1 g - r2
    for a in range(m):
        s = -r[n + a]
        for j in range(n):
            s += A[a, j] * hd[j] * hd[n + j]
        sv[a] = s
        for c in range(a, m):
            s = 0.0
            for j in range(n):
                s += A[a, j] * hd[j] * A[c, j]
            S[a, c] = s
            S[c, a] = s
    if m > 0 and not lu_solve(S, sv, LU, piv, sw):
        return False
    for i in range(n):
        s = hd[n + i]
        for a in range(m):
            s -= A[a, i] * sw[a]
        dy = s * hd[i]
        out[i] = dy
        out[o2 + i] = (r[o2 + i] + (1.0 - lam1[i]) * dy) / (1.0 - lam2[i])
        out[o2 + n + i] = (r[o2 + n + i] - (1.0 - lam1[n + i]) * dy) / (1.0 - lam2[n + i])
    for a in range(m):
        out[n + a] = sw[a]
    for i in range(o2 + 2 * n):  # noqa: SIM110 - a plain loop compiles under numba
        if not math.isfinite(out[i]):
            return False
    return True


@kernel
def box_fill_P(om, A, lam1, lam2, n, m, P):
    """The dense P of eq. 7 for the box structure (the fallback of the structured solve)."""
    N = n + m + 2 * n
    o2 = n + m
    for i in range(N):
        for j in range(N):
            P[i, j] = 0.0
    for i in range(n):
        P[i, i] = om[i]
        for k in range(m):
            P[i, n + k] = A[k, i]
            P[n + k, i] = A[k, i]
        P[i, o2 + i] = 1.0
        P[i, o2 + n + i] = -1.0
        P[o2 + i, i] = lam1[i] - 1.0
        P[o2 + n + i, i] = -(lam1[n + i] - 1.0)
    for k in range(2 * n):
        P[o2 + k, o2 + k] = 1.0 - lam2[k]


@kernel
def _box_or_dense(om, A, lam1, lam2, r, n, m, out, hd, S, LUs, pivs, sv, sw, P, LU, piv, st):
    """Structured solve; where it gives up, P is formed and LU-solved (st[4] counts those).

    Returns False only when the dense LU fails too (P is then left formed for the caller).
    """
    if box_solve(om, A, lam1, lam2, r, n, m, out, hd, S, LUs, pivs, sv, sw):
        return True
    st[4] += 1.0
    box_fill_P(om, A, lam1, lam2, n, m, P)
    return lu_solve(P, r, LU, piv, out)


class DenseLinearisation(NamedTuple):
    """The dense corrector's problem at t_k+1 (Om (n, n), p (n,), A (m, n), b (m,), C (l, n),
    d (l,), eps_fb, sizes n, m, l) and its LU scratch (LU (N, N), piv (N,) int).  Its state
    tuples are (eps (N,), P (N, N), lam1 (l,), lam2 (l,))."""

    Om: Any
    p: Any
    A: Any
    b: Any
    C: Any
    d: Any
    eps_fb: float
    n: int
    m: int
    l: int
    LU: Any
    piv: Any


class BoxLinearisation(NamedTuple):
    """The box corrector's problem at t_k+1 (om (n,) the Omega diagonal, p, A, b, d, eps_fb,
    n, m; C = [I; -I]) and the scratch of :func:`_box_or_dense` (hd, S, LUs, spiv, sv, sw, P,
    LU, piv, stats).  Its state tuples are (eps (N,), lam1 (2n,), lam2 (2n,))."""

    om: Any
    p: Any
    A: Any
    b: Any
    d: Any
    eps_fb: float
    n: int
    m: int
    hd: Any
    S: Any
    LUs: Any
    spiv: Any
    sv: Any
    sw: Any
    P: Any
    LU: Any
    piv: Any
    stats: Any


@kernel
def _copy_into(source, target):
    """target[:] = source for vectors of one length, as a loop (a slice assignment needs
    numba's runtime, which the tick's kernels do without)."""
    for i in range(source.shape[0]):
        target[i] = source[i]


@kernel
def _dense_evaluate_at(lin, z, state):
    evaluate(z, lin.Om, lin.p, lin.A, lin.b, lin.C, lin.d, lin.eps_fb, lin.n, lin.m, lin.l, *state)


@kernel
def _dense_solve(lin, state, rhs, out):
    return lu_solve(state[1], rhs, lin.LU, lin.piv, out)


@kernel
def _dense_copy(source, target):
    _copy_into(source[0], target[0])
    for i in range(source[1].shape[0]):
        _copy_into(source[1][i], target[1][i])
    _copy_into(source[2], target[2])
    _copy_into(source[3], target[3])


@kernel
def _box_evaluate_at(lin, z, state):
    evaluate_box(z, lin.om, lin.p, lin.A, lin.b, lin.d, lin.eps_fb, lin.n, lin.m, *state)


@kernel
def _box_solve(lin, state, rhs, out):
    return _box_or_dense(
        lin.om, lin.A, state[1], state[2], rhs, lin.n, lin.m, out, lin.hd, lin.S, lin.LUs,
        lin.spiv, lin.sv, lin.sw, lin.P, lin.LU, lin.piv, lin.stats,
    )  # fmt: skip


@kernel
def _box_copy(source, target):
    _copy_into(source[0], target[0])
    _copy_into(source[1], target[1])
    _copy_into(source[2], target[2])


def _is_box(lin: Any) -> bool:
    """True for a BoxLinearisation, the value (no numba) or its numba type."""
    return isinstance(lin, BoxLinearisation) or (
        getattr(lin, "instance_class", None) is BoxLinearisation
    )


def _evaluate_at(lin: Any, z: Any, state: tuple) -> None:
    """epsilon (eq. 5) into state[0] and the rest of the state at z (N,)."""
    (_box_evaluate_at if _is_box(lin) else _dense_evaluate_at)(lin, z, state)


def _solve(lin: Any, state: tuple, rhs: Any, out: Any) -> bool:
    """P out = rhs (eq. 7) with P of ``state``; False if singular."""
    return (_box_solve if _is_box(lin) else _dense_solve)(lin, state, rhs, out)


def _copy_state(lin: Any, source: tuple, target: tuple) -> None:
    """One state tuple of ``lin``'s kind into the other."""
    (_box_copy if _is_box(lin) else _dense_copy)(source, target)


# compiled: the linearisation's kind is resolved at compile time, from the type of ``lin``
@overload(_evaluate_at, jit_options=_NO_RUNTIME)
def _evaluate_at_typed(lin, z, state):
    impl = _box_evaluate_at if _is_box(lin) else _dense_evaluate_at
    return lambda lin, z, state: impl(lin, z, state)


@overload(_solve, jit_options=_NO_RUNTIME)
def _solve_typed(lin, state, rhs, out):
    impl = _box_solve if _is_box(lin) else _dense_solve
    return lambda lin, state, rhs, out: impl(lin, state, rhs, out)


@overload(_copy_state, jit_options=_NO_RUNTIME)
def _copy_state_typed(lin, source, target):
    impl = _box_copy if _is_box(lin) else _dense_copy
    return lambda lin, source, target: impl(source, target)


@kernel
def _damped_newton(
    z_out,
    goal,
    iterations,
    tol,
    rhs,
    work,
    trial,
    lin,
    current,
    candidate,
    stats,
):
    """The damped Newton corrector of step 4 (eq. 7): epsilon(z_out) -> goal at t_k+1.

    From z_out (N,), up to ``iterations`` Newton steps P dz = goal - epsilon, each damped by
    halving (up to 6 trials) until |epsilon - goal|_inf decreases; stops at ``tol`` or when no
    trial improves.  ``lin`` (:class:`DenseLinearisation` or :class:`BoxLinearisation`) picks
    how epsilon is evaluated and P solved (:func:`_evaluate_at`, :func:`_solve`,
    :func:`_copy_state`); ``current`` ends as the state (epsilon first) at z_out, ``candidate``
    is the trial scratch.  rhs, work,
    trial: (N,) scratch (rhs may be work).  stats[0] = the final miss, stats[1] = iterations;
    a singular solve sets stats[2] = 1, stats[3] = 2 (corrector stage) and stops.  Returns the
    final miss.
    """
    N = z_out.shape[0]
    _evaluate_at(lin, z_out, current)
    eps = current[0]
    miss = _miss(eps, goal)
    it = 0
    while it < iterations and miss > tol and math.isfinite(miss):
        for i in range(N):
            rhs[i] = goal[i] - eps[i]
        if not _solve(lin, current, rhs, work):
            _singular(stats, 2.0)
            break
        it += 1
        step = 1.0
        improved = False
        for _ in range(6):
            for i in range(N):
                trial[i] = z_out[i] + step * work[i]
            _evaluate_at(lin, trial, candidate)
            trial_miss = _miss(candidate[0], goal)
            if trial_miss < miss:
                _copy_into(trial, z_out)
                _copy_state(lin, candidate, current)
                miss = trial_miss
                improved = True
                break
            step *= 0.5
        if not improved:
            break
    stats[0] = miss
    stats[1] = it
    return miss


@kernel
def box_step(
    z,
    correction,
    goal,
    qz_rho,
    om0,
    A0,
    Om,
    p,
    A,
    b,
    d,
    prm,
    eps,
    lam1,
    lam2,
    vec,
    mats,
    piv,
    smat,
    spiv,
    stats,
):
    """One predictor + extrapolated fix + damped Newton corrector step for the box structure.

    On entry eps/lam1/lam2 hold epsilon, Lambda_1, Lambda_2 at (z, t_k) and om0 (n,), A0 (m, n)
    the Omega diagonal and A of t_k; Om (n, n, only its diagonal is read), p, A, b, d are the
    data at t_k+1 (C = [I; -I] implied).
    prm = [h, eps_fb, iterations, tol, recovery_threshold, max_state].  The predictor solves
    P_k dz = goal - eps - h (Q z + rho) (eq. 7) with the structured solve; so does every Newton
    iteration of the corrector (epsilon, Lambda_1, Lambda_2 re-evaluated at the trial points).

    Scratch: vec (11, N) rows z_out, z_lin, work, trial, eps_trial, lam1_t, lam2_t, hd, sv, sw,
    om (the diagonal of Om);
    mats (2, N, N) [P, LU], used only where the structured solve gives up; piv (N,) int;
    smat (2, m, m); spiv (m,) int.

    stats: [0] miss |eps - goal|_inf; [1] corrector iterations; [2] 1 if the dense fallback was
    singular too (the caller finishes with least squares); [3] that stage (1 predictor, with
    mats[0] = P_k; 2 corrector); [4] structured solves that fell back to a dense LU; [5] 1 if
    the step is healthy (miss <= recovery_threshold and |z_out|_inf <= max_state); [6]
    ||eps||_2^2 at z_out (healthy steps).  Only a
    healthy step writes z (= z_out), correction (= z_out - z_lin), eps/lam1/lam2 (at z_out) and
    om0/A0 (the data of t_k+1) in place; otherwise the caller re-evaluates.
    """
    N = z.shape[0]
    n = Om.shape[0]
    m = A.shape[0]
    l = 2 * n
    h, eps_fb, iterations, tol = prm[0], prm[1], int(prm[2]), prm[3]
    z_out, z_lin, work, trial, eps_t = vec[0], vec[1], vec[2], vec[3], vec[4]
    lam1_t, lam2_t, hd = vec[5, :l], vec[6, :l], vec[7]
    P, LU = mats[0], mats[1]
    S, LUs = smat[0], smat[1]
    sv, sw, om = vec[8, :m], vec[9, :m], vec[10, :n]
    for i in range(7):
        stats[i] = 0.0
    for i in range(n):
        om[i] = Om[i, i]
    for i in range(N):
        trial[i] = goal[i] - eps[i] - h * qz_rho[i]
    if not _box_or_dense(
        om0, A0, lam1, lam2, trial, n, m, work, hd, S, LUs, spiv, sv, sw, P, LU, piv, stats
    ):
        _singular(stats, 1.0)
        return
    for i in range(N):
        z_lin[i] = z[i] + work[i]
        z_out[i] = z_lin[i] + correction[i]
    miss = _damped_newton(
        z_out,
        goal,
        iterations,
        tol,
        trial,
        work,
        trial,
        BoxLinearisation(
            om, p, A, b, d, eps_fb, n, m, hd, S, LUs, spiv, sv, sw, P, LU, piv, stats
        ),
        (eps_t, lam1_t, lam2_t),
        (eps, lam1, lam2),
        stats,
    )
    if stats[2] != 0.0:
        return
    big = 0.0
    for i in range(N):
        a = abs(z_out[i])
        if not a <= big:
            big = a
    if not (miss <= prm[4] and big <= prm[5]):
        return
    stats[5] = 1.0
    sq = 0.0
    for i in range(N):
        correction[i] = z_out[i] - z_lin[i]
        z[i] = z_out[i]
        eps[i] = eps_t[i]
        sq += eps_t[i] * eps_t[i]
    stats[6] = sq
    for k in range(l):
        lam1[k] = lam1_t[k]
        lam2[k] = lam2_t[k]
    for i in range(n):
        om0[i] = om[i]
        for k in range(m):
            A0[k, i] = A[k, i]


@kernel
def ptc_flow(eps, t0, t1, zeta, kappa, alpha, t_c, out):  # pragma: no cover - numba
    """The exact PTC flow (eq. 12, :meth:`.schemes.PTC.flow`) of epsilon (N,) from t0 to t1
    [s] into out (N,): V = ||epsilon|| drops by zeta (t1 - t0) and through arctan(V^kappa) by
    (pi / (2 t_c^alpha)) (t1^alpha - t0^alpha) / alpha; the direction is kept.  Returns False
    (nothing written) when ||epsilon||^2 leaves [1e-300, 1e300], where the numpy flow's
    overflow-safe norm takes over (the sum of squares here is a plain loop: it may differ from
    BLAS's dot in the last bit)."""
    sq = 0.0
    for i in range(eps.shape[0]):
        sq += eps[i] * eps[i]
    if not (sq > 1e-300 and sq < 1e300):
        return False
    v = math.sqrt(sq)
    v1 = max(v - zeta * (t1 - t0), 0.0)
    if v1 > 0.0:
        drop = (
            (math.pi / (2.0 * t_c**alpha)) * (max(t1, 0.0) ** alpha - max(t0, 0.0) ** alpha)
        ) / alpha
        angle = math.atan(v1**kappa) - drop
        v1 = math.tan(angle) ** (1.0 / kappa) if angle > 0.0 else 0.0
    scale = v1 / v
    for i in range(eps.shape[0]):
        out[i] = eps[i] * scale
    return True
