# SPDX-License-Identifier: Apache-2.0
"""Short CI variant of ``bench/soak.py``: 10 s of planner + sim_bridge at 1 kHz.

Asserts what does not depend on the machine's load: no crash, both exit 0, memory growth
bounded (a 10 MB cap for the warm-up-dominated short run; the 10-minute benchmark reports
the goal of < 5 MB), no non-finite or over-limit command, and the MCAP log holds every
command the bridge received, every joint state it stepped and every message it wrote.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

BENCH = Path(__file__).resolve().parents[1] / "bench" / "soak.py"


def _soak_module():
    spec = importlib.util.spec_from_file_location("soak", BENCH)
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(module)
    return module


def test_short_soak_no_crash_bounded_memory_nothing_lost(tmp_path):
    soak = _soak_module()
    report = soak.run_soak(10.0, tmp_path, sample_period=0.5, warmup=3.0, quiet=True)
    table = soak.format_table(report)
    print("\n" + table)
    assert report["crashed"] == [], table
    assert report["exit_codes"] == {"planner": 0, "sim_bridge": 0}, table
    for name in ("planner", "sim_bridge"):
        assert report["memory"][name]["growth_mb"] < 10.0, table
    planner, log = report["planner"], report["log"]
    assert planner["ticks"] > 1000 and planner["commanded_ticks"] > 500, table
    assert planner["commands_nonfinite"] == 0 and planner["commands_over_limit"] == 0, table
    assert log["nothing_lost"], table
    assert log["commands_logged"] == log["commands_received_by_bridge"] > 500, table
    assert log["joint_states_logged"] == log["joint_states_stepped"] > 5000, table
    assert report["bridge"]["log_errors"] == 0, table
