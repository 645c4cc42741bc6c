# SPDX-License-Identifier: Apache-2.0
"""The planner node as a subprocess (launch-free) against an in-process fake kinematic arm.

One planner runs for the module on its own ROS domain; the tests talk to it through the rcl
parameter services and topics, as ``ros2 param`` and a controller would.
"""

from __future__ import annotations

import json
import math
import signal
import time

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from foznn_planner import parameters as P
from foznn_planner.core.kinematics import ROS_INITIAL_POSE, ArmKinematics
from foznn_planner.harness import (
    FakeArm,
    RosClient,
    assert_fake_arm_tracks,
    isolated_env,
    planner_on_fake_arm,
    python_json,
    start_planner,
    wait_until,
)
from foznn_planner.interfaces import (
    COMMAND_TOPIC,
    DIAGNOSTICS_TOPIC,
    FLANGE_ACTUAL_TOPIC,
    JOINT_STATES_TOPIC,
    STATUS_FIELDS,
    STATUS_TOPIC,
    status_index,
)

pytestmark = pytest.mark.ros

NODE = "/planner"
T, ERR, CMD = status_index("t"), status_index("tracking_error"), status_index("commanded")
START = {
    "path_period": 4.0,
    "path_size": 0.03,
    "path_cycles": 0,
    "velocity_controller_topic": "/forward_velocity_controller/commands",
    "trajectory_controller_topic": "/joint_trajectory_controller/joint_trajectory",
}


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    log = tmp_path_factory.mktemp("planner") / "planner.log"
    try:
        with planner_on_fake_arm(START, log_path=log) as g:
            queues = {
                "status": g.status,
                "command": g.ros.subscribe(COMMAND_TOPIC, JointTrajectoryPoint),
                "diagnostics": g.ros.subscribe(DIAGNOSTICS_TOPIC, DiagnosticArray),
            }
            yield g.planner, g.ros, g.arm, queues
    except RuntimeError as err:
        pytest.fail(str(err))


def _diag_value(msg: DiagnosticArray, key: str) -> str | None:
    for kv in msg.status[0].values:
        if kv.key == key:
            return kv.value
    return None


def test_parameters_are_declared_with_descriptors(graph):
    _, ros, _, _ = graph
    names = ros.list_parameters(NODE)
    assert set(p.name for p in P.PARAMETERS) <= set(names)
    desc = ros.describe_parameters(NODE, ["alpha", "rate", "path_cycles", "scheme"])
    assert desc["alpha"].floating_point_range[0].to_value == 1.0
    assert "fractional order" in desc["alpha"].description
    assert desc["rate"].read_only and not desc["alpha"].read_only
    assert desc["path_cycles"].integer_range[0].from_value == 0
    assert "ptc" in desc["scheme"].additional_constraints
    values = ros.get_parameters(NODE, ["path_period", "rate", "joint_names"])
    assert values == {
        "path_period": 4.0,
        "rate": 1000.0,
        "joint_names": [f"joint{i}" for i in range(1, 8)],
    }


def test_tracks_the_path_and_publishes_every_output(graph):
    planner, _ros, arm, q = graph
    first = q["status"].latest().data[T]
    q["status"].wait_for(lambda m: m.data[T] > first + 1.0, 20)

    def running_statuses() -> tuple[np.ndarray, np.ndarray]:
        status = np.array([m.data for m in q["status"].snapshot()])
        return status, (status[:, CMD] == 1.0) & (status[:, T] > 0.2)

    # one status a tick: more than 300 commanding ones (a loaded test process reads late)
    assert wait_until(lambda: running_statuses()[1].sum() > 300, 20)
    status, running = running_statuses()
    assert status.shape[1] == len(STATUS_FIELDS)
    assert_fake_arm_tracks(status[running, ERR])
    assert status[-1, status_index("step_time")] < 0.05
    cmds = q["command"].snapshot()[-200:]
    for msg in cmds:
        assert len(msg.velocities) == 7 and len(msg.positions) == 7
        assert all(math.isfinite(v) and abs(v) <= 0.65 for v in msg.velocities)
    assert cmds[-1].time_from_start.sec + cmds[-1].time_from_start.nanosec * 1e-9 > 1.0
    assert wait_until(lambda: arm.commands > 500, 20), arm.commands  # a loaded arm is slower
    with RosClient(planner.env) as extra:  # the adapters and the flange topics
        vel = extra.subscribe(START["velocity_controller_topic"], Float64MultiArray)
        traj = extra.subscribe(START["trajectory_controller_topic"], JointTrajectory)
        flange = extra.subscribe(FLANGE_ACTUAL_TOPIC, PointStamped)
        assert len(vel.wait_for(timeout=10).data) == 7
        t = traj.wait_for(timeout=10)
        assert t.joint_names == [f"joint{i}" for i in range(1, 8)]
        assert len(t.points) == 1 and len(t.points[0].velocities) == 7
        f = flange.wait_for(timeout=10)
        assert f.header.frame_id == "base_link"
        # the measured flange is the forward kinematics of a joint state the arm published
        # (exactly one of them; which one depends on the machine's latency, so all are tried)
        kin = ArmKinematics()
        point = np.array([f.point.x, f.point.y, f.point.z])
        gaps = [np.linalg.norm(point - kin.flange_position(qp)) for qp in arm.published_poses()]
        assert min(gaps) < 1e-9
    diag = q["diagnostics"].wait_for(lambda m: _diag_value(m, "reason") in ("ok", "clamped"), 5)
    assert diag.status[0].name == "planner: FOZNN planner"
    # tracking is healthy: OK while commanding normally, also while the guard clamps
    assert diag.status[0].level == DiagnosticStatus.OK
    # every status field as a key-value
    assert {kv.key for kv in diag.status[0].values} >= set(STATUS_FIELDS)


