# SPDX-License-Identifier: Apache-2.0
"""A planner frozen with SIGSTOP must not freeze the bridge: many SIGSTOP/SIGCONT cycles of a
commanding fake planner (a child process); a third node (the watcher) records the bridge's
joint states with their wall receive times.

The freeze this guards against (found with gdb): the control thread blocked in
``rcl_publish`` -> Fast DDS ``SharedMemManager::Port::try_push`` -> a lock of the stopped
planner's shared-memory port, with the GIL held, so the whole bridge stood still (2.0 s measured
once in 14 cycles; the simulation time advanced 1 ms; with this test and ``FOZNN_KEEP_SHM=1``,
the old transport: a standstill of the whole 0.6 s stop in 2 of 2 runs).  The bridge now uses
UDP on the loopback interface (:func:`foznn_planner.ros_env.udp_localhost_transport`).
Asserted over the stopped windows (all but :data:`MAX_LONG` of them, the median far below):

* the bridge's simulation never stands still: between two consecutive states the watcher
  receives, the wall gap minus the simulation time between them stays below
  :data:`MAX_STANDSTILL` (0.009-0.030 s measured on the loaded 2-core machine);
* the joint-state stream has no wall gap above :data:`MAX_GAP`;
* the bridge logs a hold in every cycle and resumes after it (every window).
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from foznn_planner.harness import isolated_env, random_domain_id, start_sim_bridge, wait_until

ROOT = Path(__file__).resolve().parents[1]
CYCLES = 16
STOPPED = 0.6  # s of wall time the planner is stopped in each cycle (> command_timeout)
RUNNING = 0.3  # s it runs between the stops
#: largest standstill [s] of the bridge's simulation seen by the watcher (a state's wall gap to
#: the previous one minus the simulation time between them); the old freeze was the whole stop
MAX_STANDSTILL = 0.4
#: largest wall gap [s] in the joint states while the planner is stopped (1 kHz states)
MAX_GAP = 0.5
#: how many cycles may exceed MAX_STANDSTILL or MAX_GAP (the freeze: every cycle)
MAX_LONG = CYCLES // 4

pytestmark = [pytest.mark.ros, pytest.mark.slow]

#: the start of both children (a FakePlanner on the domain sys.argv[1]): spin() spins a node
#: until SIGTERM
CHILD = """
import json, signal, sys
from sim_bridge.testing import FakePlanner
running = True
def stop(*_):
    global running
    running = False
signal.signal(signal.SIGTERM, stop)
def spin(node):
    while running:
        node.spin_for(0.05)
"""
#: the commanding planner
PLANNER = (
    CHILD
    + """
with FakePlanner(int(sys.argv[1]), lambda s: [0.05] * 7, lockstep=False) as planner:
    print("planner up", flush=True)
    spin(planner)
"""
)
#: the watcher: records (monotonic receive time [s], stamp [s]) of every joint state
WATCHER = (
    CHILD
    + """
with FakePlanner(int(sys.argv[1]), None, lockstep=False) as watcher:
    spin(watcher)
    rows = [(t, m.header.stamp.sec + m.header.stamp.nanosec * 1e-9) for t, m in watcher.states]
with open(sys.argv[2], "w") as stream:
    json.dump(rows, stream)
