# SPDX-License-Identifier: Apache-2.0
"""The sim_bridge node as a subprocess, driven by an in-process fake planner (launch-free)."""

from __future__ import annotations

import math
import re
import signal

import numpy as np
import pytest

from foznn_planner.harness import isolated_env, random_domain_id, start_sim_bridge
from sim_bridge.simulator import INITIAL_POSE
from sim_bridge.testing import FakePlanner

pytestmark = pytest.mark.ros

VELOCITY = [0.2, -0.1, 0.1, 0.2, -0.2, 0.3, 0.5]


def stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def test_lockstep_one_period_per_command_and_bad_commands_never_step(tmp_path):
    domain = random_domain_id()
    bad_sent = {"n": 0}

    def command(state):
        k = round(stamp(state) / 1e-3)
        if k == 100 and bad_sent["n"] == 0:  # a burst of bad commands at step 100
            bad_sent["n"] = 3
            return None
        return VELOCITY

    with (
        start_sim_bridge(
            {"pacing": "lockstep", "log_enabled": False}, env=isolated_env(domain), cwd=tmp_path
        ) as bridge,
        FakePlanner(domain, command) as planner,
    ):
        assert planner.wait_for_bridge(), bridge.output()
        assert planner.spin_until(lambda: bad_sent["n"] == 3, 20.0), bridge.output()
        for bad in ([math.nan] * 7, [0.1] * 6, [math.inf] + [0.0] * 6):
            planner.send(bad)
        planner.spin_for(0.5)  # no step may happen: the bad commands are rejected
        stamps_before = {stamp(m) for _, m in planner.states}
        assert max(stamps_before) == pytest.approx(0.1, abs=1e-9)
        planner.send(VELOCITY)  # resume
        assert planner.spin_until(lambda: stamp(planner.states[-1][1]) >= 0.3, 20.0)
        rc = bridge.stop(sig=signal.SIGINT)
        out = bridge.output()
    assert rc == 0, out
    stamps = np.array(sorted({round(stamp(m) * 1e3) for _, m in planner.states}))
    # one control period per good command: consecutive stamps 1 ms apart (duplicates are re-sends)
    assert stamps[0] == 0 and (np.diff(stamps) == 1).mean() > 0.9
    last = planner.states[-1][1]
    assert list(last.name) == [f"joint{i}" for i in range(1, 8)]
    assert len(last.position) == len(last.velocity) == len(last.effort) == 7
    moved = np.array(last.position) - np.array(INITIAL_POSE)
    expected = np.array(VELOCITY) * stamp(last)
    # each joint moved its own command's way, by its share after the Menagerie servo's lag
    # (0.80-1.00 of the integrated command at 0.3 s): a swapped, scaled or sign-flipped joint
    # falls outside
    ratio = moved / expected
    assert np.all((ratio > 0.7) & (ratio < 1.05)), ratio
    assert abs(last.effort[1]) > 10.0  # gravity is held by real torque
    rejected = re.findall(r"rejected command", out)
    assert len(rejected) == 1, out  # throttled to one line per second
    assert "real-time factor" in out


def _spin_simulated(planner, seconds: float, timeout: float = 60.0) -> None:
    """Spin until the bridge's joint states advanced ``seconds`` of simulation time (a loaded
    machine runs the real-time bridge slower than the wall clock); fails after ``timeout``."""
    start = stamp(planner.states[-1][1])
    assert planner.spin_until(lambda: stamp(planner.states[-1][1]) >= start + seconds, timeout)


def test_realtime_rate_hold_on_timeout_resume_and_description(realtime_bridge_on_fake_planner):
    phase = {"send": True}

    def command(state):
        return VELOCITY if phase["send"] else None

    with realtime_bridge_on_fake_planner(command) as (bridge, planner):
        _spin_simulated(planner, 0.6)
        moving = [m for _, m in planner.states]
        phase["send"] = False
        # the servo brings J1 to rest in ~0.7 s after the timeout; 2 s: with both cores busy it
        # was still settling (0.65 mrad in the last 50 states) after 1.3 s once
        _spin_simulated(planner, 2.0)
        held = [m for _, m in planner.states[-50:]]
        phase["send"] = True
        resume_at = len(planner.states)
        _spin_simulated(planner, 0.6)
        resumed = [m for _, m in planner.states[resume_at:]]
        assert planner.spin_until(lambda: planner.description is not None, 30.0)
        rc = bridge.stop(sig=signal.SIGTERM)
        out = bridge.output()
    assert rc == 0, out

    def off_command(m) -> float:  # |joint velocity - the command|_inf [rad/s]
        return float(np.abs(np.array(m.velocity) - VELOCITY).max())

    # moving at the command, in the phase that sends it and again after the resume: some
    # state of each phase (a loaded test process may stall its answers late in a phase, and
    # the bridge then holds for a while: the last state alone can be a hold's)
    assert min(off_command(m) for m in moving) < 0.05, off_command(moving[-1])
    assert np.abs(np.array(held[-1].velocity)).max() < 5e-3
    np.testing.assert_allclose(held[0].position, held[-1].position, atol=5e-4)
    assert min(off_command(m) for m in resumed) < 0.05, off_command(resumed[-1])
    # one hold between the move and the resume: up to the next "moving" (a loaded test
    # process may also stall its answers in the resumed phase: a second hold, the same
    # behaviour, seen under load_cores)
    first = out.index("command received: moving")
    resume = out.index("command received: moving", first + 1)
    assert out[first:resume].count("holding position") == 1, out
    assert planner.description is not None and '<robot name="rizon4"' in planner.description
    # ~1 kHz: stamps of received states are 1 ms apart (best effort may drop some)
    times = np.array([stamp(m) for _, m in planner.states])
    steps = np.diff(times)
    assert np.median(steps) == pytest.approx(1e-3, abs=1e-9)
    # real time: the simulation never runs ahead of the wall clock (a bridge stepping as fast
    # as it can would); load only slows it down, so no lower bound on the rate
    wall = np.array([t for t, _ in planner.states])
    factor = (times[-1] - times[0]) / (wall[-1] - wall[0])
    assert factor < 1.1, factor


