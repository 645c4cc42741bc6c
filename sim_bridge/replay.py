# SPDX-License-Identifier: Apache-2.0
"""``foznn-replay``: republish a run log like ``ros2 bag play``, or rebuild its report.

::

    foznn-replay RUN.mcap [--rate F] [--start-offset S] [--topics T [T ...]] [--loop]
    foznn-replay RUN.mcap --report DIR [--no-video]
    foznn-replay RUN.mcap --recover [-o OUT.mcap]

*Play* publishes every logged message (raw CDR, no re-serialisation) on its topic, with the
publishers' recorded QoS (reliability, durability, depth from ``offered_qos_profiles``), at the
original log-time spacing divided by ``--rate``, from ``--start-offset`` seconds after the first
message; ``--loop`` starts over at the end.

*Report* rebuilds from the log alone: ``joint_angles.png`` (with the joint limits),
``joint_velocities.png`` (measured and commanded, with the velocity limits), ``efforts.png``
(with the effort limits), ``tracking_error.png`` (|w_d - w| from the flange topics),
``residual.png`` and ``loop_timing.png`` (from the planner's status vector, and the bridge's
state period), ``summary.json`` and ``summary.md``, and ``run.mp4`` (``run.gif`` without
imageio-ffmpeg): the arm replayed from the joint states with the desired and actual flange paths
(:mod:`sim_bridge.render`; skipped with a one-line note where no OpenGL context can be made, or
with ``--no-video``).  Limits come from the run metadata record,
else from the URDF logged on ``/robot_description``, else from the package URDF.

A log cut short (SIGKILL) is first rewritten by :func:`sim_bridge.mcap_log.recover`.

*Recover* writes that repaired copy and nothing else: ``OUT`` (default ``RUN.recovered.mcap``
next to ``RUN``) holds every schema, channel, metadata record and message up to the first
unreadable record of ``RUN``, with a summary, an index and a rebuilt ``rosbag2`` record, so any
MCAP reader (``mcap.reader.make_reader``, ``rosbags``, ``ros2 bag``) opens it.  It prints the
messages kept per topic and why the source ended; exit status 0 when ``OUT`` was written (also
for a source that was already complete), 1 when ``RUN`` held no readable message.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import sys
import time
import xml.etree.ElementTree as ET
from dataclasses import astuple, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from mcap.reader import make_reader

from foznn_planner.core.robot import RIZON4
from foznn_planner.interfaces import STATUS_FIELDS, TopicNames, logical_topic
from foznn_planner.ros_env import localhost_discovery_default

from .mcap_log import RUN_METADATA_NAME, recover

__all__ = ["RunData", "info", "load_run", "main", "make_report", "message_class", "play"]

Array = np.ndarray


#: the topic names the nodes use (relative, but for /clock and /diagnostics)
TOPIC = TopicNames()
#: the topics :func:`load_run` decodes: all but /clock (the joint states carry its stamps)
_DECODED_TOPICS = frozenset(astuple(TOPIC)) - {TOPIC.clock}


def message_class(type_name: str) -> type:
    """The rclpy class of ``pkg/msg/Type``."""
    package, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def _readable(path: Path) -> Path:
    """``path`` if it has a summary, else a recovered copy next to it."""
    try:
        with open(path, "rb") as stream:
            if make_reader(stream).get_summary() is not None:
                return path
    except Exception:  # truncated: no footer / summary
        pass
    fixed = path.with_name(path.stem + ".recovered.mcap")
    report = recover(path, fixed)
    print(
        f"foznn-replay: {path.name} was cut short; recovered {report.messages} messages "
        f"into {fixed}",
        file=sys.stderr,
    )
    return fixed


# ---------------------------------------------------------------------------- loading
@dataclass
class RunData:
    """Everything the report needs, decoded from one log (times in s, angles in rad).

    Attributes:
        path: the log; metadata: the ``foznn_run`` record; topics: topic -> (type, count).
        joint_names: names of joint states; t: simulation time of each state [s], (N,);
        q, v, effort: positions, velocities, efforts, (N, 7); state_log_t: wall log time of
        each state [s since the epoch], (N,).
        command_log_t: (M,); commands: commanded velocities (M, 7) of the well-formed commands;
        bad_commands: commands that were not 7 finite velocities.
        flange_t, flange_error: sim time [s] and |w_d - w| [m] of matched flange pairs.
        desired_t, desired: header stamp [s] (K,) and point w_d [m] (K, 3) of every logged
        desired flange point, in log order (the stamp is 0 where the planner did not stamp).
        status_fields: labels; status: (K, F) rows of the status vector; status_log_t: their
        wall log times [s], (K,).
        diagnostics: number of diagnostics messages; urdf: logged URDF text or ``""``.
        target_log_t: wall log time [s] (T,) and target: position [m] (T, 3) of every logged
        live target (point or pose topic); actual_t, actual: header stamp [s] (K,) and the
        measured flange point w [m] (K, 3), in log order.
    """

    path: Path
    metadata: dict[str, str] = field(default_factory=dict)
    topics: dict[str, tuple[str, int]] = field(default_factory=dict)
    joint_names: list[str] = field(default_factory=list)
    t: Array = field(default_factory=lambda: np.zeros(0))
    q: Array = field(default_factory=lambda: np.zeros((0, 7)))
    v: Array = field(default_factory=lambda: np.zeros((0, 7)))
    effort: Array = field(default_factory=lambda: np.zeros((0, 7)))
    state_log_t: Array = field(default_factory=lambda: np.zeros(0))
    command_log_t: Array = field(default_factory=lambda: np.zeros(0))
    commands: Array = field(default_factory=lambda: np.zeros((0, 7)))
    bad_commands: int = 0
    flange_t: Array = field(default_factory=lambda: np.zeros(0))
    flange_error: Array = field(default_factory=lambda: np.zeros(0))
    desired_t: Array = field(default_factory=lambda: np.zeros(0))
    desired: Array = field(default_factory=lambda: np.zeros((0, 3)))
    status_fields: list[str] = field(default_factory=lambda: list(STATUS_FIELDS))
    status: Array = field(default_factory=lambda: np.zeros((0, len(STATUS_FIELDS))))
    status_log_t: Array = field(default_factory=lambda: np.zeros(0))
    diagnostics: int = 0
    urdf: str = ""
    target_log_t: Array = field(default_factory=lambda: np.zeros(0))
    target: Array = field(default_factory=lambda: np.zeros((0, 3)))
    actual_t: Array = field(default_factory=lambda: np.zeros(0))
    actual: Array = field(default_factory=lambda: np.zeros((0, 3)))

    def status_column(self, name: str) -> Array:
        """One status field over the run, (K,), or an empty array if it was not logged."""
        if name not in self.status_fields or self.status.shape[0] == 0:
            return np.zeros(0)
        return self.status[:, self.status_fields.index(name)]


def _logical_topic(full_name: str, metadata: dict[str, str]) -> str | None:
    """Which topic of :mod:`foznn_planner.interfaces` a logged channel is: by the bridge's
    recorded ``topics`` (logical -> fully-qualified, remappings included), else by its
    ``namespace`` (logs without them were written in the root namespace)."""
    try:
        recorded = json.loads(metadata.get("topics", "") or "{}")
    except ValueError:
        recorded = {}
    for topic, name in recorded.items():
        if name == full_name:
            return topic
    return logical_topic(full_name, metadata.get("namespace", "/") or "/")


def _stamp(stamp: Any) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def load_run(path: str | Path) -> RunData:
    """Decode a run log (recovering it first if it was cut short)."""
    from rclpy.serialization import deserialize_message

    path = _readable(Path(path))
    run = RunData(path=path)
    states: list[tuple[float, float, Any]] = []
    commands: list[tuple[float, list[float]]] = []
    desired: dict[float, Array] = {}
    actual: list[tuple[float, Array]] = []
    desired_order: list[Array] = []
    desired_stamps: list[float] = []
    status_rows: list[list[float]] = []
    status_times: list[float] = []
    targets: list[tuple[float, Array]] = []
    classes: dict[str, type] = {}
    logical: dict[str, str | None] = {}  # the log's topic name -> interfaces' topic
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        for record in reader.iter_metadata():
            if record.name == RUN_METADATA_NAME:
                run.metadata = dict(record.metadata)
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            type_name = schema.name if schema is not None else ""
            cls = classes.get(type_name)
            if cls is None:
                cls = classes[type_name] = message_class(type_name)
            name, count = run.topics.get(channel.topic, (type_name, 0))
            run.topics[channel.topic] = (name, count + 1)
            topic = logical.get(channel.topic)
            if topic is None:
                topic = logical[channel.topic] = _logical_topic(channel.topic, run.metadata)
            if topic not in _DECODED_TOPICS:
                continue
            msg = deserialize_message(message.data, cls)
            log_t = message.log_time * 1e-9
            if topic == TOPIC.joint_states:
                if not run.joint_names:
                    run.joint_names = list(msg.name)
                states.append((_stamp(msg.header.stamp), log_t, msg))
            elif topic == TOPIC.command:
                velocities = list(msg.velocities)
                if len(velocities) == 7 and all(math.isfinite(x) for x in velocities):
                    commands.append((log_t, velocities))
                else:
                    run.bad_commands += 1
            elif topic == TOPIC.status:
                if msg.layout.dim and msg.layout.dim[0].label:
                    run.status_fields = msg.layout.dim[0].label.split(",")
                status_rows.append(list(msg.data))
                status_times.append(log_t)
            elif topic == TOPIC.flange_desired:
                point = np.array([msg.point.x, msg.point.y, msg.point.z])
                desired[_stamp(msg.header.stamp)] = point
                desired_order.append(point)
                desired_stamps.append(_stamp(msg.header.stamp))
            elif topic == TOPIC.flange_actual:
                actual.append(
                    (_stamp(msg.header.stamp), np.array([msg.point.x, msg.point.y, msg.point.z]))
                )
            elif topic == TOPIC.robot_description:
                run.urdf = msg.data
            elif topic == TOPIC.diagnostics:
                run.diagnostics += 1
            elif topic == TOPIC.target_point:
                targets.append((log_t, np.array([msg.point.x, msg.point.y, msg.point.z])))
            elif topic == TOPIC.target_pose:
                p = msg.pose.position
                targets.append((log_t, np.array([p.x, p.y, p.z])))
    # joint states: sorted by sim time, re-sent duplicates dropped
    unique: dict[float, tuple[float, Any]] = {}
    for stamp, log_t, msg in states:
        unique.setdefault(round(stamp, 9), (log_t, msg))
    keys = sorted(unique)
    run.t = np.array(keys)
    run.state_log_t = np.array([unique[k][0] for k in keys])
    run.q = np.array([list(unique[k][1].position) for k in keys]).reshape(len(keys), -1)
    run.v = np.array([list(unique[k][1].velocity) for k in keys]).reshape(len(keys), -1)
    run.effort = np.array([list(unique[k][1].effort) for k in keys]).reshape(len(keys), -1)
    if commands:
        run.command_log_t = np.array([c[0] for c in commands])
        run.commands = np.array([c[1] for c in commands])
    # flange pairs: by header stamp when stamped, else in order
    stamped = any(s != 0.0 for s, _ in actual)
    pairs: list[tuple[float, float]] = []
    if stamped:
        for stamp, point in actual:
            if stamp in desired:
                pairs.append((stamp, float(np.linalg.norm(desired[stamp] - point))))
    else:
        for i, (_, point) in enumerate(actual[: len(desired_order)]):
            pairs.append((float(i), float(np.linalg.norm(desired_order[i] - point))))
    if pairs:
        run.flange_t = np.array([p[0] for p in pairs])
        run.flange_error = np.array([p[1] for p in pairs])
    if desired_order:
        run.desired_t = np.array(desired_stamps)
        run.desired = np.array(desired_order)
    if actual:
        run.actual_t = np.array([a[0] for a in actual])
        run.actual = np.array([a[1] for a in actual])
    if targets:
        run.target_log_t = np.array([x[0] for x in targets])
        run.target = np.array([x[1] for x in targets])
    if status_rows:
        width = max(len(r) for r in status_rows)
        run.status = np.array([r + [math.nan] * (width - len(r)) for r in status_rows])
        run.status_log_t = np.array(status_times)
    return run


def _limits_from_urdf(text: str, names: list[str]) -> tuple[Array, Array, Array, Array] | None:
    try:
        root = ET.fromstring(text)
    except ET.ParseError:
        return None
    joints = {j.get("name"): j.find("limit") for j in root.findall("joint")}
    rows = []
    for name in names:
        limit = joints.get(name)
        if limit is None:
            return None
        rows.append([float(limit.get(k, "nan")) for k in ("lower", "upper", "velocity", "effort")])
    arr = np.array(rows)
    return arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3]


def run_limits(run: RunData) -> dict[str, Any]:
    """Joint limits of the run [rad, rad/s, N m] (7,) each, and where they came from."""
    names = run.joint_names or list(RIZON4.joint_names)
    meta = run.metadata
    if all(
        k in meta
        for k in ("joint_lower_limits", "joint_upper_limits", "velocity_limits", "effort_limits")
    ):
        return {
            "source": "run metadata",
            "lower": np.array(json.loads(meta["joint_lower_limits"])),
            "upper": np.array(json.loads(meta["joint_upper_limits"])),
            "velocity": np.array(json.loads(meta["velocity_limits"])),
            "effort": np.array(json.loads(meta["effort_limits"])),
        }
    source, text = "logged URDF", run.urdf
    if not text:
        from foznn_planner.description import urdf_text

        source, text = "package URDF", urdf_text()
    found = _limits_from_urdf(text, names)
    if found is None:
        nan = np.full(len(names), np.nan)
        return {"source": "none", "lower": nan, "upper": nan, "velocity": nan, "effort": nan}
    lower, upper, velocity, effort = found
    return {
        "source": source,
        "lower": lower,
        "upper": upper,
        "velocity": velocity,
        "effort": effort,
    }


# ---------------------------------------------------------------------------- report
def summary_stats(values: Array) -> dict[str, float]:
    """samples, min, median, p99, max and RMS of the finite values (any shape)."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return {"samples": 0}
    return {
        "samples": int(values.size),
        "min": float(values.min()),
        "median": float(np.median(values)),
        "p99": float(np.percentile(values, 99)),
        "max": float(values.max()),
        "rms": float(np.sqrt(np.mean(values**2))),
        "final": float(values[-1]),
    }


