# SPDX-License-Identifier: Apache-2.0
"""The planner node with ``path_kind: target`` against the fake arm: targets over topics reach
the core's slot (their stamp shows in the status), bad ones are rejected and counted."""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin
import pytest
from geometry_msgs.msg import PointStamped, PoseStamped
from rclpy.qos import qos_profile_sensor_data
from std_msgs.msg import Float64MultiArray

from foznn_planner.core.kinematics import ArmKinematics
from foznn_planner.core.status import Status
from foznn_planner.core.targets import TargetFlag
from foznn_planner.harness import planner_on_fake_arm
from foznn_planner.interfaces import STATUS_TOPIC, TARGET_POINT_TOPIC, TARGET_POSE_TOPIC

pytestmark = pytest.mark.ros


def _stamp(msg, node) -> float:
    msg.header.stamp = node.get_clock().now().to_msg()
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def test_point_and_pose_targets_are_followed_and_bad_ones_rejected(tmp_path):
    params = {"path_kind": "target", "task": "pose", "state_timeout": 0.5}
    with planner_on_fake_arm(params, log_path=tmp_path / "planner.log") as g:
        ros, node = g.ros, g.ros.node
        point = ros.publisher(TARGET_POINT_TOPIC, PointStamped, qos_profile_sensor_data)
        pose = ros.publisher(TARGET_POSE_TOPIC, PoseStamped, qos_profile_sensor_data)
        status = ros.subscribe(STATUS_TOPIC, Float64MultiArray)
        start = status.wait_for(lambda m: m.data[Status.COMMANDED] == 1.0, 10.0)
        rejected0 = start.data[Status.TARGETS_REJECTED]
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and not (
            point.get_subscription_count() and pose.get_subscription_count()
        ):
            time.sleep(0.05)
        # a point 5 cm towards the base: the status carries its stamp, the arm gets there
        target = np.array([0.637, -0.113, 0.327])
        msg = PointStamped()
        msg.header.frame_id = "base_link"
        msg.point.x, msg.point.y, msg.point.z = target
        for _ in range(3):
            stamp = _stamp(msg, node)
            point.publish(msg)
            time.sleep(0.05)
        try:
            seen = status.wait_for(lambda m: m.data[Status.TARGET_STAMP] == stamp, 5.0)
        except TimeoutError:
            raise AssertionError(f"{stamp!r}: last status {list(status.latest().data)}") from None
        assert int(seen.data[Status.TARGET_FLAGS]) & TargetFlag.FRESH
        arrived = status.wait_for(lambda m: m.data[Status.TARGET_DISTANCE] < 2e-3, 10.0)
        assert arrived.data[Status.ORIENTATION_ERROR] < 1e-2
        # bad messages: another frame, a zero quaternion, a NaN; never reach the solver
        bad_frame = PointStamped()
        bad_frame.header.frame_id = "tool0"
        bad_frame.point.x = 0.5
        bad_quat = PoseStamped()
        bad_quat.header.frame_id = "base_link"
        bad_quat.pose.position.x = 0.5
        bad_quat.pose.orientation.w = 0.0  # a zero quaternion (the default is w = 1)
        bad_nan = PointStamped()
        bad_nan.header.frame_id = "base_link"
        bad_nan.point.x = float("nan")
        for bad in (bad_frame, bad_quat, bad_nan):
            _stamp(bad, node)
        for bad, pub in ((bad_frame, point), (bad_quat, pose), (bad_nan, point)):
            pub.publish(bad)
            time.sleep(0.02)
        counted = status.wait_for(lambda m: m.data[Status.TARGETS_REJECTED] >= rejected0 + 3, 5.0)
        assert counted.data[Status.TARGET_STAMP] == stamp  # the good target is still in use
        assert counted.data[Status.COMMANDED] == 1.0
        # a pose target turned 0.1 rad about the base z axis: the orientation follows
        q = PoseStamped()
        q.header.frame_id = "base_link"
        q.pose.position.x, q.pose.position.y, q.pose.position.z = target
        # the flange at the ROS initial pose is Ry(pi); Rz(0.1) Ry(pi) as a quaternion
        half = 0.05
        qz = np.array([0.0, 0.0, np.sin(half), np.cos(half)])
        qy = np.array([0.0, 1.0, 0.0, 0.0])
        x1, y1, z1, w1 = qz
        x2, y2, z2, w2 = qy
        q.pose.orientation.x = w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2
        q.pose.orientation.y = w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2
        q.pose.orientation.z = w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2
        q.pose.orientation.w = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
        stamp = _stamp(q, node)
        pose.publish(q)
        status.wait_for(lambda m: m.data[Status.TARGET_STAMP] == stamp, 5.0)
        R_target = pin.Quaternion(
            q.pose.orientation.w, q.pose.orientation.x, q.pose.orientation.y, q.pose.orientation.z
        ).toRotationMatrix()
        kin = ArmKinematics()
        deadline, angle = time.monotonic() + 10.0, np.inf
        while time.monotonic() < deadline and angle > 2e-3:
            time.sleep(0.1)
            R = kin.flange_rotation(list(g.arm.q))
            angle = float(np.linalg.norm(pin.log3(R_target @ R.T)))
        assert angle <= 2e-3
        assert status.latest().data[Status.COMMANDED] == 1.0


