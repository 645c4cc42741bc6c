# SPDX-License-Identifier: Apache-2.0
"""The nodes in a ROS graph as other ROS software sees them (issue 14): namespaces, QoS, the
ros2_control adapters, diagnostics levels and params files under a namespace.

Everything runs as subprocesses on an isolated domain (:func:`foznn_planner.harness.isolated_env`);
the test process only runs :class:`~foznn_planner.harness.RosClient` nodes.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from foznn_planner.core.robot import RIZON4
from foznn_planner.harness import (
    FakeArm,
    RosClient,
    isolated_env,
    planner_on_fake_arm,
    python_json,
    start_planner,
    start_sim_bridge,
    wait_until,
)
from foznn_planner.interfaces import (
    COMMAND_TOPIC,
    DIAGNOSTICS_TOPIC,
    FLANGE_ACTUAL_TOPIC,
    JOINT_STATES_TOPIC,
    STATUS_TOPIC,
    resolve,
    status_index,
)
from foznn_planner.launch_support import PACINGS

pytestmark = pytest.mark.ros

T, CMD = status_index("t"), status_index("commanded")
NAMES = list(RIZON4.joint_names)
#: topics every rclpy node has, outside any namespace of ours
BUILT_IN = {"/rosout", "/parameter_events"}


def _level(msg: DiagnosticArray) -> int:
    return (
        ord(msg.status[0].level) if isinstance(msg.status[0].level, bytes) else msg.status[0].level
    )


def _reason(msg: DiagnosticArray) -> str | None:
    return next((kv.value for kv in msg.status[0].values if kv.key == "reason"), None)


# ---------------------------------------------------------------------------- joint-state QoS
def _publish_states(pub, seconds: float) -> None:
    """Joint states of the start pose at about 200 Hz for ``seconds`` of wall time."""
    msg = JointState(name=NAMES, position=list(RIZON4.initial_pose), velocity=[0.0] * 7)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pub.publish(msg)
        time.sleep(0.005)


def test_reliable_and_best_effort_joint_states_both_drive_the_planner(tmp_path):
    """joint_state_broadcaster publishes reliable, other drivers best-effort: the planner's
    best-effort subscription matches both (a reliable subscription would miss the second)."""
    env = isolated_env()
    params = {"path_period": 4.0, "path_size": 0.02, "path_cycles": 0, "state_timeout": 0.05}
    with (
        start_planner(params, env=env, log_path=tmp_path / "p.log") as planner,
        RosClient(env) as ros,
    ):
        assert ros.wait_for_service("/planner/get_parameters", 30), planner.output()
        status = ros.subscribe(STATUS_TOPIC, Float64MultiArray)
        for qos in (
            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE),  # rclpy's default
            qos_profile_sensor_data,  # best effort
        ):
            pub = ros.publisher(JOINT_STATES_TOPIC, JointState, qos)
            # matched first: states published before discovery completes are lost to a new
            # reader (a busy machine took more than the 1.5 s of states to match, and the
            # planner never saw one)
            deadline = time.monotonic() + 20.0
            while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
                time.sleep(0.02)
            assert pub.get_subscription_count() >= 1, qos
            t_before = status.latest().data[T] if status.latest() else -1.0
            _publish_states(pub, 1.5)
            # (generous timeouts: under load this client's Python executor thread can lag
            # the planner's 1 kHz status by seconds -- a fresh-clone run with both cores
            # busy timed out at 5 s although the planner's log shows it went stale at once)
            moving = status.wait_for(
                lambda m, t0=t_before: m.data[CMD] == 1.0 and m.data[T] > t0, 30
            )
            assert moving.data[status_index("state_age")] < 0.05, qos
            ros.node.destroy_publisher(pub)
            status.wait_for(lambda m: m.data[CMD] == 0.0, 30)  # no states: stale, zero


def test_a_default_qos_subscriber_receives_the_bridges_joint_states(tmp_path):
    env = isolated_env()
    with (
        start_sim_bridge(
            {"pacing": "realtime", "log_enabled": False}, env=env, cwd=tmp_path
        ) as bridge,
        RosClient(env) as ros,
    ):
        states = ros.subscribe(JOINT_STATES_TOPIC, JointState)  # qos 10: reliable, volatile
        first = states.wait_for(timeout=30)
        assert list(first.name) == NAMES, bridge.output()
        info = ros.node.get_publishers_info_by_topic(resolve(JOINT_STATES_TOPIC))
        assert [i.qos_profile.reliability for i in info] == [ReliabilityPolicy.RELIABLE]


# ---------------------------------------------------------------------------- message lost
def test_a_slow_echo_like_reader_loses_no_status_or_flange_message():
    """What ``ros2 topic echo`` does: a depth-5 reader (reliable against our reliable
    publishers, or best-effort with ``--qos-reliability best_effort``) with a message-lost
    event callback ("A message was lost!!!") that formats every message as YAML and so falls
    behind the 1 kHz status.  Measured here with the old writer depth 10: 1769 lost events in
    15 s for the reliable reader; with the deep writer history: none.  Both readers at once
    on one planner run (each in a client of its own, as two echo processes; they were two runs
    of the planner, one reader each): each is checked alone."""
    topics = ((STATUS_TOPIC, Float64MultiArray), (FLANGE_ACTUAL_TOPIC, PointStamped))
    readers = (ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT)
    lost = {r: {topic: 0 for topic, _ in topics} for r in readers}
    received = {r: {topic: 0 for topic, _ in topics} for r in readers}
    env = isolated_env()
    params = {"path_period": 4.0, "path_size": 0.03, "path_cycles": 0}
    with planner_on_fake_arm(params, env=env) as g, RosClient(env, name="echo") as other:
        # the reliable reader in the graph's client (as before), the best-effort one beside it
        for reliability, node in zip(readers, (g.ros.node, other.node), strict=True):
            qos = QoSProfile(depth=5, reliability=reliability)
            for topic, msg_type in topics:

                def on_message(msg, topic=topic, counts=received[reliability]) -> None:
                    counts[topic] += 1
                    fields = {s.lstrip("_"): str(getattr(msg, s)) for s in msg.__slots__}
                    yaml.safe_dump(fields)  # what echo spends per message, roughly

                def on_lost(event, topic=topic, counts=lost[reliability]) -> None:
                    counts[topic] += event.total_count_change

                node.create_subscription(
                    msg_type,
                    topic,
                    on_message,
                    qos,
                    event_callbacks=SubscriptionEventCallbacks(message_lost=on_lost),
                )
        time.sleep(6.0)
        # a loaded test process formats fewer: read on until 500 each (what matters: none lost)
        wait_until(lambda: min(min(r.values()) for r in received.values()) > 500, 30)
    for reliability in readers:
        assert min(received[reliability].values()) > 500, (reliability, received)
        assert lost[reliability] == {STATUS_TOPIC: 0, FLANGE_ACTUAL_TOPIC: 0}, (
            reliability,
            lost,
            received,
        )


# ---------------------------------------------------------------------------- ros2_control
PREFIX = "rizon_"
ADAPTERS = {
    # 250 Hz: four 1 kHz topics into this Python test process fell seconds behind on a loaded
    # machine (deep readers drop nothing, so the backlog grew: every status read was from
    # before the arm moved); what is checked does not depend on the rate
    "rate": 250.0,
    "path_period": 3.0,
    "path_size": 0.02,
    "path_cycles": 1,
    "joint_prefix": PREFIX,
    "position_controller_topic": "/forward_position_controller/commands",
    "trajectory_controller_topic": "/rizon_arm_controller/joint_trajectory",
    "trajectory_horizon": 0.01,
}


DEPTH = 5000  # samples a reader keeps (its QoS depth)
ADAPTER_TOPICS = ("position_controller_topic", "trajectory_controller_topic")


def test_position_and_trajectory_adapters_for_ros2_control_and_diagnostics_levels(tmp_path):
    """The flexiv_ros2 set-up: prefixed joint names on joint_states, a position command for
    JointGroupPositionController and a zero-stamped one-point trajectory for
    joint_trajectory_controller; diagnostics OK while waiting and when finished."""
    env = isolated_env()
    with (
        start_planner(ADAPTERS, env=env, log_path=tmp_path / "p.log") as planner,
        RosClient(env) as ros,
    ):
        assert ros.wait_for_service("/planner/get_parameters", 30), planner.output()
        diagnostics = ros.subscribe(DIAGNOSTICS_TOPIC, DiagnosticArray)
        waiting = diagnostics.wait_for(lambda m: _reason(m) == "waiting", 10)
        assert _level(waiting) == 0  # OK: waiting for the first state is normal
        status = ros.subscribe(STATUS_TOPIC, Float64MultiArray)
        # deep readers (5 s at 1 kHz): a loaded test process falls behind without losing what
        # it compares; the planner publishes on after the path finished, and readers keeping the
        # newest 1000 lost every moving sample on a slow machine
        commands = ros.subscribe(COMMAND_TOPIC, JointTrajectoryPoint, DEPTH)
        positions = ros.subscribe(ADAPTERS["position_controller_topic"], Float64MultiArray, DEPTH)
        trajectories = ros.subscribe(
            ADAPTERS["trajectory_controller_topic"], JointTrajectory, DEPTH
        )
        # the readers see the planner's writers before the arm moves (volatile topics: a
        # reader matched late on a slow machine missed the whole 1.5 s path)
        for topic in (COMMAND_TOPIC, *(ADAPTERS[k] for k in ADAPTER_TOPICS)):
            assert ros.wait_for_topic(topic, 30), topic
        time.sleep(0.5)
        with FakeArm(env, RIZON4.initial_pose, joint_names=[PREFIX + n for n in NAMES]) as arm:
            status.wait_for(lambda m: m.data[CMD] == 1.0 and m.data[T] > 0.5, 20)
            finished = diagnostics.wait_for(lambda m: _reason(m) == "finished", 20)
            assert _level(finished) == 0, finished  # OK: a finished path is no fault
            assert arm.commands > 300  # the prefixed names were mapped
        # the trajectory: prefixed names, zero stamp (start now), one point at the horizon
        moving = [
            t
            for t in trajectories.snapshot()
            if any(abs(v) > 1e-4 for v in t.points[0].velocities)
        ]
        shown = f"{len(trajectories.snapshot())} trajectories, {len(commands.snapshot())} commands"
        assert moving, shown + "\n" + planner.output()[-2000:]
        for traj in trajectories.snapshot():
            assert traj.joint_names == [PREFIX + n for n in NAMES]
            assert (traj.header.stamp.sec, traj.header.stamp.nanosec) == (0, 0)
            assert len(traj.points) == 1
            tfs = traj.points[0].time_from_start
            assert tfs.sec + tfs.nanosec * 1e-9 == pytest.approx(0.01, abs=1e-9)
        # positions: the command's reference; the point: extrapolated to the horizon
        by_positions = {tuple(np.round(c.positions, 12)): c for c in commands.snapshot()}
        matched = 0
        for msg in positions.snapshot():
            cmd = by_positions.get(tuple(np.round(msg.data, 12)))
            if cmd is not None:
                matched += 1
        assert matched > 0.9 * len(positions.snapshot()) > 300
        # horizon minus the one period the reference is ahead
        extrapolate = 0.01 - 1.0 / ADAPTERS["rate"]
        checked = 0
        snap = commands.snapshot()
        received = np.array([c.positions for c in snap])
        for traj in moving[-100:]:
            point = traj.points[0]
            q_ref = np.array(point.positions) - extrapolate * np.array(point.velocities)
            gap = np.abs(received - q_ref).max(axis=1)
            # the command this point was made from: the same reference to 1e-9 (on a slow
            # stretch neighbouring commands are closer than 1e-6, so nothing looser); none
            # when it never reached this client (a loaded machine)
            if gap.min() > 1e-9:
                continue
            cmd = snap[int(np.argmin(gap))]
            np.testing.assert_allclose(cmd.velocities, point.velocities, atol=0)
            checked += 1
        assert checked >= 0.9 * min(100, len(moving))  # each one exact, not just most
        # the hold after the end: zero velocity at the reference on every adapter (once the
        # deep readers have caught up with the planner)
        assert wait_until(
            lambda: list(trajectories.latest().points[0].velocities) == [0.0] * 7, 20
        ), trajectories.latest()
        assert wait_until(
            lambda: list(positions.latest().data) == list(commands.latest().positions), 20
        ), (positions.latest(), commands.latest())


def test_adapters_are_not_published_unless_configured(tmp_path):
    env = isolated_env()
    with start_planner({}, env=env, log_path=tmp_path / "p.log") as planner, RosClient(env) as ros:
        assert ros.wait_for_service("/planner/get_parameters", 30), planner.output()
        assert ros.wait_for_topic(resolve(COMMAND_TOPIC)), planner.output()
        assert ros.wait_for_topic(resolve(STATUS_TOPIC)), planner.output()
        time.sleep(1.0)  # the rest of the planner's publishers discovered
        names = {n for n, _ in ros.node.get_topic_names_and_types()}
        assert resolve(COMMAND_TOPIC) in names
        types = {t for _, types in ros.node.get_topic_names_and_types() for t in types}
        assert "trajectory_msgs/msg/JointTrajectory" not in types
        ours = {n for n in names if n not in BUILT_IN}
        assert all(ros.node.count_publishers(n) <= 1 for n in ours)
        float_arrays = [
            n
            for n, types in ros.node.get_topic_names_and_types()
            if "std_msgs/msg/Float64MultiArray" in types
        ]
        assert float_arrays == [resolve(STATUS_TOPIC)]  # the status only, no adapter


# ---------------------------------------------------------------------------- params files
RCL_MATCH = """
import json, sys, tempfile, rclpy, yaml
from rclpy.node import Node
from foznn_planner.params_file import section_matches
keys = ["planner", "/planner", "/**", "/**/planner", "/*/planner", "arm1/planner",
        "/arm1/*", "/arm1/**", "/**/arm1/planner", "/a/arm1/planner", "/*/*/planner"]
