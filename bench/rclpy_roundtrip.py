# SPDX-License-Identifier: Apache-2.0
"""The floor a Python loop can reach here: a bare rclpy round trip at 1 kHz, two processes.

An "arm" process publishes ``sensor_msgs/JointState`` (7 joints) on a 1 kHz timer; an "echo"
process answers every state at once with a ``trajectory_msgs/JointTrajectoryPoint`` that carries
the state's stamp in ``time_from_start``.  Both use our topic names and QoS
(:mod:`foznn_planner.interfaces`; the joint states as the bridge publishes them, the command
reliable depth 10) and ``rclpy.experimental.EventsExecutor``.  The arm measures, by its own
``perf_counter``:

* the state -> command latency of every answered state (p50, p99, share within 1 ms);
* the share of state periods on time (within 0.5 ms of the 1 ms schedule).

With ``--realtime PRIORITY:IDLE_US`` both processes first take the nodes' ``realtime: auto``
settings (:func:`foznn_planner.realtime.apply_realtime`: the arm on the first CPU as the
simulator, the echo on the last as the planner, SCHED_FIFO at PRIORITY with the middleware's
threads one below, the CPU idle latency IDLE_US (-1: none)): the floor under the settings the
loop runs with.

    python bench/rclpy_roundtrip.py [--seconds 10] [--realtime 80:0] [--json OUT.json]

``bench/realtime_loop.py`` runs it in the same minutes as the planner + bridge loop and prints
the loop's figures as ratios to these.  Not a test: it prints numbers.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from foznn_planner.harness import isolated_env

__all__ = ["measure"]


def _executor():
    from rclpy.experimental import EventsExecutor

    return EventsExecutor()


def _enter_realtime(realtime: str | None, cpu: int) -> list:
    """``realtime`` "PRIORITY:IDLE_US" (or None: nothing): the nodes' ``realtime: auto`` for
    this process on CPU index ``cpu``; the outcome lines."""
    if not realtime:
        return []
    from foznn_planner.realtime import apply_realtime

    priority, idle = (int(v) for v in realtime.split(":"))
    return apply_realtime("auto", priority, cpu, idle)


def _echo(seconds: float, realtime: str | None = None) -> None:
    """The echo side: answer every joint state with a command carrying its stamp."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectoryPoint

    from foznn_planner.interfaces import COMMAND_TOPIC, JOINT_STATES_TOPIC

    rclpy.init()
    node = rclpy.create_node("roundtrip_echo")
    pub = node.create_publisher(
        JointTrajectoryPoint,
        COMMAND_TOPIC,
        QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE),
    )
    cmd = JointTrajectoryPoint()
    cmd.velocities = [0.0] * 7

    def on_state(msg: JointState) -> None:
        cmd.time_from_start.sec = msg.header.stamp.sec
        cmd.time_from_start.nanosec = msg.header.stamp.nanosec
        pub.publish(cmd)

    node.create_subscription(JointState, JOINT_STATES_TOPIC, on_state, qos_profile_sensor_data)
    executor = _executor()
    executor.add_node(node)
    _enter_realtime(realtime, -1)  # (the planner's CPU)
    end = time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.1)
    except ExternalShutdownException:  # terminated by the arm's side: done
        pass
    node.destroy_node()
    rclpy.try_shutdown()


