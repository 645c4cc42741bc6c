# SPDX-License-Identifier: Apache-2.0
"""``foznn-demo``: the simulated Rizon 4 drawing the clover under the FOZNN planner, end to end.

::

    foznn-demo --cycles 1 --out results/demo [--pacing lockstep|realtime] [--period 10]
               [--size 0.10 [0.05 ...]] [--arms 1] [--no-video] [--param name:=value ...]

Starts the MuJoCo ``sim_bridge`` and the ``planner`` as two processes (no launch files) on a
private ROS domain with localhost discovery (:mod:`foznn_planner.harness`); the planner follows
the bridge's ``/clock`` (``use_sim_time``) and runs ``--cycles`` clover cycles, then stops with
zero velocity; both processes are stopped with SIGINT.  It leaves in ``--out``:

* ``run_*.mcap`` -- the bridge's run log (joint states, commands, /clock, status, flange, ...);
* ``report/`` -- figures, the video (not with ``--no-video``) and the log summary of
  ``foznn-replay --report`` (:func:`sim_bridge.replay.make_report`);
* ``summary.json`` / ``summary.md`` -- the demo's figures of merit from the log: flange tracking
  error after t_c, joint-angle and joint-velocity margins to the planner's limits, cycle
  closure (|q_end - q_start|_inf), loop timing (planner step time, state age, deadline misses,
  joint-state period and its share within 0.5 ms of schedule, latency from a joint state to
  the next command as logged by the bridge);
* ``planner.log``, ``sim_bridge.log`` -- the processes' output.

``--pacing lockstep`` (default) advances the simulation one control period per planner command
(deterministic, as fast as the two processes can exchange messages: a 10 s cycle takes about
30 s on 2 cores), the planner ticking on each joint state (``trigger: joint_state``) at the
state's simulation time; ``realtime`` runs the physics against the wall clock at 1 kHz and the
planner on its 1 kHz timer (following ``/clock``).

``--arms N`` (N > 1) runs N bridge/planner pairs in one graph, under the namespaces ``/arm1`` ..
``/armN`` (``-r __ns:=/armK``: every topic of ours moves, see
:mod:`foznn_planner.interfaces`).  The clock: each bridge is the clock of its own arm -- in
lockstep each simulation advances with its own planner's commands, so the simulated times
differ and no one bridge can be the clock master -- and rclpy's time source subscribes the
absolute ``/clock``, so both nodes of a pair remap it (``-r /clock:=/armK/clock``; rclpy
applies the remapping to its time-source subscription).  Each arm writes ``DIR/armK/`` (log,
``report/``, summaries); ``DIR/summary.json`` holds every arm's summary and the graph seen while
they ran (all topics, the joint-state publishers per arm, topics outside the namespaces:
``/diagnostics`` only, global by convention).  ``--size`` takes one value per arm.

``--target circle|eight|steps|line`` follows a live target instead of the clover: the planner
runs ``path_kind: target`` and a ``foznn-target`` process (:mod:`foznn_planner.target_publisher`,
on the simulation clock) streams the shape from the arm's start point for ``--duration``
simulated seconds; the report adds ``target.png`` (target, desired and actual flange position)
and the summary the flange's distance to the target (one arm).

Exit status 0 when the run finished, 1 when it did not (the reason is printed), 2 for bad
arguments.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from foznn_planner.core.config import PlannerConfig
from foznn_planner.core.target_shapes import SHAPES
from foznn_planner.harness import (
    NodeProcess,
    RosClient,
    isolated_env,
    start_planner,
    start_sim_bridge,
)
from foznn_planner.interfaces import (
    DIAGNOSTICS_TOPIC,
    JOINT_STATES_TOPIC,
    STATUS_TOPIC,
    resolve,
    status_index,
)
from foznn_planner.launch_support import PACINGS

from .replay import summary_stats

__all__ = ["demo_summary", "main", "run_demo"]

_T, _CMD = status_index("t"), status_index("commanded")


def demo_summary(run: Any, config: PlannerConfig) -> dict[str, Any]:
    """Figures of merit of a run log (a :class:`sim_bridge.replay.RunData`).

    tracking error [m] after t_c from the planner's status (ticks with a FOZNN command);
    joint-angle margins [rad] to the planner's joint limits and joint-velocity margins [rad/s]
    to its velocity limits (measured and commanded); cycle closure [rad]: the largest joint
    difference between the first and the last joint state; loop timing [s].
    """
    out: dict[str, Any] = {
        "cycles": config.path.cycles,
        "period_s": config.path.period,
        "path": config.path.kind,
        "size_m": config.path.size,
    }
    status = run.status
    if status.shape[0]:
        t = run.status_column("t")
        active = run.status_column("commanded") == 1.0
        after = active & (t >= config.znn.t_c)
        err = run.status_column("tracking_error")
        out["tracking_error_after_tc_m"] = summary_stats(err[after])
        out["commanded_ticks"] = int(active.sum())
        out["planner_time_start_s"] = float(np.nanmin(t))  # the first logged tick
        out["planner_time_end_s"] = float(np.nanmax(t))
        out["step_time_s"] = summary_stats(run.status_column("step_time"))
        out["state_age_s"] = summary_stats(run.status_column("state_age")[active])
        out["deadline_misses"] = float(np.nanmax(run.status_column("deadline_misses")))
        out["recovered_ticks"] = int(np.nansum(run.status_column("recovered")))
    if run.q.shape[0]:
        low = np.asarray(config.limits.joint_lower)
        high = np.asarray(config.limits.joint_upper)
        out["min_joint_angle_margin_rad"] = float(np.min(np.minimum(run.q - low, high - run.q)))
        vlo, vhi = (
            np.asarray(config.limits.velocity_lower),
            np.asarray(config.limits.velocity_upper),
        )
        out["min_velocity_margin_rad_s"] = float(np.min(np.minimum(run.v - vlo, vhi - run.v)))
        if run.commands.shape[0]:
            out["min_command_margin_rad_s"] = float(
                np.min(np.minimum(run.commands - vlo, vhi - run.commands))
            )
        out["cycle_closure_rad"] = float(np.max(np.abs(run.q[-1] - run.q[0])))
        out["final_joint_speed_rad_s"] = float(np.max(np.abs(run.v[-1])))
        if run.state_log_t.size > 1:
            period = np.diff(run.state_log_t)
            out["joint_state_wall_period_s"] = summary_stats(period)
            nominal = float(np.median(period))
            out["state_period_on_time_share"] = float(np.mean(np.abs(period - nominal) <= 0.5e-3))
        if run.command_log_t.size and run.state_log_t.size:
            # each command against the newest joint state logged before it (wall clock)
            idx = np.searchsorted(run.state_log_t, run.command_log_t, side="right") - 1
            ok = idx >= 0
            latency = run.command_log_t[ok] - run.state_log_t[idx[ok]]
            out["state_to_command_latency_s"] = summary_stats(latency)
            out["commands_within_1ms_share"] = float(np.mean(latency <= 1e-3))
        out["sim_time_s"] = float(run.t[-1] - run.t[0])
    if run.flange_error.size:
        out["flange_topic_error_m"] = summary_stats(run.flange_error)
    if config.path.kind == "target" and status.shape[0]:
        t = run.status_column("t")
        active = run.status_column("commanded") == 1.0
        distance = run.status_column("target_distance")
        steady = active & (t >= 2.0) & np.isfinite(distance)
        if steady.any():
            out["target_distance_after_2s_m"] = summary_stats(distance[steady])
        out["targets_logged"] = int(run.target.shape[0])
        out["targets_rejected"] = float(np.nanmax(run.status_column("targets_rejected")))
    return out


def _markdown(s: dict[str, Any], mcap: Path, report_dir: Path) -> str:
    def g(key: str, sub: str | None = None, scale: float = 1.0, fmt: str = ".3g") -> str:
        v = s.get(key)
        if sub is not None and isinstance(v, dict):
            v = v.get(sub)
        return "n/a" if v is None else format(v * scale, fmt)

    what = (
        "a live target (path_kind target; the path's size and period unused)"
        if s["path"] == "target"
        else f"{s['cycles']} x {s['path']} ({s['size_m']:g} m, {s['period_s']:g} s)"
    )
    return "\n".join(
        [
            f"# foznn-demo{' ' + s['namespace'] if s.get('namespace', '/') != '/' else ''}: "
            f"{what}",
            "",
            "| figure | value |",
            "|---|---|",
            f"| tracking error after t_c, max / RMS [mm] | "
            f"{g('tracking_error_after_tc_m', 'max', 1e3)} / "
            f"{g('tracking_error_after_tc_m', 'rms', 1e3)} |",
            f"| min joint-angle margin to the limits [rad] | {g('min_joint_angle_margin_rad')} |",
            f"| min joint-velocity margin, measured / commanded [rad/s] | "
            f"{g('min_velocity_margin_rad_s')} / {g('min_command_margin_rad_s')} |",
            f"| cycle closure, max abs joint change start -> end [rad] | "
            f"{g('cycle_closure_rad')} |",
            f"| planner step time p50 / p99 [us] | {g('step_time_s', 'median', 1e6, '.0f')} / "
            f"{g('step_time_s', 'p99', 1e6, '.0f')} |",
            f"| state age p50 / p99 [ms] | {g('state_age_s', 'median', 1e3)} / "
            f"{g('state_age_s', 'p99', 1e3)} |",
            f"| deadline misses (ticks) / QP re-initialisations | {g('deadline_misses')} / "
            f"{g('recovered_ticks')} |",
            f"| joint state -> command latency p50 / p99 [ms]; share <= 1 ms | "
            f"{g('state_to_command_latency_s', 'median', 1e3)} / "
            f"{g('state_to_command_latency_s', 'p99', 1e3)}; "
            f"{g('commands_within_1ms_share', None, 100.0, '.2f')} % |",
            f"| joint-state periods within 0.5 ms of schedule [%] | "
            f"{g('state_period_on_time_share', None, 100.0, '.2f')} |",
            f"| joint-state wall period p50 / p99 [ms] | "
            f"{g('joint_state_wall_period_s', 'median', 1e3)} / "
            f"{g('joint_state_wall_period_s', 'p99', 1e3)} |",
            f"| simulated time [s] / wall time of the run [s] | {g('sim_time_s')} / "
            f"{g('wall_time_s')} |",
            "",
            f"Run log: `{mcap.name}`; figures and log summary: `{report_dir.name}/`.",
            "",
        ]
    )


@dataclass
class _Arm:
    """One simulated arm of the demo: its namespace (``""`` = none), output directory, planner
    parameters, and, while it runs, its processes and status / diagnostics queues."""

    namespace: str
    out: Path
    params: dict[str, Any]
    config: PlannerConfig
    bridge: Any = None
    planner: Any = None
    status: Any = None
    before: set[Path] = field(default_factory=set)

    @property
    def label(self) -> str:
        return self.namespace.strip("/") or "arm"

    def diagnostics_name(self) -> str:
        """The planner's DiagnosticStatus name (its fully-qualified node name, no leading /)."""
        return f"{self.namespace.strip('/') + '/' if self.namespace else ''}planner: FOZNN planner"