def summarize(run: RunData) -> dict[str, Any]:
    """The numbers of ``summary.json`` (see :func:`make_report`)."""
    limits = run_limits(run)
    out: dict[str, Any] = {
        "file": str(run.path),
        "size_bytes": run.path.stat().st_size,
        "topics": {t: {"type": ty, "count": n} for t, (ty, n) in sorted(run.topics.items())},
        "limits_source": limits["source"],
        "package_version": run.metadata.get("package_version", ""),
        "git_revision": run.metadata.get("git_revision", ""),
        "parameters": json.loads(run.metadata.get("parameters", "{}") or "{}"),
    }
    n = run.t.size
    out["joint_states"] = {
        "count": int(n),
        "sim_time": float(run.t[-1] - run.t[0]) if n else 0.0,
        "wall_time": float(run.state_log_t[-1] - run.state_log_t[0]) if n else 0.0,
    }
    if n:
        period = np.diff(run.state_log_t)
        out["joint_states"]["wall_period"] = summary_stats(period)
        margin_low = run.q.min(axis=0) - limits["lower"]
        margin_high = limits["upper"] - run.q.max(axis=0)
        out["joints"] = {
            name: {
                "min": float(run.q[:, j].min()),
                "max": float(run.q[:, j].max()),
                "lower": float(limits["lower"][j]),
                "upper": float(limits["upper"][j]),
                "min_margin": float(min(margin_low[j], margin_high[j])),
                "max_abs_velocity": float(np.abs(run.v[:, j]).max()),
                "velocity_limit": float(limits["velocity"][j]),
                "max_abs_effort": float(np.abs(run.effort[:, j]).max()),
                "effort_limit": float(limits["effort"][j]),
            }
            for j, name in enumerate(run.joint_names)
        }
        out["within_joint_limits"] = bool((margin_low >= 0).all() and (margin_high >= 0).all())
        out["within_effort_limits"] = bool((np.abs(run.effort) <= limits["effort"] + 1e-9).all())
    out["commands"] = {
        "count": int(run.commands.shape[0] + run.bad_commands),
        "well_formed": int(run.commands.shape[0]),
        "bad": run.bad_commands,
        "max_abs_velocity": float(np.abs(run.commands).max()) if run.commands.size else 0.0,
    }
    out["tracking_error_m"] = summary_stats(run.flange_error)
    out["status"] = {"count": int(run.status.shape[0])}
    for name in ("residual_norm", "step_time", "state_age", "tracking_error"):
        column = run.status_column(name)
        if column.size:
            out["status"][name] = summary_stats(column)
    for name in ("deadline_misses",):
        column = run.status_column(name)
        if column.size:
            out["status"][name] = float(np.nanmax(column))
    recovered = run.status_column("recovered")
    if recovered.size:
        out["status"]["recovered_ticks"] = int(np.nansum(recovered))
    rate = run.status_column("path_rate")  # absent in logs from before time scaling
    if rate.size:
        commanded = run.status_column("commanded")
        moving = commanded > 0.0 if commanded.size == rate.size else np.ones(rate.size, bool)
        out["status"]["path_rate_min"] = float(np.nanmin(rate[moving])) if moving.any() else 1.0
        out["status"]["time_scaled_ticks"] = int(np.count_nonzero(rate[moving] < 1.0))
    out["diagnostics"] = run.diagnostics
    return out


