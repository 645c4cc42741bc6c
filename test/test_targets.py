# SPDX-License-Identifier: Apache-2.0
"""The live target: slot checks, the reference filter, the pose task's rows and rates, the
planner following a target on the kinematic plant, the stream replay (no ROS)."""

from __future__ import annotations

import math
import threading

import numpy as np
import pinocchio as pin
import pytest

from foznn_planner.core import _kernels
from foznn_planner.core._path_kernels import PIECE_POSE
from foznn_planner.core.config import PathConfig, PlannerConfig, SafetyConfig, TaskConfig
from foznn_planner.core.kinematics import ROS_INITIAL_POSE, ArmKinematics
from foznn_planner.core.paths import CirclePath
from foznn_planner.core.planner import Planner
from foznn_planner.core.plant import KinematicPlant
from foznn_planner.core.pose_task import PoseMotionTVQP
from foznn_planner.core.status import Status
from foznn_planner.core.target_shapes import SHAPES, target_stream, write_stream_csv
from foznn_planner.core.targets import (
    OrientationSample,
    TargetConfig,
    TargetFlag,
    TargetReference,
    TargetSlot,
    quaternion_matrix,
    read_stream_csv,
)

H = 1e-3
Q0 = np.array(ROS_INITIAL_POSE)
SHOULDER = np.array([0.0, -0.03, 0.365])


@pytest.fixture(scope="module")
def kin() -> ArmKinematics:
    return ArmKinematics()


# ---------------------------------------------------------------- slot
def test_slot_rejects_bad_messages_and_counts_them():
    slot = TargetSlot()
    assert slot.offer(0.0, 0.0, "world", [0.5, 0.0, 0.5]) is not None
    assert slot.offer(0.0, 0.0, "base_link", [math.nan, 0.0, 0.5]) is not None
    assert slot.offer(0.0, 0.0, "base_link", [0.5, 0.0]) is not None
    assert "unit" in slot.offer(0.0, 0.0, "base_link", [0.5, 0, 0.5], [0, 0, 0, 0])
    assert slot.offer(0.0, 0.0, "base_link", [0.5, 0, 0.5], [0, 0, math.inf, 1]) is not None
    assert slot.rejected == 5 and slot.accepted == 0 and slot.latest() is None
    assert slot.offer(1.0, 1.0, "base_link", [0.5, 0.0, 0.5], [0, 0, 0, 1.001]) is None
    target = slot.latest()
    assert target is not None and target.seq == 1
    np.testing.assert_allclose(target.rotation, np.eye(3), atol=1e-12)


def test_slot_velocity_estimate_and_jump():
    slot = TargetSlot(max_velocity=0.25, timeout=0.5)
    slot.offer(0.0, 1.00, "base_link", [0.5, 0.0, 0.5])
    slot.offer(0.02, 1.02, "base_link", [0.5, 0.002, 0.5])  # 0.1 m/s along y
    np.testing.assert_allclose(slot.latest().velocity, [0.0, 0.1, 0.0], atol=1e-9)
    slot.offer(0.04, 1.04, "base_link", [0.7, 0.002, 0.5])  # a 0.2 m jump is not a motion
    np.testing.assert_array_equal(slot.latest().velocity, np.zeros(3))
    slot.offer(2.0, 2.0, "base_link", [0.7, 0.1, 0.5])  # after the timeout: no estimate
    np.testing.assert_array_equal(slot.latest().velocity, np.zeros(3))


def test_slot_is_consistent_across_threads():
    slot = TargetSlot(max_velocity=1e9, timeout=1e9)
    stop = threading.Event()

    def writer():
        i = 0
        while not stop.is_set():
            i += 1
            slot.offer(float(i), float(i), "base_link", [float(i), 2.0 * i, 3.0 * i])

    thread = threading.Thread(target=writer)
    thread.start()
    try:
        seen = 0
        for _ in range(20000):
            t = slot.latest()
            if t is None:
                continue
            seen += 1
            np.testing.assert_array_equal(t.position, [t.stamp, 2 * t.stamp, 3 * t.stamp])
    finally:
        stop.set()
        thread.join()
    assert seen > 0 and slot.rejected == 0


def test_quaternion_matrix_matches_pinocchio():
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        R = pin.Quaternion(q[3], q[0], q[1], q[2]).toRotationMatrix()
        np.testing.assert_allclose(quaternion_matrix(q), R, atol=1e-12)