def test_accepted_changes_take_effect_at_the_next_ticks(graph):
    _, ros, _, q = graph
    assert ros.set_parameters(NODE, {"alpha": 1.0, "t_c": 0.5}) == [(True, ""), (True, "")]
    assert ros.get_parameters(NODE, ["alpha", "t_c"]) == {"alpha": 1.0, "t_c": 0.5}
    d = q["diagnostics"].wait_for(lambda m: _diag_value(m, "alpha") == "1", 5)
    assert _diag_value(d, "t_c") == "0.5"
    # a tight velocity limit is visible in the very next commands
    t_set = time.perf_counter()
    assert ros.set_parameters(
        NODE, {"velocity_lower": [-0.002] * 7, "velocity_upper": [0.002] * 7}
    ) == [(True, ""), (True, "")]
    time.sleep(0.3)

    def after_set() -> list:
        received = q["command"].received()
        return [m for m, t in received if t > t_set + 0.05]

    assert wait_until(lambda: len(after_set()) > 50, 10)  # a loaded client receives late
    cmds = after_set()
    assert all(max(abs(v) for v in m.velocities) <= 0.002 + 1e-12 for m in cmds)
    assert (
        ros.set_parameters(
            NODE,
            {
                "velocity_lower": [-0.65] * 7,
                "velocity_upper": [0.65] * 7,
                "alpha": 0.5,
                "t_c": 0.1,
            },
        )
        == [(True, "")] * 4
    )
    # a new path period: applied with the phase kept, and the node keeps tracking
    assert ros.set_parameters(NODE, {"path_period": 6.0}) == [(True, "")]
    q["diagnostics"].wait_for(lambda m: _diag_value(m, "path_period") == "6", 5)
    t_now = q["status"].latest().data[T]
    q["status"].wait_for(
        lambda m: m.data[T] > t_now + 0.5 and m.data[CMD] == 1.0 and m.data[ERR] < 2e-3, 10
    )  # caught up after the tight limits
    assert ros.set_parameters(NODE, {"path_period": 4.0}) == [(True, "")]


@pytest.mark.parametrize(
    "values, words",
    [
        ({"alpha": 1.5}, "out of range"),
        ({"alpha": True}, "Wrong parameter type"),
        ({"alpha": 2}, "out of range"),  # an integer is converted, then range-checked
        ({"alpha": "0.5"}, "Wrong parameter type"),
        ({"scheme": "pid"}, "one of ptc"),
        ({"task_gain": 2500.0}, "task_gain / rate"),
        ({"joint_lower_limits": [3.0] * 7}, "joint_lower_limits must be < joint_upper_limits"),
        ({"start_pose": [0.0] * 6}, "7 elements"),
        ({"noise": "gauss"}, "bad noise spec"),
        ({"rate": 500.0}, "read-only"),
        ({"joint_names": ["a", "b", "c", "d", "e", "f", "g"]}, "read-only"),
    ],
)
def test_invalid_sets_are_rejected_with_a_reason_and_old_values_kept(graph, values, words):
    _, ros, _, _ = graph
    names = list(values)
    before = ros.get_parameters(NODE, names)
    results = ros.set_parameters(NODE, values)
    assert len(results) == 1 and not results[0][0]
    assert words in results[0][1], results[0][1]
    assert ros.get_parameters(NODE, names) == before