def _sim_time(run: RunData, log_t: Array) -> Array:
    """Simulation time at wall log times ``log_t`` [s], from the joint states' time map."""
    if log_t.size == 0 or run.t.size < 2:
        return np.zeros(log_t.size)
    return np.interp(log_t, run.state_log_t, run.t)


def _command_sim_time(run: RunData) -> Array:
    """Simulation time of each command (received after the state it answers)."""
    return _sim_time(run, run.command_log_t)


def _plots(run: RunData, limits: dict[str, Any], out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files: list[str] = []
    names = run.joint_names or list(RIZON4.joint_names)

    def joint_figure(
        filename: str,
        data: Array,
        limit_low: Array | None,
        limit_high: Array,
        unit: str,
        title: str,
        extra: Array | None = None,
        extra_t: Array | None = None,
    ) -> None:
        fig, axes = plt.subplots(len(names), 1, figsize=(9, 1.6 * len(names)), sharex=True)
        for j, ax in enumerate(np.atleast_1d(axes)):
            if data.size:
                ax.plot(run.t, data[:, j], lw=0.9, label="measured")
            if extra is not None and extra.size and extra_t is not None:
                ax.plot(extra_t, extra[:, j], lw=0.7, ls="--", label="commanded")
            for value in (limit_high[j], None if limit_low is None else limit_low[j]):
                if value is not None and math.isfinite(value):
                    ax.axhline(value, color="r", lw=0.8, ls=":")
            ax.set_ylabel(f"{names[j]}\n[{unit}]", fontsize=8)
            ax.grid(alpha=0.3)
        np.atleast_1d(axes)[0].set_title(title + " (red: limits)")
        np.atleast_1d(axes)[-1].set_xlabel("simulation time [s]")
        if extra is not None:
            np.atleast_1d(axes)[0].legend(fontsize=7, loc="upper right")
        fig.tight_layout()
        fig.savefig(out / filename, dpi=90)
        plt.close(fig)
        files.append(filename)

    joint_figure(
        "joint_angles.png", run.q, limits["lower"], limits["upper"], "rad", "joint angles"
    )
    joint_figure(
        "joint_velocities.png",
        run.v,
        -limits["velocity"],
        limits["velocity"],
        "rad/s",
        "joint velocities",
        run.commands,
        _command_sim_time(run),
    )
    joint_figure(
        "efforts.png", run.effort, -limits["effort"], limits["effort"], "N m", "actuator torques"
    )

    fig, ax = plt.subplots(figsize=(9, 3.5))
    if run.flange_error.size:
        ax.plot(run.flange_t, run.flange_error * 1e3, lw=0.9, label="|w_d - w| (flange topics)")
    column = run.status_column("tracking_error")
    t_status = _sim_time(run, run.status_log_t)  # status ticks on the simulation time axis
    if column.size and t_status.size:
        ax.plot(t_status, column * 1e3, lw=0.7, ls="--", label="status tracking_error")
    ax.set_xlabel("simulation time [s]")
    ax.set_ylabel("tracking error [mm]")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "tracking_error.png", dpi=90)
    plt.close(fig)
    files.append("tracking_error.png")

    fig, ax = plt.subplots(figsize=(9, 3.5))
    residual = run.status_column("residual_norm")
    if residual.size and t_status.size:
        ax.semilogy(t_status, np.maximum(residual, 1e-300), lw=0.9)
    ax.set_xlabel("simulation time [s]")
    ax.set_ylabel("||epsilon||_2")
    ax.set_title("ZNN residual (status vector)")
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(out / "residual.png", dpi=90)
    plt.close(fig)
    files.append("residual.png")

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6))
    step_time = run.status_column("step_time")
    if step_time.size and t_status.size:
        ax1.semilogy(
            t_status, np.maximum(step_time * 1e3, 1e-6), lw=0.7, label="planner step_time"
        )
    age = run.status_column("state_age")
    if age.size and t_status.size and float(np.nanmax(age)) > 0.0:  # 0 in event-driven ticks
        ax1.semilogy(t_status, np.maximum(age * 1e3, 1e-3), lw=0.7, label="state_age")
    ax1.set_xlabel("simulation time [s]")
    ax1.set_ylabel("[ms]")
    if ax1.get_legend_handles_labels()[0]:
        ax1.legend(fontsize=8)
    ax1.grid(alpha=0.3)
    label = "wall time between published joint states [ms]"
    if run.state_log_t.size > 1:
        gaps = np.diff(run.state_log_t) * 1e3
        # the range ends at the 99.9th percentile so that one long gap (start-up, a pause)
        # does not squash the distribution; the gaps beyond are counted in the label
        top = float(np.percentile(gaps, 99.9))
        beyond = int(np.count_nonzero(gaps > top))
        ax2.hist(np.clip(gaps, None, top), bins=100, log=True)
        label += f"; {beyond} longer gaps (max {gaps.max():.0f} ms) in the last bin"
    ax2.set_xlabel(label)
    ax2.set_ylabel("count")
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "loop_timing.png", dpi=90)
    plt.close(fig)
    files.append("loop_timing.png")
    if run.target.shape[0]:
        files.append(_target_figure(run, out, plt))
    return files


