# SPDX-License-Identifier: Apache-2.0
"""foznn-replay: the report's numbers equal the logged data; playback keeps the timing."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import JointTrajectoryPoint

from foznn_planner.harness import random_domain_id
from foznn_planner.interfaces import STATUS_FIELDS, TopicNames
from sim_bridge.mcap_log import RunLogger
from sim_bridge.node import CLOCK_QOS, COMMAND_QOS, JOINT_STATES_QOS
from sim_bridge.replay import make_report
from sim_bridge.testing import FakePlanner

#: the names a run log records: fully qualified (here: the root namespace)
LOGGED = TopicNames.in_namespace("/")

pytestmark = pytest.mark.ros

N = 200  # states at 100 Hz: 2 s
PERIOD_NS = 10_000_000
BASE_NS = 1_700_000_000_000_000_000


def synthetic(t: np.ndarray) -> dict[str, np.ndarray]:
    q = 0.3 * np.sin(np.outer(t, np.arange(1, 8)) * 0.5)
    return {
        "q": q,
        "v": np.gradient(q, t, axis=0),
        "effort": 10 * np.cos(np.outer(t, np.ones(7))),
        "residual": 1e-3 * np.exp(-5 * t) + 1e-9,
        "step_time": 2e-5 + 1e-6 * (np.arange(t.size) % 7),
        "error": 1e-3 * (1 + np.sin(t)),
    }


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    path = tmp_path_factory.mktemp("replay") / "run.mcap"
    t = np.arange(N) * PERIOD_NS * 1e-9
    data = synthetic(t)
    logger = RunLogger(
        path,
        flush_period=0.1,
        run_metadata={
            "parameters": json.dumps({"pacing": "realtime"}),
            "package_version": "test",
            "git_revision": "abc",
        },
    )
    logger.add_topic(LOGGED.joint_states, "sensor_msgs/msg/JointState", [JOINT_STATES_QOS])
    logger.add_topic(LOGGED.clock, "rosgraph_msgs/msg/Clock", [CLOCK_QOS])
    logger.add_topic(LOGGED.command, "trajectory_msgs/msg/JointTrajectoryPoint", [COMMAND_QOS])
    logger.add_topic(LOGGED.status, "std_msgs/msg/Float64MultiArray", [COMMAND_QOS])
    logger.add_topic(LOGGED.flange_desired, "geometry_msgs/msg/PointStamped", [COMMAND_QOS])
    logger.add_topic(LOGGED.flange_actual, "geometry_msgs/msg/PointStamped", [COMMAND_QOS])
    for k in range(N):
        log_ns = BASE_NS + k * PERIOD_NS
        state = JointState()
        state.header.stamp.sec, state.header.stamp.nanosec = divmod(k * PERIOD_NS, 10**9)
        state.name = [f"joint{i}" for i in range(1, 8)]
        state.position, state.velocity = data["q"][k].tolist(), data["v"][k].tolist()
        state.effort = data["effort"][k].tolist()
        logger.write(LOGGED.joint_states, state, log_ns)
        clock = Clock()
        clock.clock = state.header.stamp
        logger.write(LOGGED.clock, clock, log_ns)
        command = JointTrajectoryPoint()
        command.velocities = data["v"][k].tolist() if k != 50 else [0.1] * 6  # one malformed
        logger.write(LOGGED.command, command, log_ns + 100_000)
        status = Float64MultiArray()
        status.layout.dim = [MultiArrayDimension(label=",".join(STATUS_FIELDS), size=9, stride=9)]
        row = [0.0] * len(STATUS_FIELDS)
        row[0], row[1], row[3] = t[k], data["residual"][k], data["step_time"][k]
        row[4] = k // 100  # deadline_misses, cumulative
        row[STATUS_FIELDS.index("commanded")] = 1.0
        row[STATUS_FIELDS.index("path_rate")] = 0.5 if 20 <= k < 30 else 1.0  # time-scaled
        status.data = row
        logger.write(LOGGED.status, status, log_ns + 200_000)
        for topic, offset in (
            (LOGGED.flange_desired, 0.0),
            (LOGGED.flange_actual, data["error"][k]),
        ):
            point = PointStamped()
            point.header.stamp = state.header.stamp
            point.point.x, point.point.y, point.point.z = 0.5, -0.1 + offset, 0.3
            logger.write(topic, point, log_ns + 300_000)
        if k % 20 == 0:
            time.sleep(0.03)  # several chunks (closed every 0.1 s of wall time)
    logger.close()
    assert logger.stats.errors == 0 and logger.stats.messages == 6 * N
    return path, t, data


def test_report_numbers_match_the_logged_data(log, tmp_path):
    path, t, data = log
    summary = make_report(path, tmp_path / "report", video=False)  # test_render: the video
    assert "video" not in summary
    for name in (
        "joint_angles.png",
        "joint_velocities.png",
        "efforts.png",
        "tracking_error.png",
        "residual.png",
        "loop_timing.png",
        "summary.md",
    ):
        assert (tmp_path / "report" / name).stat().st_size > 1000, name
    on_disk = json.loads((tmp_path / "report" / "summary.json").read_text())
    assert on_disk["joint_states"] == summary["joint_states"]
    assert summary["joint_states"]["count"] == N
    assert summary["joint_states"]["sim_time"] == pytest.approx(t[-1])
    assert summary["joint_states"]["wall_period"]["median"] == pytest.approx(0.01, abs=1e-6)
    for j in range(7):
        joint = summary["joints"][f"joint{j + 1}"]
        assert joint["min"] == pytest.approx(data["q"][:, j].min(), abs=1e-12)
        assert joint["max"] == pytest.approx(data["q"][:, j].max(), abs=1e-12)
        assert joint["max_abs_velocity"] == pytest.approx(np.abs(data["v"][:, j]).max())
        assert joint["max_abs_effort"] == pytest.approx(10.0, abs=1e-9)
    # no run-metadata limits in this log: the package URDF's hard limits are used
    assert summary["limits_source"] == "package URDF"
    assert summary["joints"]["joint4"]["upper"] == pytest.approx(np.radians(159))
    assert summary["within_joint_limits"] and summary["within_effort_limits"]
    assert summary["commands"] == {
        "count": N,
        "well_formed": N - 1,
        "bad": 1,
        "max_abs_velocity": pytest.approx(np.abs(np.delete(data["v"], 50, axis=0)).max()),
    }
    error = summary["tracking_error_m"]
    assert error["samples"] == N
    assert error["max"] == pytest.approx(data["error"].max(), rel=1e-9)
    assert error["rms"] == pytest.approx(np.sqrt(np.mean(data["error"] ** 2)), rel=1e-9)
    residual = summary["status"]["residual_norm"]
    assert residual["median"] == pytest.approx(np.median(data["residual"]), rel=1e-12)
    assert residual["final"] == pytest.approx(data["residual"][-1], rel=1e-12)
    step = summary["status"]["step_time"]
    assert step["p99"] == pytest.approx(np.percentile(data["step_time"], 99), rel=1e-12)
    assert summary["status"]["deadline_misses"] == 1
    assert summary["status"]["time_scaled_ticks"] == 10  # path_rate read by name
    assert summary["status"]["path_rate_min"] == 0.5
    assert summary["git_revision"] == "abc"
    md = (tmp_path / "report" / "summary.md").read_text()
    assert f"Joint states: {N}" in md and "Residual" in md


def test_cli_report_and_truncated_log(log, tmp_path):
    path, _, _ = log
    from mcap.reader import make_reader

    with open(path, "rb") as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    assert len(chunks) >= 3
    last = max(chunks, key=lambda c: c.chunk_start_offset)
    cut = tmp_path / "cut.mcap"  # as if killed while writing the last chunk
    cut.write_bytes(path.read_bytes()[: last.chunk_start_offset + last.chunk_length // 2])
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "sim_bridge.replay",
            str(cut),
            "--report",
            str(tmp_path / "r"),
            "--no-video",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert "cut short" in out.stderr
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert 0 < summary["joint_states"]["count"] < N


def test_republish_keeps_timing_rate_offset_filter_and_loop(log):
    path, _, _ = log
    domain = random_domain_id()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    clocks: list[float] = []
    with FakePlanner(domain, None, publish_planner_topics=False) as listener:
        listener.node.create_subscription(
            Clock, LOGGED.clock, lambda m: clocks.append(time.monotonic()), 10
        )
        player = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "sim_bridge.replay",
                str(path),
                "--rate",
                "2",
                "--start-offset",
                "1.0",
                "--topics",
                LOGGED.joint_states,
                "--loop",
            ],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        try:
            listener.spin_until(lambda: len(listener.states) >= 200, 30.0)
        finally:
            player.send_signal(signal.SIGINT)
            try:
                player.wait(10)
            except subprocess.TimeoutExpired:
                player.kill()
                player.wait(5)
    received = listener.states
    assert len(received) >= 200, player.stderr.read().decode() if player.stderr else ""
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in received])
    arrivals = np.array([w for w, _ in received])
    assert stamps.min() >= 1.0 - 1e-9  # --start-offset 1.0 s
    wraps = np.nonzero(np.diff(stamps) < 0)[0]
    assert wraps.size >= 1  # --loop: started over
    first_pass = slice(wraps[0] + 1, wraps[1] + 1 if wraps.size > 1 else None)
    gaps = np.diff(arrivals[first_pass])
    steps = np.diff(stamps[first_pass])
    assert np.median(steps) == pytest.approx(0.01, abs=1e-6)
    # --rate 2: 10 ms of log = 5 ms of wall
    assert np.median(gaps) == pytest.approx(0.005, abs=0.0015)
    span = arrivals[first_pass][-1] - arrivals[first_pass][0]
    assert span == pytest.approx((stamps[first_pass][-1] - stamps[first_pass][0]) / 2, rel=0.2)
    assert clocks == []  # --topics filter


def test_info_lists_topics_and_counts(log):
    from sim_bridge.replay import info

    path, _, _ = log
    text = info(path)
    assert f"Messages:          {6 * N}" in text
    assert f"  {LOGGED.joint_states}  (sensor_msgs/msg/JointState, {N} messages)" in text
    assert "git abc" in text
