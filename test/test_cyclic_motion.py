# SPDX-License-Identifier: Apache-2.0
"""The cyclic-motion TVQP of eq. 21 and the closed-loop Rizon experiment (section 4.2)."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from foznn_planner.cli import main as cli_main
from foznn_planner.core.config import ZNNSettings
from foznn_planner.core.cyclic_motion import DEFAULT_TASK_GAIN, CyclicMotionTVQP
from foznn_planner.core.kinematics import ArmKinematics
from foznn_planner.core.kkt import KKTWorkspace
from foznn_planner.core.paths import CloverPath
from foznn_planner.experiments.rizon import RizonSpec, build_problem, run_rizon

THETA0 = np.radians([0.0, -40.0, 0.0, 90.0, 0.0, 40.0, 0.0])


def make_problem(kin: ArmKinematics, k: float = 50.0, mu: float = 1.0) -> CyclicMotionTVQP:
    path = CloverPath(kin.evaluate(THETA0).position, size=0.1, period=10.0)
    return CyclicMotionTVQP.from_path(kin, path, THETA0, mu=mu, task_gain=k)


def test_data_is_eq21_in_the_form_of_eq2(kinematics: ArmKinematics) -> None:
    problem = make_problem(kinematics, k=50.0, mu=2.0)
    theta = THETA0 + np.array([0.1, -0.05, 0.2, 0.1, -0.1, 0.05, 0.3])
    problem.set_measurement(1.7, theta, np.zeros(7))
    data = problem.data(1.7)
    fk = kinematics.evaluate(theta)
    ref = problem.desired(1.7)
    np.testing.assert_array_equal(data.Omega, np.eye(7))
    np.testing.assert_allclose(data.p, 2.0 * (theta - THETA0))  # psi = mu (theta - theta0)
    np.testing.assert_allclose(data.A, fk.jacobian, atol=1e-15)  # compiled pass: rounding
    np.testing.assert_allclose(data.b, ref.velocity + 50.0 * (ref.position - fk.position))
    np.testing.assert_array_equal(data.C, np.vstack([np.eye(7), -np.eye(7)]))
    lower, upper = problem.velocity_bounds(theta)
    np.testing.assert_allclose(data.d, np.concatenate([upper, -lower]))
    assert data.sizes == (7, 3, 14)


def test_rates_match_finite_differences_along_the_command(
    kinematics: ArmKinematics, assert_rates_match_differences
) -> None:
    """Omega_dot, p_dot, A_dot = J_dot, b_dot, d_dot along theta_dot = y, against central
    differences of data(t) on the predicted theta(t) = theta_meas + (t - t_meas) y."""
    problem = make_problem(kinematics)
    rng = np.random.default_rng(4)
    for trial in range(4):
        # near the joint-4 limit buffer too, where d depends on theta
        theta = THETA0 + rng.uniform(-0.3, 0.3, 7)
        if trial % 2:
            theta[3] = math.radians(150.0)
        y = rng.uniform(-0.5, 0.5, 7)
        t0 = 2.3
        problem.set_measurement(t0, theta, y)
        assert_rates_match_differences(problem, t0, y)


def test_kkt_linearisation_is_consistent_with_the_problem(kinematics: ArmKinematics) -> None:
    """eps_dot = P z_dot + Q z + rho of eq. 7 along a trajectory of the problem's data."""
    problem = make_problem(kinematics)
    rng = np.random.default_rng(1)
    theta = THETA0 + rng.uniform(-0.2, 0.2, 7)
    y = rng.uniform(-0.3, 0.3, 7)
    z = np.concatenate([y, rng.normal(size=3), np.abs(rng.normal(size=14))])
    zdot = np.concatenate([np.zeros(7), rng.normal(size=17)])  # y fixed: theta_dot = y
    problem.set_measurement(1.0, theta, y)
    ws = KKTWorkspace(7, 3, 14)
    ws.evaluate(z, problem.data(1.0), 1e-6, problem.rates(1.0, y))
    predicted = ws.P @ zdot + ws.qz_rho
    dt = 1e-6
    e_plus = ws.evaluate(z + dt * zdot, problem.data(1.0 + dt), 1e-6).copy()
    e_minus = ws.evaluate(z - dt * zdot, problem.data(1.0 - dt), 1e-6).copy()
    np.testing.assert_allclose(predicted, (e_plus - e_minus) / (2 * dt), rtol=1e-5, atol=1e-5)


def test_bad_input_is_rejected(kinematics: ArmKinematics) -> None:
    path = CloverPath(kinematics.evaluate(THETA0).position)
    with pytest.raises(ValueError, match="theta0"):
        CyclicMotionTVQP.from_path(kinematics, path, THETA0[:6])
    with pytest.raises(ValueError, match="mu"):
        CyclicMotionTVQP.from_path(kinematics, path, THETA0, mu=-1.0)
    problem = CyclicMotionTVQP.from_path(kinematics, path, THETA0)
    with pytest.raises(ValueError, match="theta"):
        problem.set_measurement(0.0, np.full(7, np.nan))
    with pytest.raises(ValueError, match="t_meas"):
        problem.set_measurement(math.inf, THETA0)
    # rates with a non-finite y never raise inside the loop: NaN rates instead
    assert np.isnan(problem.rates(0.0, np.full(7, np.nan)).p).all()
    assert DEFAULT_TASK_GAIN * 1e-3 < 2.0  # the default gain is stable at 1 kHz