def _target_figure(run: RunData, out: Path, plt: Any) -> str:
    """``target.png``: the live target (logged target topic, on the simulation time axis by its
    log time), the desired w_d and the actual w (flange topics, by their stamps), per axis."""
    t_target = _sim_time(run, run.target_log_t)
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for i, (ax, name) in enumerate(zip(axes, "xyz", strict=True)):
        ax.step(t_target, run.target[:, i], where="post", lw=0.8, label="target")
        if run.desired.shape[0]:
            ax.plot(run.desired_t, run.desired[:, i], lw=0.9, ls="--", label="desired w_d")
        if run.actual.shape[0]:
            ax.plot(run.actual_t, run.actual[:, i], lw=0.7, ls=":", label="actual w")
        ax.set_ylabel(f"{name} [m]")
        ax.grid(alpha=0.3)
    axes[0].set_title("live target, desired and actual flange position (base frame)")
    axes[0].legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("simulation time [s]")
    fig.tight_layout()
    fig.savefig(out / "target.png", dpi=90)
    plt.close(fig)
    return "target.png"


def _markdown(summary: dict[str, Any], figures: list[str]) -> str:
    lines = [
        f"# Run report: `{Path(summary['file']).name}`",
        "",
        f"package {summary['package_version'] or '?'}, git "
        f"`{summary['git_revision'] or '?'}`, limits from {summary['limits_source']}",
        "",
        "| topic | type | messages |",
        "|---|---|---|",
    ]
    lines += [f"| `{t}` | {v['type']} | {v['count']} |" for t, v in summary["topics"].items()]
    js = summary["joint_states"]
    lines += [
        "",
        f"Joint states: {js['count']} over {js['sim_time']:.3f} s of simulation time "
        f"({js['wall_time']:.3f} s wall).",
        "",
    ]
    if "joints" in summary:
        lines += [
            "| joint | min [rad] | max [rad] | limits [rad] | margin [rad] | "
            "max abs v [rad/s] (limit) | max abs effort [N m] (limit) |",
            "|---|---|---|---|---|---|---|",
        ]
        for name, j in summary["joints"].items():
            lines.append(
                f"| {name} | {j['min']:.4f} | {j['max']:.4f} | [{j['lower']:.3f}, "
                f"{j['upper']:.3f}] | {j['min_margin']:.4f} | "
                f"{j['max_abs_velocity']:.4f} ({j['velocity_limit']:.3f}) | "
                f"{j['max_abs_effort']:.2f} ({j['effort_limit']:.0f}) |"
            )
        lines += [
            "",
            f"Within joint limits: {summary['within_joint_limits']}; within effort "
            f"limits: {summary['within_effort_limits']}.",
        ]
    c = summary["commands"]
    lines += [
        "",
        f"Commands: {c['count']} ({c['bad']} malformed), max |v| "
        f"{c['max_abs_velocity']:.4f} rad/s.",
    ]
    te = summary["tracking_error_m"]
    if te.get("samples"):
        lines.append(
            f"Tracking error |w_d - w|: max {te['max'] * 1e3:.3f} mm, rms "
            f"{te['rms'] * 1e3:.3f} mm, final {te['final'] * 1e3:.3f} mm "
            f"({te['samples']} samples)."
        )
    st = summary["status"]
    if st.get("residual_norm", {}).get("samples"):
        r = st["residual_norm"]
        lines.append(
            f"Residual ||eps||: median {r['median']:.3e}, max {r['max']:.3e}, final "
            f"{r['final']:.3e} ({st['count']} ticks)."
        )
    if st.get("step_time", {}).get("samples"):
        s = st["step_time"]
        lines.append(
            f"Planner step time: median {s['median'] * 1e6:.1f} us, p99 "
            f"{s['p99'] * 1e6:.1f} us, max {s['max'] * 1e6:.1f} us; deadline misses "
            f"{st.get('deadline_misses', 0):.0f}."
        )
    if "time_scaled_ticks" in st:
        lines.append(
            f"Time scaling: the path was slowed on {st['time_scaled_ticks']} commanded ticks "
            f"(min path rate {st['path_rate_min']:.3f})."
        )
    lines += ["", "Figures: " + ", ".join(f"[{f}]({f})" for f in figures), ""]
    return "\n".join(lines)


