# SPDX-License-Identifier: Apache-2.0
"""``foznn-replay --recover``: a SIGKILLed bridge's log becomes a file plain readers open."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from foznn_planner.harness import isolated_env, random_domain_id, start_sim_bridge
from sim_bridge.replay import main as replay_main
from sim_bridge.testing import FakePlanner

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
VELOCITY = [0.1, 0.0, 0.0, 0.1, 0.0, 0.0, 0.2]


def _replay(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    return subprocess.run(
        [sys.executable, "-m", "sim_bridge.replay", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.fixture(scope="module")
def killed_log(tmp_path_factory) -> Path:
    """The log of a realtime bridge SIGKILLed after ~2 s of commands and planner topics."""
    tmp = tmp_path_factory.mktemp("killed")
    domain = random_domain_id()
    params = {"pacing": "realtime", "log_dir": str(tmp / "runs"), "log_flush_period": 0.2}
    with (
        start_sim_bridge(params, env=isolated_env(domain), cwd=tmp) as bridge,
        FakePlanner(domain, lambda s: VELOCITY, lockstep=False) as planner,
    ):
        assert planner.wait_for_bridge(), bridge.output()
        planner.spin_for(2.0)
        assert bridge.stop(sig=signal.SIGKILL) == -signal.SIGKILL
    [log] = bridge.logs()
    return log


def test_recover_cli_makes_a_killed_log_readable_by_plain_readers(killed_log, tmp_path):
    # as is, a seeking reader fails (no summary / footer)
    with pytest.raises(Exception), open(killed_log, "rb") as stream:  # noqa: B017
        list(make_reader(stream).iter_messages())
    out = tmp_path / "fixed.mcap"
    result = _replay(str(killed_log), "--recover", "-o", str(out))
    assert result.returncode == 0, result.stdout + result.stderr
    total = int(re.search(r"recovered (\d+) messages into", result.stdout).group(1))
    reported = {
        m.group(1): int(m.group(2)) for m in re.finditer(r"^  (\S+): (\d+)$", result.stdout, re.M)
    }
    assert "cut short" in result.stdout
    assert total > 1000 and sum(reported.values()) == total
    # a channel whose first messages were still unwritten at the kill is listed with 0
    # (seen for /diagnostics under load); readers list only what has messages
    with_messages = {topic: n for topic, n in reported.items() if n > 0}
    with open(out, "rb") as stream:
        reader = make_reader(stream)
        assert reader.get_summary() is not None
        plain = Counter(channel.topic for _, channel, _ in reader.iter_messages())
    assert dict(plain) == with_messages
    with AnyReader([out]) as reader:
        seen = Counter()
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            seen[connection.topic] += 1
    assert dict(seen) == with_messages
    assert {"/joint_states", "/clock"} <= set(reported)


def test_recover_default_output_and_no_overwrite(killed_log, tmp_path, capsys):
    copy = tmp_path / "run.mcap"
    copy.write_bytes(killed_log.read_bytes())
    assert replay_main([str(copy), "--recover"]) == 0
    assert (tmp_path / "run.recovered.mcap").is_file()
    assert replay_main([str(copy), "--recover", "-o", str(copy)]) == 2
    assert copy.read_bytes() == killed_log.read_bytes()  # the source is never touched
    assert "overwrite" in capsys.readouterr().err


def test_recover_of_a_complete_log_is_a_copy(tmp_path, capsys):
    from sim_bridge.mcap_log import RunLogger

    path = tmp_path / "ok.mcap"
    logger = RunLogger(path, flush_period=0.05)
    logger.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    for i in range(10):
        logger.write("/joint_states", b"\x00\x01\x00\x00" + bytes(60), log_time_ns=i + 1)
    logger.close()
    assert replay_main([str(path), "--recover", "-o", str(tmp_path / "c.mcap")]) == 0
    out = capsys.readouterr().out
    assert ": complete" in out and "recovered 10 messages" in out
