# SPDX-License-Identifier: Apache-2.0
"""Bad input at the ROS level: the planner and the sim_bridge as subprocesses (launch-free).

One planner runs for the module on its own ROS domain with an in-process fake arm that
publishes its joint states in a shuffled joint order.  The tests pause the arm and publish
malformed ``sensor_msgs/JointState`` messages themselves, send bad parameter sets through the
rcl parameter services, start nodes with bad params files or a malformed URDF, and send bad
commands to the bridge.  Asserted every time: a clear log line on the subprocess output, the
node stays up (it answers its parameter service and commands again afterwards), and every
command the planner published is finite and within the velocity limits.
"""

from __future__ import annotations

import math
import random
import re
import signal
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from test_reliability_core import _bad_value
from trajectory_msgs.msg import JointTrajectoryPoint

from foznn_planner import parameters as P
from foznn_planner.core.robot import RIZON4
from foznn_planner.harness import (
    ENDLESS_CLOVER,
    FakeArm,
    RosClient,
    isolated_env,
    joint_state,
    planner_on_fake_arm,
    random_domain_id,
    start_planner,
    start_sim_bridge,
    wait_until,
)
from foznn_planner.interfaces import (
    COMMAND_TOPIC,
    DIAGNOSTICS_TOPIC,
    JOINT_STATES_TOPIC,
    PLANNER_NODE,
    STATUS_TOPIC,
    status_index,
)
from sim_bridge.simulator import VELOCITY_LIMITS
from sim_bridge.testing import FakePlanner

pytestmark = pytest.mark.ros

NODE = f"/{PLANNER_NODE}"
NAMES = list(RIZON4.joint_names)
T, CMD = status_index("t"), status_index("commanded")
VMAX = 0.65  # the planner's default velocity bounds [rad/s]
SHUFFLED = ["joint3", "joint7", "joint1", "joint5", "joint2", "joint6", "joint4"]


class Graph:
    """The module's planner, client, fake arm and message queues."""

    def __init__(self, planner, ros: RosClient, arm: FakeArm, status=None) -> None:
        self.planner, self.ros, self.arm = planner, ros, arm
        self.status = (
            status if status is not None else ros.subscribe(STATUS_TOPIC, Float64MultiArray)
        )
        self.commands = ros.subscribe(COMMAND_TOPIC, JointTrajectoryPoint)
        self.diagnostics = ros.subscribe(DIAGNOSTICS_TOPIC, DiagnosticArray)
        self.states = ros.publisher(JOINT_STATES_TOPIC, JointState, qos_profile_sensor_data)

    def now(self):
        return self.ros.node.get_clock().now()

    def state(
        self,
        q: list[float] | None = None,
        names: list[str] | None = None,
        stamp_offset: float = 0.0,
    ) -> JointState:
        """A joint state of the arm's current pose in joint1..7 order (editable)."""
        return joint_state(self.now(), q if q is not None else self.arm.q, names, stamp_offset)

    def inject(
        self,
        make: Callable[[], JointState | None],
        until: Callable[[], bool],
        timeout: float = 6.0,
        bad: float = 0.6,
        good: float = 0.3,
        rate: float = 200.0,
    ) -> bool:
        """Pause the arm and publish ``make()`` at ``rate`` for ``bad`` s, then let the arm
        publish for ``good`` s, and repeat until ``until()`` (True) or ``timeout`` (False).
        Alternating re-creates the transition into the fault, so the planner's throttled
        (2 s) state log line comes again."""
        deadline = time.monotonic() + timeout
        try:
            while time.monotonic() < deadline:
                self.arm.paused = True
                end = time.monotonic() + bad
                while time.monotonic() < end:
                    msg = make()
                    if msg is not None:
                        self.states.publish(msg)
                    time.sleep(1.0 / rate)
                    if until():
                        return True
                self.arm.paused = False
                time.sleep(good)
            return until()
        finally:
            self.arm.paused = False

    def log_since(self, offset: int) -> str:
        return self.planner.output()[offset:]

    def saw_reason(self, reason: str, since: float) -> bool:
        """A /diagnostics message received after ``since`` (perf_counter) gives ``reason``."""
        for msg, t in self.diagnostics.received():
            if t > since and any(
                kv.key == "reason" and kv.value == reason for kv in msg.status[0].values
            ):
                return True
        return False

    def wait_commanding(self, timeout: float = 10.0) -> None:
        """The planner commands again (status commanded = 1) after now."""
        t0 = time.perf_counter()
        self.status.wait_for(lambda m: m.data[CMD] == 1.0 and self._after(t0), timeout)

    def _after(self, t0: float) -> bool:
        return bool(self.status.times) and self.status.times[-1] > t0

    def check_commands(self) -> int:
        """Every command received so far: 7 finite velocities within +-VMAX."""
        msgs = self.commands.snapshot()
        for m in msgs:
            assert len(m.velocities) == 7, m
            assert all(math.isfinite(v) and abs(v) <= VMAX + 1e-12 for v in m.velocities), m
            assert all(math.isfinite(p) for p in m.positions), m
        return len(msgs)

    def alive(self) -> None:
        assert self.planner.running(), self.planner.output()[-3000:]
        assert self.ros.get_parameters(NODE, ["alpha"], timeout=10)["alpha"] is not None


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    log = tmp_path_factory.mktemp("planner") / "planner.log"
    try:
        with planner_on_fake_arm(
            ENDLESS_CLOVER, log_path=log, arm_rate=250.0, order=SHUFFLED
        ) as g:
            yield Graph(g.planner, g.ros, g.arm, g.status)
    except RuntimeError as err:
        pytest.fail(str(err))


