# SPDX-License-Identifier: Apache-2.0
"""``bench/load_cores.py``: bounded, stops by itself, wraps a command and returns its status."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = str(ROOT / "bench" / "load_cores.py")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is gone for our purpose
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def test_load_stops_at_the_duration_and_uses_the_cores():
    begin = time.monotonic()
    out = subprocess.run(
        [sys.executable, SCRIPT, "--workers", "2", "--duration", "1.5"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    wall = time.monotonic() - begin
    assert out.returncode == 0, out.stderr
    assert 1.4 < wall < 20.0
    cpu = float(re.search(r"([0-9.]+) s CPU used by the workers", out.stderr).group(1))
    assert cpu > 0.2, out.stderr  # busy (an idle 1.5 s uses ~0; the machine is shared)


def test_wrapped_command_ends_the_load_and_gives_its_status():
    begin = time.monotonic()
    out = subprocess.run(
        [sys.executable, SCRIPT, "--duration", "60", "--", sys.executable, "-c", "exit(3)"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 3, out.stderr
    assert time.monotonic() - begin < 30.0  # not the 60 s of the duration


def test_workers_stop_when_the_script_is_killed():
    proc = subprocess.Popen(
        [sys.executable, SCRIPT, "--workers", "2", "--duty", "0.2", "--duration", "120"],
        stderr=subprocess.PIPE,
        text=True,
    )
    line = proc.stderr.readline()
    pids = [int(p) for p in re.search(r"pids ([0-9 ]+)\)", line).group(1).split()]
    assert len(pids) == 2 and all(_alive(p) for p in pids)
    proc.send_signal(signal.SIGKILL)
    proc.wait(10.0)
    end = time.monotonic() + 10.0
    while time.monotonic() < end and any(_alive(p) for p in pids):
        time.sleep(0.05)
    assert not any(_alive(p) for p in pids)  # orphans notice the parent is gone


def test_bad_arguments_are_refused():
    for args in (["--duration", "0"], ["--duration", "1e9"], ["--duty", "1.5"]):
        out = subprocess.run(
            [sys.executable, SCRIPT, *args], capture_output=True, text=True, timeout=30
        )
        assert out.returncode == 2, args