def test_closed_loop_clover_with_the_paper_noise() -> None:
    """3 s of the clover at 1 kHz, alpha 0.5, paper noise: sub-1e-4 m tracking after t_c,
    every sample inside the limits and the smoothed bounds, no recovery needed."""
    spec = RizonSpec(duration=3.0)
    result = run_rizon(spec)
    s = result.summary
    assert not s["nan"] and not s["diverged"]
    assert s["max_tracking_error_after_tc_m"] < 1e-4
    assert s["min_angle_margin_rad"] > 0.0
    assert s["min_velocity_margin_rad_s"] > 0.0
    assert s["min_smoothed_bound_margin_rad_s"] > -1e-9
    # without the network's noise rejection ([38]) the same loop tracks far worse
    worse = run_rizon(RizonSpec(znn=ZNNSettings(scheme="ref38", zeta=None), duration=3.0)).summary
    assert worse["median_residual_after_tc"] > 5 * s["median_residual_after_tc"]


def test_velocity_bounds_hold_when_the_path_asks_for_too_much() -> None:
    """A fast circle needs more than 0.65 rad/s: commands saturate at the bounds (never
    beyond) and the tracking error grows instead."""
    result = run_rizon(RizonSpec(path="circle", size=0.15, period=1.5, noise="none", duration=1.5))
    assert np.abs(result.qd).max() <= 0.65 + 1e-6
    assert np.abs(result.qd).max() > 0.6
    assert np.isfinite(result.q).all()


def test_experiment_cli_writes_the_documented_outputs(tmp_path) -> None:
    out = tmp_path / "run"
    args = "rizon --scheme ptc --alpha 1.0 --noise paper-robot --rate 1000 --duration 0.5"
    code = cli_main([*args.split(), "--out", str(out), "--quiet"])
    assert code == 0
    with open(out / "trajectory.csv") as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    for col in (
        ["t"]
        + [f"q_{i}" for i in range(1, 8)]
        + [f"qd_{i}" for i in range(1, 8)]
        + ["ee_x", "ee_y", "ee_z", "ee_des_x", "ee_des_y", "ee_des_z", "residual_norm"]
    ):
        assert col in header
    assert len(rows) == 1 + 501
    summary = json.loads((out / "summary.json").read_text())["summary"]
    assert summary["alpha"] == 1.0 and summary["rate_hz"] == 1000.0
    for name in ("joint_angles.png", "joint_velocities.png", "tracking_error.png", "path_3d.png"):
        assert (out / name).stat().st_size > 10_000
    assert cli_main(["rizon", "--alpha", "1.5", "--out", str(out), "--quiet"]) == 2
    assert cli_main(["rizon", "--k", "5000", "--out", str(out), "--quiet"]) == 2


def test_experiment_all_runs_in_worker_processes(tmp_path) -> None:
    """``rizon --all`` runs its eight runs on worker processes, whose results (with the
    path, whose compiled sample is bound machine code) come back to the parent pickled: a
    path pickles, and samples the same after it."""
    import pickle

    path = CloverPath(np.array([0.5, 0.0, 0.4]))
    clone = pickle.loads(pickle.dumps(path))
    for t in (0.3, 4.2):
        for got, expected in zip(clone.sample(t), path.sample(t), strict=True):
            np.testing.assert_array_equal(got, expected)
    out = tmp_path / "all"
    args = "rizon --all --jobs 2 --rate 500 --duration 0.2 --no-plots --quiet"
    assert cli_main([*args.split(), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert len(list((out / "runs").glob("*.csv"))) == 8, summary.keys()


def test_build_problem_paths(kinematics: ArmKinematics) -> None:
    for kind in ("clover", "circle", "p2p"):
        _problem, path = build_problem(RizonSpec(path=kind), kinematics)
        np.testing.assert_allclose(
            path.sample(0.0).position, kinematics.evaluate(THETA0).position, atol=1e-12
        )


@pytest.mark.parametrize(
    "pose_deg,tracks",
    [
        ((0.0, -40.0, 0.0, 150.0, 0.0, 40.0, 0.0), True),  # joint 4 five degrees from its limit
        ((0.0, -5.0, 0.0, 10.0, 0.0, 5.0, 0.0), True),  # near the stretched-out singularity
        ((0.0, 0.0, 0.0, 2.0, 0.0, 2.0, 0.0), False),  # at it: the task is out of reach
    ],
)
def test_near_limits_and_singularities_commands_stay_bounded(pose_deg, tracks) -> None:
    spec = RizonSpec(start_pose=tuple(math.radians(a) for a in pose_deg), duration=2.0)
    result = run_rizon(spec)
    s = result.summary
    assert not s["nan"]
    assert s["min_angle_margin_rad"] > 0.0  # the paper's joint-angle limits hold
    assert np.abs(result.qd).max() <= 0.65 + 1e-12  # the guard keeps y inside the bounds
    assert s["min_smoothed_bound_margin_rad_s"] >= -1e-12
    if tracks:
        assert s["max_tracking_error_after_tc_m"] < 1e-4