#: Topics of other nodes (rclpy's own) that every graph has outside our namespaces.
_ROS_BUILT_IN_TOPICS = {"/rosout", "/parameter_events"}


def _graph(ros: RosClient, arms: list[_Arm]) -> dict[str, Any]:
    """What the graph looks like while the arms run: every topic, the publishers of each
    arm's joint states, and the topics outside the arms' namespaces."""
    topics = sorted(name for name, _ in ros.node.get_topic_names_and_types())
    spaces = [a.namespace + "/" for a in arms if a.namespace]
    outside = [
        t
        for t in topics
        if spaces and not any(t.startswith(ns) for ns in spaces) and t not in _ROS_BUILT_IN_TOPICS
    ]
    return {
        "topics": topics,
        "joint_state_publishers": {
            resolve(JOINT_STATES_TOPIC, a.namespace or "/"): ros.node.count_publishers(
                resolve(JOINT_STATES_TOPIC, a.namespace or "/")
            )
            for a in arms
        },
        "outside_namespaces": outside,
    }


def _last_line(text: str) -> str:
    """The last non-empty line of a node's output, without rcl's ``[LEVEL] [stamp] [name]: ``
    prefix (or "starting" when it printed nothing yet)."""
    lines = [line for line in text.splitlines() if line.strip()]
    if not lines:
        return "starting"
    return lines[-1].split("]: ", 1)[-1].strip()


