# SPDX-License-Identifier: Apache-2.0
"""An unset or empty ROS_AUTOMATIC_DISCOVERY_RANGE gets LOCALHOST (empty means SUBNET to rmw):
the helper, the bridge module at import and a started bridge's environment."""

from __future__ import annotations

import os
import random
import subprocess
import sys
import time
from pathlib import Path

import pytest

from foznn_planner.ros_env import localhost_discovery_default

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


def child_env(**extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(random.SystemRandom().randint(1, 100))
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    env["PYTHONUNBUFFERED"] = "1"
    env.update(extra)
    return env


def test_node_module_sets_localhost_at_import_when_empty():
    code = "import os, sim_bridge.node; print(os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'])"
    out = subprocess.run(
        [sys.executable, "-c", code],
        env=child_env(ROS_AUTOMATIC_DISCOVERY_RANGE=""),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "LOCALHOST"


def test_started_bridge_runs_with_localhost_when_the_variable_is_empty(tmp_path, monkeypatch):
    """The test session's own variable empty: the BridgeProcess child gets LOCALHOST."""
    from sim_bridge.testing import BridgeProcess, random_domain_id

    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "")
    with BridgeProcess(random_domain_id(), tmp_path, {"log_enabled": False}) as bridge:
        environ = Path(f"/proc/{bridge.process.pid}/environ").read_bytes().split(b"\0")
        deadline = time.monotonic() + 30
        while "pacing" not in bridge.output() and time.monotonic() < deadline:
            time.sleep(0.1)
        running = bridge.process.poll() is None
    assert b"ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST" in environ
    assert running, bridge.output()
