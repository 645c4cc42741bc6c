# SPDX-License-Identifier: Apache-2.0
"""End-to-end real-time loop: the planner and the MuJoCo sim_bridge as two processes at 1 kHz.

Runs ``foznn-demo --pacing realtime`` (the bridge paced by the wall clock, the planner on a timer
at 1 kHz on simulation time) for the given clover cycles and prints what the issue asks for:

* the share of joint-state periods on time (within 0.5 ms of their median: 1 ms by default),
* the latency from a joint state's publication to the command that answers it (p50, p99) and
  the share answered within 1 ms,
* the planner's step compute time (p50, p99) and its deadline misses,
* the flange tracking error under the physics (max, RMS after t_c), limit margins, closure.

    python bench/realtime_loop.py [--cycles 1] [--period 10] [--size 0.1] [--out DIR]
        [--json OUT.json] [--planner-param NAME:=VALUE ...] [--bridge-param NAME:=VALUE ...]

``--planner-param`` / ``--bridge-param`` set a planner / sim_bridge parameter for the run (YAML
value syntax), for instance ``--planner-param telemetry_rate:=100 --planner-param realtime:=auto
--bridge-param realtime:=auto``.

Numbers depend on the machine and on what else runs on it: the load average is printed, and
the bare rclpy round trip (:mod:`rclpy_roundtrip`: JointState out, JointTrajectoryPoint back,
EventsExecutor on both sides, our topics and QoS) is measured in the same run, just before the
loop, so that the loop's figures read as ratios to what any Python loop can reach here.  When
the planner runs with ``realtime: auto``, the bare round trip runs a second time with both of
its processes under the same settings (``rclpy_roundtrip --realtime``: each pinned to its
node's CPU, SCHED_FIFO at the planner's ``realtime_priority`` with the middleware's threads
one below, its ``realtime_idle_latency``), and the loop is compared with both: the brief's bare
floor and the floor under the settings the loop runs with.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
from pathlib import Path

from rclpy_roundtrip import measure as bare_round_trip

from sim_bridge.demo import parse_param, run_demo


def _nodes_realtime(params: dict) -> str | None:
    """The planner's ``realtime: auto`` settings as ``rclpy_roundtrip --realtime`` takes them,
    "PRIORITY:IDLE_US" (defaults 80 and 0), or None with ``realtime`` off."""
    if params.get("realtime", "off") != "auto":
        return None
    priority = int(params.get("realtime_priority", 80))
    return f"{priority}:{int(params.get('realtime_idle_latency', 0))}"


def _ms(stats: dict, key: str) -> str:
    return f"{1e3 * stats[key]:.2f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cycles", type=int, default=1)
    parser.add_argument("--period", type=float, default=10.0, help="clover period [s]")
    parser.add_argument("--size", type=float, default=0.10, help="clover size iota [m]")
    parser.add_argument("--out", type=Path, default=None, help="keep the run here")
    parser.add_argument("--json", type=Path, default=None, help="write the figures as JSON")
    parser.add_argument(
        "--bare-seconds",
        type=float,
        default=10.0,
        help="length of the bare rclpy round trip [s] (0: skip it)",
    )
    for side in ("planner", "bridge"):
        parser.add_argument(
            f"--{side}-param",
            type=parse_param,
            action="append",
            default=[],
            metavar="NAME:=VALUE",
            help=f"a {side} parameter for the run (repeatable)",
        )
    args = parser.parse_args(argv)
    extra, bridge_extra = dict(args.planner_param), dict(args.bridge_param)
    bare = bare_round_trip(args.bare_seconds) if args.bare_seconds > 0 else None
    # the same bare round trip under the planner's realtime settings: the floor under the
    # settings the loop runs with
    settings, bare_rt = _nodes_realtime(extra), None
    if bare is not None and settings is not None:
        bare_rt = bare_round_trip(args.bare_seconds, realtime=settings)
    out = args.out or Path(tempfile.mkdtemp(prefix="foznn_rt_"))
    load_before = os.getloadavg()
    code, s = run_demo(
        args.cycles,
        out,
        pacing="realtime",
        period=args.period,
        size=args.size,
        extra=extra,
        bridge_extra=bridge_extra,
        log=lambda msg: print(msg, file=sys.stderr),
        video=False,  # the figures are numbers; the report's plots stay
    )
    load_after = os.getloadavg()
    if code != 0 or not s:
        print(f"realtime loop failed (exit {code}): {s.get('reason', '') if s else ''}")
        return 1
    lat, step, err = (
        s["state_to_command_latency_s"],
        s["step_time_s"],
        s["tracking_error_after_tc_m"],
    )
    rows = [
        (
            "joint-state periods on time (±0.5 ms of their median) [%]",
            f"{100 * s['state_period_on_time_share']:.2f}",
        ),
        ("state -> command latency p50 / p99 [ms]", f"{_ms(lat, 'median')} / {_ms(lat, 'p99')}"),
        ("commands within 1 ms of their state [%]", f"{100 * s['commands_within_1ms_share']:.2f}"),
        ("planner step p50 / p99 [ms]", f"{_ms(step, 'median')} / {_ms(step, 'p99')}"),
        ("planner deadline misses [ticks]", f"{s['deadline_misses']:.0f}"),
        (
            "tracking error after t_c max / RMS [mm]",
            f"{1e3 * err['max']:.3f} / {1e3 * err['rms']:.3f}",
        ),
        (
            "min joint-angle / velocity margin",
            f"{s['min_joint_angle_margin_rad']:.3f} rad / "
            f"{s['min_velocity_margin_rad_s']:.3f} rad/s",
        ),
        ("cycle closure [rad]", f"{s['cycle_closure_rad']:.2e}"),
        ("simulated / wall time [s]", f"{s['sim_time_s']:.1f} / {s['wall_time_s']:.1f}"),
    ]
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, python "
        f"{platform.python_version()}; load average {load_before[0]:.2f} before, "
        f"{load_after[0]:.2f} after"
    )
    for side, given in (("planner", extra), ("bridge", bridge_extra)):
        if given:
            print(f"{side} parameters: " + ", ".join(f"{k}={v}" for k, v in given.items()))
    if bare is not None:
        rows += [
            ("bare round trip p50 / p99 [ms]",
             f"{1e3 * bare['latency_p50_s']:.2f} / {1e3 * bare['latency_p99_s']:.2f}"),
            ("loop p99 / bare p99 (target <= 1.2)",
             f"{lat['p99'] / bare['latency_p99_s']:.2f}"),
            ("bare: within 1 ms / periods on time [%]",
             f"{100 * bare['within_1ms_share']:.2f} / {100 * bare['period_on_time_share']:.2f}"),
        ]  # fmt: skip
    if bare_rt is not None:
        priority, idle = settings.split(":")
        rows += [
            (f"bare, the nodes' realtime (FIFO {priority}, idle {idle} us): p50 / p99 [ms]",
             f"{1e3 * bare_rt['latency_p50_s']:.2f} / {1e3 * bare_rt['latency_p99_s']:.2f}"),
            ("loop p99 / that bare p99",
             f"{lat['p99'] / bare_rt['latency_p99_s']:.2f}"),
            ("that bare: within 1 ms / periods on time [%]",
             f"{100 * bare_rt['within_1ms_share']:.2f} / "
             f"{100 * bare_rt['period_on_time_share']:.2f}"),
        ]  # fmt: skip
    width = max(len(r[0]) for r in rows)
    for name, value in rows:
        print(f"{name:<{width}}  {value}")
    print(f"run kept in {out}")
    if args.json:
        args.json.write_text(
            json.dumps(
                {
                    "load_average": [load_before, load_after],
                    "summary": s,
                    "bare": bare,
                    "bare_realtime": bare_rt,
                },
                indent=2,
                default=str,
            )
            + "\n"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
