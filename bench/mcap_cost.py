# SPDX-License-Identifier: Apache-2.0
"""Cost of the MCAP run log at 1 kHz (prints numbers; not a test).

1. producer side: one ``RunLogger.write`` call (what the control thread pays per message);
2. writer thread: serialisation + chunking + compression per message (off the control path);
3. a paced 1 kHz run with the bridge's topic set (joint states, /clock, command, status, two
   flange points per tick, diagnostics at 2 Hz): logging cost per tick, file size per minute;
4. the simulator's control step with and without the writer thread running (GIL contention);
5. the bridge node in ``lockstep`` with an in-process fake planner (one command per state), log
   on and off: the real-time factor, i.e. what the log costs the closed loop.

Usage: ``python bench/mcap_cost.py [--seconds S] [--lockstep-steps N] [--messages N]
[--control-steps N]`` (defaults 5 s, 3000, 20000 messages for 1-2, 4000 control steps for 4).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectoryPoint

from foznn_planner.core.robot import RIZON4
from foznn_planner.interfaces import STATUS_FIELDS, TopicNames
from sim_bridge.mcap_log import RunLogger, serialize_exact, type_name_of
from sim_bridge.simulator import Simulator

#: the logs hold fully-qualified names, as the bridge writes them (root namespace)
LOGGED = TopicNames.in_namespace("/")


def joint_state(k: int) -> JointState:
    """A JointState like the bridge's, at tick k."""
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 1_000_000, 10**9)
    msg.name = list(RIZON4.joint_names)
    msg.position = list(np.sin(k * 1e-3 + np.arange(7)))
    msg.velocity = list(np.cos(k * 1e-3 + np.arange(7)))
    msg.effort = list(10 * np.sin(k * 1e-3 + np.arange(7)))
    return msg


def pct(values: list[float] | np.ndarray, unit: float = 1e6) -> str:
    arr = np.asarray(values) * unit
    return f"median {np.median(arr):7.2f}  p99 {np.percentile(arr, 99):7.2f}  max {arr.max():8.2f}"


def producer_and_writer(tmp: Path, count: int = 20000) -> None:
    messages = [joint_state(k) for k in range(count)]
    for label, payloads in (
        ("JointState object", messages),
        ("serialised bytes (what the node passes)", [serialize_exact(m) for m in messages]),
    ):
        logger = RunLogger(tmp / "a.mcap", flush_period=0.5)  # zstd
        logger.add_topic(LOGGED.joint_states, type_name_of(JointState))
        costs = []
        for payload in payloads:
            begin = time.perf_counter()
            logger.write(LOGGED.joint_states, payload)
            costs.append(time.perf_counter() - begin)
        logger.close()
        print(f"1. RunLogger.write, {label} (producer) [us]: {pct(costs)}")
        print(
            f"2.   writer thread CPU per message [us]: "
            f"{logger.stats.write_time / logger.stats.messages * 1e6:.2f}"
        )
    ser, plain = [], []
    for msg in messages[:5000]:
        begin = time.perf_counter()
        serialize_exact(msg)
        ser.append(time.perf_counter() - begin)
        begin = time.perf_counter()
        serialize_message(msg)
        plain.append(time.perf_counter() - begin)
    print(
        f"   serialize_exact (node control thread; replaces publish's own serialisation) "
        f"[us]: {pct(ser)}"
    )
    print(f"   rclpy serialize_message alone [us]: {pct(plain)}")


