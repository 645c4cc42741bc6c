# SPDX-License-Identifier: Apache-2.0
"""The bridge with a full disk: the run log stops cleanly, the arm is still simulated and held,
the stop summary and the exit status (3) say the log is incomplete, the file is recoverable.

The full disk is ``RLIMIT_FSIZE`` in the child (with SIGXFSZ ignored, a write past the limit
fails with ``EFBIG``, as one past a full disk fails with ``ENOSPC``).
"""

from __future__ import annotations

import bisect
import os
import re
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from foznn_planner.harness import random_domain_id
from sim_bridge.mcap_log import recover
from sim_bridge.testing import FakePlanner

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
VELOCITY = [0.1, 0.0, 0.0, 0.1, 0.0, 0.0, 0.2]
FILE_LIMIT = 150_000  # bytes: ~1-2 s of a 1 kHz run log


def _limit_file_size() -> None:  # in the child, before exec
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (FILE_LIMIT, FILE_LIMIT))


def _wait_for(path: Path, text: str, timeout: float, planner: FakePlanner) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if text in path.read_text(errors="replace"):
            return True
        planner.spin_for(0.05)
    return False


@pytest.mark.skipif(not hasattr(resource, "RLIMIT_FSIZE"), reason="needs RLIMIT_FSIZE")
def test_disk_full_log_stops_cleanly_arm_held_exit_3(tmp_path):
    domain = random_domain_id()
    env = dict(os.environ)
    env.update(
        ROS_DOMAIN_ID=str(domain),
        ROS_LOG_DIR=str(tmp_path / "ros_log"),
        PYTHONUNBUFFERED="1",
        PYTHONPATH=os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]),
    )
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    args = [sys.executable, "-m", "sim_bridge.node", "--ros-args"]
    for rule in (
        "pacing:=realtime",
        f"log_dir:={tmp_path / 'runs'}",
        "log_flush_period:=0.1",
        "command_timeout:=0.1",
    ):
        args += ["-p", rule]
    err_path = tmp_path / "bridge.err"
    phase = {"send": True}
    with open(err_path, "wb") as err, open(tmp_path / "bridge.out", "wb") as out:
        proc = subprocess.Popen(
            args, cwd=tmp_path, env=env, stdout=out, stderr=err, preexec_fn=_limit_file_size
        )
        try:
            with FakePlanner(
                domain,
                lambda s: VELOCITY if phase["send"] else None,
                lockstep=False,
                publish_planner_topics=True,
            ) as planner:
                assert planner.wait_for_bridge(30.0), err_path.read_text()
                assert _wait_for(err_path, "write failed", 30.0, planner), err_path.read_text()
                failed_at = time.monotonic()
                planner.spin_for(1.0)  # still commanded after the failure
                phase["send"] = False
                assert _wait_for(err_path, "holding position", 5.0, planner)
                planner.spin_for(1.0)  # the hold settles

                def first_late() -> int:  # the first state received 1.5 s after the failure
                    return bisect.bisect_right(
                        planner.states, failed_at + 1.5, key=lambda state: state[0]
                    )

                # the simulation goes on: states keep coming (waited for until 100 came, as
                # slowly as a loaded machine delivers them to this process)
                planner.spin_until(lambda: len(planner.states) - first_late() > 100, 20.0)
                late = [m for _, m in planner.states[first_late() :]]
            proc.send_signal(signal.SIGINT)
            rc = proc.wait(30.0)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(5.0)
    text = err_path.read_text(errors="replace")
    # the simulation went on after the log failed, and holds the arm without commands
    assert len(late) > 100, text
    assert max(abs(v) for v in late[-1].velocity) < 0.01
    assert "Traceback" not in text, text
    assert rc == 3, text
    match = re.search(r"log INCOMPLETE: (\d+) messages kept, (\d+) dropped", text)
    assert match, text
    kept, dropped = int(match.group(1)), int(match.group(2))
    assert kept > 0 and dropped > 0
    assert "foznn-replay --recover" in text
    [log] = sorted((tmp_path / "runs").glob("*.mcap"))
    assert log.stat().st_size <= FILE_LIMIT
    fixed = tmp_path / "fixed.mcap"
    report = recover(log, fixed)
    assert report.messages == kept  # the summary counts exactly what the file holds
    with open(fixed, "rb") as stream:
        assert sum(1 for _ in make_reader(stream).iter_messages()) == kept
    with AnyReader([fixed]) as reader:
        assert sum(1 for _ in reader.messages()) == kept
