# SPDX-License-Identifier: Apache-2.0
"""Soak benchmark: the planner and the sim_bridge at 1 kHz for a long run (issue 7).

::

    python bench/soak.py                      # 600 s (10 min)
    python bench/soak.py --duration 15 --json soak.json --workdir /tmp/soak

Starts the sim_bridge (realtime pacing, MCAP log on) and the planner (``use_sim_time``, an
endless clover) as subprocesses on a random ROS domain, with an in-process client that
receives every command and status message.  Every ``--sample-period`` seconds it samples the
resident set size (VmRSS of each process and its children).  At the end it stops the planner
(SIGINT: final zero command), then the bridge (SIGINT: log finished), reads the whole MCAP log
back and prints a table; ``--json`` writes the same figures.

Reported: RSS at warm-up (after ``--warmup`` s) and at the end, growth and the slope of a
least-squares fit [MB/min] for both processes (goal: growth < 5 MB); the planner's deadline
misses (cumulative status field), worst and p99 step time; planner ticks vs commanded ticks;
the bridge's steps, real-time factor and overruns; and the log check: commands received by the
client, received by the bridge, logged; joint states stepped vs logged; messages per topic.
Commands are checked on the client: non-finite or above the velocity bound are counted.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import re
import signal
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

PLANNER_PARAMS: dict[str, Any] = {
    "use_sim_time": True,
    "path_period": 4.0,
    "path_size": 0.03,
    "path_cycles": 0,
    "task_gain": 5.0,
}
BRIDGE_PARAMS: dict[str, Any] = {"pacing": "realtime", "command_timeout": 0.1, "log_dir": "runs"}
VELOCITY_BOUND = 0.65  # the planner's default velocity bounds [rad/s]
MB = 1024.0 * 1024.0


def _children(pid: int) -> list[int]:
    """Process ids of ``pid`` and all its descendants (Linux /proc)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        for task in Path(f"/proc/{p}/task").glob("*"):
            with contextlib.suppress(OSError):
                todo += [int(c) for c in (task / "children").read_text().split()]
    return out