#: (parameters, the name the error must give) of the bad starts below
BAD_PARAMETERS = [
    ({"pacing": "fast"}, "pacing"),
    ({"timestep": 0.5}, "timestep"),
    ({"kp": [1.0, 2.0]}, "kp"),
    ({"publish_rate": 300.0}, "publish_rate"),
    ({"initial_pose": [0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0]}, "initial_pose"),
    ({"log_dir": "/proc/no_such_dir"}, "log_dir"),
]


@pytest.fixture(scope="module")
def bad_parameter_runs(tmp_path_factory) -> dict[str, tuple[int | None, str]]:
    """Each bad start of :data:`BAD_PARAMETERS`, run up front two at a time (each a bridge
    that exits during its start-up, in a directory of its own): name -> (exit code, output)."""
    from concurrent.futures import ThreadPoolExecutor

    def run(params: dict, name: str) -> tuple[int | None, str]:
        cwd = tmp_path_factory.mktemp(name)
        with start_sim_bridge(params, env=isolated_env(random_domain_id()), cwd=cwd) as bridge:
            rc = bridge.wait(30.0)
            return rc, bridge.output()

    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {name: pool.submit(run, params, name) for params, name in BAD_PARAMETERS}
        return {name: future.result() for name, future in futures.items()}


@pytest.mark.parametrize(("params", "name"), BAD_PARAMETERS)
def test_bad_parameter_gives_clear_error_and_nonzero_exit(bad_parameter_runs, params, name):
    rc, out = bad_parameter_runs[name]
    assert rc == 2, out
    assert f"parameter '{name}'" in out, out


def test_params_file_is_honoured(tmp_path):
    config = tmp_path / "bridge.yaml"
    config.write_text(
        "sim_bridge:\n  ros__parameters:\n    publish_rate: 500\n"
        "    duration: 0.2\n    log_enabled: false\n    command_timeout: 7\n"
    )
    with start_sim_bridge(
        None, env=isolated_env(random_domain_id()), cwd=tmp_path, params_file=config
    ) as bridge:
        rc = bridge.wait(30.0)
        out = bridge.output()
    assert rc == 0, out  # integer values for doubles are accepted; duration stops the run
    assert "200 steps" in out, out
    bad = tmp_path / "bad.yaml"
    bad.write_text("sim_bridge:\n  ros__parameters:\n    kv: [1.0, 2.0, 3.0]\n")
    with start_sim_bridge(
        None, env=isolated_env(random_domain_id()), cwd=tmp_path / "b", params_file=bad
    ) as bridge:
        rc = bridge.wait(30.0)
        out = bridge.output()
    assert rc == 2 and "parameter 'kv'" in out, out


def _closed_loop_run(tmp_path, steps: int) -> tuple[dict[int, tuple[float, ...]], np.ndarray]:
    """Lockstep run with a joint-space P controller as the planner: (positions + efforts by
    stamp [ms], the target [rad])."""
    domain = random_domain_id()
    target = np.array(INITIAL_POSE) + np.array([0.2, -0.1, 0.1, 0.2, -0.2, 0.1, 0.3])

    def command(state):
        return list(np.clip(2.0 * (target - np.array(state.position)), -0.5, 0.5))

    with (
        start_sim_bridge(
            {"pacing": "lockstep", "log_enabled": False}, env=isolated_env(domain), cwd=tmp_path
        ) as bridge,
        FakePlanner(domain, command, publish_planner_topics=False) as planner,
    ):
        assert planner.wait_for_bridge(), bridge.output()
        assert planner.spin_until(lambda: len(planner.sent) >= steps, 60.0), bridge.output()
        bridge.stop(sig=signal.SIGINT)
    states = {
        round(stamp(m) * 1e3): tuple(m.position) + tuple(m.effort) for _, m in planner.states
    }
    return {k: v for k, v in states.items() if k <= steps - 1}, target


def test_lockstep_closed_loop_is_deterministic_and_converges(tmp_path):
    first, target = _closed_loop_run(tmp_path / "a", 1500)
    second, _ = _closed_loop_run(tmp_path / "b", 1500)
    assert sorted(first) == list(range(1500))
    assert first == second  # bit-identical states, step by step
    final = np.array(first[1499][:7])
    assert np.abs(final - target).max() < 0.02  # the P loop through ROS and the physics
