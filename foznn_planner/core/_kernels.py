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

try:  # pragma: no cover - exercised through AVAILABLE
    if os.environ.get("FOZNN_PURE_NUMPY", "") not in ("", "0"):
        raise ImportError("disabled by FOZNN_PURE_NUMPY")
    from numba import njit

    AVAILABLE = True
except ImportError:  # pragma: no cover
    AVAILABLE = False

    def njit(*args, **kwargs):  # type: ignore[no-redef]
        def wrap(fn):
            return fn

        return wrap if not args or not callable(args[0]) else args[0]


__all__ = ["AVAILABLE", "evaluate", "exact_step", "lu_solve", "rates"]

_PIVOT_TOL = 1e-300


@njit(cache=True, fastmath=False)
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
    for k in range(m):
        s = -b[k]
        for j in range(n):
            s += A[k, j] * z[j]
            P[n + k, j] = A[k, j]
        eps[n + k] = s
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


@njit(cache=True, fastmath=False)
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
    for k in range(m):
        s = -db[k]
        for j in range(n):
            s += dA[k, j] * z[j]
        out[n + k] = s
    for k in range(l):
        s = dd[k]
        for j in range(n):
            s -= dC[k, j] * z[j]
        out[n + m + k] = (1.0 - lam1[k]) * s


@njit(cache=True, fastmath=False)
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


@njit(cache=True, fastmath=False)
def _miss(eps, goal):
    worst = 0.0
    for i in range(eps.shape[0]):
        a = abs(eps[i] - goal[i])
        if not a <= worst:  # also catches NaN
            worst = a
    return worst


@njit(cache=True, fastmath=False)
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
        stats[2] = 1.0
        stats[3] = 1.0
        return
    for i in range(N):
        z_lin[i] = z[i] + work[i]
        z_out[i] = z_lin[i] + correction[i]
    evaluate(z_out, Om, p, A, b, C, d, eps_fb, n, m, l, eps, P, lam1, lam2)
    miss = _miss(eps, goal)
    it = 0
    while it < iterations and miss > tol and math.isfinite(miss):
        for i in range(N):
            work[i] = goal[i] - eps[i]
        if not lu_solve(P, work, LU, piv, work):
            stats[2] = 1.0
            stats[3] = 2.0
            break
        it += 1
        step = 1.0
        improved = False
        for _ in range(6):
            for i in range(N):
                trial[i] = z_out[i] + step * work[i]
            evaluate(trial, Om, p, A, b, C, d, eps_fb, n, m, l, eps_trial, P_trial, lam1_t, lam2_t)
            trial_miss = _miss(eps_trial, goal)
            if trial_miss < miss:
                z_out[:] = trial
                eps[:] = eps_trial
                P[:, :] = P_trial
                lam1[:] = lam1_t
                lam2[:] = lam2_t
                miss = trial_miss
                improved = True
                break
            step *= 0.5
        if not improved:
            break
    stats[0] = miss
    stats[1] = it