def paced_run(tmp: Path, seconds: float, compression: str) -> None:
    path = tmp / f"paced_{compression}.mcap"
    logger = RunLogger(path, flush_period=0.5, compression=compression)
    topics = {
        LOGGED.joint_states: JointState,
        LOGGED.clock: Clock,
        LOGGED.command: JointTrajectoryPoint,
        LOGGED.status: Float64MultiArray,
        LOGGED.flange_desired: PointStamped,
        LOGGED.flange_actual: PointStamped,
        LOGGED.diagnostics: DiagnosticArray,
    }
    for topic, cls in topics.items():
        logger.add_topic(topic, type_name_of(cls))
    ticks = int(seconds * 1000)
    costs = []
    deadline = time.perf_counter()
    for k in range(ticks):
        state = joint_state(k)
        clock = Clock()
        clock.clock = state.header.stamp
        command = JointTrajectoryPoint()
        command.velocities = list(state.velocity)
        command.positions = list(state.position)
        status = Float64MultiArray()
        status.data = [float(k)] * len(STATUS_FIELDS)
        point = PointStamped()
        point.header.stamp = state.header.stamp
        point.point.x = 0.5 + 1e-4 * np.sin(k * 1e-3)
        # as in the node: states/clock serialised once (and published), planner topics and
        # commands arrive as raw bytes
        raw = [serialize_exact(m) for m in (command, status, point, point)]
        begin = time.perf_counter()
        logger.write(LOGGED.joint_states, serialize_exact(state))
        logger.write(LOGGED.clock, serialize_exact(clock))
        logger.write(LOGGED.command, raw[0])
        logger.write(LOGGED.status, raw[1])
        logger.write(LOGGED.flange_desired, raw[2])
        logger.write(LOGGED.flange_actual, raw[3])
        if k % 500 == 0:
            diag = DiagnosticArray()
            diag.status = [DiagnosticStatus(name="planner", message="ok")]
            logger.write(LOGGED.diagnostics, diag)
        costs.append(time.perf_counter() - begin)
        deadline += 1e-3
        delay = deadline - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
    logger.close()
    size = path.stat().st_size
    messages = logger.stats.messages
    print(
        f"3. paced 1 kHz run, {compression}, {seconds:g} s, {messages} messages "
        f"({messages / seconds:.0f}/s), {logger.stats.chunks_flushed} chunks:"
    )
    print(f"   producer cost per tick (2 serialisations + 6-7 writes) [us]: {pct(costs)}")
    print(
        f"   writer thread CPU per message [us]: "
        f"{logger.stats.write_time / messages * 1e6:.2f} "
        f"(busy {logger.stats.write_time / seconds * 100:.1f} % of one core)"
    )
    print(
        f"   file: {size / 1e6:.2f} MB -> {size / seconds * 60 / 1e6:.1f} MB per minute "
        f"({size / messages:.1f} B per message)"
    )


def control_step_contention(tmp: Path, steps: int = 4000) -> None:
    sim = Simulator()
    command = np.full(7, 0.1)

    def run(with_logger: bool) -> list[float]:
        sim.reset()
        logger = None
        if with_logger:
            logger = RunLogger(tmp / "c.mcap", flush_period=0.5)
            logger.add_topic(LOGGED.joint_states, type_name_of(JointState))
        costs = []
        deadline = time.perf_counter()
        for k in range(steps):
            begin = time.perf_counter()
            sim.apply_command(command)
            sim.step_control_period()
            costs.append(time.perf_counter() - begin)
            if logger is not None:
                data = serialize_exact(joint_state(k))
                for _ in range(6):  # the per-tick message load of a run
                    logger.write(LOGGED.joint_states, data)
            deadline += 1e-3
            delay = deadline - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        if logger is not None:
            logger.close()
        return costs

    print("4. simulator control step (2 physics steps) at 1 kHz [us]:")
    print(f"   without log writer: {pct(run(False))}")
    print(f"   with log writer:    {pct(run(True))}")


def lockstep_factor(tmp: Path, steps: int) -> None:
    import re
    import signal

    from foznn_planner.harness import isolated_env, random_domain_id, start_sim_bridge
    from sim_bridge.testing import FakePlanner

    print(f"5. lockstep bridge + fake planner, {steps} steps:")
    for log, executor in ((True, "events"), (False, "events"), (True, "single")):
        domain = random_domain_id()
        params = {
            "pacing": "lockstep",
            "log_enabled": log,
            "log_dir": str(tmp / "runs"),
            "executor": executor,
        }
        with (
            start_sim_bridge(
                params, env=isolated_env(domain), cwd=tmp / f"lockstep_{log}_{executor}"
            ) as bridge,
            FakePlanner(domain, lambda s: [0.1] * 7, publish_planner_topics=False) as fake,
        ):
            if not fake.wait_for_bridge():
                print("   bridge did not start:", bridge.output()[-500:])
                return
            fake.send([0.1] * 7)
            fake.spin_until(lambda: len(fake.sent) >= steps, 300.0)
            bridge.stop(sig=signal.SIGINT)
            match = re.search(r"real-time factor ([0-9.]+)", bridge.output())
        factor = float(match.group(1)) if match else float("nan")
        print(
            f"   log {'on ' if log else 'off'}, {executor:6s} executor: real-time factor "
            f"{factor:.2f} "
            f"({1 / max(factor, 1e-9):.2f} ms wall per 1 ms control period)"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--lockstep-steps", type=int, default=3000)
    parser.add_argument("--messages", type=int, default=20000, help="messages timed in 1 and 2")
    parser.add_argument("--control-steps", type=int, default=4000, help="1 kHz steps in 4")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        producer_and_writer(Path(tmp), args.messages)
        for compression in ("zstd", "lz4"):
            paced_run(Path(tmp), args.seconds, compression)
        control_step_contention(Path(tmp), args.control_steps)
        if args.lockstep_steps > 0:
            lockstep_factor(Path(tmp), args.lockstep_steps)


if __name__ == "__main__":
    main()
