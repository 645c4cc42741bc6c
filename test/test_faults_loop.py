# SPDX-License-Identifier: Apache-2.0
"""Faults of the closed loop planner + sim_bridge (both as subprocesses, realtime pacing, the
planner on simulation time as documented): kill a peer mid-run, restart it, stop both with
SIGINT / SIGTERM.  Checked: the survivor holds (zero velocity / position hold), the MCAP log
stays readable with ``rosbags`` and holds every command the bridge received, the restarted peer
resumes control, and a clean stop leaves a final zero command and a complete log.
"""

from __future__ import annotations

import math
import re
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from rclpy.qos import qos_profile_sensor_data
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectoryPoint

from foznn_planner import interfaces
from foznn_planner.harness import (
    RosClient,
    isolated_env,
    random_domain_id,
    start_planner,
    start_sim_bridge,
    wait_until,
)
from sim_bridge.mcap_log import recover

pytestmark = [pytest.mark.ros, pytest.mark.slow]
#: the logged (fully-qualified) names of the joint states and the commands
STATES = interfaces.resolve(interfaces.JOINT_STATES_TOPIC)
COMMANDS = interfaces.resolve(interfaces.COMMAND_TOPIC)

T, CMD, ERR = (
    interfaces.status_index("t"),
    interfaces.status_index("commanded"),
    interfaces.status_index("tracking_error"),
)
PLANNER = {
    "use_sim_time": True,
    "path_period": 4.0,
    "path_size": 0.03,
    "path_cycles": 0,
    "task_gain": 5.0,
}
BRIDGE = {"pacing": "realtime", "command_timeout": 0.1, "log_dir": "runs"}
VMAX = 0.65


class Loop:
    """A test client on the loop's domain: commands, status and joint states with receive
    times (perf_counter)."""

    def __init__(self, domain: int) -> None:
        self.env = isolated_env(domain)
        self.domain = domain
        self.ros = RosClient(self.env)
        self.commands = self.ros.subscribe(interfaces.COMMAND_TOPIC, JointTrajectoryPoint)
        self.status = self.ros.subscribe(interfaces.STATUS_TOPIC, Float64MultiArray)
        self.states = self.ros.subscribe(
            interfaces.JOINT_STATES_TOPIC, JointState, qos_profile_sensor_data
        )

    def since(self, queue, t0: float) -> list:
        return [m for m, t in queue.received() if t > t0]

    def wait_tracking(self, after: float, seconds: float = 0.5, timeout: float = 40.0) -> None:
        """Status commanded = 1 with planner time advanced by ``seconds`` since ``after``."""
        first: dict[str, float] = {}

        def ok(m) -> bool:
            if m.data[CMD] != 1.0 or self.status.times[-1] <= after:
                return False
            first.setdefault("t", m.data[T])
            return m.data[T] > first["t"] + seconds

        self.status.wait_for(ok, timeout)

    def check_commands(self) -> None:
        for m in self.commands.snapshot():
            assert len(m.velocities) == 7
            assert all(math.isfinite(v) and abs(v) <= VMAX + 1e-12 for v in m.velocities), m

    def close(self) -> None:
        self.ros.close()


def _read_log(path: Path) -> dict[str, list]:
    """Every message of a (complete or recovered) run log, deserialised, by topic."""
    out: dict[str, list] = {}
    with AnyReader([path]) as reader:
        for connection, _, raw in reader.messages():
            out.setdefault(connection.topic, []).append(
                reader.deserialize(raw, connection.msgtype)
            )
    return out


def _summary(bridge_output: str) -> dict[str, int]:
    m = re.search(
        r"stopped: (\d+) steps.*commands (\d+) \((\d+) rejected\).*log (\d+) "
        r"messages, (\d+) errors",
        bridge_output,
    )
    assert m, bridge_output[-3000:]
    return dict(
        zip(
            ("steps", "commands", "rejected", "messages", "errors"),
            (int(g) for g in m.groups()),
            strict=True,
        )
    )


@pytest.fixture()
def loop():
    client = Loop(random_domain_id())
    yield client
    client.close()


@pytest.fixture(scope="module")
def bridge_kill_run(tmp_path_factory) -> dict:
    """The bridge-kill scenario, once for the module: SIGKILL the bridge mid-run, watch the
    planner for 1 s, start a new bridge, then SIGINT the planner and the bridge."""
    tmp_path = tmp_path_factory.mktemp("bridge_kill")
    loop = Loop(random_domain_id())
    bridge = start_sim_bridge(BRIDGE, env=isolated_env(loop.domain), cwd=tmp_path / "a")
    planner = start_planner(PLANNER, env=loop.env, log_path=tmp_path / "planner.log")
    second = None
    run: dict = {"loop": loop, "planner": planner, "tmp": tmp_path}
    try:
        loop.wait_tracking(0.0, 1.0)
        run["moving"] = list(loop.commands.latest().velocities)
        killed = time.perf_counter()
        bridge.stop(sig=signal.SIGKILL)
        time.sleep(1.0)
        run["after_kill"] = loop.since(loop.commands, killed)
        zeros = [
            t - killed for m, t in loop.commands.received() if t > killed and not any(m.velocities)
        ]
        run["zero_delay"] = zeros[0] if zeros else math.inf
        run["last_after_kill"] = loop.commands.latest()
        run["planner_alive"] = planner.running()
        [run["log_a"]] = bridge.logs()
        restarted = time.perf_counter()
        second = start_sim_bridge(BRIDGE, env=isolated_env(loop.domain), cwd=tmp_path / "b")
        try:
            loop.wait_tracking(restarted, 0.5)
            run["resumed"] = True
            run["error_after_restart"] = loop.status.latest().data[ERR]
        except TimeoutError:
            run["resumed"] = False
        run["code_p"] = planner.stop(sig=signal.SIGINT)
        time.sleep(0.3)
        run["code_b"] = second.stop(sig=signal.SIGINT)
        run["out_b"] = second.output()
        [run["log_b"]] = second.logs()
        run["final"] = loop.commands.latest()
        yield run
    finally:
        planner.stop()
        bridge.stop(sig=signal.SIGKILL)
        if second is not None:
            second.stop()
        loop.close()


