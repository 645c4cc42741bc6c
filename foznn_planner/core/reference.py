# SPDX-License-Identifier: Apache-2.0
"""An accurate QP reference y*(t), lambda*(t) for a TVQP at any instant.

The QP of eq. 2 at one instant is solved by DAQP (a dual active-set solver, MIT licence); the
active set it reports is then polished by one exact equality-constrained KKT solve (least
squares, so a degenerate vertex where LICQ fails still gives the unique y*).  The result has
KKT residuals at machine precision (about 1e-15 on the paper's example), matching the paper's
quadprog reference at 1e-15.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .problem import Array, QPData

__all__ = ["QPSolution", "reference_state", "solve_qp"]

_EQUALITY = 5  # DAQP "sense" flag for an equality row


@dataclass
class QPSolution:
    """y (n,), lambda_1 (m,), lambda_2 (l,) >= 0, and ``active`` (l,) bool inequality flags."""

    y: Array
    lambda1: Array
    lambda2: Array
    active: Array

    def state(self) -> Array:
        """The neural state z* = [y; lambda_1; lambda_2]."""
        return np.concatenate([self.y, self.lambda1, self.lambda2])


def solve_qp(data: QPData, active_tol: float = 1e-9) -> QPSolution:
    """Solve eq. 2 at one instant; raises RuntimeError if the QP is infeasible or fails."""
    import daqp  # imported here so the rest of the core does not need it

    _n, m, l = data.sizes
    H = np.ascontiguousarray(data.Omega, dtype=float)
    H = 0.5 * (H + H.T)
    A_all = np.ascontiguousarray(np.vstack([data.A, data.C]), dtype=float)
    upper = np.concatenate([data.b, data.d]).astype(float)
    lower = np.concatenate([data.b, np.full(l, -1e30)]).astype(float)
    sense = np.zeros(m + l, dtype=np.intc)
    sense[:m] = _EQUALITY
    x, _, exitflag, info = daqp.solve(
        H, np.asarray(data.p, float), A_all, upper, lower, sense, primal_tol=1e-12, dual_tol=1e-12
    )
    if exitflag < 1:
        raise RuntimeError(f"reference QP failed (DAQP exit flag {exitflag})")
    lam = np.asarray(info["lam"], dtype=float)
    active = (lam[m:] > active_tol) | (np.abs(data.C @ x - data.d) <= active_tol)
    return _polish(data, active, x, lam)


def _polish(data: QPData, active: Array, x: Array, lam: Array) -> QPSolution:
    """Exact KKT solve on the active set; keeps DAQP's answer if polishing makes it worse."""
    n, m, l = data.sizes
    rows = np.vstack([data.A, data.C[active]])
    rhs_rows = np.concatenate([data.b, data.d[active]])
    k = rows.shape[0]
    K = np.zeros((n + k, n + k))
    K[:n, :n] = data.Omega
    K[:n, n:] = rows.T
    K[n:, :n] = rows
    sol = np.linalg.lstsq(K, np.concatenate([-data.p, rhs_rows]), rcond=None)[0]
    y = sol[:n]
    lam1 = sol[n : n + m]
    lam2 = np.zeros(l)
    lam2[active] = np.maximum(sol[n + m :], 0.0)
    fallback = QPSolution(x.copy(), lam[:m].copy(), np.maximum(lam[m:], 0.0), active)
    polished = QPSolution(y, lam1, lam2, active)
    if _kkt_error(data, polished) <= _kkt_error(data, fallback):
        return polished
    return fallback


def _kkt_error(data: QPData, s: QPSolution) -> float:
    stationarity = data.Omega @ s.y + data.p + data.A.T @ s.lambda1 + data.C.T @ s.lambda2
    feasibility = np.concatenate([data.A @ s.y - data.b, np.maximum(data.C @ s.y - data.d, 0.0)])
    comp = s.lambda2 * (data.d - data.C @ s.y)
    return float(
        max(
            np.abs(stationarity).max(initial=0.0),
            np.abs(feasibility).max(initial=0.0),
            np.abs(comp).max(initial=0.0),
        )
    )


def reference_state(data: QPData) -> Array:
    """z* = [y*; lambda_1*; lambda_2*] at one instant (see :func:`solve_qp`)."""
    return solve_qp(data).state()


#: weight w of the equality rows in :func:`relaxed_state` (eq. 2 with A y = b as a penalty)
RELAXED_WEIGHT = 1e4


def relaxed_state(data: QPData, weight: float = RELAXED_WEIGHT) -> Array:
    """z = [y; lambda_1; lambda_2] of eq. 2 with the equality as a penalty, for an instant
    whose QP is infeasible (a task the bounds cannot meet: the command then does as much of
    it as the bounds allow, least squares in A y - b):

        min 1/2 y^T Omega y + p^T y + w/2 |A y - b|^2   s.t.  C y <= d

    lambda_1 = w (A y - b) makes the stationarity row of eq. 2's KKT system hold exactly
    (Omega y + p + A^T lambda_1 + C^T lambda_2 = 0); only A y = b is missed.  Raises
    RuntimeError when even the bounds C y <= d cannot hold.
    """
    import daqp

    l = data.sizes[2]
    A, b = np.asarray(data.A, dtype=float), np.asarray(data.b, dtype=float)
    H = np.asarray(data.Omega, dtype=float) + weight * (A.T @ A)
    H = np.ascontiguousarray(0.5 * (H + H.T))
    f = np.array(data.p, dtype=float) - weight * (A.T @ b)
    C = np.array(data.C, dtype=float, order="C")  # (DAQP wants writable buffers)
    upper = np.array(data.d, dtype=float)
    lower = np.full(l, -1e30)
    sense = np.zeros(l, dtype=np.intc)
    y, _, exitflag, info = daqp.solve(
        H, f, C, upper, lower, sense, primal_tol=1e-12, dual_tol=1e-12
    )
    if exitflag < 1:
        raise RuntimeError(f"relaxed QP failed (DAQP exit flag {exitflag})")
    y = np.asarray(y, dtype=float)
    lam2 = np.maximum(np.asarray(info["lam"], dtype=float), 0.0)
    return np.concatenate([y, weight * (A @ y - b), lam2])


#: |A y - b|_inf [the task rows' units] above which a state misses the equality: the relaxed
#: state of a QP without a solution (:func:`misses_equality`)
EQUALITY_MISS = 1e-6


def misses_equality(data: QPData, z: Array) -> bool:
    """True when z (n+m+l,) misses A y = b of the data by more than :data:`EQUALITY_MISS`
    (a :func:`relaxed_state`: the QP had no solution)."""
    miss = data.A @ z[: data.Omega.shape[0]] - data.b
    return bool(miss.size) and float(np.abs(miss).max()) > EQUALITY_MISS


def recovery_state(data: QPData) -> Array:
    """The solver's recovery state: :func:`reference_state`, or :func:`relaxed_state` where
    the QP is infeasible."""
    try:
        return reference_state(data)
    except RuntimeError:
        return relaxed_state(data)
