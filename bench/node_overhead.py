# SPDX-License-Identifier: Apache-2.0
"""Node overhead beyond the core tick: the planner node's callbacks against ``Planner.step``.

    python bench/node_overhead.py [--seconds 10] [--no-listener] [--planner-param NAME:=VALUE]

One :class:`~foznn_planner.planner_node.PlannerNode` (default parameters unless given) in this
process, driven at its rate in real time from the main thread, as its executor would: each
control period one ``sensor_msgs/JointState``'s bytes into the joint-state callback (the
node's subscription is raw: it reads the bytes itself), then the timer callback (the tick).
A kinematic plant integrates the published velocities.  A listener subprocess on the same
isolated graph subscribes the command, the status and both flange topics, so every
publication is sent over the loopback as in a real graph (``--no-listener``: nobody
matched).  Per tick, on the wall clock (``perf_counter``):

* node = the joint-state callback + the tick callback;
* core = ``Planner.step`` inside that tick (timed by a wrapper around it);
* overhead = node - core: reading the state, the guards around the step, the publications.

Prints p50 / p99 / max of each [us] and the overhead's share.  What it leaves out: DDS
reception and the executor's dispatch (the bare round trip of ``bench/realtime_loop.py``
measures those).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

import numpy as np


def _listen() -> int:
    """The listener subprocess: subscribe the planner's outputs and spin until killed."""
    import rclpy
    from geometry_msgs.msg import PointStamped
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from std_msgs.msg import Float64MultiArray
    from trajectory_msgs.msg import JointTrajectoryPoint

    from foznn_planner.interfaces import TopicNames
    from foznn_planner.ros_env import udp_localhost_transport

    topics = TopicNames()
    udp_localhost_transport()  # as the sim_bridge, the logger of these topics
    rclpy.init()
    node = rclpy.create_node("node_overhead_listener")
    count = [0]

    def callback(_msg: object) -> None:
        count[0] += 1

    for msg_type, topic in (
        (JointTrajectoryPoint, topics.command),
        (Float64MultiArray, topics.status),
        (PointStamped, topics.flange_desired),
        (PointStamped, topics.flange_actual),
    ):
        node.create_subscription(msg_type, topic, callback, 1000)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    print("listening", flush=True)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):  # terminate(): rclpy's SIGTERM
        pass
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seconds", type=float, default=10.0, help="measured run [s]")
    p.add_argument("--warmup", type=float, default=1.0, help="unmeasured start [s]")
    p.add_argument("--no-listener", action="store_true", help="no subscriber on the outputs")
    p.add_argument(
        "--planner-param",
        action="append",
        default=[],
        metavar="NAME:=VALUE",
        help="a planner parameter (repeatable), e.g. telemetry_rate:=100",
    )
    p.add_argument("--listen", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.listen:
        return _listen()

    import os

    from foznn_planner.harness import isolated_env

    env = isolated_env()
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})

    import rclpy
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from foznn_planner.cdr import serialize_exact
    from foznn_planner.core.kinematics import ROS_INITIAL_POSE
    from foznn_planner.core.robot import RIZON4
    from foznn_planner.interfaces import TopicNames, status_index
    from foznn_planner.planner_node import PlannerNode
    from sim_bridge.demo import parse_param

    params = dict(parse_param(text) for text in args.planner_param)
    listener = None
    if not args.no_listener:
        listener = subprocess.Popen(
            [sys.executable, __file__, "--listen"],
            env=env,
            stdout=subprocess.PIPE,
            text=True,
        )
        assert listener.stdout is not None
        listener.stdout.readline()  # "listening"
    rclpy.init()
    node = PlannerNode(parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    try:
        if listener is not None:  # wait until the listener matched every output
            outputs = TopicNames()
            topics = (outputs.command, outputs.status, outputs.flange_desired)
            topics += (outputs.flange_actual,)
            deadline = time.monotonic() + 20.0
            while (
                time.monotonic() < deadline
                and min(node.count_subscribers(topic) for topic in topics) == 0
            ):
                time.sleep(0.05)
        planner = node.planner
        step = planner.step
        core: list[float] = []

        def timed_step(*a: object, **k: object) -> object:
            t0 = time.perf_counter()
            out = step(*a, **k)
            core.append(time.perf_counter() - t0)
            return out

        planner.step = timed_step  # type: ignore[method-assign]
        period = planner.config.period
        names = list(RIZON4.joint_names)
        q = np.asarray(ROS_INITIAL_POSE, dtype=float)  # where the simulated arm starts
        msg = JointState(name=names, position=q.tolist(), velocity=[0.0] * len(names))
        total: list[float] = []
        reasons: dict[str, int] = {}
        tracking: list[float] = []
        rates: list[float] = []
        ERROR, RATE = status_index("tracking_error"), status_index("path_rate")
        ticks = int(round((args.warmup + args.seconds) / period))
        skip = int(round(args.warmup / period))
        next_t = time.perf_counter()
        last_ns = node.get_clock().now().nanoseconds
        for k in range(ticks):
            next_t += period
            now_ns = node.get_clock().now().nanoseconds
            # the plant applied the last command over the time since the last tick
            q = q + 1e-9 * (now_ns - last_ns) * planner.out.velocities
            last_ns = now_ns
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now_ns, 1_000_000_000)
            msg.position = q.tolist()
            data = serialize_exact(msg)  # the bytes the raw subscription hands over
            t0 = time.perf_counter()
            node._on_joint_state_raw(data)
            node._on_tick()
            total.append(time.perf_counter() - t0)
            if k >= skip:  # the reasons and tracking of the measured ticks
                reasons[planner.out.reason] = reasons.get(planner.out.reason, 0) + 1
                tracking.append(planner.out.status[ERROR])
                rates.append(planner.out.status[RATE])
            delay = next_t - time.perf_counter()
            if delay > 0.0:
                time.sleep(delay)
        node_us = 1e6 * np.asarray(total[skip:])
        core_us = 1e6 * np.asarray(core[-node_us.size :])
        overhead = node_us - core_us
        print(
            f"planner parameters: {params or 'defaults'}; listener: "
            f"{'no' if listener is None else 'yes'}; ticks {node_us.size}; reasons {reasons}"
        )
        for name, values in (("node", node_us), ("core", core_us), ("overhead", overhead)):
            print(
                f"{name:9s} p50 {np.percentile(values, 50):7.1f}  p99 "
                f"{np.percentile(values, 99):7.1f}  max {values.max():8.1f} us"
            )
        print(
            f"tracking error max {1e3 * max(tracking):.3f} mm; path rate s_dot min "
            f"{min(rates):.6f}"
        )
        print(
            f"overhead share of the node's tick (medians): "
            f"{np.median(overhead) / np.median(node_us):.0%}"
        )
    finally:
        node.stop_command_watchdog()
        node.destroy_node()
        rclpy.try_shutdown()
        if listener is not None:
            listener.terminate()
            listener.wait(timeout=10)
    return 0


if __name__ == "__main__":
    sys.exit(main())