def _arm(seconds: float, warmup: float, realtime: str | None = None) -> dict:
    """The arm side: publish at 1 kHz, time each answer; returns the figures."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectoryPoint

    from foznn_planner.interfaces import COMMAND_TOPIC, JOINT_STATES_TOPIC

    rclpy.init()
    node = rclpy.create_node("roundtrip_arm")
    pub = node.create_publisher(JointState, JOINT_STATES_TOPIC, qos_profile_sensor_data)
    msg = JointState(name=[f"joint{i}" for i in range(1, 8)])
    msg.position, msg.velocity = [0.0] * 7, [0.0] * 7
    sent: dict[int, float] = {}
    latency: list[float] = []
    periods: list[float] = []
    state = {"k": 0, "last": math.nan, "t0": time.perf_counter()}

    def on_timer() -> None:
        now = time.perf_counter()
        k = state["k"] = state["k"] + 1
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k, 1000)[0], (k % 1000) * 10**6
        sent[k] = now
        pub.publish(msg)
        if now - state["t0"] > warmup and math.isfinite(state["last"]):
            periods.append(now - state["last"])
        state["last"] = now

    def on_command(cmd: JointTrajectoryPoint) -> None:
        now = time.perf_counter()
        k = cmd.time_from_start.sec * 1000 + cmd.time_from_start.nanosec // 10**6
        t = sent.pop(k, None)
        if t is not None and t - state["t0"] > warmup:
            latency.append(now - t)

    node.create_subscription(
        JointTrajectoryPoint,
        COMMAND_TOPIC,
        on_command,
        QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE),
    )
    executor = _executor()
    executor.add_node(node)
    applied = _enter_realtime(realtime, 0)  # (the simulator's CPU)
    deadline = time.monotonic() + 20.0  # wait for the echo to match
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    node.create_timer(1e-3, on_timer)
    state["t0"] = time.perf_counter()
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.1)
    node.destroy_node()
    rclpy.try_shutdown()
    lat, per = np.array(latency), np.array(periods)
    return {
        "states": int(state["k"]),
        "answered": int(lat.size),
        "latency_p50_s": float(np.median(lat)) if lat.size else math.nan,
        "latency_p99_s": float(np.percentile(lat, 99)) if lat.size else math.nan,
        "within_1ms_share": float(np.mean(lat <= 1e-3)) if lat.size else math.nan,
        "period_on_time_share": float(np.mean(np.abs(per - 1e-3) <= 0.5e-3)) if per.size else 0,
        "realtime": [line for _, line in applied],
    }


def measure(seconds: float = 10.0, warmup: float = 1.0, realtime: str | None = None) -> dict:
    """Run the echo and the arm as child processes on an isolated graph; the figures.
    ``realtime``: "PRIORITY:IDLE_US", both sides with the nodes' ``realtime: auto``."""
    env = isolated_env()
    script = str(Path(__file__).resolve())
    rt = ["--realtime", realtime] if realtime else []
    echo = subprocess.Popen(
        [sys.executable, script, "--role", "echo", "--seconds", str(seconds + 25.0), *rt],
        env=env,
    )
    try:
        out = subprocess.run(
            [sys.executable, script, "--role", "arm", "--seconds", str(seconds),
             "--warmup", str(warmup), *rt],
            env=env, capture_output=True, text=True, timeout=seconds + 60.0, check=True,
        )  # fmt: skip
        return json.loads(out.stdout.strip().splitlines()[-1])
    finally:
        echo.terminate()
        echo.wait(10.0)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--warmup", type=float, default=1.0)
    parser.add_argument("--role", choices=("both", "arm", "echo"), default="both")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument(
        "--realtime",
        default=None,
        metavar="PRIORITY:IDLE_US",
        help="both sides with the nodes' realtime: auto (SCHED_FIFO PRIORITY, idle latency)",
    )
    args = parser.parse_args(argv)
    if args.role == "echo":
        _echo(args.seconds, args.realtime)
        return 0
    if args.role == "arm":
        print(json.dumps(_arm(args.seconds, args.warmup, args.realtime)))
        return 0
    r = measure(args.seconds, args.warmup, args.realtime)
    print(f"bare rclpy round trip (EventsExecutor both sides), {r['answered']} states answered:")
    for line in r["realtime"]:
        print(f"  the arm's realtime: {line}")
    print(
        f"  state -> command latency p50 / p99 [ms]  {1e3 * r['latency_p50_s']:.3f} / "
        f"{1e3 * r['latency_p99_s']:.3f}"
    )
    print(f"  commands within 1 ms [%]                 {100 * r['within_1ms_share']:.2f}")
    print(f"  state periods on time (±0.5 ms) [%]      {100 * r['period_on_time_share']:.2f}")
    if args.json:
        args.json.write_text(json.dumps(r, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
