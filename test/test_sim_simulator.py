# SPDX-License-Identifier: Apache-2.0
"""The MuJoCo arm alone: velocity tracking, hold, limits, bad commands, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from sim_bridge.simulator import EFFORT_LIMITS, SimConfig, Simulator

STEP_COMMAND = np.array([0.3, -0.3, 0.5, 0.3, 0.6, -0.6, 1.0])  # rad/s


@pytest.fixture(scope="module")
def sim(simulator) -> Simulator:
    return simulator()


def run(sim: Simulator, command: np.ndarray | None, periods: int):
    states = []
    for _ in range(periods):
        if command is not None:
            sim.apply_command(command)
        states.append(sim.step_control_period())
    return states


def test_velocity_step_is_tracked_within_documented_error_and_settling_time(sim):
    """Documented (docs/sim_bridge.md): 5 % settling <= 0.8 s (J1, the slowest, ~0.7 s);
    after 1 s |v - v_cmd| < 0.01 rad/s and |q_ref - q| < 5 mrad on every joint."""
    sim.reset()
    states = run(sim, STEP_COMMAND, 1500)
    velocities = np.array([s.velocities for s in states])
    outside = np.abs(velocities - STEP_COMMAND) > 0.05 * np.abs(STEP_COMMAND)
    settling = np.array([(np.nonzero(outside[:, j])[0].max() + 1) * 1e-3 for j in range(7)])
    assert (settling <= 0.8).all(), settling
    assert settling.max() > 0.05  # the physics is not an ideal integrator
    assert np.abs(velocities[1000:] - STEP_COMMAND).max() < 0.01
    assert np.abs(sim.position_reference - sim.true_positions()).max() < 5e-3
    # the reference is the integral of the command
    expected = np.array(sim.config.initial_pose) + 1.5 * STEP_COMMAND
    np.testing.assert_allclose(sim.position_reference, expected, atol=1e-9)
    assert not states[-1].holding and states[-1].time == pytest.approx(1.5)


def test_hold_under_gravity_without_any_command(sim):
    sim.reset()
    start = sim.true_positions()
    states = run(sim, None, 2000)
    assert all(s.holding for s in states)
    assert np.abs(sim.true_positions() - start).max() < 1e-6
    # gravity is real: the hold needs tens of N m on joint 2 (gravity compensation)
    assert abs(states[-1].efforts[1]) > 20.0


def test_timeout_holds_logs_once_and_resumes(sim):
    sim.reset()
    run(sim, STEP_COMMAND * 0.2, 300)  # moving
    assert not sim.holding
    timeout_periods = round(sim.config.command_timeout / sim.config.control_period)
    states = run(sim, None, timeout_periods)
    assert not states[-1].holding  # still within the timeout: keeps the last command
    states = run(sim, None, 800)
    assert states[0].holding and sim.hold_events == 1
    frozen = sim.position_reference
    states = run(sim, None, 200)
    np.testing.assert_array_equal(sim.position_reference, frozen)
    assert np.abs(states[-1].velocities).max() < 1e-3
    assert np.abs(sim.true_positions() - frozen).max() < 1e-3
    assert sim.hold_events == 1  # one event, not one per period
    states = run(sim, STEP_COMMAND * 0.2, 1)
    assert not states[0].holding


def test_commands_past_the_limits_stop_at_the_limits_with_bounded_torque(sim):
    sim.reset()
    command = np.array([0.0, -2.0, 0.0, 2.0, 0.0, 0.0, 0.0])
    states = run(sim, command, 3000)
    positions = np.array([s.positions for s in states])
    efforts = np.array([s.efforts for s in states])
    # arriving at 2 rad/s the arm overshoots the (soft) limit by < 0.02 rad, then settles on it
    tol = 0.02
    assert (positions >= sim.lower_limits - tol).all()
    assert (positions <= sim.upper_limits + tol).all()
    assert positions[-1, 1] == pytest.approx(sim.lower_limits[1], abs=1e-3)
    assert positions[-1, 3] == pytest.approx(sim.upper_limits[3], abs=1e-3)
    assert (np.abs(efforts) <= np.array(EFFORT_LIMITS) + 1e-9).all()
    assert np.abs(efforts[:, 1]).max() > 0.9 * EFFORT_LIMITS[1]  # it did push


def test_effort_limit_binds_gravity_wins_over_a_weak_arm():
    sim = Simulator(SimConfig(effort_limits=(10.0,) * 7))
    states = run(sim, None, 500)
    efforts = np.array([s.efforts for s in states])
    assert (np.abs(efforts) <= 10.0 + 1e-9).all()
    assert abs(efforts[-1, 1]) == pytest.approx(10.0)
    assert sim.true_positions()[1] < sim.config.initial_pose[1] - 0.3  # the arm sags


@pytest.mark.parametrize(
    "bad",
    [
        [np.nan, 0, 0, 0, 0, 0, 0],
        [0, 0, np.inf, 0, 0, 0, 0],
        [0.1] * 6,
        [0.1] * 8,
        ["a"] * 7,
        None,
    ],
)
def test_bad_commands_are_rejected_and_never_touch_the_physics(bad):
    sim, reference = Simulator(), Simulator()
    run(sim, STEP_COMMAND, 10)
    run(reference, STEP_COMMAND, 10)
    with pytest.raises(ValueError):
        sim.apply_command(bad)
    a, b = sim.step_control_period(), reference.step_control_period()
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.velocities, b.velocities)


def test_determinism_with_noise_and_reset():
    config = SimConfig(sensor_noise_std=1e-3, seed=7)
    first, second = Simulator(config), Simulator(config)
    a = run(first, STEP_COMMAND, 200)
    b = run(second, STEP_COMMAND, 200)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.positions, y.positions)
        np.testing.assert_array_equal(x.efforts, y.efforts)
    first.reset()
    c = run(first, STEP_COMMAND, 200)
    np.testing.assert_array_equal(a[-1].positions, c[-1].positions)
    # the noise is there, with the configured size
    noise = np.array([s.positions for s in a]) - np.array(
        [s.positions for s in run(Simulator(), STEP_COMMAND, 200)]
    )
    assert 0.5e-3 < noise.std() < 2e-3


def test_command_latency_delays_the_command():
    sim = Simulator(SimConfig(command_latency_steps=5))
    states = []
    for _ in range(5):
        sim.apply_command(STEP_COMMAND)
        states.append(sim.step_control_period())
    assert all(s.holding for s in states)
    np.testing.assert_allclose(sim.position_reference, sim.config.initial_pose, atol=0)
    sim.apply_command(STEP_COMMAND)
    assert not sim.step_control_period().holding


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"timestep": 0.0}, "timestep"),
        ({"control_period": 0.0007}, "control_period"),
        ({"kp": (1.0,) * 6}, "kp"),
        ({"kv": (-1.0,) * 7}, "kv"),
        ({"sensor_noise_std": -1.0}, "sensor_noise_std"),
        ({"command_latency_steps": -1}, "command_latency_steps"),
        ({"command_timeout": float("nan")}, "command_timeout"),
        ({"effort_limits": (0.0,) * 7}, "effort_limits"),
    ],
)
def test_bad_config_names_the_field(kwargs, name):
    with pytest.raises(ValueError, match=name):
        SimConfig(**kwargs)


def test_initial_pose_outside_limits_is_rejected():
    with pytest.raises(ValueError, match="initial_pose"):
        Simulator(SimConfig(initial_pose=(0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0)))


def test_flange_position_matches_the_fact_sheet_at_the_initial_pose():
    sim = Simulator()
    np.testing.assert_allclose(sim.flange_position(), (0.687, -0.113, 0.327), atol=1e-3)
    run(sim, None, 100)  # held: stays there
    np.testing.assert_allclose(sim.flange_position(), (0.687, -0.113, 0.327), atol=1e-3)


def test_the_compiled_servo_substep_is_the_numpy_expressions_bit_for_bit():
    """Simulator's per-substep servo input (``_servo_substep``: reference integration, the
    joint-limit clip that zeroes v_ref, the PD torque) against the numpy expressions it
    replaced, on random states with joints driven past both limits."""
    from sim_bridge.simulator import _servo_substep

    rng = np.random.default_rng(11)
    lower, upper = -np.linspace(1.0, 3.0, 7), np.linspace(1.5, 2.5, 7)
    kp, kv = rng.uniform(10, 700, 7), rng.uniform(5, 150, 7)
    qpos, qvel = rng.normal(size=9), rng.normal(size=9)  # (MjData-like: more entries)
    q_index, v_index = np.arange(1, 8, dtype=np.intp), np.arange(2, 9, dtype=np.intp)
    for k in range(300):
        q_ref = rng.uniform(lower - 0.2, upper + 0.2) if k % 3 else rng.uniform(lower, upper)
        v_ref = rng.normal(scale=50.0, size=7)
        h = float(rng.choice([5e-4, 1e-3, 0.3]))
        want_q, want_v = q_ref.copy(), v_ref.copy()
        want_q += h * want_v
        low, high = want_q < lower, want_q > upper
        if low.any() or high.any():
            np.clip(want_q, lower, upper, out=want_q)
            want_v[low | high] = 0.0
        want_ctrl = kp * (want_q - qpos[q_index]) + kv * (want_v - qvel[v_index])
        ctrl = np.full(7, np.nan)
        _servo_substep(q_ref, v_ref, h, lower, upper, qpos, qvel, q_index, v_index, kp, kv, ctrl)
        np.testing.assert_array_equal(q_ref, want_q)
        np.testing.assert_array_equal(v_ref, want_v)
        np.testing.assert_array_equal(ctrl, want_ctrl)