# ---------------------------------------------------------------------------- joint states
def test_shuffled_joint_order_is_mapped_by_name(graph):
    """The arm publishes joint3, joint7, joint1, ...: the planner tracks (error in mm)."""

    def commanding() -> np.ndarray:
        status = np.array([m.data for m in graph.status.snapshot()])
        return status[(status[:, CMD] == 1.0) & (status[:, T] > 0.3)]

    assert wait_until(lambda: len(commanding()) > 100, 20), len(commanding())  # loaded machine
    running = commanding()
    assert np.median(running[:, status_index("tracking_error")]) < 5e-3
    graph.check_commands()


def _nan(g: Graph) -> JointState:
    msg = g.state()
    msg.position[2] = math.nan
    return msg


def _inf(g: Graph) -> JointState:
    msg = g.state()
    msg.position[5] = -math.inf
    return msg


def _nan_velocity(g: Graph) -> JointState:
    msg = g.state()
    msg.velocity = [math.nan] * 7
    return msg


@pytest.mark.parametrize("make", [_nan, _inf, _nan_velocity], ids=["nan", "inf", "qd_nan"])
def test_nonfinite_joint_states_give_zero_and_a_log_line(graph, make):
    offset, t0 = len(graph.planner.output()), time.perf_counter()
    seen = graph.inject(
        lambda: make(graph),
        lambda: (
            graph.saw_reason("nonfinite_state", t0)
            and "planner state: nonfinite_state" in graph.log_since(offset)
        ),
        timeout=8.0,
    )
    assert seen, graph.log_since(offset)[-2000:]
    graph.wait_commanding()
    graph.alive()
    graph.check_commands()


def _names(names: list[str], n_pos: int | None = None) -> Callable[[Graph], JointState]:
    def make(g: Graph) -> JointState:
        q = dict(zip(NAMES, g.arm.q, strict=True))
        msg = g.state(names=names)
        msg.position = [q.get(n, 0.1) for n in names][: n_pos or len(names)]
        msg.velocity = [0.0] * len(msg.position)
        return msg

    return make


@pytest.mark.parametrize(
    ("make", "text"),
    [
        (_names(NAMES[:6]), "missing joints ['joint7'], unknown joints []"),
        (_names(NAMES[:6] + ["gripper"]), "missing joints ['joint7'], unknown joints ['gripper']"),
        (
            _names(["shoulder"] + NAMES[1:]),
            "missing joints ['joint1'], unknown joints ['shoulder']",
        ),
        (_names(NAMES, n_pos=6), "joint state rejected: 6 positions for 7 names"),
        (_names(NAMES[:6] + ["joint1"]), "missing joints ['joint7']"),
        (lambda g: JointState(), "missing joints ['joint1'"),
    ],
    ids=["too_few", "six_and_gripper", "unknown", "short_positions", "duplicate", "empty"],
)
def test_rejected_joint_states_log_the_reason_and_go_stale(graph, make, text):
    offset, t0 = len(graph.planner.output()), time.perf_counter()
    seen = graph.inject(
        lambda: make(graph),
        lambda: text in graph.log_since(offset) and graph.saw_reason("stale_state", t0),
        timeout=8.0,
    )
    assert seen, graph.log_since(offset)[-2000:]
    graph.wait_commanding()
    graph.alive()
    graph.check_commands()


