# SPDX-License-Identifier: Apache-2.0
"""The core's hard guards (issue 13, pure: no ROS): the position guard and the hardware cap of
the velocity limits.

Measured before: with ``max_tracking_error: 0`` (the fault off, documented as valid) and a path
out of reach, joints went several radians past their limits (a fake arm's joint 2 reached
10.2 rad, limit 2.30); the velocity parameters accepted +-10 rad/s, above the hardware limits.
"""

from __future__ import annotations

import numpy as np
import pytest

from foznn_planner import parameters as P
from foznn_planner.core.kinematics import ROS_INITIAL_POSE
from foznn_planner.core.planner import Planner
from foznn_planner.core.plant import KinematicPlant
from foznn_planner.core.robot import RIZON4
from foznn_planner.parameters import planner_config
from foznn_planner.paramspec import ParameterError

PERIOD = 1e-3
HW = np.array(RIZON4.hardware_velocity)


def _drive(planner: Planner, ticks: int) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """The planner on the ideal plant from the ROS initial pose: (every q (ticks, 7), every
    command (ticks, 7), the reasons)."""
    plant = KinematicPlant(np.array(ROS_INITIAL_POSE), PERIOD, 0.0)
    qs, vs, reasons = [], [], []
    for _ in range(ticks):
        out = planner.step(plant.t, plant.theta, None, 0.0)
        vs.append(out.velocities.copy())
        reasons.append(out.reason)
        plant.step(out.velocities)
        qs.append(plant.theta.copy())
    return np.array(qs), np.array(vs), reasons


@pytest.mark.parametrize("guard", ["flat", "smoothed", "none"])
def test_an_unreachable_path_with_the_fault_off_never_passes_a_joint_limit(guard):
    """p2p 0.6 m along +x from the initial pose (beyond the 0.78 m reach), fault off, the
    hardware velocity limits as bounds: every joint stays within its configured limits."""
    cfg = planner_config(
        path_kind="p2p",
        path_size=0.6,
        path_period=2.0,
        max_tracking_error=0.0,
        task_gain=50.0,
        velocity_lower=tuple(-HW),
        velocity_upper=tuple(HW),
        command_guard=guard,
        time_scaling=False,  # eq. 21 drives into the limits; time scaling would slow down first
    )
    planner = Planner(cfg)
    qs, vs, reasons = _drive(planner, 3000)
    lower, upper = np.array(cfg.limits.joint_lower), np.array(cfg.limits.joint_upper)
    assert np.isfinite(qs).all()
    assert np.all(qs >= lower - 1e-12) and np.all(qs <= upper + 1e-12), (
        qs.min(axis=0) - lower,
        upper - qs.max(axis=0),
    )
    # the QP is infeasible once the arm is stretched out: the recovery's least squares within
    # the TVQP's bounds stretches it as far as it goes, without pushing a joint into a limit
    # (before it, the frozen command drove a joint onto its limit, where the guard held it:
    # the position guard's own tests below)
    assert not {"nonfinite_command", "solver_error"} & set(reasons), set(reasons)
    assert np.all(np.abs(vs) <= HW + 1e-12)


def test_the_position_guard_reports_the_joint_and_lets_it_move_back():
    """Joint 4 on its upper limit and the path pushing on: the command never moves it out;
    a joint already outside (a limit lowered under it) may only move back inside."""
    q0 = np.array(ROS_INITIAL_POSE)
    cfg = planner_config(max_tracking_error=0.0)
    upper = np.array(cfg.limits.joint_upper)
    planner = Planner(cfg)
    q = q0.copy()
    q[3] = upper[3] + 0.05  # 50 mrad outside the configured limit (inside the plausible)
    out = planner.step(PERIOD, q, None, 0.0)
    for k in range(2, 400):
        out = planner.step(k * PERIOD, q, None, 0.0)
        assert out.velocities[3] <= 0.0, (k, out.velocities)
        q = q + PERIOD * out.velocities
    assert out.commanded


def test_the_horizon_bounds_the_step_to_the_limit():
    """With the arm 1 mrad under joint 1's upper limit and a command of +0.65 rad/s, the
    guard allows at most 1 mrad / (10 periods) = 0.1 rad/s."""
    cfg = planner_config(max_tracking_error=0.0)
    planner = Planner(cfg)
    q = np.array(ROS_INITIAL_POSE)
    out = planner.step(PERIOD, q, None, 0.0)
    q[0] = cfg.limits.joint_upper[0] - 1e-3
    planner.start(PERIOD, q)
    v = np.zeros(7)
    v[0] = 0.65
    assert planner._position_guard(q, v) == 0
    assert v[0] == pytest.approx(1e-3 / (10 * PERIOD), rel=1e-9)
    v[:] = -0.65  # away from the limit: untouched
    assert planner._position_guard(q, v) == -1 and np.all(v == -0.65)
    assert out.reason in ("ok", "clamped")


@pytest.mark.parametrize(
    ("values", "words"),
    [
        ({"velocity_upper": (2.5,) * 7}, "velocity_upper joint 1: 2.5 rad/s is beyond"),
        ({"velocity_lower": (-2.1,) * 7}, "velocity_lower joint 1: -2.1 rad/s is beyond"),
        (
            {"velocity_upper": (2.0, 2.0, 2.5, 2.0, 2.0, 2.0, 2.0)},
            "velocity_upper joint 3: 2.5 rad/s is beyond the hardware velocity limit +-2.4435",
        ),
    ],
)
def test_velocity_limits_above_the_hardware_limits_are_rejected(values, words):
    with pytest.raises(ParameterError) as err:
        planner_config(**values)
    assert words in str(err.value), str(err.value)
    name = next(iter(values))
    assert err.value.name == name
    assert P.check_rules(values) is not None


def test_velocity_limits_up_to_the_hardware_limits_are_accepted():
    cfg = planner_config(velocity_lower=tuple(-HW), velocity_upper=tuple(HW))
    assert cfg.limits.velocity_upper == RIZON4.hardware_velocity
    # the parameter range: at most the largest hardware limit (4.8869 rad/s)
    reason = P.validate_value("velocity_upper", [10.0] * 7)
    assert reason is not None and "above the maximum 4.8869" in reason, reason
    reason = P.validate_value("velocity_lower", [-10.0] * 7)
    assert reason is not None and "below the minimum -4.8869" in reason, reason
