# SPDX-License-Identifier: Apache-2.0
"""RIHS01 type hashes in the run log: ``type_hash`` reads the installed type-description JSON,
and a logged file's channels (and its ``rosbag2`` record) carry the hash rosidl computes."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from rosidl_generator_type_description import calculate_type_hash
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectoryPoint

from sim_bridge.mcap_log import RunLogger, type_hash

TYPES = ("sensor_msgs/msg/JointState", "trajectory_msgs/msg/JointTrajectoryPoint")


def installed_json(type_name: str) -> dict:
    package, kind, name = type_name.split("/")
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for prefix in [*prefixes, sys.prefix]:
        path = Path(prefix) / "share" / package / kind / f"{name}.json"
        if path.is_file():
            return json.loads(path.read_text())
    raise AssertionError(f"no {type_name} JSON installed")


def expected_hash(type_name: str) -> str:
    """The hash recomputed from the type description (REP-2011), checked against the JSON's."""
    data = installed_json(type_name)
    computed = calculate_type_hash(data["type_description_msg"])
    listed = {e["type_name"]: e["hash_string"] for e in data["type_hashes"]}
    assert listed[type_name] == computed
    return computed


@pytest.mark.parametrize("type_name", TYPES)
def test_type_hash_is_the_installed_rihs01_hash(type_name):
    value = type_hash(type_name)
    assert value.startswith("RIHS01_") and len(value) == 7 + 64
    assert value == expected_hash(type_name)


def test_type_hash_missing_or_malformed_is_empty(tmp_path, monkeypatch):
    share = tmp_path / "share" / "fake_msgs" / "msg"
    share.mkdir(parents=True)
    (share / "Thing.msg").write_text("float64 x\n")  # a .msg without its JSON
    (share / "Bad.json").write_text(
        '{"type_hashes": [{"type_name": "fake_msgs/msg/Bad", "hash_string": "RIHS01_xyz"}]}'
    )
    (share / "Broken.json").write_text("{not json")
    good = "RIHS01_" + "ab" * 32
    (share / "Good.json").write_text(
        json.dumps({"type_hashes": [{"type_name": "fake_msgs/msg/Good", "hash_string": good}]})
    )
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    assert type_hash("fake_msgs/msg/Thing") == ""
    assert type_hash("fake_msgs/msg/Bad") == ""
    assert type_hash("fake_msgs/msg/Broken") == ""
    assert type_hash("fake_msgs/msg/Good") == good
    assert type_hash("no_such_pkg/msg/X") == ""
    assert type_hash("JointState") == ""
    # the real types are still found after the first prefix (sys.prefix comes last)
    assert type_hash(TYPES[0]) == expected_hash(TYPES[0])


def test_logged_channels_and_bag_record_carry_the_hash(tmp_path):
    path = tmp_path / "run.mcap"
    logger = RunLogger(path, flush_period=0.1)
    logger.add_topic("/joint_states", TYPES[0])
    logger.add_topic("/foznn_planner/joint_command", TYPES[1])
    state = JointState()
    state.name, state.position = ["joint1"], [0.5]
    logger.write("/joint_states", state)
    point = JointTrajectoryPoint()
    point.velocities = [0.1] * 7
    logger.write("/foznn_planner/joint_command", point)
    logger.close()
    assert logger.stats.errors == 0 and logger.stats.messages == 2
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        bag = {m.name: m.metadata for m in reader.iter_metadata()}["rosbag2"]
    channels = {
        summary.schemas[c.schema_id].name: c.metadata["topic_type_hash"]
        for c in summary.channels.values()
    }
    assert channels == {t: expected_hash(t) for t in TYPES}
    topics = yaml.safe_load(bag["serialized_metadata"])["topics_with_message_count"]
    assert {
        t["topic_metadata"]["type"]: t["topic_metadata"]["type_description_hash"] for t in topics
    } == channels