def test_an_extra_joint_is_ignored_and_ours_are_taken_by_name(graph):
    """All seven joints plus a gripper (joint_state_broadcaster publishes every joint): the
    states are accepted (was: every one rejected as ``unknown joints ['gripper']``)."""
    offset, t0 = len(graph.planner.output()), time.perf_counter()
    make = _names(["gripper", *SHUFFLED])
    ok = graph.inject(
        lambda: make(graph),
        lambda: (
            sum(
                1
                for m, t in zip(
                    graph.status.snapshot()[-200:], list(graph.status.times)[-200:], strict=False
                )
                if t > t0 + 0.1 and m.data[CMD] == 1.0
            )
            > 50
        ),
        timeout=4.0,
        bad=1.0,
    )
    assert ok, graph.log_since(offset)[-2000:]
    assert "joint state rejected" not in graph.log_since(offset)
    graph.check_commands()


def test_duplicate_joint_names_are_named_in_the_log(graph):
    offset = len(graph.planner.output())
    make = _names(NAMES + ["joint3"])
    seen = graph.inject(
        lambda: make(graph),
        lambda: "duplicate joints ['joint3']" in graph.log_since(offset),
        timeout=6.0,
    )  # the line is throttled (2 s)
    assert seen, graph.log_since(offset)[-1000:]


def test_empty_velocity_arrays_and_unset_or_future_stamps_are_accepted(graph):
    """velocity = [] (optional), stamp 0 (unset: receive time), stamp 5 s ahead (clamped to
    the receive time): the planner keeps commanding from these states."""
    kinds = [("empty_velocity", {}), ("unset_stamp", {}), ("future_stamp", {})]
    for kind, _ in kinds:

        def make(kind=kind) -> JointState:
            if kind == "future_stamp":
                return graph.state(stamp_offset=5.0)
            msg = graph.state()
            if kind == "empty_velocity":
                msg.velocity = []
            else:
                msg.header.stamp.sec = msg.header.stamp.nanosec = 0
            return msg

        t0 = time.perf_counter()
        ok = graph.inject(
            make,
            lambda t0=t0: (
                sum(
                    1
                    for m, t in zip(
                        graph.status.snapshot()[-200:],
                        list(graph.status.times)[-200:],
                        strict=False,
                    )
                    if t > t0 + 0.1 and m.data[CMD] == 1.0
                )
                > 50
            ),
            timeout=4.0,
            bad=1.0,
        )
        assert ok, (kind, graph.planner.output()[-2000:])
    graph.check_commands()


def test_stamps_in_the_past_give_a_stale_hold(graph):
    offset, t0 = len(graph.planner.output()), time.perf_counter()
    seen = graph.inject(
        lambda: graph.state(stamp_offset=-1.0),
        lambda: (
            "planner state: stale_state (joint state" in graph.log_since(offset)
            and graph.saw_reason("stale_state", t0)
        ),
    )
    assert seen, graph.log_since(offset)[-2000:]
    graph.wait_commanding()
    graph.check_commands()


def test_stamps_jumping_backwards_keep_commands_bounded(graph):
    """Stamps alternate now / 0.5 s ago: the planner alternates between command and hold."""
    flip = {"n": 0}

    def make() -> JointState:
        flip["n"] += 1
        return graph.state(stamp_offset=-0.5 if flip["n"] % 4 == 0 else 0.0)

    t0 = time.perf_counter()
    graph.inject(make, lambda: False, timeout=1.5, bad=1.5)
    window = [m.data for m, t in graph.status.received() if t > t0]
    assert window and all(math.isfinite(d[T]) for d in window)
    graph.wait_commanding()
    graph.alive()
    graph.check_commands()


def test_a_burst_of_joint_states_keeps_the_node_up(graph):
    """5000 states back to back (no sleep), then normal operation."""
    graph.arm.paused = True
    try:
        for _ in range(5000):
            graph.states.publish(graph.state())
    finally:
        graph.arm.paused = False
    graph.wait_commanding()
    graph.alive()
    graph.check_commands()