def test_foznn_target_waits_for_its_subscribers_before_the_first_row():
    """--wait-subscribers: no row is written before the reader matched (best-effort rows
    written before discovery reach nobody: without the wait a reader started beside the
    publisher missed the first seconds of its stream); exit 1 when nobody comes."""
    import subprocess
    import sys

    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from foznn_planner.harness import RosClient, isolated_env, wait_until
    from foznn_planner.target_publisher import build_stream, parser

    env = isolated_env()
    options = ["--rate", "50", "--duration", "0.5", "--wait-subscribers", "1"]
    argv = [sys.executable, "-m", "foznn_planner.target_publisher", *options]
    rows = build_stream(parser().parse_args(options))  # t = 0, 0.02, ..., 0.5 s
    # best effort as the publisher's, but deep: on a loaded machine the publisher catches up
    # late rows in a burst, which a 5-deep reader history would partly overwrite (that is not
    # what this checks)
    deep = QoSProfile(depth=len(rows), reliability=ReliabilityPolicy.BEST_EFFORT)
    with RosClient(env) as ros:
        targets = ros.subscribe(TARGET_POINT_TOPIC, PointStamped, qos=deep)
        done = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=60.0)
        assert done.returncode == 0, done.stderr
        # the rows on the way to this client's reader (its executor thread lags on a loaded
        # machine: a fixed 0.2 s wait saw 23 of 26 there)
        wait_until(lambda: len(targets) >= len(rows) - 1, 10.0)
        got = np.array([[m.point.x, m.point.y, m.point.z] for m in targets.snapshot()])
    assert len(got) >= len(rows) - 1, done.stderr
    # the stream's first rows arrived (without the wait the reader got none of them)
    assert np.allclose(got[0], rows[0, 1:4]) or np.allclose(got[0], rows[1, 1:4]), got[:3]
    alone = subprocess.run(
        [*argv, "--wait-timeout", "0.5"], env=isolated_env(), capture_output=True, text=True
    )
    assert alone.returncode == 1 and "0 of 1 subscribers" in alone.stderr, alone.stderr


def test_a_low_telemetry_rate_still_reports_the_first_tick_of_each_target():
    """telemetry_rate 2 Hz: the status comes twice a second, and at the first tick that
    takes up a new target (a client times its targets by it; bench/target_latency.py)."""
    params = {"path_kind": "target", "state_timeout": 0.5, "telemetry_rate": 2.0}
    with planner_on_fake_arm(params) as g:
        ros, node = g.ros, g.ros.node
        point = ros.publisher(TARGET_POINT_TOPIC, PointStamped, qos_profile_sensor_data)
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and not point.get_subscription_count():
            time.sleep(0.05)
        msg = PointStamped()
        msg.header.frame_id = "base_link"
        stamps = []
        g.status.clear()
        for k in range(20):  # 1 mm steps, one every 50 ms (50 ticks apart)
            msg.point.x, msg.point.y, msg.point.z = 0.687 - 1e-3 * k, -0.113, 0.327
            stamps.append(_stamp(msg, node))
            point.publish(msg)
            time.sleep(0.05)
        time.sleep(0.6)
        status = [m.data for m in g.status.snapshot()]
    first = {}
    for s in status:
        first.setdefault(s[Status.TARGET_STAMP], s[Status.TARGET_AGE])
    reported = [t for t in stamps if t in first]
    # (best effort: allow one lost on the way); at 2 Hz alone 2-3 of the 20 would show
    assert len(reported) >= len(stamps) - 1, (len(reported), len(status))
    # each first status is that of the tick that took the target up: a target arrived within
    # about a tick before it (not up to the 0.5 s of the telemetry period)
    assert np.median([first[t] for t in reported]) < 0.01, [first[t] for t in reported]
    assert len(status) <= len(stamps) + 6, len(status)  # not a status every tick
