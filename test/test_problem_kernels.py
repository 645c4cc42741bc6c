# SPDX-License-Identifier: Apache-2.0
"""The compiled per-tick data/rates of the arm TVQPs (core/_problem_kernels.py) equal the numpy
ones: eq. 21, the time-scaled problem and the pose task, on random states (inside and near the
joint-limit buffers), bit for bit (and so within the 1e-12 the issue asks)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from foznn_planner.core import _problem_kernels
from foznn_planner.core.cyclic_motion import CyclicMotionTVQP
from foznn_planner.core.kinematics import ROS_INITIAL_POSE, ArmKinematics
from foznn_planner.core.paths import CloverPath
from foznn_planner.core.pose_task import ConstantOrientation, PoseMotionTVQP
from foznn_planner.core.problem import QPData
from foznn_planner.core.time_scaling import TimeScaledTVQP

pytestmark = pytest.mark.skipif(not _problem_kernels.AVAILABLE, reason="numba not available")

Q0 = np.array(ROS_INITIAL_POSE)
FIELDS = ("Omega", "p", "A", "b", "C", "d")


def _pair(kinematics: ArmKinematics, kind: str):
    """(compiled, numpy) twins of one problem kind on the same path."""
    path = CloverPath(kinematics.evaluate(Q0).position, size=0.1, period=10.0)

    def make():
        if kind == "eq21":
            return CyclicMotionTVQP.from_path(kinematics, path, Q0, mu=1.5, task_gain=120.0)
        if kind == "scaled":
            return TimeScaledTVQP.from_path(kinematics, path, Q0, mu=0.7, task_gain=80.0)
        R0 = kinematics.flange_rotation(Q0)
        return PoseMotionTVQP.from_reference(
            kinematics, path, ConstantOrientation(R0), Q0, mu=1.2, task_gain=60.0
        )

    compiled, numpy_twin = make(), make()
    numpy_twin._compiled = numpy_twin._compiled_slot = False
    return compiled, numpy_twin


def _assert_same(got: QPData, want: QPData, what: str) -> None:
    for name in FIELDS:
        a, b = getattr(got, name), getattr(want, name)
        assert a.shape == b.shape, (what, name)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12, err_msg=f"{what} {name}")
        assert np.array_equal(a, b, equal_nan=True), f"{what} {name}: not bit for bit"


@pytest.mark.parametrize("kind", ["eq21", "scaled", "pose"])
def test_compiled_data_and_rates_equal_numpy(kinematics: ArmKinematics, kind: str) -> None:
    compiled, numpy_twin = _pair(kinematics, kind)
    # every kind's rows are known to the compiled step; the pose task's data() and rates()
    # rows stay in numpy (its compiled rows run inside the compiled step), its slot look-up
    # is compiled
    assert compiled._compiled_slot and compiled._compiled
    rng = np.random.default_rng({"eq21": 1, "scaled": 2, "pose": 3}[kind])
    for trial in range(40):
        theta = Q0 + rng.uniform(-0.4, 0.4, 7)
        if trial % 3 == 0:  # inside a joint-limit buffer: theta-dependent bounds and slopes
            theta[3] = math.radians(rng.uniform(145.0, 154.0))
        cmd = rng.uniform(-0.6, 0.6, 7)
        t_meas = rng.uniform(0.0, 9.0)
        y = rng.uniform(-0.6, 0.6, compiled.n)
        if kind == "scaled":
            y[7] = rng.uniform(0.0, 1.0)
        gain = rng.uniform(0.0, 300.0) if trial % 7 == 5 else compiled.task_gain
        for problem in (compiled, numpy_twin):
            problem.set_task_gain(gain)
            problem.set_measurement(t_meas, theta, cmd)
            if kind == "scaled":
                problem.set_phase(t_meas * 0.8, float(y[7]))
        for dt in (0.0, 1e-3, 2.5e-3):
            t = t_meas + dt
            _assert_same(compiled.data(t), numpy_twin.data(t), f"{kind} data trial {trial}")
            _assert_same(
                compiled.rates(t, y), numpy_twin.rates(t, y), f"{kind} rates trial {trial}"
            )
    # the cached slot is shared by data and rates at one instant: one pass per new theta
    assert compiled.kinematics_calls == numpy_twin.kinematics_calls


@pytest.mark.parametrize("kind", ["eq21", "scaled"])
def test_compiled_rates_of_a_non_finite_y_are_nan(kinematics: ArmKinematics, kind: str) -> None:
    compiled, numpy_twin = _pair(kinematics, kind)
    y = np.zeros(compiled.n)
    y[2] = math.nan
    _assert_same(compiled.rates(0.0, y), numpy_twin.rates(0.0, y), "nan rates")
    assert np.isnan(compiled.rates(0.0, y).A).all()
    compiled.set_measurement(0.5, Q0 + 0.1, np.full(7, 0.2))
    before = (compiled.t_meas, compiled.theta_meas, compiled.command)
    bad_theta = np.r_[Q0[:6], math.inf]
    with pytest.raises(ValueError, match="theta must be a finite"):
        compiled.set_measurement(0.0, bad_theta)
    with pytest.raises(ValueError, match="theta must be a finite"):
        compiled.set_measurement(0.0, bad_theta, np.zeros(7))
    with pytest.raises(ValueError, match="theta_dot_cmd must be a finite"):
        compiled.set_measurement(0.0, Q0, np.full(7, math.nan))
    with pytest.raises(ValueError, match="theta_dot_cmd must be a finite"):
        compiled.set_measurement(0.0, Q0, np.zeros(6))
    after = (compiled.t_meas, compiled.theta_meas, compiled.command)
    assert before[0] == after[0]  # a rejected measurement changes nothing
    assert np.array_equal(before[1], after[1]) and np.array_equal(before[2], after[2])


def test_kernels_against_their_numpy_expressions() -> None:
    """Each kernel alone against the expression it replaces, on random inputs."""
    pk = _problem_kernels
    rng = np.random.default_rng(11)
    for _ in range(50):
        theta, theta0, cmd = rng.normal(size=7), rng.normal(size=7), rng.normal(size=7)
        w, pos, vel, acc = (rng.normal(size=3) for _ in range(4))
        J, J_dot = rng.normal(size=(3, 7)), rng.normal(size=(3, 7))
        mu, gain, pull, dt = rng.uniform(0, 3), rng.uniform(0, 300), rng.uniform(1, 20), 1e-3
        y = rng.normal(size=8)
        jy = J @ y[:7]
        out = np.empty(7)
        lo, hi = theta - 0.1, theta + 0.1
        assert pk.predict_theta(theta, cmd, dt, lo - 1.0, hi + 1.0, out)
        assert np.array_equal(out, theta + dt * cmd)
        assert not pk.predict_theta(theta, cmd, 0.0, lo + 0.2, hi, out)
        assert np.array_equal(out, theta)
        p, b = np.empty(7), np.empty(3)
        pk.position_data_rows(theta, theta0, mu, w, pos, vel, gain, p, b)
        assert np.array_equal(p, mu * (theta - theta0))
        assert np.array_equal(b, vel + gain * (pos - w))
        pk.position_rate_rows(y[:7], jy, mu, vel, acc, gain, p, b)
        assert np.array_equal(p, mu * y[:7])
        assert np.array_equal(b, acc + gain * (vel - jy))
        p8, A, b = np.empty(8), np.empty((3, 8)), np.empty(3)
        pk.phase_data_rows(theta, theta0, mu, pull, w, J, pos, vel, gain, p8, A, b)
        assert np.array_equal(p8, np.r_[(theta - theta0) * mu, -pull])
        assert np.array_equal(A, np.c_[J, -vel])
        assert np.array_equal(b, gain * (pos - w))
        pk.phase_rate_rows(y, jy, J_dot, mu, vel, acc, gain, p8, A, b)
        assert np.array_equal(p8, np.r_[y[:7] * mu, 0.0])
        assert np.array_equal(A, np.c_[J_dot, -y[7] * acc])
        assert np.array_equal(b, gain * (y[7] * vel - jy))
        assert pk.all_finite(y) and not pk.all_finite(np.r_[y, -math.inf])
        store, cmd_store = np.zeros(7), np.zeros(7)
        assert pk.store_measurement(theta, cmd, store, cmd_store)
        assert np.array_equal(store, theta) and np.array_equal(cmd_store, cmd)
        assert not pk.store_measurement(theta * 0.5, np.r_[cmd[:6], math.nan], store, cmd_store)
        assert np.array_equal(store, theta) and np.array_equal(cmd_store, cmd)  # untouched


@pytest.mark.parametrize("kind", ["eq21", "scaled", "pose"])
def test_handed_out_data_survive_the_refilled_passes(kinematics: ArmKinematics, kind: str):
    """The compiled path refills an evicted slot's kinematics buffers: data and rates handed
    out earlier must keep their values (the bench keeps a whole run of them)."""
    compiled, numpy_twin = _pair(kinematics, kind)
    assert compiled._recycle_passes
    rng = np.random.default_rng(5)
    kept = []
    for k in range(3 * 4):  # three times the cache size: every slot is refilled
        theta = Q0 + rng.uniform(-0.3, 0.3, 7)
        cmd, y = rng.uniform(-0.5, 0.5, 7), rng.uniform(0.0, 0.5, compiled.n)
        t = 0.01 * k
        for problem in (compiled, numpy_twin):
            problem.set_measurement(t, theta, cmd)
        kept.append((compiled.data(t + 1e-3), compiled.rates(t + 1e-3, y)))
        kept.append((numpy_twin.data(t + 1e-3), numpy_twin.rates(t + 1e-3, y)))
    for k in range(0, len(kept), 2):
        (data, rates), (data_np, rates_np) = kept[k], kept[k + 1]
        _assert_same(data, data_np, f"kept data {k}")
        _assert_same(rates, rates_np, f"kept rates {k}")


def test_compiled_smoothed_bounds_equal_numpy() -> None:
    """JointVelocityBounds.rows_into and box_into (compiled loops) give the rows and the box of
    the numpy evaluate:
    inside the buffers, at their edges, at and beyond the limits; the flat case writes nothing
    and a non-finite angle is reported, not evaluated."""
    from foznn_planner.core.joint_bounds import JointVelocityBounds
    from foznn_planner.core.tasks import JointVelocityLimit

    bounds = JointVelocityBounds()
    limit = JointVelocityLimit(bounds)
    lo, hi = bounds.theta_lower, bounds.theta_upper
    rng = np.random.default_rng(7)
    thetas = [rng.uniform(lo - 0.2, hi + 0.2) for _ in range(200)]
    thetas += [rng.uniform(bounds.eta1 - 0.05, bounds.eta1 + 0.05) for _ in range(100)]
    thetas += [rng.uniform(bounds.eta2 - 0.05, bounds.eta2 + 0.05) for _ in range(100)]
    edge = Q0.copy()
    for value in (bounds.eta1[3], bounds.eta2[3], lo[3], hi[3]):
        edge[3] = value
        thetas.append(edge.copy())
    filled = 0
    for theta in thetas:
        lower, upper = np.full(7, np.nan), np.full(7, np.nan)
        assert bounds.box_into(theta, lower, upper) != _problem_kernels.ROWS_NONFINITE
        sb = bounds.evaluate(theta)
        np.testing.assert_allclose(lower, sb.lower, rtol=0, atol=1e-15)
        np.testing.assert_allclose(upper, sb.upper, rtol=0, atol=1e-15)
        d, slope = np.full(14, np.nan), np.full(14, np.nan)
        code = bounds.rows_into(theta, d, slope)
        sb = bounds.evaluate(theta)
        want_d = np.concatenate((sb.upper, -sb.lower))
        want_slope = np.concatenate((sb.upper_slope, -sb.lower_slope))
        if bounds.is_flat(theta):
            assert code == _problem_kernels.ROWS_FLAT and np.isnan(d).all()
            assert limit.inequality(theta)[1] is limit.flat_rows()[1]
            continue
        filled += 1
        assert code == _problem_kernels.ROWS_FILLED
        np.testing.assert_allclose(d, want_d, rtol=0, atol=1e-15)
        np.testing.assert_allclose(slope, want_slope, rtol=1e-14, atol=1e-15)
        got_d, got_slope = limit.inequality(theta)
        assert np.array_equal(got_d, d) and np.array_equal(got_slope, slope)
    assert filled > 300
    bad = Q0.copy()
    bad[2] = math.nan
    assert bounds.rows_into(bad, np.empty(14), np.empty(14)) == _problem_kernels.ROWS_NONFINITE
    assert bounds.box_into(bad, np.empty(7), np.empty(7)) == _problem_kernels.ROWS_NONFINITE
    with pytest.raises(ValueError):
        limit.inequality(bad)