def _random_state(g: Graph, rng: np.random.Generator) -> JointState:
    """A random (mostly malformed) joint state: names, lengths, values, stamps."""
    names = list(NAMES)
    kind = int(rng.integers(8))
    if kind == 0:
        names = list(rng.permutation(NAMES))[: int(rng.integers(0, 8))]
    elif kind == 1:
        names = names + ["gripper"] * int(rng.integers(1, 3))
    elif kind == 2:
        names[int(rng.integers(7))] = names[int(rng.integers(7))]
    q = dict(zip(NAMES, g.arm.q, strict=True))
    msg = g.state(names=names, stamp_offset=float(rng.choice([0.0, 0.0, -2.0, 3.0, -1e6])))
    msg.position = [q.get(n, 0.0) for n in names]
    values = [math.nan, math.inf, -math.inf, 1e300, 1.0]
    for i in range(len(msg.position)):
        if rng.random() < 0.15:
            msg.position[i] = float(rng.choice(values)) + (msg.position[i] if i % 2 else 0.0)
    n = len(msg.position)
    msg.position = (
        msg.position[: int(rng.integers(0, n + 1))] if rng.random() < 0.2 else msg.position
    )
    msg.velocity = [float(rng.choice([0.0, math.nan]))] * int(rng.choice([0, n, 3]))
    return msg


def test_fuzz_random_joint_states_keep_the_node_up_and_commands_bounded(graph):
    """1000 random (mostly malformed) joint states at ~300 Hz, then normal operation.  The
    fault latch is off meanwhile (max_tracking_error 0): a random 1e300 angle would latch a
    tracking fault for the rest of the module (tested last, by the 1 rad jump)."""
    rng = np.random.default_rng(3)
    # meanwhile the planner acts on the garbage it accepts (finite random angles): slow bounds
    # keep the fake arm (which integrates every command) near the path, so that the restored
    # fault limit does not latch on a drift the fuzz itself caused
    slow = {"max_tracking_error": 0.0, "velocity_lower": [-1e-3] * 7, "velocity_upper": [1e-3] * 7}
    assert graph.ros.set_parameters(NODE, slow) == [(True, "")] * 3
    graph.arm.paused = True
    try:
        for _ in range(1000):
            graph.states.publish(_random_state(graph, rng))
            time.sleep(1 / 300)
    finally:
        graph.arm.paused = False
        time.sleep(0.2)  # true states again before the latch is back on
        restore = {
            "velocity_lower": [-VMAX] * 7,
            "velocity_upper": [VMAX] * 7,
            "max_tracking_error": 0.1,
        }
        assert graph.ros.set_parameters(NODE, restore) == [(True, "")] * 3
    # should the fuzz have latched a fault anyway (a drift beyond the restored limit), the
    # operator's restart clears it; the node must then command again
    graph.ros.call(Trigger, f"{NODE}/restart", Trigger.Request())
    graph.wait_commanding()
    graph.alive()
    graph.check_commands()


# ---------------------------------------------------------------------------- parameters
@pytest.mark.parametrize(
    "values, words",
    [
        ({"alpha": math.nan}, "out of range"),
        ({"gamma": math.inf}, "out of range"),
        ({"start_pose": []}, "Wrong parameter type"),  # rclpy types an empty list as bytes
        ({"start_pose": [0.1] * 6}, "7 elements"),
        # integers are converted to the double array (as at start-up), then range-checked
        ({"velocity_upper": [1, 1, 1, 1, 1, 1, 100]}, "velocity_upper"),
        ({"velocity_upper": [True] * 7}, "Wrong parameter type"),
        ({"velocity_upper": [math.nan] * 7}, "finite"),
        ({"latency_compensation": "yes"}, "Wrong parameter type"),
        ({"path_cycles": 1.5}, "Wrong parameter type"),
        ({"state_timeout": 0.0}, "out of range"),
        ({"joint_upper_limits": [-3.0] * 7}, "joint_lower_limits must be < joint_upper_limits"),
        ({"joint_upper_limits": [0.0] * 7}, "start_pose joints"),  # the start pose now outside
        ({"start_pose": [3.0] * 7}, "outside the joint limits"),
        ({"no_such_parameter": 1.0}, ""),
    ],
)
def test_bad_parameter_sets_are_rejected_and_the_node_runs_on(graph, values, words):
    names = [n for n in values if n != "no_such_parameter"]
    before = graph.ros.get_parameters(NODE, names) if names else {}
    results = graph.ros.set_parameters(NODE, values)
    assert len(results) == 1 and not results[0][0], results
    assert words in results[0][1], results[0][1]
    if names:
        assert graph.ros.get_parameters(NODE, names) == before
    graph.wait_commanding()
    graph.check_commands()