def rss_bytes(pid: int) -> int:
    """Resident set size [bytes] of ``pid`` and its descendants (0 if gone)."""
    total = 0
    for p in _children(pid):
        try:
            for line in Path(f"/proc/{p}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1]) * 1024
        except OSError:
            pass
    return total


def _growth(samples: list[tuple[float, int]], warmup: float) -> dict[str, float]:
    """RSS figures of one process from (elapsed s, bytes) samples."""
    import numpy as np

    live = [(t, r) for t, r in samples if r > 0]
    if not live:
        return {
            "rss_start_mb": math.nan,
            "rss_end_mb": math.nan,
            "growth_mb": math.nan,
            "slope_mb_per_min": math.nan,
            "rss_max_mb": math.nan,
        }
    after = [(t, r) for t, r in live if t >= warmup] or live[-1:]
    t = np.array([s[0] for s in after])
    r = np.array([s[1] for s in after]) / MB
    slope = float(np.polyfit(t, r, 1)[0] * 60.0) if len(after) >= 3 else math.nan
    return {
        "rss_start_mb": float(r[0]),
        "rss_end_mb": float(r[-1]),
        "growth_mb": float(r[-1] - r[0]),
        "slope_mb_per_min": slope,
        "rss_max_mb": float(max(x[1] for x in live) / MB),
    }


def count_log(path: Path) -> dict[str, int]:
    """Messages per topic of a finished MCAP run log (every chunk decompressed)."""
    from mcap.reader import make_reader

    counts: dict[str, int] = {}
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        for _, channel, _ in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


def _bridge_summary(text: str) -> dict[str, float]:
    m = re.search(
        r"stopped: (\d+) steps, sim ([\d.]+) s in ([\d.]+) s wall \(real-time factor "
        r"([\d.]+)\), commands (\d+) \((\d+) rejected\), overruns (\d+), log (\d+) "
        r"messages, (\d+) errors",
        text,
    )
    if not m:
        return {}
    keys = (
        "steps",
        "sim_time",
        "wall_time",
        "real_time_factor",
        "commands_received",
        "commands_rejected",
        "overruns",
        "log_messages",
        "log_errors",
    )
    return {k: float(v) for k, v in zip(keys, m.groups(), strict=True)}


def run_soak(
    duration: float,
    workdir: Path,
    sample_period: float = 1.0,
    warmup: float | None = None,
    quiet: bool = False,
) -> dict[str, Any]:
    """Run the soak for ``duration`` s of wall time in ``workdir``; returns the report."""
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from trajectory_msgs.msg import JointTrajectoryPoint

    from foznn_planner import interfaces
    from foznn_planner.harness import (
        RosClient,
        isolated_env,
        random_domain_id,
        start_planner,
        start_sim_bridge,
    )

    warmup = min(30.0, 0.1 * duration) if warmup is None else warmup
    workdir.mkdir(parents=True, exist_ok=True)
    domain = random_domain_id()
    env = isolated_env(domain)
    stats = {
        "commands": 0,
        "commands_live": 0,
        "states": 0,
        "nonfinite": 0,
        "over_limit": 0,
        "status": 0,
        "commanded": 0,
        "worst_step": 0.0,
        "deadline_misses": 0.0,
        "step_times": [],
    }

    def on_command(msg: Any) -> None:
        stats["commands"] += 1
        stats["commands_live"] += int(stats["states"] > 0)  # after the bridge came up
        v = msg.velocities
        if not all(math.isfinite(x) for x in v):
            stats["nonfinite"] += 1
        elif any(abs(x) > VELOCITY_BOUND + 1e-12 for x in v):
            stats["over_limit"] += 1

    i_step, i_miss, i_cmd = (
        interfaces.status_index(n) for n in ("step_time", "deadline_misses", "commanded")
    )

    def on_status(msg: Any) -> None:
        d = msg.data
        stats["status"] += 1
        stats["commanded"] += int(d[i_cmd] == 1.0)
        stats["worst_step"] = max(stats["worst_step"], d[i_step])
        stats["deadline_misses"] = d[i_miss]
        if stats["status"] % 10 == 0:  # a 10 % sample for the percentiles
            stats["step_times"].append(d[i_step])

    def on_state(msg: Any) -> None:
        stats["states"] += 1

    ros = RosClient(env, name="soak")
    ros.node.create_subscription(
        JointState, interfaces.JOINT_STATES_TOPIC, on_state, qos_profile_sensor_data
    )
    ros.node.create_subscription(JointTrajectoryPoint, interfaces.COMMAND_TOPIC, on_command, 1000)
    ros.node.create_subscription(Float64MultiArray, interfaces.STATUS_TOPIC, on_status, 1000)
    bridge = start_sim_bridge(BRIDGE_PARAMS, env=isolated_env(domain), cwd=workdir / "bridge")
    planner = start_planner(PLANNER_PARAMS, env=env, log_path=workdir / "planner.log")
    samples: dict[str, list[tuple[float, int]]] = {"planner": [], "sim_bridge": []}
    crashed: list[str] = []
    try:
        t_start = time.monotonic()
        deadline = t_start + 60.0
        while stats["commanded"] == 0 and time.monotonic() < deadline:  # start-up
            if not planner.running() or bridge.proc.poll() is not None:
                break
            time.sleep(0.1)
        if stats["commanded"] == 0:
            raise RuntimeError(
                "the loop did not start:\n" + planner.output()[-2000:] + bridge.output()[-2000:]
            )
        t0 = time.monotonic()
        next_print = t0
        while (elapsed := time.monotonic() - t0) < duration:
            samples["planner"].append((elapsed, rss_bytes(planner.pid)))
            samples["sim_bridge"].append((elapsed, rss_bytes(bridge.proc.pid)))
            for name, alive in (
                ("planner", planner.running()),
                ("sim_bridge", bridge.proc.poll() is None),
            ):
                if not alive and name not in crashed:
                    crashed.append(name)
            if crashed:
                break
            if not quiet and time.monotonic() >= next_print:
                print(
                    f"  {elapsed:7.1f} s  planner {samples['planner'][-1][1] / MB:7.1f} MB"
                    f"  bridge {samples['sim_bridge'][-1][1] / MB:7.1f} MB  ticks "
                    f"{stats['status']}  misses {stats['deadline_misses']:.0f}",
                    flush=True,
                )
                next_print += max(10.0, duration / 20)
            time.sleep(sample_period)
        wall = time.monotonic() - t0
        code_planner = planner.stop(sig=signal.SIGINT)
        time.sleep(0.5)  # the final zero command reaches the bridge (and its log)
        code_bridge = bridge.stop(sig=signal.SIGINT)
    finally:
        planner.stop()
        bridge.stop()
        time.sleep(0.2)
        ros.close()
    out_bridge = bridge.output()
    summary = _bridge_summary(out_bridge)
    logs = bridge.logs()
    counts = count_log(logs[0]) if logs else {}
    import numpy as np

    steps = np.array(stats["step_times"]) if stats["step_times"] else np.array([math.nan])
    report: dict[str, Any] = {
        "duration_s": wall,
        "warmup_s": warmup,
        "crashed": crashed,
        "exit_codes": {"planner": code_planner, "sim_bridge": code_bridge},
        "memory": {name: _growth(s, warmup) for name, s in samples.items()},
        "planner": {
            "ticks": stats["status"],
            "commanded_ticks": stats["commanded"],
            "tick_rate_hz": stats["status"] / max(wall, 1e-9),
            "deadline_misses": stats["deadline_misses"],
            "worst_step_ms": stats["worst_step"] * 1e3,
            "p99_step_ms": float(np.percentile(steps, 99) * 1e3),
            "median_step_ms": float(np.median(steps) * 1e3),
            "commands_nonfinite": stats["nonfinite"],
            "commands_over_limit": stats["over_limit"],
        },
        "bridge": summary,
        "log": {
            "path": str(logs[0]) if logs else None,
            "messages_per_topic": counts,
            "commands_received_by_client": stats["commands"],
            "commands_received_by_client_after_first_state": stats["commands_live"],
            "commands_received_by_bridge": int(summary.get("commands_received", -1)),
            "commands_logged": counts.get(interfaces.resolve(interfaces.COMMAND_TOPIC), 0),
            # the planner publishes one command and one status per tick (plus 3 zero
            # commands when it stops): the status count the bridge logged is the number
            # of commands it should have received
            "status_logged": counts.get(interfaces.resolve(interfaces.STATUS_TOPIC), 0),
            "joint_states_stepped": int(summary.get("steps", -1)) + 1,  # + initial
            "joint_states_logged": counts.get(
                interfaces.resolve(interfaces.JOINT_STATES_TOPIC), 0
            ),
            "messages_logged": sum(counts.values()),
            "messages_written": int(summary.get("log_messages", -1)),
            "size_mb": logs[0].stat().st_size / MB if logs else 0.0,
        },
        "samples": samples,
    }
    log = report["log"]
    log["nothing_lost"] = bool(
        log["commands_logged"] == log["commands_received_by_bridge"]
        and log["joint_states_logged"] == log["joint_states_stepped"]
        and log["messages_logged"] == log["messages_written"]
    )
    return report


def format_table(report: dict[str, Any]) -> str:
    """The report as a markdown table."""
    mem, pl, br, log = (report[k] for k in ("memory", "planner", "bridge", "log"))
    rows = [
        ("wall time [s]", f"{report['duration_s']:.1f} (warm-up {report['warmup_s']:.0f})"),
        ("crashed", ", ".join(report["crashed"]) or "none"),
        (
            "exit codes planner / bridge",
            f"{report['exit_codes']['planner']} / {report['exit_codes']['sim_bridge']}",
        ),
    ]
    for name in ("planner", "sim_bridge"):
        m = mem[name]
        rows.append(
            (
                f"{name} RSS start -> end [MB]",
                f"{m['rss_start_mb']:.1f} -> {m['rss_end_mb']:.1f} (growth "
                f"{m['growth_mb']:+.2f}, slope {m['slope_mb_per_min']:+.3f} MB/min, max "
                f"{m['rss_max_mb']:.1f})",
            )
        )
    rows += [
        (
            "planner ticks (commanded)",
            f"{pl['ticks']} ({pl['commanded_ticks']}), {pl['tick_rate_hz']:.0f} Hz",
        ),
        ("planner deadline misses", f"{pl['deadline_misses']:.0f}"),
        (
            "planner step time median / p99 / worst [ms]",
            f"{pl['median_step_ms']:.3f} / {pl['p99_step_ms']:.3f} / {pl['worst_step_ms']:.2f}",
        ),
        (
            "commands non-finite / over the bound",
            f"{pl['commands_nonfinite']} / {pl['commands_over_limit']}",
        ),
        (
            "bridge steps, real-time factor, overruns",
            f"{br.get('steps', math.nan):.0f}, {br.get('real_time_factor', math.nan):.2f}, "
            f"{br.get('overruns', math.nan):.0f}",
        ),
        (
            "commands: client (after 1st state) / bridge / logged",
            f"{log['commands_received_by_client']} "
            f"({log['commands_received_by_client_after_first_state']}) / "
            f"{log['commands_received_by_bridge']} / {log['commands_logged']}",
        ),
        ("planner status logged (= ticks, commands sent - 3)", f"{log['status_logged']}"),
        (
            "joint states: stepped / logged",
            f"{log['joint_states_stepped']} / {log['joint_states_logged']}",
        ),
        (
            "log messages: written / read back",
            f"{log['messages_written']} / {log['messages_logged']} ({log['size_mb']:.1f} MB)",
        ),
        ("nothing lost", "yes" if log["nothing_lost"] else "NO"),
    ]
    width = max(len(r[0]) for r in rows)
    lines = [f"| {'quantity':<{width}} | value |", f"|{'-' * (width + 2)}|---|"]
    lines += [f"| {k:<{width}} | {v} |" for k, v in rows]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=600.0, help="wall seconds (600)")
    parser.add_argument("--sample-period", type=float, default=1.0, help="RSS sampling [s]")
    parser.add_argument(
        "--warmup",
        type=float,
        default=None,
        help="RSS baseline after this many s (default min(30, 10%%))",
    )
    parser.add_argument("--workdir", type=Path, default=None, help="logs (default: temp)")
    parser.add_argument("--json", type=Path, default=None, help="write the report here")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    workdir = args.workdir or Path(tempfile.mkdtemp(prefix="soak-"))
    print(f"soak: {args.duration:g} s of planner + sim_bridge at 1 kHz in {workdir}", flush=True)
    report = run_soak(args.duration, workdir, args.sample_period, args.warmup, args.quiet)
    print(format_table(report))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1, default=str))
        print(f"report: {args.json}")
    ok = not report["crashed"] and report["log"]["nothing_lost"]
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