"""
)


def _child(code: str, args: list[str], env: dict[str, str], log: Path) -> subprocess.Popen:
    with open(log, "wb") as err:  # the child keeps its own copy of the descriptor
        return subprocess.Popen(
            [sys.executable, "-c", code, *args], env=env, stdout=subprocess.DEVNULL, stderr=err
        )


def test_stopped_planner_never_freezes_the_bridge(tmp_path):
    """No DDS in the test process: the bridge, the planner (shared memory, as the real one)
    and the watcher (UDP, so that the stopped planner cannot block *it*) are children."""
    from foznn_planner.ros_env import udp_localhost_transport

    domain = random_domain_id()
    params = {"pacing": "realtime", "command_timeout": 0.1, "log_dir": str(tmp_path / "runs")}
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    watcher_env = dict(env)
    watcher_env.pop("FOZNN_KEEP_SHM", None)  # (FOZNN_KEEP_SHM=1 runs the bridge the old way)
    assert udp_localhost_transport(watcher_env, str(tmp_path))
    rows_path = tmp_path / "watcher.json"
    windows: list[tuple[float, float]] = []
    with start_sim_bridge(params, env=isolated_env(domain), cwd=tmp_path) as bridge:
        watcher = _child(WATCHER, [str(domain), str(rows_path)], watcher_env, tmp_path / "w.err")
        planner = _child(PLANNER, [str(domain)], env, tmp_path / "p.err")
        try:
            assert wait_until(lambda: "command received" in bridge.output(), 60.0), bridge.output()
            time.sleep(RUNNING)
            for _ in range(CYCLES):
                planner.send_signal(signal.SIGSTOP)
                begin = time.monotonic()
                time.sleep(STOPPED)
                windows.append((begin, time.monotonic()))
                planner.send_signal(signal.SIGCONT)
                time.sleep(RUNNING)
        finally:
            planner.send_signal(signal.SIGCONT)
            for child in (planner, watcher):
                child.terminate()
                child.wait(20.0)
        rc = bridge.stop(sig=signal.SIGINT)
        out = bridge.output()
    assert rc == 0, out
    rows = np.array(json.loads(rows_path.read_text()))
    assert len(rows) > 1000, (tmp_path / "w.err").read_text()
    times, stamps = rows[:, 0], rows[:, 1]
    gaps, standstills = [], []
    for begin, end in windows:
        inside = times[(times >= begin) & (times <= end)]
        edges = np.concatenate([[begin], inside, [end]])
        gaps.append(float(np.diff(edges).max()))
        # consecutive received states from just before to just after the window
        sel = np.flatnonzero((times >= begin - 0.2) & (times <= end + 0.2))
        wall, sim = np.diff(times[sel]), np.diff(stamps[sel])
        standstills.append(float((wall - sim).max()) if sel.size > 1 else end - begin)
    print(
        f"\nplanner stopped {CYCLES} x {STOPPED} s: worst joint-state gap {max(gaps):.3f} s, "
        f"worst simulation standstill {max(standstills):.3f} s"
    )
    # the freeze stood the simulation still for the whole stop in every cycle (0.60 s each,
    # measured with the old transport): the median cycle and three quarters of the cycles
    # must stay far below that (a loaded machine deschedules the bridge now and then: 3 of 24
    # cycles seen, on the code before this test's refactoring too)
    long = [s for s in standstills if s >= MAX_STANDSTILL]
    assert np.median(standstills) < 0.5 * MAX_STANDSTILL and len(long) <= MAX_LONG, (
        standstills,
        out[-3000:],
    )
    assert np.median(gaps) < 0.5 * MAX_GAP and sum(g >= MAX_GAP for g in gaps) <= MAX_LONG, (
        gaps,
        out[-3000:],
    )
    holds = len(re.findall(r"holding position", out))
    resumes = len(re.findall(r"command received: moving", out))
    assert holds >= CYCLES and resumes >= CYCLES, out[-3000:]


def test_frozen_bridge_holds_on_the_wall_clock_when_it_resumes(
    realtime_bridge_on_fake_planner,
):
    """The bridge itself stopped for 0.5 s right after the last command: on resume that
    command is only ~20 ms old in simulation time but 0.5 s old on the wall clock, so the
    bridge holds at once (the simulation-time timeout alone would execute it for 80 ms more)."""
    velocity = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5]
    phase = {"send": True}

    def command(state):
        return velocity if phase["send"] else None

    with realtime_bridge_on_fake_planner(command) as (bridge, planner):
        planner.spin_for(0.5)
        phase["send"] = False
        planner.spin_for(0.02)  # the last commands reach the bridge
        bridge.proc.send_signal(signal.SIGSTOP)
        time.sleep(0.5)
        resumed = time.monotonic()
        bridge.proc.send_signal(signal.SIGCONT)
        received = len(planner.states)
        # 0.3 s of joint states after the resume, however slowly a loaded machine runs it
        assert planner.spin_until(lambda: len(planner.states) > received + 300, 60.0), (
            bridge.output()[-2000:]
        )
        rc = bridge.stop(sig=signal.SIGINT)
        out = bridge.output()
    assert rc == 0, out
    after = [(t, m) for t, m in planner.states if t > resumed]
    assert len(after) > 100, out
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in after])
    q7 = np.array([m.position[6] for _, m in after])
    # 0.1 s of simulation time after the resume: the arm holds (the servo settles within
    # ~7 mrad) instead of 80 ms more of the old 0.5 rad/s (40 mrad)
    window = stamps <= stamps[0] + 0.1
    assert np.ptp(q7[window]) < 0.02, (np.ptp(q7[window]), out[-2000:])
    assert "of wall time" in out and "holding position" in out, out[-2000:]
