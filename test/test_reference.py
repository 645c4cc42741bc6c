# SPDX-License-Identifier: Apache-2.0
"""The accurate QP reference (DAQP + active-set polish) against brute-force enumeration."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from foznn_planner.core.examples import PaperExample, RandomTVQP
from foznn_planner.core.problem import QPData
from foznn_planner.core.reference import RELAXED_WEIGHT, recovery_state, relaxed_state, solve_qp


def brute_force(data: QPData) -> np.ndarray:
    """Minimum over every active set whose KKT point is feasible with lambda >= 0."""
    n, m, l = data.sizes
    best, best_cost = None, np.inf
    for k in range(0, min(l, n - m) + 1):
        for active in itertools.combinations(range(l), k):
            rows = np.vstack([data.A, data.C[list(active)]])
            K = np.block([[data.Omega, rows.T], [rows, np.zeros((rows.shape[0],) * 2)]])
            rhs = np.concatenate([-data.p, data.b, data.d[list(active)]])
            try:
                sol = np.linalg.solve(K, rhs)
            except np.linalg.LinAlgError:
                continue
            y, lam = sol[:n], sol[n + m :]
            if np.all(data.C @ y <= data.d + 1e-9) and np.all(lam >= -1e-9):
                cost = 0.5 * y @ data.Omega @ y + data.p @ y
                if cost < best_cost:
                    best, best_cost = y, cost
    assert best is not None
    return best


@pytest.mark.parametrize("seed", range(6))
def test_matches_enumeration_and_satisfies_kkt_to_round_off(seed: int) -> None:
    problem = RandomTVQP(4, 1, 5, seed=seed, degenerate=seed % 2 == 1)
    for t in (0.0, 0.7, 2.1):
        data = problem.data(t)
        sol = solve_qp(data)
        np.testing.assert_allclose(sol.y, brute_force(data), atol=1e-9)
        stationarity = (
            data.Omega @ sol.y + data.p + data.A.T @ sol.lambda1 + data.C.T @ sol.lambda2
        )
        assert np.abs(stationarity).max() < 1e-10
        assert np.abs(data.A @ sol.y - data.b).max() < 1e-10
        assert np.all(data.C @ sol.y <= data.d + 1e-10)
        assert np.all(sol.lambda2 >= 0.0)
        assert np.abs(sol.lambda2 * (data.d - data.C @ sol.y)).max() < 1e-10
        assert sol.state().shape == (problem.dim,)


def test_paper_example_solution_on_the_box() -> None:
    problem = PaperExample()
    for t in np.linspace(0.0, 10.0, 41):
        data = problem.data(float(t))
        sol = solve_qp(data)
        assert np.abs(sol.y).max() <= 1.0 + 1e-12
        np.testing.assert_allclose(sol.y, brute_force(data), atol=1e-9)
        assert np.array_equal(sol.active, np.abs(data.C @ sol.y - data.d) <= 1e-9)


def test_infeasible_problem_raises() -> None:
    data = QPData(
        Omega=np.eye(1),
        p=np.zeros(1),
        A=np.ones((1, 1)),
        b=np.array([5.0]),
        C=np.ones((1, 1)),
        d=np.array([1.0]),
    )  # y = 5 and y <= 1
    with pytest.raises(RuntimeError, match="reference QP"):
        solve_qp(data)


def _box_data(b: float) -> QPData:
    """Omega = I (2 joints), A y = y1 + y2 = b, |y| <= 1 as C = [I; -I], d = 1."""
    C = np.vstack([np.eye(2), -np.eye(2)])
    return QPData(np.eye(2), np.zeros(2), np.ones((1, 2)), np.array([b]), C, np.ones(4))


def test_relaxed_state_does_what_the_bounds_allow_on_an_infeasible_qp() -> None:
    """y1 + y2 = 10 with |y| <= 1 cannot hold: the recovery's relaxed state is the command
    the bounds allow that comes nearest (y = (1, 1)), with the KKT stationarity row exact
    (lambda_1 = w (A y - b)); a feasible QP keeps the exact reference."""
    data = _box_data(10.0)
    with pytest.raises(RuntimeError):
        solve_qp(data)
    z = recovery_state(data)
    np.testing.assert_array_equal(z, relaxed_state(data))
    y, lam1, lam2 = z[:2], z[2:3], z[3:]
    np.testing.assert_allclose(y, [1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(lam1, RELAXED_WEIGHT * (data.A @ y - data.b))
    assert np.all(lam2 >= 0.0) and np.all(data.C @ y <= data.d + 1e-12)
    stationarity = data.Omega @ y + data.p + data.A.T @ lam1 + data.C.T @ lam2
    assert np.abs(stationarity).max() <= 1e-9 * np.abs(lam1).max()
    # partly reachable along another direction: the least squares in A y - b
    box = _box_data(0.0)
    data = QPData(np.eye(2), np.zeros(2), np.array([[1.0, 0.0]]), np.array([3.0]), box.C, box.d)
    np.testing.assert_allclose(relaxed_state(data)[:2], [1.0, 0.0], atol=1e-9)
    feasible = _box_data(1.0)
    np.testing.assert_array_equal(recovery_state(feasible), solve_qp(feasible).state())
