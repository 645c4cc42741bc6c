# SPDX-License-Identifier: Apache-2.0
"""The time-scaled cyclic-motion TVQP (core/time_scaling.py): rows, rates, structure, s_dot."""

from __future__ import annotations

import math

import numpy as np
import pytest

from foznn_planner.core import _problem_kernels
from foznn_planner.core.kinematics import ArmKinematics
from foznn_planner.core.paths import CirclePath, CloverPath, RetimedPath
from foznn_planner.core.problem import check_structure
from foznn_planner.core.reference import solve_qp
from foznn_planner.core.solver import SolverConfig, ZNNSolver
from foznn_planner.core.time_scaling import (
    DEFAULT_PHASE_PULL,
    DEFAULT_PHASE_WEIGHT,
    TimeScaledTVQP,
)

THETA0 = np.radians([0.0, -40.0, 0.0, 90.0, 0.0, 40.0, 0.0])


def make_problem(
    kin: ArmKinematics, period: float = 10.0, k: float = 50.0, mu: float = 1.0, kind=CloverPath
) -> TimeScaledTVQP:
    path = RetimedPath(kind(kin.evaluate(THETA0).position, 0.1, period), 0.0)
    return TimeScaledTVQP.from_path(kin, path, THETA0, mu=mu, task_gain=k)


def test_data_rows_and_the_box_structure(kinematics: ArmKinematics) -> None:
    problem = make_problem(kinematics, k=50.0, mu=2.0)
    theta = THETA0 + np.array([0.1, -0.05, 0.2, 0.1, -0.1, 0.05, 0.3])
    problem.set_measurement(1.7, theta, np.zeros(7))
    problem.set_phase(1.2, 0.5)
    data = problem.data(1.7)
    assert data.sizes == (8, 3, 16)
    check_structure(data, "box")  # Omega diagonal, C = [I; -I]
    fk = kinematics.evaluate(theta)
    ref = problem.desired(1.2)  # sampled at the phase, not at t
    np.testing.assert_array_equal(np.diag(data.Omega), [1.0] * 7 + [DEFAULT_PHASE_WEIGHT])
    np.testing.assert_allclose(data.p[:7], 2.0 * (theta - THETA0))
    assert data.p[7] == -DEFAULT_PHASE_PULL
    np.testing.assert_allclose(data.A[:, :7], fk.jacobian, atol=1e-15)  # compiled pass: rounding
    np.testing.assert_array_equal(data.A[:, 7], -ref.velocity)  # -dw_d/ds
    np.testing.assert_allclose(data.b, 50.0 * (ref.position - fk.position))
    lower, upper = problem.velocity_bounds(theta)
    np.testing.assert_array_equal(data.d, np.r_[upper, 1.0, -lower, 0.0])
    # near a limit buffer the bounds depend on theta; the structure still holds
    theta[3] = math.radians(150.0)
    problem.set_measurement(1.7, theta)
    data = problem.data(1.7)
    check_structure(data, "box")
    assert data.d[7] == 1.0 and data.d[15] == 0.0
    lower, upper = problem.velocity_bounds(theta)
    assert upper[3] < 0.65  # the buffer bites


def test_phase_is_predicted_like_theta(kinematics: ArmKinematics) -> None:
    problem = make_problem(kinematics)
    problem.set_measurement(2.0, THETA0, np.zeros(7))
    problem.set_phase(1.5, 0.25)
    assert problem.phase_at(2.0) == 1.5
    assert problem.phase_at(2.4) == pytest.approx(1.6)
    problem.set_measurement(2.4, THETA0)  # keeps the predicted phase
    assert problem.phase == (pytest.approx(1.6), 0.25)
    with pytest.raises(ValueError):
        problem.set_phase(1.0, 1.5)


@pytest.mark.parametrize("buffer", [False, True])
def test_rates_match_finite_differences(
    kinematics: ArmKinematics, buffer: bool, assert_rates_match_differences
) -> None:
    """Every rate along y = [theta_dot; s_dot] against central differences of data(t) on the
    predicted theta(t) and s(t)."""
    problem = make_problem(kinematics)
    rng = np.random.default_rng(7 + buffer)
    for _ in range(3):
        theta = THETA0 + rng.uniform(-0.3, 0.3, 7)
        if buffer:
            theta[3] = math.radians(150.0)
        y = np.r_[rng.uniform(-0.5, 0.5, 7), rng.uniform(0.1, 0.9)]
        t0 = 2.3
        problem.set_measurement(t0, theta, y[:7])
        problem.set_phase(rng.uniform(1.0, 8.0), y[7])
        rates = assert_rates_match_differences(problem, t0, y)
        if buffer:
            assert np.abs(rates.d).max() > 0.0  # the theta-dependent bound was exercised