def test_an_integer_for_a_double_is_accepted_at_runtime_as_at_start_up(graph):
    """``ros2 param set /planner alpha 1`` as ``-p alpha:=1``: converted to 1.0 before rclpy's
    type check; the descriptor still says double, with its range."""
    from rcl_interfaces.msg import ParameterType

    _, ros, _, q = graph
    assert ros.set_parameters(NODE, {"alpha": 1, "velocity_upper": [1] * 7}) == [
        (True, ""),
        (True, ""),
    ]
    values = ros.get_parameters(NODE, ["alpha", "velocity_upper"])
    assert values == {"alpha": 1.0, "velocity_upper": [1.0] * 7}
    assert isinstance(values["alpha"], float)
    desc = ros.describe_parameters(NODE, ["alpha", "velocity_upper"])
    assert desc["alpha"].type == ParameterType.PARAMETER_DOUBLE
    assert desc["velocity_upper"].type == ParameterType.PARAMETER_DOUBLE_ARRAY
    assert desc["alpha"].floating_point_range[0].to_value == 1.0
    q["diagnostics"].wait_for(lambda m: _diag_value(m, "alpha") == "1", 5)
    assert ros.set_parameters(NODE, {"alpha": 0.5, "velocity_upper": [0.65] * 7}) == [
        (True, ""),
        (True, ""),
    ]


def test_joint_states_with_unknown_or_missing_joints_are_rejected(graph):
    planner, ros, _, _ = graph
    pub = ros.publisher(JOINT_STATES_TOPIC, JointState, qos_profile_sensor_data)
    bad = JointState(name=[f"joint{i}" for i in range(1, 7)] + ["gripper"], position=[0.0] * 7)
    rejected = "joint state rejected: missing joints ['joint7'], unknown joints ['gripper']"
    # a new writer: messages sent before the planner's reader matched it are lost (best
    # effort), so wait for the match, then send until the rejection is logged
    assert wait_until(lambda: pub.get_subscription_count() > 0, 20)

    def sent_and_rejected() -> bool:
        pub.publish(bad)
        return rejected in planner.output()

    assert wait_until(sent_and_rejected, 10), planner.output()[-2000:]


def test_stale_joint_states_give_a_zero_hold_then_resume(graph):
    _, ros, arm, q = graph
    timeout = ros.get_parameters(NODE, ["state_timeout"])["state_timeout"]
    arm.paused = True
    try:
        stale = q["status"].wait_for(lambda m: m.data[CMD] == 0.0, 5)
        assert stale.data[status_index("state_age")] > timeout  # zero because it went stale
        warn = q["diagnostics"].wait_for(lambda m: _diag_value(m, "reason") == "stale_state", 5)
        assert warn.status[0].level == DiagnosticStatus.WARN
        time.sleep(0.1)
        assert q["command"].latest().velocities.tolist() == [0.0] * 7
    finally:
        arm.paused = False
    t_resume = q["status"].latest().data[T]
    # (20 s: with both cores busy the resumed states took longer than 5 s to come through once)
    q["status"].wait_for(lambda m: m.data[CMD] == 1.0 and m.data[T] > t_resume, 20)


def test_dump_loads_back_with_params_file(graph, tmp_path):
    _, ros, _, _ = graph
    assert ros.set_parameters(NODE, {"path_size": 0.025}) == [(True, "")]
    text = ros.dump_parameters(NODE)
    dumped = yaml.safe_load(text)["/planner"]["ros__parameters"]
    assert dumped["path_size"] == 0.025 and dumped["rate"] == 1000.0
    path = tmp_path / "dump.yaml"
    path.write_text(text)
    env2 = isolated_env()
    with start_planner(None, env=env2, params_file=path) as second, RosClient(env2) as ros2:
        assert ros2.wait_for_service(f"{NODE}/get_parameters", 30), second.output()
        again = ros2.get_parameters(NODE, list(dumped))
        assert again == dumped


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_shutdown_signal_publishes_zero_and_exits_cleanly(tmp_path, sig):
    env = isolated_env()
    with RosClient(env) as ros:
        commands = ros.subscribe(COMMAND_TOPIC, JointTrajectoryPoint)
        status = ros.subscribe(STATUS_TOPIC, Float64MultiArray)
        planner = start_planner(
            {"path_period": 4.0, "path_size": 0.03}, env=env, log_path=tmp_path / "p.log"
        )
        try:
            # the process to signal is the one that answers (its own start-up line first)
            assert planner.wait_for_output("planner up", 60), planner.output()
            with FakeArm(env, ROS_INITIAL_POSE):
                status.wait_for(lambda m: m.data[CMD] == 1.0 and m.data[T] > 0.5, 30)
                commands.wait_for(lambda m: any(abs(v) > 1e-4 for v in m.velocities), 10)
                code = planner.stop(sig=sig)
        finally:
            planner.stop()
        assert code == 0, planner.output()
        time.sleep(0.2)
        assert commands.latest().velocities.tolist() == [0.0] * 7
        assert "zero velocity published" in planner.output()


