# SPDX-License-Identifier: Apache-2.0
"""Latency from a target message to the first planner tick that uses it, in real-time pacing.

    python bench/target_latency.py [--count 500] [--rate 50] [--speed 0.1]

A planner subprocess (``path_kind: target``, the 1 kHz timer) drives the harness's FakeArm; a
client publishes ``geometry_msgs/PointStamped`` targets (a circle at ``--speed`` through the
start point, ``--rate`` per second) and subscribes the status.  Per target:

* target -> command [ms]: the target's DDS source timestamp (when DDS wrote it; the client
  also subscribes its own targets to read it) -> the source timestamp of the first status
  whose ``target_stamp`` is the target's stamp: when the planner published the status of the
  first tick using the target, right after that tick's command (both the system clock of one
  machine); the latency the issue asks for, without the client's own reception in it;
* end-to-end [ms]: client publish -> the client's Python callback receives that status (adds
  the second DDS hop and the client's executor: an upper bound);
* in-node [ms]: that status's ``target_age`` = the tick's clock time - the arrival time in the
  node's callback (the wait in the slot for the next tick);

and the flange's distance to the target at each status (steady after 3 s).  Prints p50, p99
and max of each.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--count", type=int, default=500)
    p.add_argument("--rate", type=float, default=50.0)
    p.add_argument("--speed", type=float, default=0.1)
    p.add_argument(
        "--planner-param",
        action="append",
        default=[],
        metavar="NAME:=VALUE",
        help="an extra planner parameter (repeatable), e.g. realtime:=auto",
    )
    args = p.parse_args(argv)

    from geometry_msgs.msg import PointStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from std_msgs.msg import Float64MultiArray

    from foznn_planner.core.kinematics import ROS_INITIAL_POSE, ArmKinematics
    from foznn_planner.core.status import Status
    from foznn_planner.core.target_shapes import target_stream
    from foznn_planner.harness import planner_on_fake_arm
    from foznn_planner.interfaces import STATUS_TOPIC, TARGET_POINT_TOPIC
    from sim_bridge.demo import parse_param

    p0 = ArmKinematics().flange_position(np.asarray(ROS_INITIAL_POSE))
    rows = target_stream(
        "circle", p0, speed=args.speed, rate=args.rate, duration=args.count / args.rate
    )
    params = {"path_kind": "target", "state_timeout": 0.1}
    params.update(parse_param(text) for text in args.planner_param)
    published: dict[float, float] = {}  # target stamp [s] -> first status source stamp [s]

    written: dict[float, float] = {}  # target stamp [s] -> its DDS source timestamp [s]

    def on_status(msg: Float64MultiArray, info: dict) -> None:  # with the DDS message info
        published.setdefault(msg.data[Status.TARGET_STAMP], info["source_timestamp"] * 1e-9)

    def on_own_target(msg: PointStamped, info: dict) -> None:
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        written[stamp] = info["source_timestamp"] * 1e-9

    with planner_on_fake_arm(params) as g:
        node = g.ros.node
        node.create_subscription(Float64MultiArray, STATUS_TOPIC, on_status, 1000)
        # our own targets, for the time DDS wrote each (the main thread may wait for the GIL
        # between taking the stamp and the write)
        own = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
        node.create_subscription(PointStamped, TARGET_POINT_TOPIC, on_own_target, own)
        pub = g.ros.publisher(TARGET_POINT_TOPIC, PointStamped, qos_profile_sensor_data)
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        msg = PointStamped()
        msg.header.frame_id = "base_link"
        sent: list[tuple[float, float]] = []  # (stamp [s], publish perf_counter [s])
        start = time.perf_counter()
        for row in rows:
            delay = start + row[0] - time.perf_counter()
            if delay > 0.0:
                time.sleep(delay)
            msg.header.stamp = node.get_clock().now().to_msg()
            msg.point.x, msg.point.y, msg.point.z = (float(v) for v in row[1:4])
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            sent.append((stamp, time.perf_counter()))
            pub.publish(msg)
        time.sleep(0.2)
        with g.status._cond:
            msgs, times = list(g.status.messages), list(g.status.times)
    first: dict[float, tuple[float, float]] = {}
    distance = []
    for m, t in zip(msgs, times, strict=True):
        s = m.data[Status.TARGET_STAMP]
        if s not in first:
            first[s] = (t, m.data[Status.TARGET_AGE])
        if m.data[Status.COMMANDED] == 1.0:
            distance.append((t, m.data[Status.TARGET_DISTANCE]))
    e2e, innode, command, missing = [], [], [], 0
    for stamp, t_pub in sent:
        if stamp in first:
            e2e.append(1e3 * (first[stamp][0] - t_pub))
            innode.append(1e3 * first[stamp][1])
        else:
            missing += 1
        if stamp in published and stamp in written:
            command.append(1e3 * (published[stamp] - written[stamp]))
    steady = [d for t, d in distance if t - start > 3.0 and math.isfinite(d)]

    def stats(name: str, values: list[float], unit: str) -> None:
        a = np.asarray(values)
        print(
            f"{name}: n={a.size} p50 {np.percentile(a, 50):.3f} p99 {np.percentile(a, 99):.3f} "
            f"max {a.max():.3f} {unit}"
        )

    # (a target in no status did not reach the planner: the targets are best-effort, as
    # sensor streams are; the client's own reader did receive them)
    print(
        f"targets sent {len(sent)}, seen in the status {len(e2e)}, in no status (lost on the "
        f"way to the planner: best effort) {missing}"
    )
    print(f"planner parameters: {params}")
    stats("target -> command (status source timestamp of the first tick using it)", command, "ms")
    stats("end-to-end publish -> client receives that status", e2e, "ms")
    stats("in-node arrival -> tick (target_age)", innode, "ms")
    if steady:
        mm = [1e3 * d for d in steady]
        stats("flange distance to the last target (steady, t > 3 s)", mm, "mm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
