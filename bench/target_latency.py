# SPDX-License-Identifier: Apache-2.0
"""Latency from a target message to the first planner tick that uses it, in real-time pacing.

    python bench/target_latency.py [--count 500] [--rate 50] [--speed 0.1]

A planner subprocess (``path_kind: target``, the 1 kHz timer) drives the harness's FakeArm;
``foznn-target`` in a process of its own publishes ``geometry_msgs/PointStamped`` targets (a
circle at ``--speed`` through the start point, ``--rate`` per second), as a user's target
source would; this process subscribes the targets and the status.  (The targets used to be
published from this process, whose Python threads also serve the FakeArm and two 1 kHz status
readers: its publishing thread woke 20-90 ms late for about 5 % of the targets and then wrote
two at once, the older superseded before any tick.)  Per target:

* target -> command [ms]: the target's DDS source timestamp (when DDS wrote it, read by this
  process's own target reader) -> the source timestamp of the first status whose
  ``target_stamp`` is the target's stamp: when the planner published the status of the first
  tick using the target, right after that tick's command (both the system clock of one
  machine); the latency the issue asks for, without this process's own reception in it;
* end-to-end [ms]: the target's DDS write -> this process's Python callback receives that
  status (system clock; adds the second DDS hop and this executor: an upper bound);
* in-node [ms]: that status's ``target_age`` = the tick's clock time - the arrival time in the
  node's callback (the wait in the slot for the next tick);

and the flange's distance to the target at each status (steady: from 3 s after the first
target to the last one; after it the planner extrapolates the last target for its timeout,
then holds it).  Prints p50, p99
and max of each.
"""

from __future__ import annotations

import argparse
import math
import subprocess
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
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    from foznn_planner.core.kinematics import ROS_INITIAL_POSE, ArmKinematics
    from foznn_planner.core.status import Status
    from foznn_planner.harness import isolated_env, planner_on_fake_arm
    from foznn_planner.interfaces import STATUS_TOPIC, TARGET_POINT_TOPIC
    from sim_bridge.demo import parse_param

    p0 = ArmKinematics().flange_position(np.asarray(ROS_INITIAL_POSE))
    duration = args.count / args.rate
    params = {"path_kind": "target", "state_timeout": 0.1}
    params.update(parse_param(text) for text in args.planner_param)
    # target stamp [s] -> (first status source stamp [s], its reception here, time.time [s])
    published: dict[float, tuple[float, float]] = {}
    written: dict[float, float] = {}  # target stamp [s] -> its DDS source timestamp [s]

    def on_status(msg: Float64MultiArray, info: dict) -> None:  # with the DDS message info
        stamp = msg.data[Status.TARGET_STAMP]
        if stamp not in published:
            published[stamp] = (info["source_timestamp"] * 1e-9, time.time())

    def on_target(msg: PointStamped, info: dict) -> None:
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        written[stamp] = info["source_timestamp"] * 1e-9

    env = isolated_env()
    publisher_argv = [sys.executable, "-m", "foznn_planner.target_publisher", "--shape"]
    publisher_argv += ["circle", "--speed", str(args.speed), "--rate", str(args.rate)]
    publisher_argv += ["--duration", str(duration), "--center", ",".join(map(str, p0))]
    publisher_argv += ["--wait-subscribers", "2"]  # the planner and this process
    with planner_on_fake_arm(params, env=env) as g:
        node = g.ros.node
        node.create_subscription(Float64MultiArray, STATUS_TOPIC, on_status, 1000)
        targets = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
        node.create_subscription(PointStamped, TARGET_POINT_TOPIC, on_target, targets)
        source = subprocess.run(
            publisher_argv, env=env, capture_output=True, text=True, timeout=duration + 60.0
        )
        time.sleep(0.2)
        with g.status._cond:
            msgs, times = list(g.status.messages), list(g.status.times)
    if source.returncode != 0:
        print(source.stderr[-2000:], file=sys.stderr)
        return 1
    first: dict[float, float] = {}  # target stamp -> target_age of the first status using it
    used_at: dict[float, float] = {}  # target stamp -> that status's reception [s]
    distance = []
    for m, t in zip(msgs, times, strict=True):
        stamp = m.data[Status.TARGET_STAMP]
        if stamp not in first:
            first[stamp], used_at[stamp] = m.data[Status.TARGET_AGE], t
        if m.data[Status.COMMANDED] == 1.0:
            distance.append((t, m.data[Status.TARGET_DISTANCE]))
    e2e, innode, command, missing, superseded = [], [], [], 0, 0
    stamps = sorted(written)
    for k, stamp in enumerate(stamps):
        if stamp in first:
            innode.append(1e3 * first[stamp])
        elif k + 1 < len(stamps) and written[stamps[k + 1]] - written[stamp] < 2e-3:
            superseded += 1  # the next one was written within two ticks: used instead
        else:
            missing += 1
        if stamp in published:
            command.append(1e3 * (published[stamp][0] - written[stamp]))
            e2e.append(1e3 * (published[stamp][1] - written[stamp]))
    seen = [used_at[stamp] for stamp in stamps if stamp in used_at]
    begin, end = (seen[0] + 3.0, seen[-1]) if seen else (math.inf, -math.inf)
    steady = [d for t, d in distance if begin < t <= end and math.isfinite(d)]
    sent = source.stderr.strip().splitlines()[-1] if source.stderr.strip() else ""

    def stats(name: str, values: list[float], unit: str) -> None:
        a = np.asarray(values)
        print(
            f"{name}: n={a.size} p50 {np.percentile(a, 50):.3f} p99 {np.percentile(a, 99):.3f} "
            f"max {a.max():.3f} {unit}"
        )

    # (a target in no status and not superseded did not reach the planner: the targets are
    # best-effort, as sensor streams are; this process's own reader did receive them)
    print(
        f"{sent}; targets seen here {len(stamps)}, in the status {len(innode)}, superseded "
        f"before a tick by the next one {superseded}, in no status (lost on the way to the "
        f"planner: best effort) {missing}"
    )
    print(f"planner parameters: {params}")
    stats("target -> command (status source timestamp of the first tick using it)", command, "ms")
    stats("end-to-end publish -> client receives that status", e2e, "ms")
    stats("in-node arrival -> tick (target_age)", innode, "ms")
    if steady:
        mm = [1e3 * d for d in steady]
        stats("flange distance to the last target (steady, while the stream runs)", mm, "mm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