def test_bad_start_up_parameters_exit_with_status_2(tmp_path):
    env = isolated_env()
    planner = start_planner({"task_gain": 2500.0}, env=env, log_path=tmp_path / "bad.log")
    try:
        planner.proc.wait(timeout=30)
    finally:
        planner.stop()
    assert planner.returncode == 2
    assert "task_gain / rate" in planner.output()


#: a lockstep planner node in a process of its own, before any /clock message, fed the joint
#: states of argv[1] (JSON [[position offset [rad], stamp nanoseconds], ...]: the ROS initial
#: pose plus the offset, stamped (0, ns)); prints its clock [ns] and its tick count after each
LOCKSTEP_STATES = """
import json, sys
import numpy as np
import rclpy
from rclpy.parameter import Parameter
from foznn_planner.core.kinematics import ROS_INITIAL_POSE
from foznn_planner.launch_support import PACINGS
from foznn_planner.planner_node import PlannerNode
rclpy.init()
params = {"use_sim_time": True, **PACINGS["lockstep"]}
node = PlannerNode(parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
names = list(node._joint_names)
q, qd = np.array(ROS_INITIAL_POSE), np.zeros(7)
ticks = []
for offset, ns in json.loads(sys.argv[1]):
    node._accept_state(names, q + offset, qd, 0, ns)  # the state callback's part
    ticks.append(node.ticks)
print(json.dumps([node.get_clock().now().nanoseconds, ticks]))
node.destroy_node()
rclpy.shutdown()
"""


def _lockstep_ticks(states: list[tuple[float, int]]) -> tuple[int, list[int]]:
    """(the node's clock [ns], its tick count after each state) of :data:`LOCKSTEP_STATES`."""
    clock_ns, ticks = python_json(
        LOCKSTEP_STATES, json.dumps(states), env=isolated_env(), timeout=180
    )
    return clock_ns, ticks


def test_a_resent_first_state_of_a_lockstep_simulator_is_answered_once():
    """Seen in a fresh-clone run with both cores busy: the bridge re-sent its first state
    (simulated time 0, so stamp 0) while the planner was still starting; the planner answered
    both, the simulator stepped twice for one state and ran a period ahead of the planner for
    the whole run (3001 commanded ticks for 3000 states, or a tracking error 36 % off the
    calm run's).  A zero-stamped state with the last one's positions to the bit is that
    resend; one with other positions (an unstamped, moving arm) is new."""
    # the first state (stamp 0) twice, then a zero-stamped state with other positions (an
    # unstamped, moving arm), then a stamped one twice
    _, ticks = _lockstep_ticks(
        [(0.0, 0), (0.0, 0), (1e-6, 0), (1e-6, 1_000_000), (1e-6, 1_000_000)]
    )
    assert ticks == [1, 1, 2, 3, 3], ticks


def test_lockstep_states_before_the_first_clock_message_are_each_answered():
    """Seen in a fresh-clone run: a lockstep run stood still for 2 s until the watchdog's zero
    stepped it.  Before the planner had matched the simulator's /clock its clock read 0, every
    state more than 10 ms ahead of it took the stamp 0, and the second of those counted as a
    re-sent one: no command, so no step, so no new state or clock.  Each state is answered
    once, by its own stamp; a re-sent one still gets no second command."""
    # 40 states 1 ms apart, then the last one re-sent
    clock_ns, ticks = _lockstep_ticks([(0.0, k * 1_000_000) for k in [*range(40), 39]])
    assert clock_ns == 0  # no /clock on this graph: the premise
    assert ticks[:40] == list(range(1, 41)), ticks  # every state ticked once
    assert ticks[40] == 40, ticks  # the resend did not
