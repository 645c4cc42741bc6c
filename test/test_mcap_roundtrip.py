# SPDX-License-Identifier: Apache-2.0
"""A real run's MCAP log through the independent reader ``rosbags``: every message decodes,
counts, types and timestamps are right, and the rosbag2 / run metadata records are there."""

from __future__ import annotations

import itertools
import json
import re
import signal
from collections import defaultdict

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from foznn_planner.harness import isolated_env, random_domain_id, start_sim_bridge
from foznn_planner.interfaces import TopicNames, resolve
from sim_bridge.mcap_log import type_hash
from sim_bridge.testing import FakePlanner

#: the names a run log records: fully qualified (here: the root namespace)
LOGGED = TopicNames.in_namespace("/")

pytestmark = pytest.mark.ros

VELOCITY = [0.1, -0.1, 0.2, 0.1, -0.2, 0.2, 0.3]
TYPES = {
    LOGGED.joint_states: "sensor_msgs/msg/JointState",
    LOGGED.clock: "rosgraph_msgs/msg/Clock",
    LOGGED.robot_description: "std_msgs/msg/String",
    LOGGED.command: "trajectory_msgs/msg/JointTrajectoryPoint",
    LOGGED.status: "std_msgs/msg/Float64MultiArray",
    LOGGED.diagnostics: "diagnostic_msgs/msg/DiagnosticArray",
    LOGGED.flange_desired: "geometry_msgs/msg/PointStamped",
    LOGGED.flange_actual: "geometry_msgs/msg/PointStamped",
}
PLANNER_TOPICS = (LOGGED.status, LOGGED.diagnostics, LOGGED.flange_desired, LOGGED.flange_actual)
STEPS = 1500


def stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


@pytest.fixture(scope="module")
def lockstep_run(tmp_path_factory):
    """A lockstep run of STEPS control periods with a fake planner; returns (log, planner
    record, bridge output)."""
    workdir = tmp_path_factory.mktemp("roundtrip")
    domain = random_domain_id()
    started = {"on": False}
    params = {"pacing": "lockstep", "log_dir": str(workdir / "runs"), "log_flush_period": 0.2}
    with (
        start_sim_bridge(params, env=isolated_env(domain), cwd=workdir) as bridge,
        FakePlanner(domain, lambda s: VELOCITY if started["on"] else None) as planner,
    ):
        assert planner.wait_for_bridge(), bridge.output()
        # the bridge subscribes the planner topics once it sees their publishers
        assert planner.spin_until(
            lambda: all(planner.node.count_subscribers(t) > 0 for t in PLANNER_TOPICS), 10.0
        ), bridge.output()
        started["on"] = True
        planner.send(VELOCITY)  # kick off: every new state is answered from now on
        done = planner.spin_until(lambda: len(planner.sent) >= STEPS, 60.0)
        started["on"] = False
        planner.spin_for(0.3)
        rc = bridge.stop(sig=signal.SIGINT)
        output = bridge.output()
        assert done and rc == 0, output
        logs = bridge.logs()
        record = {
            "sent": list(planner.sent),
            "diagnostics": sum(1 for i in range(1, len(planner.sent) + 1) if i % 500 == 1),
        }
    assert len(logs) == 1
    return logs[0], record, output


def test_every_message_decodes_with_right_counts_types_and_times(lockstep_run):
    path, record, output = lockstep_run
    sent = record["sent"]
    counts: dict[str, int] = defaultdict(int)
    log_times: dict[str, list[int]] = defaultdict(list)
    decoded: dict[str, list] = defaultdict(list)
    with AnyReader([path]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == TYPES
        for connection, timestamp, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)  # raises on any bad message
            counts[connection.topic] += 1
            log_times[connection.topic].append(timestamp)
            decoded[connection.topic].append(msg)
        assert {c.topic: c.msgcount for c in reader.connections} == dict(counts)
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    # commands as received (reliable): all of them, in order, with their values
    assert counts[LOGGED.command] == len(sent) >= STEPS
    np.testing.assert_array_equal([list(m.velocities) for m in decoded[LOGGED.command]], sent)
    # planner topics, subscribed before the first command: every message
    for topic in (LOGGED.status, LOGGED.flange_desired, LOGGED.flange_actual):
        assert counts[topic] == len(sent), topic
    assert counts[LOGGED.diagnostics] == record["diagnostics"]
    assert counts[LOGGED.robot_description] == 1
    assert '<robot name="rizon4"' in decoded[LOGGED.robot_description][0].data
    # one state per control period: stamps 0..steps ms (a few re-sends may repeat one)
    stamps = [stamp_ns(m.header.stamp) for m in decoded[LOGGED.joint_states]]
    steps = len(sent)  # each good command advanced one period
    assert sorted(set(stamps)) == [k * 1_000_000 for k in range(steps + 1)]
    assert all(b >= a for a, b in itertools.pairwise(stamps))
    assert counts[LOGGED.clock] == counts[LOGGED.joint_states]
    assert [stamp_ns(m.clock) for m in decoded[LOGGED.clock]] == stamps
    # log times: wall-clock ns, non-decreasing per topic, within the run
    for topic, times in log_times.items():
        assert all(b >= a for a, b in itertools.pairwise(times)), topic
    first = min(t[0] for t in log_times.values())
    last = max(t[-1] for t in log_times.values())
    assert 0 < last - first < 120e9 and first > 1.5e18
    # the state reflects the commands: velocities tracked in the second half
    final = decoded[LOGGED.joint_states][-1]
    assert np.abs(np.array(final.velocity) - VELOCITY).max() < 0.02
    # QoS of the publishers, in rosbag2's form
    # joint states reliable, as joint_state_broadcaster (a default-QoS subscriber gets them)
    assert qos[LOGGED.joint_states][0].reliability.name.lower() == "reliable"
    assert qos[LOGGED.command][0].reliability.name.lower() == "reliable"
    assert qos[LOGGED.robot_description][0].durability.name.lower() == "transient_local"
    match = re.search(r"real-time factor ([0-9.]+)", output)
    assert match, output
    print(
        f"\nlockstep real-time factor {float(match.group(1)):.2f}, "
        f"{path.stat().st_size / 1e3:.0f} kB for {steps} periods"
    )