def _closed_loop(kin: ArmKinematics, problem: TimeScaledTVQP, seconds: float):
    """The problem under the FOZNN on an ideal kinematic plant at 1 kHz, the phase integrated
    from the applied s_dot, until the phase covers the path (or ``seconds`` of time)."""
    h, theta, s = 1e-3, THETA0.copy(), 0.0
    problem.set_measurement(0.0, theta, np.zeros(7))
    problem.set_phase(0.0, 0.0)
    solver = ZNNSolver(problem, SolverConfig())
    solver.reset(0.0, solve_qp(problem.data(0.0)).state())
    period = problem.path.duration
    rates, dist = [], []
    for _ in range(round(seconds / h)):
        y = solver.y.copy()
        lo, hi = problem.velocity_bounds(theta)
        v, s_dot = np.clip(y[:7], lo, hi), min(max(y[7], 0.0), 1.0)
        problem.set_measurement(solver.t, theta, v)
        problem.set_phase(s, s_dot)
        solver.step(h)
        theta, s = theta + h * v, s + h * s_dot
        rates.append(s_dot)
        dist.append(np.linalg.norm(kin.flange_position(theta) - problem.desired(s).position))
        if s >= period:
            break
    return theta, s, np.array(rates), np.array(dist)


def test_feasible_path_runs_at_full_rate(kinematics: ArmKinematics) -> None:
    problem = make_problem(kinematics, period=10.0, k=200.0)
    _theta, s, rates, dist = _closed_loop(kinematics, problem, 3.0)
    assert np.abs(rates - 1.0).max() <= 1e-6  # s_dot = 1: eq. 21 itself
    assert s == pytest.approx(3.0, abs=1e-5)
    assert dist.max() < 1e-5


def test_infeasible_path_slows_down_and_stays_on_the_curve(kinematics: ArmKinematics) -> None:
    # a 10 cm circle in 2 s asks for more than +-0.65 rad/s
    problem = make_problem(kinematics, period=2.0, k=200.0, kind=CirclePath)
    theta, s, rates, dist = _closed_loop(kinematics, problem, 6.0)
    assert s >= 2.0  # the whole curve
    assert rates.min() < 0.9
    assert len(rates) > 2100  # took longer than 2 s
    assert dist[100:].max() < 1e-3  # on w_d(s), a point of the curve
    end = kinematics.flange_position(theta)
    assert np.linalg.norm(end - problem.path.p0) < 1e-4  # back at the start point


def test_experiment_time_scaling_flag_covers_the_curve(tmp_path) -> None:
    """``rizon --time-scaling`` on a too-fast circle: exit 0, the whole curve, the new columns
    and summary entries.  Without the flag eq. 21 cannot hold the curve: the QP is infeasible
    on the fast part, the recovery does what the bounds allow (least squares) and the flange
    cuts the curve by centimetres (before the relaxed recovery the frozen command left it by
    decimetres: exit code 3, :data:`EXIT_DIVERGED`)."""
    import csv
    import json

    from foznn_planner.cli import main as cli_main

    common = ["rizon", "--path", "circle", "--period", "2", "--noise", "none", "--rate", "500"]
    common += ["--no-plots", "--quiet"]
    assert cli_main([*common, "--time-scaling", "--out", str(tmp_path / "ts")]) == 0
    s = json.loads((tmp_path / "ts" / "summary.json").read_text())["summary"]
    assert s["time_scaling"] and s["path_covered"] and not s["diverged"]
    assert s["duration_stretch"] > 1.0 and s["run_time_s"] > 2.0
    assert s["min_path_rate"] < 0.9 and s["time_scaled_s"] > 0.0
    assert s["max_curve_distance_after_tc_m"] < 1e-3
    assert s["end_distance_to_start_m"] < 1e-4
    assert s["max_abs_joint_velocity_rad_s"] <= 0.65 + 1e-12
    assert s["longest_frozen_command_s"] < 0.1
    with open(tmp_path / "ts" / "trajectory.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert float(rows[-1]["path_time"]) >= 2.0 - 1e-9
    assert min(float(r["path_rate"]) for r in rows[:-1]) < 0.9
    assert cli_main([*common, "--out", str(tmp_path / "eq21")]) == 0
    s = json.loads((tmp_path / "eq21" / "summary.json").read_text())["summary"]
    assert not s["time_scaling"] and not s["diverged"] and s["recoveries"] > 0
    assert s["max_tracking_error_after_tc_m"] < 0.05
    assert s["max_curve_distance_after_tc_m"] > 5e-3  # off the curve, time scaling on it


@pytest.mark.skipif(not _problem_kernels.AVAILABLE, reason="the compiled step needs numba")
@pytest.mark.parametrize(("period", "kind"), [(10.0, CloverPath), (2.0, CirclePath)])
def test_the_compiled_time_scaled_step_equals_the_separate_calls(
    kinematics: ArmKinematics, period: float, kind
) -> None:
    """The time-scaled problem's one-call step (data, structured step and rates,
    ``fused_box_step``) against the solver's separate calls: the same run to rounding, on a
    feasible clover and on a circle too fast for the bounds (s_dot < 1, phase rows active)."""
    runs = []
    for compiled in (True, False):
        path = RetimedPath(kind(kinematics.evaluate(THETA0).position, 0.1, period), 0.0)
        problem = TimeScaledTVQP.from_path(
            kinematics, path, THETA0, mu=1.0, task_gain=200.0, compiled_step=compiled
        )
        assert problem.compiled_step == compiled
        _theta, s, rates, dist = _closed_loop(kinematics, problem, 2.5)
        runs.append((s, rates, dist))
    (s1, r1, d1), (s2, r2, d2) = runs
    assert s1 == pytest.approx(s2, abs=1e-9)
    np.testing.assert_allclose(r1, r2, rtol=0, atol=1e-9)
    np.testing.assert_allclose(d1, d2, rtol=0, atol=1e-9)
    if period == 2.0:
        assert r1.min() < 0.9  # the scaling acted