def test_inconsistent_atomic_parameter_set_is_rejected_as_a_whole(graph):
    from rcl_interfaces.srv import SetParametersAtomically
    from rclpy.parameter import Parameter

    names = ["joint_lower_limits", "joint_upper_limits", "alpha"]
    before = graph.ros.get_parameters(NODE, names)
    request = SetParametersAtomically.Request()
    request.parameters = [
        Parameter(n, value=v).to_parameter_msg()
        for n, v in (
            ("joint_lower_limits", [1.0] * 7),
            ("joint_upper_limits", [0.5] * 7),
            ("alpha", 0.9),
        )
    ]
    response = graph.ros.call(
        SetParametersAtomically, f"{NODE}/set_parameters_atomically", request
    )
    assert not response.result.successful and response.result.reason
    assert graph.ros.get_parameters(NODE, names) == before
    graph.wait_commanding()


SAFE_FUZZ = (
    "alpha gamma t_c r kappa zeta eps_fb noise_observer_gain bound_kappa state_timeout scheme"
    " rate joint_names start_from start_pose latency_compensation diagnostics_rate"
).split()


def test_fuzz_parameter_sets_through_the_service(graph):
    """60 random (mostly invalid) sets: each either applies (and reads back) or is rejected
    with a reason and changes nothing; the planner keeps publishing bounded commands."""
    rng = np.random.default_rng(5)
    original = graph.ros.get_parameters(NODE, SAFE_FUZZ)
    accepted = rejected = 0
    try:
        for _ in range(60):
            name = str(rng.choice(SAFE_FUZZ))
            value = _bad_value(rng, P.by_name(name))
            if value is None:
                continue
            before = graph.ros.get_parameters(NODE, [name])
            try:
                [(ok, reason)] = graph.ros.set_parameters(NODE, {name: value})
            except (TypeError, ValueError, AssertionError):
                continue  # rclpy cannot even build the message (e.g. a mixed list)
            after = graph.ros.get_parameters(NODE, [name])
            if ok:
                accepted += 1
                assert after[name] == (list(value) if isinstance(value, tuple) else value)
            else:
                rejected += 1
                assert reason, (name, value)
                assert after == before, (name, value, reason)
        graph.wait_commanding()
        graph.alive()
        graph.check_commands()
    finally:
        writable = {n: v for n, v in original.items() if not P.by_name(n).read_only}
        assert all(ok for ok, _ in graph.ros.set_parameters(NODE, writable))
    assert rejected > 20


# ---------------------------------------------------------------------------- the jump (last)
def test_zz_one_radian_jump_latches_zero_velocity(graph):
    """A 1 rad jump of joint 2 in the measured state (in one arm period: faster than the
    hardware allows): implausible_state, latched after implausible_latch_ticks, zero velocity
    from then on (until the planner restarts); the latched reason wins over stale_state
    (measured: ``stale_state`` under load while the fault held); the node stays up.  Runs
    last in the module."""
    offset = len(graph.planner.output())

    def make() -> JointState:
        q = list(graph.arm.q)
        q[1] += 1.0
        return graph.state(q=q)

    seen = graph.inject(
        make,
        lambda: "latched until restart" in graph.log_since(offset),
        timeout=5.0,
    )
    assert seen, graph.log_since(offset)[-2000:]
    assert "implausible_state (joint 2 moved" in graph.log_since(offset)
    time.sleep(0.5)  # the arm publishes its true pose again: the fault stays latched
    t0 = time.perf_counter()

    def late() -> list:
        received = graph.commands.received()
        return [m for m, t in received if t > t0]

    time.sleep(0.3)
    assert wait_until(lambda: len(late()) > 20, 10)  # a loaded reader gets them later
    assert all(not any(m.velocities) for m in late())
    # the arm goes silent (stale states): the reported reason stays the latched one
    t1 = time.perf_counter()

    def stale_reasons() -> list[str]:  # the diagnostics' reasons while the arm is silent
        received = graph.diagnostics.received()
        return [
            kv.value
            for m, t in received
            if t > t1 + 0.1
            for kv in m.status[0].values
            if kv.key == "reason"
        ]

    graph.arm.paused = True
    try:
        graph.diagnostics.wait_for(lambda m: True, 5)
        time.sleep(1.2)  # two or more diagnostics at 2 Hz while stale
        wait_until(lambda: len(stale_reasons()) >= 2, 10)  # later on a loaded machine
    finally:
        graph.arm.paused = False
    reasons = stale_reasons()
    assert len(reasons) >= 2 and set(reasons) == {"implausible_state"}, reasons
    graph.alive()
    assert graph.check_commands() > 1000
    # the operator clears the fault: the path starts again from the measured pose
    reply = graph.ros.call(Trigger, f"{NODE}/restart", Trigger.Request())
    assert reply.success and "implausible_state" in reply.message, reply
    graph.wait_commanding()
    graph.check_commands()