# ---------------------------------------------------------------- filter
def _run_filter(ref: TargetReference, slot: TargetSlot, targets, steps: int, rot: bool = False):
    """Advance the reference ``steps`` ticks; targets(k) -> (position, quaternion|None) or
    None; returns positions, velocities (steps, 3) and the flags."""
    p, v, flags = np.empty((steps, 3)), np.empty((steps, 3)), []
    for k in range(steps):
        t = k * H
        new = targets(k)
        if new is not None:
            slot.offer(t, t, "base_link", *new)
        flags.append(ref.advance(t, H, t, slot.latest()))
        s = ref.sample(t)
        p[k], v[k] = s.position, s.velocity
    return p, v, flags


def test_filter_jump_is_bounded_and_does_not_overshoot():
    cfg = TargetConfig()
    p0 = np.array([0.6, -0.1, 0.4])
    ref = TargetReference(p0, np.eye(3), cfg, SHOULDER)
    slot = TargetSlot()
    goal = p0 + np.array([-0.2, 0.0, 0.0])
    p, v, flags = _run_filter(ref, slot, lambda k: (goal, None) if k == 10 else None, 3000)
    speed = np.linalg.norm(v, axis=1)
    assert speed.max() <= cfg.max_velocity + 1e-12
    assert speed.max() >= 0.99 * cfg.max_velocity  # reaches its cruise speed
    dv = np.linalg.norm(np.diff(v, axis=0), axis=1)
    assert dv.max() <= cfg.max_acceleration * H + 1e-12  # no velocity step
    overshoot = (p - goal) @ np.array([-1.0, 0.0, 0.0])
    assert overshoot.max() <= 1e-6
    assert np.linalg.norm(p[-1] - goal) < 1e-6 and speed[-1] < 1e-5
    assert all(f & TargetFlag.FRESH for f in flags[10:510])  # then older than the timeout:
    assert all(f & TargetFlag.STALE for f in flags[511:])  # held, and the motion completes


def test_filter_sample_is_consistent_on_a_piece():
    ref = TargetReference([0.6, 0.0, 0.4], np.eye(3), TargetConfig(), SHOULDER)
    slot = TargetSlot()
    slot.offer(0.0, 0.0, "base_link", [0.5, 0.1, 0.45], [0.1, 0.0, 0.0, 0.995])
    for k in range(50):
        ref.advance(k * H, H, k * H, slot.latest())
    t, eps = 50 * H - 0.4 * H, 1e-7
    ref.advance(49 * H, H, 49 * H, slot.latest())
    a, b = ref.sample(t - eps), ref.sample(t + eps)
    s = ref.sample(t)
    np.testing.assert_allclose((b.position - a.position) / (2 * eps), s.velocity, atol=1e-8)
    np.testing.assert_allclose((b.velocity - a.velocity) / (2 * eps), s.acceleration, atol=1e-6)
    oa, ob, o = ref.orientation(t - eps), ref.orientation(t + eps), ref.orientation(t)
    omega = pin.log3(ob.rotation @ oa.rotation.T) / (2 * eps)
    np.testing.assert_allclose(omega, o.angular_velocity, atol=1e-6)
    # continuity across pieces: the next piece starts where this one ends
    end = ref.sample(50 * H)
    ref.advance(50 * H, H, 50 * H, slot.latest())
    np.testing.assert_allclose(ref.sample(50 * H).position, end.position, atol=1e-15)
    np.testing.assert_allclose(ref.sample(50 * H).velocity, end.velocity, atol=1e-15)


def test_filter_follows_a_moving_target_without_lag():
    p0 = np.array([0.6, -0.1, 0.4])
    ref = TargetReference(p0, np.eye(3), TargetConfig(), SHOULDER)
    slot = TargetSlot()
    vel = np.array([0.0, 0.1, 0.0])

    def targets(k):
        return (p0 + vel * k * H, None) if k % 20 == 0 else None  # 50 Hz stream

    p, v, _ = _run_filter(ref, slot, targets, 3000)
    k = np.arange(3000)
    error = np.linalg.norm(p - (p0 + np.outer(k * H, vel)), axis=1)
    assert error[1500:].max() < 1e-5
    np.testing.assert_allclose(v[-1], vel, atol=1e-6)


