# SPDX-License-Identifier: Apache-2.0
"""SIGKILL mid-run: the log keeps everything up to at most ~1 s before the kill."""

from __future__ import annotations

import signal
import time

import pytest
from rosbags.highlevel import AnyReader

from foznn_planner.harness import isolated_env, random_domain_id, start_sim_bridge
from foznn_planner.interfaces import COMMAND_TOPIC, JOINT_STATES_TOPIC, resolve
from sim_bridge.mcap_log import recover
from sim_bridge.testing import FakePlanner

pytestmark = pytest.mark.ros

VELOCITY = [0.1, 0.0, 0.0, 0.1, 0.0, 0.0, 0.2]


def test_sigkill_loses_at_most_the_last_second(tmp_path):
    domain = random_domain_id()
    params = {"pacing": "realtime", "log_dir": str(tmp_path / "runs")}  # flush period 0.5 s
    with (
        start_sim_bridge(params, env=isolated_env(domain), cwd=tmp_path) as bridge,
        FakePlanner(
            domain, lambda s: VELOCITY, lockstep=False, publish_planner_topics=False
        ) as planner,
    ):
        assert planner.wait_for_bridge(), bridge.output()
        planner.spin_for(2.5)
        kill_ns = time.time_ns()
        rc = bridge.stop(sig=signal.SIGKILL)
        sent = len(planner.sent)
    assert rc == -signal.SIGKILL
    [log] = bridge.logs()
    # no footer/summary: not readable as is
    with pytest.raises(Exception), AnyReader([log]) as reader:  # noqa: B017
        list(reader.messages())
    report = recover(log, tmp_path / "recovered.mcap")
    assert not report.complete and report.messages > 0
    last: dict[str, int] = {}
    counts: dict[str, int] = {}
    with AnyReader([tmp_path / "recovered.mcap"]) as reader:
        for connection, timestamp, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            last[connection.topic] = max(last.get(connection.topic, 0), timestamp)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
    lost = (kill_ns - last[resolve(JOINT_STATES_TOPIC)]) / 1e9
    print(
        f"\nSIGKILL: {lost:.3f} s of joint states lost, "
        f"{counts[resolve(JOINT_STATES_TOPIC)]} kept; "
        f"{counts.get(resolve(COMMAND_TOPIC), 0)} of {sent} commands kept"
    )
    assert 0 <= lost <= 1.0
    assert counts[resolve(COMMAND_TOPIC)] >= 0.5 * sent  # ~2.5 s of commands, at most 1 s lost
