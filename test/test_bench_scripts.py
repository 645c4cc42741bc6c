# SPDX-License-Identifier: Apache-2.0
"""The benchmark scripts run (tiny configurations) and print real, finite figures, so they
cannot rot.  No timing is asserted: benchmarks report numbers, tests check they exist."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]


def run_script(*args: str, timeout: float = 240.0) -> str:
    proc = subprocess.run(
        [sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return proc.stdout


def test_step_cost_prints_and_writes_every_row(tmp_path) -> None:
    out = tmp_path / "step.json"
    # a smoke run: few untimed and timed calls (every row is still computed and printed)
    args = ["--steps", "300", "--warmup", "100", "--repeat", "300"]
    text = run_script("bench/step_cost.py", *args, "--json", str(out))
    rows = json.loads(out.read_text())
    problems = {r["problem"] for r in rows}
    assert len(problems) == 3 and any("dim 24" in p for p in problems)
    assert any("structured" in r["what"] for r in rows)  # eq. 21 with the box structure
    for r in rows:
        assert math.isfinite(r["median_us"]) and 0.0 < r["median_us"] <= r["p99_us"], r
        assert r["what"] in text


def test_mcap_cost_reports_cost_and_size(tmp_path) -> None:
    args = ["--seconds", "1", "--lockstep-steps", "0", "--messages", "2000"]
    text = run_script("bench/mcap_cost.py", *args, "--control-steps", "500")
    sizes = [float(v) for v in re.findall(r"-> ([0-9.]+) MB per minute", text)]
    assert len(sizes) == 2 and all(1.0 < s < 1000.0 for s in sizes), text
    assert "writer thread CPU per message" in text


def test_realtime_loop_runs_both_nodes_and_reports(tmp_path) -> None:
    out = tmp_path / "rt.json"
    args = ["--period", "4.0", "--size", "0.02", "--out", str(tmp_path / "run")]
    args += ["--bare-seconds", "2"]
    # both nodes as on a robot: SCHED_FIFO where permitted, telemetry at 100 Hz; the loop at
    # 250 Hz: with both cores busy (bench/load_cores.py) the 1 kHz loop answered a quarter of
    # its states within 1 ms (37-41 ms at p99) and fell into the tracking fault, while at
    # 250 Hz it follows this path to 1.1 mm median / 9.0 mm max (the 1 kHz figures are the
    # benchmark's: bench/realtime_loop.py runs at 1 kHz by default)
    args += ["--planner-param", "realtime:=auto", "--planner-param", "telemetry_rate:=100"]
    args += ["--planner-param", "rate:=250.0"]
    args += ["--bridge-param", "realtime:=auto", "--bridge-param", "control_period:=0.004"]
    args += ["--bridge-param", "publish_rate:=250.0"]
    text = run_script("bench/realtime_loop.py", *args, "--json", str(out))
    report = json.loads(out.read_text())
    summary, bare = report["summary"], report["bare"]
    shown = f"{text}\nload average {report['load_average']}"  # what a failure prints
    assert summary["finished"] and summary["pacing"] == "realtime", shown
    assert 0.0 <= summary["state_period_on_time_share"] <= 1.0, shown
    assert summary["state_to_command_latency_s"]["median"] > 0.0, shown
    # tracking, not just running: a 2 cm clover (4 cm extent) in 4 s; deterministic lockstep
    # at 1 kHz follows it to 0.25 mm median / 1.0 mm max (foznn-demo --period 4.0 --size
    # 0.02), real time on a loaded machine adds its late commands (above).  An arm that does
    # not follow is a centimetre or more off on most ticks; the max allows stalls.
    err = summary["tracking_error_after_tc_m"]
    assert err["median"] < 5e-3 and err["max"] < 3e-2, shown
    assert "state -> command latency" in text
    # the floor, measured in the same run (2 s at 1 kHz: ~2000 round trips, fewer under load)
    assert bare["answered"] > 200, shown
    assert 0.0 < bare["latency_p50_s"] <= bare["latency_p99_s"], shown
    assert "loop p99 / bare p99" in text
    # and the floor under the loop's own realtime settings: both of its processes took them
    # (applied, or the refusal said), and the loop is read against it too
    rt = report["bare_realtime"]
    assert rt["answered"] > 200 and 0.0 < rt["latency_p50_s"] <= rt["latency_p99_s"], shown
    assert any(line.startswith("SCHED_FIFO") for line in rt["realtime"]), shown
    assert any(line.startswith("CPU affinity") for line in rt["realtime"]), shown
    assert "bare, the nodes' realtime (FIFO 80, idle 0 us)" in text, shown
    assert "planner parameters: realtime=auto, telemetry_rate=100, rate=250.0" in text
    assert "bridge parameters: realtime=auto, control_period=0.004, publish_rate=250.0" in text
    assert list((tmp_path / "run").glob("*.mcap"))


def test_node_overhead_times_the_node_around_the_core_tick() -> None:
    text = run_script("bench/node_overhead.py", "--seconds", "1", "--warmup", "0.5")
    rows = {
        name: float(p50)
        for name, p50 in re.findall(r"^(node|core|overhead)\s+p50\s+([0-9.]+)", text, re.M)
    }
    assert set(rows) == {"node", "core", "overhead"}, text
    # the node's tick holds the core's step, and the overhead is what is left of it
    assert 0.0 < rows["core"] < rows["node"], text
    assert "listener: yes" in text and "tracking error max" in text, text


def test_target_latency_reports_the_latency_the_floor_and_the_steal() -> None:
    text = run_script(
        "bench/target_latency.py", "--count", "60", "--floor-count", "30", timeout=180.0
    )
    for name in (
        "target -> command",
        "in-node arrival -> tick",
        "floor: the same stream",
        "beside: the same targets",
    ):
        line = next(x for x in text.splitlines() if x.startswith(name))
        p50, p99 = (float(v) for v in re.findall(r"p(?:50|99) ([0-9.]+)", line))
        assert 0.0 < p50 <= p99 < 1e3, line
    assert re.search(r"in the status (\d+)", text) and "hypervisor steal" in text
    assert re.search(r"took over 1 ms \(the bound less one period\): \d+ of \d+", text)
    if "not measured" not in text:  # a Linux /proc/stat: the slow targets set beside it
        assert re.search(r"targets over 2 ms to their command: \d+, with steal", text)


def test_steal_sampler_reads_the_counters_and_matches_intervals_to_windows() -> None:
    sys.path.insert(0, str(ROOT / "bench"))
    from steal import StealSampler, read_counters

    stat = "cpu  10 1 5 100 2 0 1 7 0 0\ncpu0 5 0 2 50 1 0 0 3 0 0\nintr 1\n"
    assert read_counters(stat) == (7, 126)  # steal, the sum of the first eight
    assert read_counters("cpu  1 2 3\n") is None and read_counters("intr 1\n") is None
    sampler = StealSampler(period=0.02)
    sampler.windows = [(10.00, 0, 4), (10.02, 1, 4), (10.04, 0, 4), (10.10, 0, 4)]
    assert sampler.share() == 1 / 16 and sampler.windows_with_steal() == 0.25
    assert sampler.stolen_between(10.005, 10.006)  # its window (ends 10.02) saw steal
    assert sampler.stolen_between(10.03, 10.031)  # one period after it: still matched
    assert not sampler.stolen_between(10.08, 10.09)  # only windows without steal near it
    with StealSampler(period=0.01) as live:  # the thread samples this machine (late when
        # the machine is busy: wait for its windows, not for a fixed time)
        deadline = time.monotonic() + 10.0
        while live.available and len(live.windows) < 3 and time.monotonic() < deadline:
            time.sleep(0.01)
    assert not live.available or len(live.windows) >= 3
    assert 0.0 <= live.share() <= 1.0 and live.summary()