def make_report(path: str | Path, out_dir: str | Path, video: bool = True) -> dict[str, Any]:
    """Write the figures, ``summary.json`` and ``summary.md`` of a run log into ``out_dir``,
    and with ``video`` the run's video (``run.mp4`` or ``run.gif``, :mod:`sim_bridge.render`).

    Returns the summary dictionary (also in ``summary.json``); its ``video`` entry has the
    file, frames, duration and size, or ``skipped`` with the reason (also printed on stderr).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    run = load_run(path)
    summary = summarize(run)
    figures = _plots(run, run_limits(run), out)
    summary["figures"] = figures
    if video and run.t.size:
        from .render import render_video

        result = render_video(run.path, out, run=run)
        summary["video"] = result.as_dict()
        print(f"foznn-replay: {result.note}", file=sys.stderr)
        if result.path is not None:
            figures.append(result.path.name)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "summary.md").write_text(_markdown(summary, figures))
    return summary


# ---------------------------------------------------------------------------- play
def _qos_from_metadata(text: str) -> Any:
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    profiles = yaml.safe_load(text) if text else None
    first = profiles[0] if profiles else {}
    reliability = (
        ReliabilityPolicy.BEST_EFFORT
        if str(first.get("reliability")) in ("best_effort", "2")
        else ReliabilityPolicy.RELIABLE
    )
    durability = (
        DurabilityPolicy.TRANSIENT_LOCAL
        if str(first.get("durability")) in ("transient_local", "1")
        else DurabilityPolicy.VOLATILE
    )
    depth = int(first.get("depth") or 10)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(depth, 1),
        reliability=reliability,
        durability=durability,
    )


def play(
    path: str | Path,
    rate: float = 1.0,
    start_offset: float = 0.0,
    topics: list[str] | None = None,
    loop: bool = False,
    max_loops: int | None = None,
) -> int:
    """Republish a run log with its original timing (see the module docstring).

    Args:
        path: the log; rate: playback speed factor (> 0); start_offset: skip this many seconds
        from the first message; topics: only these topics (default all); loop: start over at
        the end; max_loops: stop after this many passes even with ``loop``.

    Returns:
        Number of messages published.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException

    if not rate > 0:
        raise ValueError(f"--rate must be > 0, got {rate}")
    path = _readable(Path(path))
    rclpy.init()
    node = rclpy.create_node("foznn_replay")
    published = 0
    try:
        with open(path, "rb") as stream:
            reader = make_reader(stream)
            summary = reader.get_summary()
            assert summary is not None
            start = summary.statistics.message_start_time if summary.statistics else 0
            publishers = {}
            for channel in summary.channels.values():
                if topics and channel.topic not in topics:
                    continue
                schema = summary.schemas[channel.schema_id]
                publishers[channel.topic] = node.create_publisher(
                    message_class(schema.name),
                    channel.topic,
                    _qos_from_metadata(channel.metadata.get("offered_qos_profiles", "")),
                )
            if not publishers:
                print("foznn-replay: no topic to play", file=sys.stderr)
                return 0
            time.sleep(0.5)  # let subscribers discover the publishers
            first_time = start + int(start_offset * 1e9)
            passes = 0
            while True:
                wall0 = time.perf_counter()
                for _, channel, message in reader.iter_messages(
                    topics=list(publishers), start_time=first_time, log_time_order=True
                ):
                    target = wall0 + (message.log_time - first_time) * 1e-9 / rate
                    delay = target - time.perf_counter()
                    if delay > 0:
                        time.sleep(delay)
                    publishers[channel.topic].publish(bytes(message.data))
                    published += 1
                    if not rclpy.ok():
                        return published
                passes += 1
                if not loop or (max_loops is not None and passes >= max_loops):
                    break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return published