def test_bridge_killed_planner_publishes_zero_within_its_timeout(bridge_kill_run):
    run = bridge_kill_run
    assert any(abs(v) > 1e-4 for v in run["moving"])
    last = run["last_after_kill"]
    assert last is not None and not any(last.velocities), (
        f"{len(run['after_kill'])} commands after the kill, last {list(last.velocities)}"
    )
    # the watchdog's wall-clock timeout is max(state_timeout, 0.2 s); margin for the load
    print(f"\nfirst zero command {run['zero_delay']:.3f} s after the bridge was killed")
    assert run["zero_delay"] < 0.6, run["zero_delay"]
    assert "no joint state for" in run["planner"].output()  # the watchdog's log line


def test_bridge_killed_planner_stays_up_and_the_log_is_recoverable(bridge_kill_run):
    run = bridge_kill_run
    assert run["planner_alive"], run["planner"].output()[-2000:]
    tmp = run["tmp"]
    report = recover(run["log_a"], tmp / "a_recovered.mcap")
    assert report.messages > 0 and not report.complete
    messages = _read_log(tmp / "a_recovered.mcap")
    assert len(messages[STATES]) > 500 and messages[COMMANDS]


def test_bridge_restarted_planner_resumes_and_sigint_stops_both_cleanly(bridge_kill_run):
    """The new bridge starts at t = 0 (simulation time jumps back) in the initial pose: the
    planner resumes commanding; SIGINT: exit 0 both, final zero command, complete log."""
    run = bridge_kill_run
    planner = run["planner"]
    assert run["resumed"], planner.output()[-2000:]
    print(f"\nflange error 0.5 s after the bridge restart: {run['error_after_restart']:.4f} m")
    assert run["error_after_restart"] < 0.1  # the arm's jump back stays under the fault limit
    assert run["code_p"] == 0, planner.output()[-2000:]
    assert run["code_b"] == 0, run["out_b"][-2000:]
    assert not any(run["final"].velocities)
    assert "planner stopped: zero velocity published" in planner.output()
    run["loop"].check_commands()
    messages = _read_log(run["log_b"])  # complete: readable without recovery
    summary = _summary(run["out_b"])
    assert summary["errors"] == 0
    assert len(messages[COMMANDS]) == summary["commands"]  # every command is logged
    assert not any(messages[COMMANDS][-1].velocities)  # the final zero is in the log


@pytest.mark.parametrize("stop_signal", [signal.SIGTERM])
def test_planner_killed_bridge_holds_log_readable_restart_resumes(tmp_path, loop, stop_signal):
    """SIGKILL the planner: the bridge holds position after command_timeout (logged once);
    a new planner resumes control; SIGTERM to both: exit 0, final zero, complete log that
    holds every command the bridge received."""
    bridge = start_sim_bridge(BRIDGE, env=isolated_env(loop.domain), cwd=tmp_path)
    first = start_planner(PLANNER, env=loop.env, log_path=tmp_path / "p1.log")
    second = None
    try:
        loop.wait_tracking(0.0, 1.0)
        killed = time.perf_counter()
        first.stop(sig=signal.SIGKILL)
        time.sleep(2.0)
        held = loop.since(loop.states, killed + 1.5)  # after the 0.1 s timeout and settling
        assert len(held) > 20, (
            len(held),
            len(loop.since(loop.states, killed)),
            bridge.output()[-1500:],
        )
        q = np.array([m.position for m in held])
        v = np.array([m.velocity for m in held])
        assert np.abs(q - q[0]).max() < 1e-3, np.abs(q - q[0]).max()  # position held
        assert np.abs(v).max() < 0.01
        assert bridge.proc.poll() is None, bridge.output()[-2000:]
        assert "holding position" in bridge.output()
        restarted = time.perf_counter()
        second = start_planner(PLANNER, env=loop.env, log_path=tmp_path / "p2.log")
        loop.wait_tracking(restarted, 0.5)

        def moving() -> bool:  # a state since the restart in which the arm moves again
            recent = loop.since(loop.states, restarted)
            return any(np.abs(np.array(m.velocity)).max() > 1e-4 for m in recent[-50:])

        # (waited for, not read in a fixed window: a loaded machine delays the listener)
        assert wait_until(moving, timeout=5.0), len(loop.since(loop.states, restarted))
        code_p = second.stop(sig=stop_signal)
        time.sleep(0.3)
        code_b = bridge.stop(stop_signal)
        out_b = bridge.output()
    finally:
        first.stop()
        if second is not None:
            second.stop()
        bridge.stop()
    assert code_p == 0, second.output()[-2000:]
    assert code_b == 0, out_b[-2000:]
    assert out_b.count("command received: moving") >= 2, out_b
    assert not any(loop.commands.latest().velocities)
    loop.check_commands()
    [log] = bridge.logs()
    messages = _read_log(log)
    summary = _summary(out_b)
    assert summary["errors"] == 0
    assert len(messages[COMMANDS]) == summary["commands"]
    assert not any(messages[COMMANDS][-1].velocities)
    n_states = len(messages[STATES])
    assert n_states == summary["steps"] + 1, (n_states, summary)  # initial state + every step
    assert sum(len(v) for v in messages.values()) == summary["messages"]