# ---------------------------------------------------------------------------- start-up
def _run_until(proc, text: str, timeout: float = 30.0) -> tuple[int | None, str]:
    """Wait for ``text`` or the exit; stop the process; (exit status or None, output)."""
    proc.wait_for_output(text, timeout)
    code = proc.returncode
    proc.stop()
    return code, proc.output()


def _bad_prefix(tmp_path: Path) -> str:
    """An ament prefix registering foznn_planner with a malformed rizon4.urdf, in front."""
    share = tmp_path / "prefix" / "share"
    (share / "ament_index" / "resource_index" / "packages").mkdir(parents=True)
    (share / "ament_index" / "resource_index" / "packages" / "foznn_planner").touch()
    (share / "foznn_planner" / "urdf").mkdir(parents=True)
    (share / "foznn_planner" / "urdf" / "rizon4.urdf").write_text('<robot name="rizon4"><link')
    import sys

    return f"{tmp_path / 'prefix'}:{sys.prefix}"


def _start_bridge(
    env: dict[str, str],
    tmp_path: Path,
    params: dict | None = None,
    params_file: Path | None = None,
):
    from foznn_planner.harness import start_sim_bridge

    return start_sim_bridge(
        params,
        env=env,
        params_file=params_file,
        log_path=tmp_path / f"bridge-{random.randint(0, 1 << 30)}.log",
    )


def test_malformed_urdf_gives_a_clear_error_and_exit_2(tmp_path):
    env = isolated_env()
    env["AMENT_PREFIX_PATH"] = _bad_prefix(tmp_path)
    planner = start_planner(None, env=env, log_path=tmp_path / "p.log")
    bridge = _start_bridge(env, tmp_path, {"log_enabled": False})
    p_code, p_out = _run_until(planner, "planner up")
    b_code, b_out = _run_until(bridge, "pacing")
    assert p_code == 2 and "does not contain a valid URDF model" in p_out, p_out
    assert b_code == 2 and "bad parameter 'model'" in b_out and "XML" in b_out, b_out


