# SPDX-License-Identifier: Apache-2.0
"""An unset or empty ROS_AUTOMATIC_DISCOVERY_RANGE gets LOCALHOST (empty means SUBNET to rmw):
the helper, the bridge module at import and a started bridge's environment."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from foznn_planner.harness import isolated_env, wait_until
from foznn_planner.ros_env import localhost_discovery_default

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("value", [None, "", "  "])
def test_discovery_default_is_localhost_when_unset_or_empty(value):
    env = {} if value is None else {"ROS_AUTOMATIC_DISCOVERY_RANGE": value}
    assert localhost_discovery_default(env) == "LOCALHOST"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"


@pytest.mark.parametrize("value", ["SUBNET", "OFF", "SYSTEM_DEFAULT", "LOCALHOST"])
def test_discovery_default_keeps_a_value(value):
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": value}
    assert localhost_discovery_default(env) == value


def _range_after_import(**extra: str) -> list[str]:
    code = (
        "import os, sim_bridge.node; "
        "print(os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']); "
        "print(os.environ.get('FASTRTPS_DEFAULT_PROFILES_FILE', ''))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        env=isolated_env(ROS_AUTOMATIC_DISCOVERY_RANGE="", **extra),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.splitlines()


def test_node_module_sets_localhost_at_import_when_empty():
    """Empty -> LOCALHOST at import; the transport profile is only chosen in ``main``."""
    assert _range_after_import() == ["LOCALHOST", ""]


def test_started_bridge_runs_with_localhost_when_the_variable_is_empty(tmp_path, monkeypatch):
    """The test session's own variable empty: the bridge child (harness) gets LOCALHOST."""
    from foznn_planner.harness import isolated_env, random_domain_id, start_sim_bridge

    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "")
    env = isolated_env(random_domain_id())
    with start_sim_bridge({"log_enabled": False}, env=env, cwd=tmp_path) as bridge:
        deadline = time.monotonic() + 30
        while "pacing" not in bridge.output() and time.monotonic() < deadline:
            time.sleep(0.1)
        environ = Path(f"/proc/{bridge.proc.pid}/environ").read_bytes().split(b"\0")
        running = bridge.proc.poll() is None
        out = bridge.output()
    assert running, out
    assert b"ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST" in environ, out


# ---------------------------------------------------------------------------- UDP localhost
def test_udp_localhost_profile_replaces_shm_only_in_localhost_mode(tmp_path):
    import xml.etree.ElementTree as ET

    from foznn_planner.ros_env import udp_localhost_transport

    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    assert udp_localhost_transport(env, str(tmp_path))
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    profile = Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"])
    root = ET.parse(profile).getroot()  # well-formed
    text = profile.read_text()
    assert "<useBuiltinTransports>false</useBuiltinTransports>" in text
    assert "<address>127.0.0.1</address>" in text and "SHM" not in text
    assert root.tag.endswith("profiles")
    for kept in (
        {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"},
        {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "FOZNN_KEEP_SHM": "1"},
        {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "FASTRTPS_DEFAULT_PROFILES_FILE": "x"},
        {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"},
        {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_STATIC_PEERS": "10.0.0.2"},
    ):
        before = dict(kept)
        assert not udp_localhost_transport(kept, str(tmp_path))
        assert kept == before


def test_started_bridge_has_no_shared_memory_transport(tmp_path):
    """The bridge's Fast DDS participant runs no shared-memory listener thread (``dds.shm.*``);
    it still talks to this LOCALHOST test process (which has one)."""
    from foznn_planner.harness import isolated_env, random_domain_id, start_sim_bridge
    from sim_bridge.testing import FakePlanner

    domain = random_domain_id()
    with (
        start_sim_bridge({"log_enabled": False}, env=isolated_env(domain), cwd=tmp_path) as bridge,
        FakePlanner(domain, None, lockstep=False) as watcher,
    ):
        assert watcher.wait_for_bridge(), bridge.output()
        tasks = Path(f"/proc/{bridge.proc.pid}/task")
        names = {(t / "comm").read_text().strip() for t in tasks.iterdir()}
    assert any(n.startswith("dds.udp") for n in names), names
    assert not any(n.startswith("dds.shm") for n in names), names


_CHILD = """
import sys, time
from foznn_planner.ros_env import PARENT_PID_VARIABLE, end_with_parent
import os
end_with_parent()
print("ready", PARENT_PID_VARIABLE in os.environ, flush=True)
time.sleep(120)
"""

_STARTER = """
import os, sys, time
from foznn_planner.harness import NodeProcess
child = NodeProcess([sys.executable, "-c", sys.argv[1]], dict(os.environ), log_path=sys.argv[2])
print(child.pid, flush=True)
time.sleep(120)
"""


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            return f.read().rsplit(b")", 1)[1].split()[0] != b"Z"
    except OSError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl PR_SET_PDEATHSIG: Linux")
def test_a_process_the_harness_starts_ends_with_the_process_that_started_it(tmp_path):
    """A killed test process (or a timed-out CI job) must leave no node running: the child
    of a NodeProcess gets SIGTERM when its starter dies, and does not pass the variable on."""
    log = tmp_path / "child.log"
    starter = subprocess.Popen(
        [sys.executable, "-c", _STARTER, _CHILD, str(log)],
        env=isolated_env(),
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        child = int(starter.stdout.readline())

        def ready() -> bool:
            return log.exists() and "ready" in log.read_text()

        assert wait_until(ready, 60), log.read_text() if log.exists() else "no output"
        assert log.read_text().split() == ["ready", "False"]  # not inherited further
        assert _alive(child)
        starter.kill()  # SIGKILL: the starter cannot clean up
        starter.wait(10)
        gone = wait_until(lambda: not _alive(child), 10)
        assert gone, "the child outlived the process that started it"
    finally:
        starter.kill()
        starter.wait(10)


def test_the_parent_variable_is_not_passed_on():
    from foznn_planner.ros_env import PARENT_PID_VARIABLE, end_with_parent

    env = {PARENT_PID_VARIABLE: "not a pid", "OTHER": "1"}
    end_with_parent(env)  # not a pid: nothing to follow
    assert env == {"OTHER": "1"}
