# SPDX-License-Identifier: Apache-2.0
"""The planner node's real-time settings: telemetry at its own rate (the command alone on the
other ticks), realtime: auto (CPU affinity and SCHED_FIFO, or the refusal logged) and the
scheduled garbage collector, on the launch-free harness's fake arm."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest
from trajectory_msgs.msg import JointTrajectoryPoint

from foznn_planner.harness import isolated_env, planner_on_fake_arm, start_sim_bridge
from foznn_planner.interfaces import COMMAND_TOPIC, status_index

pytestmark = pytest.mark.ros

T, ERR, CMD = status_index("t"), status_index("tracking_error"), status_index("commanded")


def test_telemetry_rate_realtime_and_scheduled_collector(tmp_path):
    params = {
        "path_period": 4.0,
        "path_size": 0.03,
        "path_cycles": 0,
        "telemetry_rate": 20.0,
        "realtime": "auto",
        "realtime_priority": 10,
        "garbage_collection": "scheduled",
    }
    with planner_on_fake_arm(params, log_path=tmp_path / "planner.log") as g:
        commands = g.ros.subscribe(COMMAND_TOPIC, JointTrajectoryPoint)
        g.status.clear()
        time.sleep(2.0)
        status = np.array([m.data for m in g.status.snapshot()])
        n_commands = len(commands.snapshot())
        out = g.planner.output()
    assert status.shape[0] >= 5, out  # ~40 in 2 s at 20 Hz; a loaded machine ticks late
    # about telemetry_rate (every tick would be ~2000 in 2 s, 1 ms apart); "t" follows the
    # joint states' stamps, so single gaps jitter by a few ms; it stands still while the
    # planner holds (a fake arm the load stalls goes stale), so only the gaps between two
    # commanding statuses say how often the status comes
    moving = status[:, CMD] == 1.0
    gaps = np.diff(status[:, T])[moving[:-1] & moving[1:]]
    assert status.shape[0] <= 60 and gaps.size >= 3, (status.shape, gaps)
    assert 0.045 <= np.median(gaps) <= 0.2, gaps
    assert n_commands > 5 * status.shape[0], (n_commands, status.shape[0])  # every tick
    running = status[status[:, CMD] == 1.0]
    assert running.shape[0] > 0 and np.median(running[:, ERR]) < 2e-3  # still tracking
    assert "realtime: CPU affinity: pinned to CPU" in out, out
    assert "realtime: SCHED_FIFO: priority 10" in out or "SCHED_FIFO: refused" in out, out


def test_the_simulator_takes_the_first_cpu_and_stops_cleanly(tmp_path):
    env = isolated_env()
    params = {
        "realtime": "auto",
        "realtime_priority": 5,
        "log_dir": str(tmp_path),
        "pacing": "realtime",
    }
    with start_sim_bridge(params, env=env, log_path=tmp_path / "bridge.log") as bridge:
        assert bridge.wait_for_output("realtime: SCHED_FIFO", 60), bridge.output()
        assert bridge.wait_for_output("realtime: CPU affinity", 5), bridge.output()
        first = sorted(os.sched_getaffinity(0))[0]
        out = bridge.output()
        assert f"pinned to CPU {first} " in out or "CPU affinity: refused" in out, out
        assert bridge.stop(30, signal.SIGINT) == 0, bridge.output()