def _stream_that_stops(extrapolation: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 50 Hz point stream moving at 0.1 m/s along y for 1 s, then silent: the reference's
    positions (3000, 3), the last target and the direction."""
    cfg = TargetConfig(extrapolation=extrapolation)
    p0, direction = np.array([0.6, -0.1, 0.4]), np.array([0.0, 1.0, 0.0])
    ref, slot = TargetReference(p0, np.eye(3), cfg, SHOULDER), TargetSlot()
    last, positions = p0, np.empty((3000, 3))
    for k in range(3000):
        t = k * H
        if k % 20 == 0 and k <= 1000:
            last = p0 + 0.1 * t * direction
            slot.offer(t, t, "base_link", last)
        ref.advance(t, H, t, slot.latest())
        positions[k] = ref.sample(t).position
    return positions, last, direction


def test_a_stream_that_stops_is_not_run_past():
    """Between messages the target is extrapolated with its velocity (no lag in motion); a
    stream that ends is extrapolated for target_extrapolation only, then its last target is
    held: the reference stops within extrapolation x v + the braking distance v^2 / (2 a_max)
    past it and settles on it.  Extrapolating over the whole timeout (0.5 s) ran 55 mm past."""
    cfg = TargetConfig()
    positions, last, direction = _stream_that_stops(cfg.extrapolation)
    moving = positions[500:1000] - (positions[500] + 0.1 * H * np.arange(500)[:, None] * direction)
    assert np.abs(moving).max() < 1e-4  # 20 ms between messages: followed without lag
    braking = 0.1**2 / (2 * cfg.max_acceleration)
    overrun = float(((positions - last) @ direction).max())
    assert overrun <= cfg.extrapolation * 0.1 + braking + 1e-4
    np.testing.assert_allclose(positions[-1], last, atol=1e-6)
    whole_timeout, _, _ = _stream_that_stops(cfg.timeout)
    assert float(((whole_timeout - last) @ direction).max()) > 4 * overrun


def test_filter_out_of_reach_stale_and_leash():
    cfg = TargetConfig(timeout=0.1)
    p0 = np.array([0.6, -0.1, 0.4])
    ref = TargetReference(p0, np.eye(3), cfg, SHOULDER)
    slot = TargetSlot()
    far = SHOULDER + np.array([2.0, 0.0, 0.0])
    slot.offer(0.0, 0.0, "base_link", far)
    flags = ref.advance(0.0, H, 0.0, slot.latest())
    assert flags & TargetFlag.OUT_OF_REACH
    np.testing.assert_allclose(np.linalg.norm(ref.target_position - SHOULDER), cfg.reach_max)
    flags = ref.advance(H, H, 0.5, slot.latest())  # 0.5 s old > timeout
    assert flags & TargetFlag.STALE and not flags & TargetFlag.FRESH
    # an arm stuck at p0 while the reference ran 0.04 m ahead: the input stays on the leash
    slot.offer(1.0, 1.0, "base_link", p0 + np.array([-0.3, 0.0, 0.0]))
    for k in range(400):
        ref.advance(H * (k + 2), H, 1.0, slot.latest(), w_meas=p0)
    assert ref.flags & TargetFlag.LIMITED
    assert np.linalg.norm(ref.sample(H * 402).position - p0) <= cfg.leash + 1e-9


def test_filter_angular_leash_holds_the_orientation_near_the_arm():
    """An arm whose orientation is stuck at R0 while the target turns 1 rad away: the
    reference turns up to the angular leash and waits there (limited)."""
    cfg = TargetConfig()
    p0 = np.array([0.6, -0.1, 0.4])
    ref = TargetReference(p0, np.eye(3), cfg, SHOULDER)
    slot = TargetSlot()
    turned = pin.exp3(np.array([0.0, 0.0, 1.0]))
    slot.offer(0.0, 0.0, "base_link", p0, pin.Quaternion(turned).coeffs())
    for k in range(3000):
        ref.advance(k * H, H, 0.0, slot.latest(), w_meas=p0, R_meas=np.eye(3))
    assert ref.flags & TargetFlag.LIMITED
    angle = np.linalg.norm(pin.log3(ref.orientation(3000 * H).rotation))
    assert 0.5 * cfg.angular_leash < angle <= cfg.angular_leash + 1e-6


def test_filter_samples_are_fresh_arrays_and_the_maps_match_pinocchio():
    """A sample handed out stays as it was after the next advance (the piece's state is
    updated in place); the compiled exp3 matches Pinocchio's; R_d after an advance is
    exp3(omega s + alpha s^2 / 2) R of the piece."""
    from foznn_planner.core._target_kernels import exp3_into

    rng = np.random.default_rng(4)
    out = np.zeros((3, 3))
    for angle in (0.0, 1e-9, 1e-5, 1e-4, 1e-3, 0.3, 2.0, math.pi):
        x = rng.normal(size=3)
        x *= angle / np.linalg.norm(x)
        exp3_into(x, out)
        np.testing.assert_allclose(out, pin.exp3(x), rtol=0, atol=1e-15)
    ref = TargetReference([0.6, 0.0, 0.4], np.eye(3), TargetConfig(), SHOULDER)
    slot = TargetSlot()
    slot.offer(0.0, 0.0, "base_link", [0.5, 0.1, 0.45], [0.1, 0.0, 0.0, 0.995])
    for k in range(20):
        ref.advance(k * H, H, k * H, slot.latest())
    s, o = ref.sample(20 * H), ref.orientation(20 * H)
    kept = [a.copy() for a in (*s, *o)]
    ref.advance(20 * H, H, 20 * H, slot.latest())
    for a, b in zip((*s, *o), kept, strict=True):
        assert np.array_equal(a, b)
    start, later = ref.orientation(20 * H), ref.orientation(20.5 * H)
    w, alpha = start.angular_velocity, start.angular_acceleration
    dt = 0.5 * H
    expected = pin.exp3(w * dt + 0.5 * dt * dt * alpha) @ start.rotation
    np.testing.assert_allclose(later.rotation, expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(later.angular_velocity, w + dt * alpha, rtol=0, atol=1e-15)


# ---------------------------------------------------------------- pose task
class _SpinRef:
    """R_d(t) = exp3(w t) R0 (constant angular velocity: exactly consistent)."""

    def __init__(self, R0, w):
        self.R0, self.w = R0, np.asarray(w)

    def orientation(self, t):
        return OrientationSample(pin.exp3(self.w * t) @ self.R0, self.w, np.zeros(3))


def test_pose_rows_and_rates_against_finite_differences(kin):
    q = Q0 + 0.1
    fp = kin.evaluate_pass(q)
    R0 = pin.exp3(np.array([0.05, 0.02, -0.03])) @ fp.rotation
    path = CirclePath(fp.position + 0.01, 0.1, 5.0)
    problem = PoseMotionTVQP.from_reference(
        kin, path, _SpinRef(R0, [0.1, -0.2, 0.15]), q, task_gain=50.0
    )
    assert (problem.n, problem.m, problem.l) == (7, 6, 14)
    y = np.random.default_rng(0).normal(size=7) * 0.3
    problem.set_measurement(0.3, q, y)
    t, eps = 0.5, 1e-6
    data = problem.data(t)
    pin.computeJointJacobians(kin.model, kin._data, problem.theta_at(t))
    J = pin.getFrameJacobian(
        kin.model, kin._data, kin.model.getFrameId(kin.flange_frame), pin.LOCAL_WORLD_ALIGNED
    )
    np.testing.assert_allclose(data.A, J, atol=1e-12)
    rates = problem.rates(t, y)
    plus, minus = problem.data(t + eps), problem.data(t - eps)
    for name in ("A", "b", "p"):
        fd = (getattr(plus, name) - getattr(minus, name)) / (2 * eps)
        np.testing.assert_allclose(getattr(rates, name), fd, atol=2e-7, err_msg=name)


def test_angular_jacobian_dot_against_finite_differences(kin):
    q = Q0 + np.linspace(-0.2, 0.3, 7)
    y = np.linspace(0.4, -0.3, 7)
    fp = kin.evaluate_pass(q)
    fp.jacobian_dot(y)
    analytic = fp.angular_jacobian_dot(y)
    eps = 1e-6
    fd = (
        kin.evaluate_pass(q + eps * y).motion[3:] - kin.evaluate_pass(q - eps * y).motion[3:]
    ) / (2 * eps)
    np.testing.assert_allclose(analytic, fd, atol=1e-8)


# ---------------------------------------------------------------- the planner
def _planner(kind: str = "position", **target) -> tuple[Planner, KinematicPlant]:
    config = PlannerConfig(
        path=PathConfig(kind="target"),
        task=TaskConfig(kind=kind, task_gain=200.0, latency_compensation=False),
        safety=SafetyConfig(state_timeout=1.0),
        target=TargetConfig(**target),
        noise="none",
    )
    return Planner(config), KinematicPlant(ROS_INITIAL_POSE, config.period)


def test_planner_follows_a_moving_point_and_rejects_bad_messages():
    planner, plant = _planner()
    p0 = None
    vel = np.array([0.0, 0.1, 0.0])
    errors = []
    for k in range(2500):
        t = plant.t
        if p0 is not None and k % 20 == 0:
            planner.targets.offer(t, t, "base_link", p0 + vel * t)
            planner.targets.offer(t, t, "base_link", [math.nan, 0.0, 0.0])
            planner.targets.offer(t, t, "tool0", p0)
        out = planner.step(t, plant.theta)
        if p0 is None:
            p0 = out.flange_actual.copy()
        assert np.isfinite(out.velocities).all() and out.commanded
        plant.step(out.velocities)
        if k >= 1500:
            errors.append(np.linalg.norm(out.flange_actual - (p0 + vel * t)))
    assert max(errors) < 1e-3
    assert out.status[Status.TARGETS_REJECTED] == 2 * len(range(20, 2500, 20))
    assert int(out.status[Status.TARGET_FLAGS]) & TargetFlag.FRESH
    assert out.status[Status.TARGET_STAMP] == pytest.approx(2.48)


def test_planner_out_of_reach_target_is_approached_without_a_fault():
    planner, plant = _planner()
    planner.step(plant.t, plant.theta)
    planner.targets.offer(plant.t, plant.t, "base_link", [1.5, -0.113, 0.33])
    for _ in range(4000):
        out = planner.step(plant.t, plant.theta)
        plant.step(out.velocities)
    assert out.commanded and out.reason in ("ok", "clamped")
    assert int(out.status[Status.TARGET_FLAGS]) & TargetFlag.OUT_OF_REACH
    assert "out_of_reach" in out.detail
    reach = np.linalg.norm(out.flange_actual - SHOULDER)
    assert reach == pytest.approx(TargetConfig().reach_max, abs=1e-3)


def test_planner_pose_task_follows_a_rotating_target():
    planner, plant = _planner("pose")
    kin = ArmKinematics()
    p0, R0 = kin.flange_position(Q0), kin.flange_rotation(Q0)
    stream = target_stream(
        "circle", p0, R0, speed=0.1, angular_speed=0.2, axis=(0.3, 0.3, 0.9), duration=3.0
    )
    rows, i = stream, 0
    worst = 0.0
    for k in range(3000):
        t = plant.t
        while i < len(rows) and rows[i, 0] <= t + 1e-12:
            planner.targets.offer(t, rows[i, 0], "base_link", rows[i, 1:4], rows[i, 4:8])
            i += 1
        tau, q = planner.tau, plant.theta.copy()
        out = planner.step(t, plant.theta)
        plant.step(out.velocities)
        if k % 500 == 250:  # the status's error: R(q) from the tick's pass, as Pinocchio's
            R_d = planner.problem.desired_orientation(tau).rotation
            expected = np.linalg.norm(pin.log3(R_d @ kin.flange_rotation(q).T))
            assert out.status[Status.ORIENTATION_ERROR] == pytest.approx(expected, abs=1e-10)
        if k > 1000:
            worst = max(worst, out.status[Status.ORIENTATION_ERROR])
            R_t = quaternion_matrix(rows[i - 1, 4:8])
            lag = np.linalg.norm(pin.log3(R_t @ kin.flange_rotation(plant.theta).T))
            assert lag < 0.02  # within one stream sample of the target
    assert worst < 1e-4
    assert isinstance(planner.problem, PoseMotionTVQP)
    if _kernels.AVAILABLE:  # the piece's pose sampled inside the compiled call
        assert planner.problem._compiled_path.kind == PIECE_POSE
        assert not planner.problem._step_orients


@pytest.mark.parametrize(
    ("jump", "turn"), [(0.2, 0.0), (0.1, 0.5)], ids=["0.2 m out of reach", "0.1 m and 0.5 rad"]
)
def test_planner_pose_task_reaches_a_jumping_target_it_cannot_follow_at_once(jump, turn):
    """A pose target jumps (the filter moves the reference at up to 0.25 m/s, faster than the
    joint velocity bounds let the arm move with its orientation held): the QP is infeasible for
    a while, the recovery's least squares moves the arm as fast as the bounds allow, and the
    arm reaches the target (the one projected onto the workspace shell when out of reach)
    without a tracking fault.  Before the relaxed recovery the network's last state was kept,
    the command froze, the arm drifted off and the fault latched at 0.1 m."""
    planner, plant = _planner("pose")
    kin = ArmKinematics()
    p0, R0 = kin.flange_position(Q0), kin.flange_rotation(Q0)
    goal = p0 + np.array([jump, 0.0, 0.0])
    R_goal = pin.exp3(turn * np.array([0.0, 0.6, 0.8])) @ R0
    quaternion = pin.Quaternion(R_goal).coeffs()
    reasons, recovered, worst = set(), 0, 0.0
    for k in range(4000):
        t = plant.t
        if k % 20 == 0:
            at_goal = k >= 500
            planner.targets.offer(
                t, t, "base_link", goal if at_goal else p0, quaternion if at_goal else
                pin.Quaternion(R0).coeffs()
            )  # fmt: skip
        out = planner.step(t, plant.theta)
        plant.step(out.velocities)
        reasons.add(out.reason)
        recovered += out.status[Status.RECOVERED] > 0.0
        worst = max(worst, out.status[Status.TRACKING_ERROR])
        assert np.abs(out.velocities).max() <= 0.65 + 1e-12
    assert "tracking_fault" not in reasons and recovered > 50, (reasons, recovered)
    assert worst < 0.05  # the leash keeps the reference near the arm meanwhile
    reached = planner.desired().position  # the reference, settled on the (projected) target
    assert np.linalg.norm(kin.flange_position(plant.theta) - reached) < 1e-6
    assert out.status[Status.ORIENTATION_ERROR] < 1e-6
    if jump > 0.15:
        assert int(out.status[Status.TARGET_FLAGS]) & TargetFlag.OUT_OF_REACH
    else:
        assert np.linalg.norm(reached - goal) < 1e-9


# ---------------------------------------------------------------- streams
def test_shapes_start_at_p0_and_round_trip_csv(tmp_path):
    p0 = np.array([0.6, -0.1, 0.4])
    for shape in SHAPES:
        rows = target_stream(shape, p0, np.eye(3), angular_speed=0.2, duration=2.0)
        np.testing.assert_allclose(rows[0, 1:4], p0, atol=1e-12)
        path = tmp_path / f"{shape}.csv"
        write_stream_csv(str(path), rows)
        np.testing.assert_allclose(read_stream_csv(str(path)), rows, atol=1e-8)
    circle = target_stream("circle", p0, speed=0.1, rate=100.0)
    speed = np.linalg.norm(np.diff(circle[:, 1:4], axis=0), axis=1) * 100.0
    np.testing.assert_allclose(speed, 0.1, rtol=1e-3)
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x,y,z\n0,1,2\n")
    with pytest.raises(ValueError):
        read_stream_csv(str(bad))


def test_experiment_replays_a_stream(tmp_path):
    from foznn_planner.experiments import rizon

    kin = ArmKinematics()
    p0 = kin.flange_position(Q0)
    rows = target_stream("steps", p0, size=0.1, duration=1.5, hold=0.5)
    path = tmp_path / "steps.csv"
    write_stream_csv(str(path), rows)
    args = rizon.argparse.ArgumentParser()
    rizon.add_arguments(args)
    ns = args.parse_args(["--out", str(tmp_path), "--path", "stream", "--stream", str(path)])
    spec = rizon.spec_from_args(ns)
    assert spec.duration == pytest.approx(1.5)
    summary = rizon.run_rizon(spec).summary
    assert summary["max_jump_overshoot_m"] < 1e-3
    assert summary["max_desired_acceleration_m_s2"] <= TargetConfig().max_acceleration + 1e-9
    assert summary["min_velocity_margin_rad_s"] >= 0.0
    bad = args.parse_args(["--out", str(tmp_path), "--path", "stream"])
    with pytest.raises(ValueError):
        rizon.spec_from_args(bad)


def test_task_kind_is_structural():
    from dataclasses import replace

    planner, plant = _planner()
    planner.step(plant.t, plant.theta)
    pose = replace(planner.config, task=replace(planner.config.task, kind="pose"))
    with pytest.raises(ValueError, match="task is structural"):
        planner.reconfigure(pose)
    # the target filter's bounds are not: applied at the next tick, the state kept
    slower = replace(planner.config, target=TargetConfig(max_velocity=0.05))
    planner.reconfigure(slower)
    planner.targets.offer(plant.t, plant.t, "base_link", [0.6, -0.113, 0.33])
    speeds = []
    for _ in range(500):
        out = planner.step(plant.t, plant.theta)
        plant.step(out.velocities)
        speeds.append(np.linalg.norm(planner.desired().velocity))
    assert max(speeds) <= 0.05 + 1e-12 and max(speeds) > 0.04


def test_foznn_target_writes_its_stream_without_ros(tmp_path):
    from foznn_planner import target_publisher

    path = tmp_path / "pose.csv"
    argv = ["--shape", "eight", "--pose", "--angular-speed", "0.2", "--duration", "2"]
    assert target_publisher.main([*argv, "--write", str(path)]) == 0
    rows = read_stream_csv(str(path))
    assert rows.shape == (101, 8)
    np.testing.assert_allclose(rows[0, 1:4], ArmKinematics().flange_position(Q0), atol=1e-8)
    assert target_publisher.main(["--rate", "0", "--write", str(path)]) == 2


@pytest.mark.parametrize("kind", ["position", "pose"])
def test_the_one_call_tick_follows_a_target_as_the_python_tick_does(kind, faulty_reading):
    """A live target's tick as one compiled call (Planner._tick_in_one_call: the planner's
    part, the orientation error, the reference's advance and the measurement-and-step in
    ``planner_target_tick``) gives every output of the Python tick to the last bit, through
    a jump the arm cannot follow at once (recoveries), a bad message, and the tick's faults:
    a NaN reading, an implausible jump, a non-finite solver state, a stale state, a clock
    that goes back and a late tick (the arm ran on with the last command)."""
    config = _planner(kind)[0].config
    planners = [  # (a clock that stands still: no compute-time deadline misses)
        (Planner(config, clock=lambda: 0.0), KinematicPlant(ROS_INITIAL_POSE, config.period))
        for _ in range(2)
    ]
    planners[1][0]._tick_in_one_call = lambda *args: False  # the Python tick
    kin = ArmKinematics()
    p0, R0 = kin.flange_position(Q0), kin.flange_rotation(Q0)
    quaternion = pin.Quaternion(pin.exp3(0.4 * np.array([0.0, 0.6, 0.8])) @ R0).coeffs()
    step_time = int(Status.STEP_TIME)
    for k in range(1500):
        outs = []
        for planner, plant in planners:
            t = plant.t
            if k % 20 == 0:
                goal = p0 + (np.array([0.15, 0.0, 0.0]) if k >= 400 else 0.0)
                q = quaternion if kind == "pose" and k >= 400 else pin.Quaternion(R0).coeffs()
                planner.targets.offer(t, t, "base_link", goal, q if kind == "pose" else None)
                if k == 600:
                    planner.targets.offer(t, t, "base_link", [math.nan, 0.0, 0.0])
            q, t, age = faulty_reading(planner, plant, k, 700, plant.theta.copy(), t, 0.0)
            out = planner.step(t, q, None, age)
            plant.step(out.velocities)
            outs.append(out)
        a, b = outs
        assert (a.reason, a.detail) == (b.reason, b.detail), k
        for name in ("velocities", "positions", "flange_desired", "flange_actual"):
            assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), (k, name)
        sa, sb = a.status.copy(), b.status.copy()
        sa[step_time] = sb[step_time] = 0.0
        assert np.array_equal(sa, sb, equal_nan=True), k
    fast = planners[0][0]
    # the command history (the one call records in its kernel): the same ring
    ring_a, ring_b = (p[0]._history.compiled_operands() for p in planners)
    for i in (0, 1, 3):  # times, commands, the newest index
        assert np.array_equal(ring_a[i], ring_b[i]), i
    if _kernels.AVAILABLE:  # with numba: the whole tick in one call
        assert fast._target_tick is not None
        assert fast.solver._measured_call is None  # (not the solver's own call)