def info(path: str | Path) -> str:
    """``ros2 bag info``-like text: size, duration, start, message counts per topic, metadata."""
    path = _readable(Path(path))
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    stats = summary.statistics
    counts = stats.channel_message_counts if stats else {}
    start = stats.message_start_time if stats else 0
    duration = (stats.message_end_time - start) * 1e-9 if stats else 0.0
    compression = sorted({c.compression or "none" for c in summary.chunk_indexes})
    lines = [
        f"Files:             {path.name}",
        f"Bag size:          {path.stat().st_size / 1e6:.2f} MB",
        f"Storage id:        mcap ({', '.join(compression)} chunks, {len(summary.chunk_indexes)})",
        f"Duration:          {duration:.3f} s",
        f"Start:             {time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime(start * 1e-9))} UTC",
        f"Messages:          {stats.message_count if stats else 0}",
        "Topic information:",
    ]
    for cid, channel in sorted(summary.channels.items()):
        schema = summary.schemas.get(channel.schema_id)
        lines.append(
            f"  {channel.topic}  ({schema.name if schema else '?'}, {counts.get(cid, 0)} messages)"
        )
    run = metadata.get(RUN_METADATA_NAME, {})
    if run:
        lines.append(
            f"Run:               package {run.get('package_version', '?')}, git "
            f"{run.get('git_revision', '') or '?'}, started "
            f"{run.get('start_time_utc', '?')}"
        )
    return "\n".join(lines)


