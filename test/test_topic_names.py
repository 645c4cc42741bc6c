# SPDX-License-Identifier: Apache-2.0
"""interfaces.TopicNames: one field a topic, the nodes' names and their fully-qualified forms."""

from __future__ import annotations

from dataclasses import astuple

from foznn_planner import interfaces
from foznn_planner.interfaces import TopicNames


def test_fields_are_every_topic_of_the_two_nodes():
    names = TopicNames()
    live_targets = {interfaces.TARGET_POINT_TOPIC, interfaces.TARGET_POSE_TOPIC}
    assert set(astuple(names)) == set(interfaces.TOPICS) | live_targets
    assert len(astuple(names)) == len(interfaces.TOPICS) + len(live_targets)
    assert names.joint_states == interfaces.JOINT_STATES_TOPIC == "joint_states"
    assert names.command == "foznn_planner/joint_command"
    assert names.clock == "/clock" and names.diagnostics == "/diagnostics"


def test_in_namespace_resolves_every_name():
    root = TopicNames.in_namespace("/")
    assert root.joint_states == "/joint_states"
    assert root.robot_description == "/robot_description"
    assert root.flange_actual == "/foznn_planner/flange_actual"
    arm = TopicNames.in_namespace("arm1/")
    assert arm.status == "/arm1/foznn_planner/status"
    assert arm.target_pose == "/arm1/foznn_planner/target_pose"
    assert (arm.clock, arm.diagnostics) == ("/clock", "/diagnostics")  # absolute: kept
    for relative, full in zip(astuple(TopicNames()), astuple(arm), strict=True):
        assert full == interfaces.resolve(relative, "/arm1")