rows = []
for ns in ["/", "/arm1", "/a/arm1"]:
    for key in keys:
        f = tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False)
        yaml.safe_dump({key: {"ros__parameters": {"alpha": 0.75}}}, f)
        f.close()
        ctx = rclpy.context.Context()
        rclpy.init(args=["x", "--ros-args", "--params-file", f.name], context=ctx)
        node = Node("planner", namespace=ns, context=ctx,
                    automatically_declare_parameters_from_overrides=True)
        fqn = node.get_fully_qualified_name()
        rows.append([fqn, key, node.has_parameter("alpha"), section_matches(key, fqn)])
        node.destroy_node()
        rclpy.shutdown(context=ctx)
print(json.dumps(rows))
"""


def test_params_file_sections_match_nodes_as_rcl_does():
    """``params_file.section_matches`` against rcl itself: a plain ``planner:`` section is
    ``/planner`` only (the old check took it for ``/arm1/planner`` too)."""
    rows = python_json(RCL_MATCH, env=isolated_env(), timeout=120)
    assert len(rows) == 33
    assert [r for r in rows if r[2] != r[3]] == []
    assert ["/arm1/planner", "planner", False, False] in rows


def test_a_namespaced_dump_reloads_without_warnings_and_a_plain_section_warns(tmp_path):
    """``ros2 param dump /arm1/planner`` loads back into ``/arm1/planner``: no warning (also
    not for rclpy's own start_type_description_service and use_sim_time); a ``planner:``
    section under ``-r __ns:=/arm1`` matches nothing and is reported."""
    env = isolated_env()
    with (
        start_planner(
            {"path_size": 0.025, "alpha": 1},
            env=env,
            namespace="/arm1",
            log_path=tmp_path / "a.log",
        ) as first,
        RosClient(env) as ros,
    ):
        assert ros.wait_for_service("/arm1/planner/get_parameters", 30), first.output()
        text = ros.dump_parameters("/arm1/planner")
    dumped = yaml.safe_load(text)["/arm1/planner"]["ros__parameters"]
    assert {"start_type_description_service", "use_sim_time"} <= set(dumped)
    assert dumped["alpha"] == 1.0 and dumped["path_size"] == 0.025
    path = tmp_path / "dump.yaml"
    path.write_text(text)
    plain = tmp_path / "plain.yaml"
    plain.write_text(yaml.safe_dump({"planner": {"ros__parameters": {"alpha": 0.75}}}))
    env2 = isolated_env()
    with (
        start_planner(
            None, env=env2, params_file=path, namespace="/arm1", log_path=tmp_path / "b.log"
        ) as second,
        RosClient(env2) as ros2,
    ):
        assert ros2.wait_for_service("/arm1/planner/get_parameters", 30), second.output()
        assert ros2.get_parameters("/arm1/planner", list(dumped)) == dumped
        assert second.wait_for_output("planner up", 30)
        output = second.output()
    assert "WARN" not in output and "matches no" not in output, output
    with start_planner(
        None, env=env2, params_file=plain, namespace="/arm1", log_path=tmp_path / "c.log"
    ) as third:
        assert third.wait_for_output("planner up", 60), third.output()
    assert "section 'planner' matches no node" in third.output()


# ---------------------------------------------------------------------------- two arms
def test_two_sim_pairs_in_namespaces_share_one_graph_without_crosstalk(tmp_path):
    """Two bridge/planner pairs under /arm1 and /arm2 (``-r __ns:=``, each its own
    ``/clock``), lockstep, different clover sizes: one joint-state publisher per namespace, a
    default-QoS subscriber receives them, the parameters answer at /arm1/planner, nothing of
    ours outside the namespaces but /diagnostics, and each bridge's log holds its own arm."""
    from foznn_planner.core.kinematics import ArmKinematics
    from sim_bridge.replay import load_run

    env = isolated_env()
    sizes = {"/arm1": 0.02, "/arm2": 0.035}
    processes = []
    try:
        for ns, size in sizes.items():
            work = tmp_path / ns.strip("/")
            processes.append(
                start_sim_bridge(
                    {"pacing": "lockstep", "log_dir": str(work)}, env=env, cwd=work, namespace=ns
                )
            )
            processes.append(
                start_planner(
                    {
                        "use_sim_time": True,
                        **PACINGS["lockstep"],  # the demo's and the launch file's settings
                        "path_period": 3.0,
                        "path_size": size,
                        "path_cycles": 1,
                    },
                    env=env,
                    namespace=ns,
                    log_path=work / "planner.log",
                )
            )
        with RosClient(env) as ros:
            states = {ns: ros.subscribe(f"{ns}/joint_states", JointState) for ns in sizes}
            status = {
                ns: ros.subscribe(f"{ns}/foznn_planner/status", Float64MultiArray) for ns in sizes
            }
            diagnostics = ros.subscribe(DIAGNOSTICS_TOPIC, DiagnosticArray)
            for ns in sizes:
                logs = "\n".join(p.output()[-1500:] for p in processes)
                assert states[ns].wait_for(timeout=60) is not None, logs
                status[ns].wait_for(lambda m: m.data[CMD] == 1.0 and m.data[T] > 0.2, 60)
            topics = dict(ros.node.get_topic_names_and_types())
            outside = sorted(
                t for t in topics if not t.startswith(("/arm1/", "/arm2/")) and t not in BUILT_IN
            )
            assert outside == [DIAGNOSTICS_TOPIC], outside
            for ns in sizes:
                assert ros.node.count_publishers(f"{ns}/joint_states") == 1
                assert ros.node.count_publishers(f"{ns}/clock") == 1
                assert ros.node.count_publishers(f"{ns}/foznn_planner/joint_command") == 1
                assert ros.node.count_subscribers(f"{ns}/foznn_planner/joint_command") == 1
            assert ros.get_parameters("/arm1/planner", ["alpha", "path_size"], timeout=30) == {
                "alpha": 0.5,
                "path_size": 0.02,
            }
            assert ros.get_parameters("/arm2/planner", ["path_size"], timeout=30) == {
                "path_size": 0.035
            }
            names = set()
            assert wait_until(
                lambda: (
                    names.update(s.name for m in diagnostics.snapshot() for s in m.status)
                    or {"arm1/planner: FOZNN planner", "arm2/planner: FOZNN planner"} <= names
                ),
                30,
            ), names
            for ns in sizes:  # both arms finish their own (simulated) 3 s
                try:
                    status[ns].wait_for(
                        lambda m: m.data[CMD] == 0.0 and m.data[T] >= 3.0 - 1e-3, 240
                    )
                except TimeoutError:
                    pytest.fail(f"{ns}: {list(status[ns].latest().data)}\n{logs}")
    finally:
        codes = [p.stop(timeout=20.0) for p in reversed(processes)]
    assert codes == [0, 0, 0, 0], "\n".join(p.output()[-1500:] for p in processes)
    kinematics = ArmKinematics()
    for ns, size in sizes.items():
        (log,) = sorted((tmp_path / ns.strip("/")).glob("*.mcap"))
        run = load_run(log)
        assert run.metadata["namespace"] == ns
        assert all(t.startswith(ns + "/") or t == DIAGNOSTICS_TOPIC for t in run.topics), (
            run.topics
        )
        assert run.status.shape[0] > 1500 and run.q.shape[0] > 1500  # the replay read them
        # the arm drew its own clover: x extent 2 iota of its own planner's size
        flange = np.array([kinematics.flange_position(q) for q in run.q[::10]])
        extent = float(flange[:, 0].max() - flange[:, 0].min())
        assert extent == pytest.approx(2 * size, rel=0.1), (ns, extent)
        desired_extent = float(run.desired[:, 0].max() - run.desired[:, 0].min())
        assert desired_extent == pytest.approx(2 * size, rel=0.02), (ns, desired_extent)
        assert math.isfinite(run.flange_error.max()) and run.flange_error.max() < 5e-3