def _recover_command(source: Path, output: Path | None) -> int:
    """``--recover``: write the repaired copy, print what it holds; exit status."""
    destination = (
        output if output is not None else source.with_name(source.stem + ".recovered.mcap")
    )
    if destination.resolve() == source.resolve():
        print(f"foznn-replay: --recover would overwrite {source}; give -o OUT", file=sys.stderr)
        return 2
    try:
        report = recover(source, destination)
    except OSError as exc:
        print(f"foznn-replay: cannot recover {source}: {exc}", file=sys.stderr)
        return 2
    how = "complete" if report.complete else f"cut short ({report.error})"
    print(f"foznn-replay: {source}: {how}")
    for topic, count in sorted(report.topics.items()):
        print(f"  {topic}: {count}")
    print(f"foznn-replay: recovered {report.messages} messages into {destination}")
    return 0 if report.messages > 0 else 1


def main(argv: list[str] | None = None) -> int:
    """Console script ``foznn-replay``."""
    localhost_discovery_default(os.environ)
    parser = argparse.ArgumentParser(prog="foznn-replay", description=__doc__.split("\n\n")[0])
    parser.add_argument("log", type=Path, help="run log (.mcap)")
    parser.add_argument(
        "--report",
        type=Path,
        metavar="DIR",
        help="write figures and summary.{md,json} to DIR instead of playing",
    )
    parser.add_argument("--no-video", action="store_true", help="--report without the run's video")
    parser.add_argument("--rate", type=float, default=1.0, help="playback speed factor")
    parser.add_argument(
        "--start-offset",
        type=float,
        default=0.0,
        metavar="S",
        help="start S seconds after the first message",
    )
    parser.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics")
    parser.add_argument("--loop", action="store_true", help="start over at the end")
    parser.add_argument(
        "--recover",
        action="store_true",
        help="write a repaired, complete copy of a log cut short (SIGKILL, disk full) and exit",
    )
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        metavar="OUT",
        help="with --recover: the repaired copy (default RUN.recovered.mcap)",
    )
    parser.add_argument(
        "--info",
        action="store_true",
        help="print topics, counts and metadata (like ros2 bag info) and exit",
    )
    args = parser.parse_args(argv)
    if not args.log.is_file():
        parser.error(f"{args.log}: no such file")
    if args.output is not None and not args.recover:
        parser.error("-o/--output goes with --recover")
    if args.recover:
        return _recover_command(args.log, args.output)
    if args.info:
        print(info(args.log))
        return 0
    if args.report is not None:
        summary = make_report(args.log, args.report, video=not args.no_video)
        print(
            f"foznn-replay: report of {summary['joint_states']['count']} joint states in "
            f"{args.report}"
        )
        return 0
    if not args.rate > 0:
        parser.error("--rate must be > 0")
    count = play(
        args.log,
        rate=args.rate,
        start_offset=args.start_offset,
        topics=args.topics,
        loop=args.loop,
    )
    print(f"foznn-replay: published {count} messages")
    return 0


if __name__ == "__main__":
    sys.exit(main())