def _yaml(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_params_file_wrong_type_or_range_exits_nonzero_naming_the_parameter(tmp_path):
    env = isolated_env()
    runs = []
    for i, line in enumerate(["alpha: fast", "path_cycles: -3"]):
        f = _yaml(tmp_path, f"bad{i}.yaml", f"planner:\n  ros__parameters:\n    {line}\n")
        runs.append(
            (line, start_planner(None, env=env, params_file=f, log_path=tmp_path / f"bad{i}.log"))
        )
    for line, proc in runs:
        code, out = _run_until(proc, "planner up")
        assert code not in (None, 0), (line, out[-2000:])
        assert line.split(":")[0] in out, (line, out[-2000:])


def test_params_file_wrong_type_gives_one_clear_line_and_exit_2(tmp_path):
    f = _yaml(tmp_path, "bad.yaml", "planner:\n  ros__parameters:\n    alpha: fast\n")
    code, out = _run_until(
        start_planner(None, env=isolated_env(), params_file=f, log_path=tmp_path / "bad.log"),
        "planner up",
    )
    assert code == 2 and "Traceback" not in out and "planner: " in out, out[-2000:]


@pytest.mark.parametrize(
    "text",
    [
        "planner:\n  ros__parameters:\n    alpha: 0.7\n    no_such_key: 3\n",
        "planer:\n  ros__parameters:\n    alpha: 0.7\n",
    ],
    ids=["unknown_key", "wrong_node_name"],
)
def test_params_file_keys_that_match_nothing_are_warned_about(tmp_path, text):
    f = _yaml(tmp_path, "p.yaml", text)
    code, out = _run_until(
        start_planner(None, env=isolated_env(), params_file=f, log_path=tmp_path / "p.log"),
        "planner state",
    )
    assert code is None, out  # it starts
    assert ("no_such_key" in out or "planer" in out) and "WARN" in out, out[-2000:]


def test_bridge_params_file_unknown_key_is_an_error_wrong_node_a_warning(tmp_path):
    env = isolated_env()
    unknown = _yaml(
        tmp_path,
        "u.yaml",
        "sim_bridge:\n  ros__parameters:\n    log_enabled: false\n    no_such_key: 3\n",
    )
    wrong = _yaml(
        tmp_path,
        "w.yaml",
        "simbridge:\n  ros__parameters:\n    duration: 0.2\n"
        "sim_bridge:\n  ros__parameters:\n    log_enabled: false\n",
    )
    a = _start_bridge(env, tmp_path, params_file=unknown)
    b = _start_bridge(isolated_env(), tmp_path, params_file=wrong)
    a_code, a_out = _run_until(a, "pacing")
    b_code, b_out = _run_until(b, "pacing")
    assert a_code == 2 and "parameter 'no_such_key'" in a_out, a_out
    assert b_code is None, b_out  # runs, and says the section matched no node
    assert "'simbridge'" in b_out and "matches no node" in b_out, b_out


# ---------------------------------------------------------------------------- bridge commands
def test_bridge_rejects_bad_commands_and_clips_absurd_ones(tmp_path):
    """NaN, inf, 6, 8 or 0 velocities are rejected (throttled log line with the count) and
    never move the arm; 1e300 rad/s is clipped to the velocity limits; the bridge stays up."""
    domain = random_domain_id()
    params = {"pacing": "realtime", "log_enabled": False, "command_timeout": 0.05}
    bad = [[math.nan] * 7, [0.1] * 6, [0.1] * 8, [], [math.inf] + [0.0] * 6]
    vmax = np.array(VELOCITY_LIMITS)
    with (
        start_sim_bridge(params, env=isolated_env(domain), cwd=tmp_path) as bridge,
        FakePlanner(domain, None, lockstep=False, publish_planner_topics=False) as fake,
    ):
        assert fake.wait_for_bridge(), bridge.output()
        fake.spin_for(0.3)
        start = np.array(fake.states[-1][1].position)
        for _ in range(60):  # only bad commands for ~0.6 s: the arm does not move
            for cmd in bad:
                fake.send(cmd)
            fake.spin_for(0.01)
        held = np.array(fake.states[-1][1].position)
        np.testing.assert_allclose(held, start, atol=1e-4)
        n_before = len(fake.states)

        def moved() -> bool:  # a state the clipped commands moved more than 0.1 rad
            return any(
                np.abs(np.array(m.position) - held).max() > 0.1 for _, m in fake.states[n_before:]
            )

        # 0.8 s of absurd commands, longer until the bridge shows their motion (a loaded
        # machine runs it at a fraction of real time, and its queue would end unread)
        t_end, deadline = time.monotonic() + 0.8, time.monotonic() + 20.0
        while time.monotonic() < t_end or (not moved() and time.monotonic() < deadline):
            fake.send([1e300, -1e300, 1e300, -1e300, 1e300, -1e300, 1e300])
            fake.spin_for(0.005)
        moving = [m for _, m in fake.states[n_before:]]
        rc = bridge.stop(sig=signal.SIGINT)
        out = bridge.output()
    assert rc == 0, out
    assert "rejected command" in out and "non-finite" in out, out
    assert out.count("rejected command") <= 3  # throttled: one line per second at most
    counts = re.search(r"commands (\d+) \((\d+) rejected\)", out)
    assert counts, out  # the summary line counts the rejections (reliable, depth 10)
    assert 250 <= int(counts.group(2)) <= 300 and int(counts.group(1)) > 300, out
    assert moving
    for m in moving:
        assert np.isfinite(m.position).all() and np.isfinite(m.velocity).all()
        assert np.all(np.abs(m.velocity) <= 1.5 * vmax), m.velocity  # servo overshoot margin
    assert np.abs(np.array(moving[-1].position) - held).max() > 0.1  # it did move