def test_rosbag2_and_run_metadata_records(lockstep_run):
    path, record, _ = lockstep_run
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        header = reader.get_header()
        summary = reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        schemas = {s.name: s for s in summary.schemas.values()}
        channels = list(summary.channels.values())
        chunk_compressions = {c.compression for c in summary.chunk_indexes}
    assert header.profile == "ros2"
    assert chunk_compressions == {"zstd"} and len(summary.chunk_indexes) >= 2
    assert all(s.encoding == "ros2msg" for s in schemas.values())
    joint_state = schemas["sensor_msgs/msg/JointState"].data.decode()
    assert "MSG: std_msgs/Header" in joint_state and "MSG: builtin_interfaces/Time" in joint_state
    assert all(
        c.message_encoding == "cdr" and "offered_qos_profiles" in c.metadata for c in channels
    )
    # RIHS01 type hashes as rosbag2 in Jazzy writes them (test_mcap_type_hash checks the value)
    for c in channels:
        assert c.metadata["topic_type_hash"] == type_hash(summary.schemas[c.schema_id].name)
        assert re.fullmatch(r"RIHS01_[0-9a-f]{64}", c.metadata["topic_type_hash"]), c.topic
    bag = yaml.safe_load(metadata["rosbag2"]["serialized_metadata"])
    assert bag["version"] == 9 and bag["storage_identifier"] == "mcap"
    assert bag["message_count"] == summary.statistics.message_count
    per_topic = {
        t["topic_metadata"]["name"]: t["message_count"] for t in bag["topics_with_message_count"]
    }
    counted = {
        summary.channels[cid].topic: n
        for cid, n in summary.statistics.channel_message_counts.items()
    }
    assert per_topic == counted
    assert per_topic[LOGGED.command] == len(record["sent"])
    run = metadata["foznn_run"]
    params = json.loads(run["parameters"])
    assert params["pacing"] == "lockstep" and len(params["kp"]) == 7
    assert run["package_version"] == "0.1.0"
    assert "git_revision" in run and len(json.loads(run["joint_upper_limits"])) == 7
    # the names the bridge resolved (root namespace here): the replay maps them back
    assert run["namespace"] == "/" and run["node_name"] == "/sim_bridge"
    assert json.loads(run["topics"]) == {
        topic: resolve(topic) for topic in json.loads(run["topics"])
    }
    named, logged = set(json.loads(run["topics"]).values()), {c.topic for c in channels}
    # every channel is named; only the live-target topics, unpublished in this run, have none
    assert logged <= named
    assert named - logged <= {LOGGED.target_point, LOGGED.target_pose}


def test_report_of_the_real_run(lockstep_run, tmp_path):
    from sim_bridge.replay import make_report

    path, record, _ = lockstep_run
    summary = make_report(path, tmp_path / "report")
    assert summary["limits_source"] == "run metadata"
    assert summary["joint_states"]["count"] == len(record["sent"]) + 1  # unique stamps
    assert summary["commands"]["count"] == len(record["sent"])
    assert summary["status"]["count"] == len(record["sent"])
    assert summary["tracking_error_m"]["samples"] == len(record["sent"])
    assert summary["tracking_error_m"]["max"] == pytest.approx(1e-4, rel=1e-6)
    assert summary["within_joint_limits"] and summary["within_effort_limits"]
    assert summary["parameters"]["pacing"] == "lockstep"
    assert (tmp_path / "report" / "joint_angles.png").stat().st_size > 1000
    # the video of the run (skipped only where no OpenGL context can be made)
    video = summary["video"]
    if "skipped" in video:
        pytest.skip(video["skipped"])
    steps = len(record["sent"])  # 1 ms each: 30 fps frames over that much simulation time
    assert video["frames"] == int(steps * 1e-3 * 30 + 1e-9) + 1
    assert 0 < (tmp_path / "report" / video["file"]).stat().st_size == video["size_bytes"]