def run_demo(
    cycles: int,
    out: Path,
    pacing: str = "lockstep",
    period: float = 10.0,
    size: float | Sequence[float] = 0.10,
    extra: dict[str, Any] | None = None,
    log=print,
    bridge_extra: dict[str, Any] | None = None,
    arms: int = 1,
    target: str | None = None,
    duration: float = 20.0,
    video: bool = True,
) -> tuple[int, dict[str, Any]]:
    """Run the demo (see the module docstring); returns (exit status, summary).

    ``extra``: planner parameters, ``bridge_extra``: sim_bridge parameters for every arm.
    ``target``: a ``foznn-target`` shape to follow for ``duration`` simulated seconds instead
    of the path (one arm).  ``video``: the report renders the run's video (``run.mp4``).

    With ``arms`` > 1 the pairs run in one graph under the namespaces ``/arm1``, ``/arm2``, ...
    (each pair remaps ``/clock`` to ``/armN/clock``: its own simulation time), each in
    ``out/armN`` with its own log, report and summary; ``size`` may give one clover size per
    arm.  The summary then holds ``arms`` (each arm's summary) and ``graph`` (the topics seen
    while they ran).
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float64MultiArray

    from foznn_planner import parameters as params

    out = out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    sizes = [float(v) for v in (size if isinstance(size, (list, tuple)) else [size])]
    if len(sizes) == 1:
        sizes *= arms
    if arms < 1 or len(sizes) != arms:
        raise ValueError(f"{arms} arms need 1 or {arms} sizes, got {len(sizes)}")
    if target is not None and arms != 1:
        raise ValueError("--target drives one arm")
    team: list[_Arm] = []
    for k in range(arms):
        planner_params: dict[str, Any] = {
            "use_sim_time": True,
            "path_cycles": int(cycles),
            "path_period": float(period),
            "path_size": sizes[k],
            # lockstep: event-driven ticks, wall-clock watchdogs at 2 s; in real time the
            # timer only ever uses the newest state
            **PACINGS[pacing],
        }
        if target is not None:
            planner_params["path_kind"] = "target"
        planner_params.update(extra or {})
        namespace = f"/arm{k + 1}" if arms > 1 else ""
        arm_out = out / namespace.strip("/") if namespace else out
        arm_out.mkdir(parents=True, exist_ok=True)
        config = params.build_config(planner_params)
        team.append(_Arm(namespace, arm_out, planner_params, config))
    env = isolated_env()
    first = team[0].config
    log(
        f"foznn-demo: ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, {arms} arm(s), {cycles} x "
        f"{first.path.kind} {', '.join(f'{v:g}' for v in sizes)} m / {period:g} s, pacing "
        f"{pacing}; output in {out}"
    )
    started = time.monotonic()
    for arm in team:
        arm.before = set(arm.out.glob("*.mcap"))
        arm.bridge = start_sim_bridge(
            {"pacing": pacing, "log_dir": str(arm.out), **(bridge_extra or {})},
            env=env,
            log_path=arm.out / "sim_bridge.log",
            namespace=arm.namespace,
        )
    code, reason = 1, ""
    graph: dict[str, Any] = {}
    publisher: NodeProcess | None = None
    try:
        with RosClient(env, name="foznn_demo") as ros:
            diagnostics = ros.subscribe(DIAGNOSTICS_TOPIC, DiagnosticArray, maxlen=100)
            for arm in team:
                ns = arm.namespace or "/"
                arm.status = ros.subscribe(
                    resolve(STATUS_TOPIC, ns), Float64MultiArray, maxlen=1000
                )
                if not ros.wait_for_topic(resolve(JOINT_STATES_TOPIC, ns), 60.0):
                    raise RuntimeError(
                        f"the sim_bridge {arm.label} published no joint states within 60 s:\n"
                        + arm.bridge.output()[-2000:]
                    )
            for arm in team:
                arm.planner = start_planner(
                    arm.params,
                    env=env,
                    log_path=arm.out / "planner.log",
                    namespace=arm.namespace,
                )
            total = first.path.duration if target is None else float(duration)
            if target is not None:
                publisher = NodeProcess(
                    [sys.executable, "-m", "foznn_planner.target_publisher", "--shape", target,
                     "--duration", f"{float(duration):g}", "--sim-time"],
                    env,
                    "foznn_target",
                    team[0].out / "target.log",
                )  # fmt: skip
            budget = 60.0 + (3.0 if pacing == "realtime" else 30.0 * arms) * total
            deadline = time.monotonic() + budget
            last_print, last_wait = 0.0, time.monotonic()
            while True:
                latest = [arm.status.latest() for arm in team]
                if all(
                    m is not None and m.data[_CMD] == 0.0 and m.data[_T] >= total - 1e-3
                    for m in latest
                ):
                    break
                if target is not None and all(
                    m is not None and m.data[_T] >= total for m in latest
                ):
                    break  # a live target never finishes: stop after the stream
                if not graph and all(m is not None and m.data[_CMD] == 1.0 for m in latest):
                    graph = _graph(ros, team)  # every pair up and commanding
                for diag in diagnostics.snapshot()[-10:]:
                    for st in diag.status:
                        if st.message.startswith("tracking_fault"):
                            raise RuntimeError(f"the planner stopped: {st.name}: {st.message}")
                for arm in team:
                    if not arm.planner.running() or not arm.bridge.running():
                        raise RuntimeError(
                            f"a node of {arm.label} exited early:\n"
                            + arm.planner.output()[-1500:]
                            + arm.bridge.output()[-1500:]
                        )
                if time.monotonic() > deadline:
                    times = ", ".join(f"{m.data[_T] if m else 0:.2f}" for m in latest)
                    raise RuntimeError(
                        f"the run did not finish within {budget:.0f} s (planner time {times} s)"
                    )
                if latest[0] is None and time.monotonic() - last_wait > 10.0:
                    last_wait = time.monotonic()  # (the first start after an install
                    # compiles the planner's kernels for up to a minute: say so)
                    log(f"  waiting for the planner: {_last_line(team[0].planner.output())}")
                if latest[0] is not None and time.monotonic() - last_print > 2.0:
                    last_print = time.monotonic()
                    log(
                        "  "
                        + "; ".join(
                            f"{arm.label} planner time {m.data[_T]:6.2f} / {total:g} s, "
                            f"tracking error {m.data[status_index('tracking_error')] * 1e3:.3f} mm"
                            for arm, m in zip(team, latest, strict=True)
                            if m is not None
                        )
                    )
                time.sleep(0.05)
            if not graph:
                graph = _graph(ros, team)
            time.sleep(0.5)  # the stopped arm's final states into the log
            code = 0
    except RuntimeError as err:
        reason = str(err)
    finally:
        if publisher is not None:
            publisher.stop()
        for arm in team:
            if arm.planner is not None:
                arm.planner.stop()
        for arm in team:
            arm.bridge.stop(timeout=20.0)
    wall = time.monotonic() - started
    summaries: dict[str, dict[str, Any]] = {}
    for arm in team:
        arm_summary = _arm_report(arm, code, reason, pacing, wall, log, video)
        if not arm_summary:
            return 1, {}
        summaries[arm.label] = arm_summary
    if arms == 1:
        summary = summaries[team[0].label]
        summary["graph"] = graph
        (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    else:
        summary = {
            "finished": code == 0,
            "reason": reason,
            "pacing": pacing,
            "wall_time_s": wall,
            "arms": summaries,
            "graph": graph,
        }
        (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        (out / "summary.md").write_text(
            "\n".join((arm.out / "summary.md").read_text() for arm in team)
        )
    if code != 0:
        log(f"foznn-demo: the run did not finish: {reason}")
    log((out / "summary.md").read_text())
    log(f"foznn-demo: summary {out / 'summary.md'} and summary.json ({wall:.1f} s wall)")
    return code, summary


def _arm_report(
    arm: _Arm, code: int, reason: str, pacing: str, wall: float, log, video: bool = True
) -> dict[str, Any]:
    """The report (with the video unless ``video`` is False) and summary of one arm's run log
    ({} when no log was written)."""
    logs = sorted(set(arm.out.glob("*.mcap")) - arm.before, key=lambda p: p.stat().st_mtime)
    if not logs:
        log(f"foznn-demo: no MCAP log was written in {arm.out}. {reason}")
        return {}
    mcap = logs[-1]
    from .replay import load_run, make_report

    report_dir = arm.out / "report"
    report = make_report(mcap, report_dir, video=video)
    video = report.get("video", {})
    video_line = (
        f"  video {report_dir / video['file']}"
        if "file" in video
        else f"  video: {video.get('skipped', 'not rendered')}"
    )
    run = load_run(mcap)
    summary = demo_summary(run, arm.config)
    summary.update(
        {
            "finished": code == 0,
            "reason": reason,
            "pacing": pacing,
            "namespace": arm.namespace or "/",
            "logged_topics": sorted(run.topics),
            "wall_time_s": wall,
            "mcap": str(mcap),
            "report": str(report_dir),
        }
    )
    (arm.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (arm.out / "summary.md").write_text(_markdown(summary, mcap, report_dir))
    log(
        f"foznn-demo: {arm.label}: log {mcap}\n  figures {report_dir}/*.png\n{video_line}\n"
        f"  node output {arm.out / 'planner.log'}, {arm.out / 'sim_bridge.log'}"
    )
    return summary


def parse_param(text: str) -> tuple[str, Any]:
    """``NAME:=VALUE`` (as ``ros2 run ... -p``) -> (name, value parsed as YAML); an
    ArgumentTypeError otherwise (for argparse's ``type=``)."""
    name, sep, raw = text.partition(":=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"expected name:=value, got {text!r}")
    import yaml

    return name, yaml.safe_load(raw)


def main(argv: Sequence[str] | None = None) -> int:
    """The ``foznn-demo`` console script."""
    parser = argparse.ArgumentParser(prog="foznn-demo", description=__doc__.split("\n")[0])
    parser.add_argument("--cycles", type=int, default=1, help="clover cycles (default 1)")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument(
        "--pacing",
        choices=("lockstep", "realtime"),
        default="lockstep",
        help="lockstep (default: deterministic) or wall-clock realtime",
    )
    parser.add_argument("--period", type=float, default=10.0, help="cycle period [s]")
    parser.add_argument(
        "--size",
        type=float,
        nargs="+",
        default=[0.10],
        help="clover size iota [m]: one for every arm, or one per arm",
    )
    parser.add_argument(
        "--arms",
        type=int,
        default=1,
        help="simulated arms in one graph (> 1: namespaces /arm1, /arm2, ...; default 1)",
    )
    parser.add_argument(
        "--target",
        choices=SHAPES,
        default=None,
        help="follow a live target of this shape (foznn-target) instead of the clover",
    )
    parser.add_argument(
        "--duration", type=float, default=20.0, help="with --target: simulated time [s]"
    )
    parser.add_argument(
        "--no-video", action="store_true", help="the report without the run's video (run.mp4)"
    )
    parser.add_argument(
        "--param",
        type=parse_param,
        action="append",
        default=[],
        metavar="NAME:=VALUE",
        help="extra planner parameter (repeatable)",
    )
    args = parser.parse_args(argv)
    from foznn_planner import parameters as params

    extra = dict(args.param)
    if args.cycles < 1 or not math.isfinite(args.period):
        print("foznn-demo: error: --cycles must be >= 1", file=sys.stderr)
        return 2
    if args.arms < 1 or len(args.size) not in (1, args.arms):
        print(
            f"foznn-demo: error: --arms must be >= 1, with 1 or {args.arms} --size values",
            file=sys.stderr,
        )
        return 2
    for size in args.size:
        values = {
            "path_cycles": args.cycles,
            "path_period": args.period,
            "path_size": size,
            **extra,
        }
        reason = params.validate(values)
        if reason is not None:
            print(f"foznn-demo: error: {reason}", file=sys.stderr)
            return 2
    sizes = args.size if len(args.size) > 1 else args.size[0]
    if args.target is not None and not (math.isfinite(args.duration) and args.duration > 0.0):
        print("foznn-demo: error: --duration must be > 0", file=sys.stderr)
        return 2
    if args.target is not None and args.arms != 1:
        print("foznn-demo: error: --target drives one arm", file=sys.stderr)
        return 2
    code, _ = run_demo(
        args.cycles, args.out, args.pacing, args.period, sizes, extra, arms=args.arms,
        target=args.target, duration=args.duration, video=not args.no_video,
    )  # fmt: skip
    return code


if __name__ == "__main__":
    sys.exit(main())
