# SPDX-License-Identifier: Apache-2.0
"""Topic names and params-file sections without a ROS graph (pure string functions)."""

from __future__ import annotations

import yaml

from foznn_planner import interfaces
from foznn_planner.params_file import node_fqn_from_args, unmatched_params_file_sections


def test_relative_names_resolve_into_the_namespace_and_back():
    assert interfaces.resolve(interfaces.JOINT_STATES_TOPIC) == "/joint_states"
    assert interfaces.resolve(interfaces.STATUS_TOPIC, "arm1/") == "/arm1/foznn_planner/status"
    assert interfaces.resolve(interfaces.CLOCK_TOPIC, "/arm1") == "/clock"  # absolute
    assert interfaces.resolve(interfaces.DIAGNOSTICS_TOPIC, "/arm1") == "/diagnostics"
    for ns in ("/", "/arm1", "/a/b"):
        for topic in interfaces.TOPICS:
            assert interfaces.logical_topic(interfaces.resolve(topic, ns), ns) == topic
    assert interfaces.logical_topic("/arm1/clock", "/arm1") == interfaces.CLOCK_TOPIC
    assert interfaces.logical_topic("/arm2/joint_states", "/arm1") is None
    assert interfaces.logical_topic("/joint_states", "/arm1") is None


def test_the_node_name_comes_from_the_ros_args():
    assert node_fqn_from_args(["x"], "planner") == "/planner"
    args = ["x", "--ros-args", "-r", "__ns:=/arm1", "-r", "other:__node:=y"]
    assert node_fqn_from_args(args, "planner") == "/arm1/planner"
    args = ["x", "--ros-args", "-r", "__ns:=arm2/", "--remap", "planner:__node:=p2"]
    assert node_fqn_from_args(args, "planner") == "/arm2/p2"
    assert node_fqn_from_args(["x", "-r", "__ns:=/arm1"], "planner") == "/planner"  # not ROS


def test_a_plain_section_does_not_match_a_namespaced_node(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(
        yaml.safe_dump({k: {"ros__parameters": {"alpha": 0.5}} for k in ("planner", "/**")})
    )
    root = ["x", "--ros-args", "--params-file", str(path)]
    assert unmatched_params_file_sections(root, "planner") == []
    namespaced = [*root, "-r", "__ns:=/arm1"]
    assert unmatched_params_file_sections(namespaced, "planner") == [(str(path), "planner")]
    assert unmatched_params_file_sections(root, "planner", "/arm1") == [(str(path), "planner")]
