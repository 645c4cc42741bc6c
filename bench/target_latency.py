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
* the rest [ms]: target -> command less in-node: the DDS hop to the node's callback and the
  tick (its step time, ``Planner.step``, printed beside it);

and the flange's distance to the target at each status (steady: from 3 s after the first
target to the last one; after it the planner extrapolates the last target for its timeout,
then holds it).  Prints p50, p99 and max of each.  Beside the planner (``--beside``, the
default) a bare subscriber process on the same stream, at the default scheduler, notes each
target's hop to it at the same instant: of the targets whose hop and tick to the planner took
longer than the bound less one period, how many were as late to it says whether the machine or
the planner held them.  Then the hypervisor's steal during the run
(``bench/steal.py``: the CPU time the host of this shared VM gave to others) and how many of
the targets slower than ``--slow-ms`` (default 2, the issue's bound) had steal counted around
their time, beside the same share for the others.

The planner runs with ``telemetry_rate: 100`` unless ``--planner-param`` says otherwise: its
status at 100 Hz and at every tick that takes up a new target, which is all this measures.
With a status every tick (``telemetry_rate: 0``) this process's executor, which also serves
the FakeArm, took 2000 statuses a second on its two readers; the arm's states then came 20 ms
late or more on 5-19 % of the ticks (measured in the planner), the solver recovered after the
state jumps, and the flange's p99 distance to the target was 4-8 mm instead of 1.1-1.3 mm.

The floor (``--floor-count`` targets first, 0: none): the same ``foznn-target`` stream into a
bare subscriber process (EventsExecutor, the planner's QoS and its ``realtime`` setting), the
header stamp -> its callback.  On this machine that hop depends on the stream's rate (p50
0.24 ms at 1 kHz, 0.41 ms at 200 Hz, 0.55-0.72 ms at 50 Hz: at a low rate both processes wake
from idle), and a target then waits up to one period for the next tick: the floor of target ->
command is about the floor's hop plus one period.  The planner's hop + tick is compared with
it from the same instant, the header stamp.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def _floor_subscriber(seconds: float, realtime: str) -> None:
    """The floor's receiving side: a bare node that only notes, per target, the wall time from
    its header stamp to its callback (EventsExecutor, the planner's QoS and, with ``realtime``
    "auto", its CPU and SCHED_FIFO setting); prints them as one JSON list of [stamp [s], hop
    [s]] when the stream ends (2 s without a target; 0.3 s once told with SIGUSR1 that the
    publisher has exited) or after ``seconds``."""
    ended = [False]  # SIGUSR1: the publisher exited, what is left of the stream is on its way
    signal.signal(signal.SIGUSR1, lambda *_: ended.__setitem__(0, True))
    import rclpy
    from geometry_msgs.msg import PointStamped
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import qos_profile_sensor_data

    from foznn_planner.interfaces import TARGET_POINT_TOPIC
    from foznn_planner.realtime import apply_realtime

    rclpy.init()
    node = rclpy.create_node("target_floor")
    hops: list[tuple[float, float]] = []

    last = [math.inf]  # monotonic time of the last target

    def on_target(msg: PointStamped) -> None:
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        hops.append((stamp, time.time() - stamp))
        last[0] = time.monotonic()

    node.create_subscription(PointStamped, TARGET_POINT_TOPIC, on_target, qos_profile_sensor_data)
    apply_realtime(realtime, 80, -1, 0)  # (the planner's defaults with realtime: auto)
    executor = EventsExecutor()
    executor.add_node(node)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.1)
        if time.monotonic() - last[0] > (0.3 if ended[0] else 2.0):  # (stream over)
            break
    print(json.dumps(hops))
    node.destroy_node()
    rclpy.try_shutdown()


def _start_floor(env: dict, seconds: float, realtime: str) -> subprocess.Popen:
    """A bare subscriber process (:func:`_floor_subscriber`) on the targets for ``seconds``."""
    script = str(Path(__file__).resolve())
    argv = [sys.executable, script, "--role", "floor", "--seconds", str(seconds)]
    return subprocess.Popen(argv + ["--realtime", realtime], env=env, stdout=subprocess.PIPE)


def _floor_hops(sink: subprocess.Popen, timeout: float, ended: bool) -> dict[float, float]:
    """The bare subscriber's target stamp [s] -> its stamp -> callback time [s]; ``ended``:
    the publisher exited cleanly (the subscriber is told so: it stops at the stream's end
    instead of after 2 s without a target)."""
    if ended:
        sink.send_signal(signal.SIGUSR1)
    out, _ = sink.communicate(timeout=timeout)
    if sink.returncode != 0:
        raise RuntimeError(f"the floor subscriber failed (exit {sink.returncode})")
    return {stamp: hop for stamp, hop in json.loads(out.decode().strip().splitlines()[-1])}


def _floor(publisher_argv: list[str], env: dict, seconds: float, realtime: str) -> list[float]:
    """The same target stream into a bare subscriber instead of the planner: its stamp ->
    callback times [s], the floor of the DDS hop at this stream's rate on this machine."""
    sink = _start_floor(env, seconds + 6.0, realtime)
    source = subprocess.run(
        publisher_argv, env=env, capture_output=True, text=True, timeout=seconds + 60.0
    )
    hops = _floor_hops(sink, seconds + 60.0, source.returncode == 0)
    if source.returncode != 0:
        raise RuntimeError(f"the floor run failed: {source.stderr[-2000:]}")
    return list(hops.values())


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
    p.add_argument(
        "--floor-count",
        type=int,
        default=250,
        help="targets of the floor run before the planner's (0: none)",
    )
    p.add_argument(
        "--slow-ms",
        type=float,
        default=2.0,
        help="a target slower than this to its command [ms] is set beside the host's steal",
    )
    p.add_argument(
        "--beside",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="a bare subscriber on the same stream during the planner's run: each target's "
        "hop to it beside the planner's (--no-beside: none)",
    )
    p.add_argument("--role", choices=("main", "floor"), default="main", help=argparse.SUPPRESS)
    p.add_argument("--seconds", type=float, default=10.0, help=argparse.SUPPRESS)
    p.add_argument("--realtime", default="off", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.role == "floor":
        _floor_subscriber(args.seconds, args.realtime)
        return 0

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
    # telemetry_rate: the status at 100 Hz and at each tick that takes up a new target (what
    # this measures): at every tick, 1000 statuses a second kept this process's executor, which
    # also serves the FakeArm, so busy that the arm's states came 20 ms late or more on up to a
    # fifth of the ticks (and its jumps made the solver recover)
    params = {"path_kind": "target", "state_timeout": 0.1, "telemetry_rate": 100.0}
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
    floor: list[float] = []
    if args.floor_count > 0:  # the same stream, into a bare subscriber first
        floor_argv = list(publisher_argv)
        floor_argv[floor_argv.index("--duration") + 1] = str(args.floor_count / args.rate)
        floor = _floor(
            floor_argv + ["--wait-subscribers", "1"],
            env,
            args.floor_count / args.rate,
            str(params.get("realtime", "off")),
        )
    # the planner, this process and (--beside) a bare subscriber during the planner's run
    publisher_argv += ["--wait-subscribers", "3" if args.beside else "2"]
    sys.path.insert(0, str(Path(__file__).resolve().parent))  # steal.py next to this file
    from steal import StealSampler

    beside: dict[float, float] = {}
    with planner_on_fake_arm(params, env=env) as g, StealSampler() as steal:
        # the bare subscriber beside the planner (default scheduler: not on the planner's CPU
        # at SCHED_FIFO), so each target's hop to it is known at the same instant
        sink = _start_floor(env, duration + 30.0, "off") if args.beside else None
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
        if sink is not None:  # (told that the stream is over, it ends 0.3 s after it)
            beside = _floor_hops(sink, 40.0, source.returncode == 0)
    if source.returncode != 0:
        print(source.stderr[-2000:], file=sys.stderr)
        return 1
    first: dict[float, float] = {}  # target stamp -> target_age of the first status using it
    used_at: dict[float, float] = {}  # target stamp -> that status's reception [s]
    step_ms: list[float] = []  # the planner's own step time at those ticks [ms]
    distance = []
    for m, t in zip(msgs, times, strict=True):
        stamp = m.data[Status.TARGET_STAMP]
        if stamp not in first:
            first[stamp], used_at[stamp] = m.data[Status.TARGET_AGE], t
            step_ms.append(1e3 * m.data[Status.STEP_TIME])
        if m.data[Status.COMMANDED] == 1.0:
            distance.append((t, m.data[Status.TARGET_DISTANCE]))
    e2e, innode, command, missing, superseded = [], [], [], 0, 0
    hop = []  # target -> command less the wait in the node: the DDS hop and the tick
    stamped = []  # the target's header stamp -> that status (as the floor is measured)
    # (stamped, the same target's hop to the bare subscriber beside the planner) [ms]
    pairs: list[tuple[float, float]] = []
    # (over --slow-ms to the command, steal counted around it) per target with a status
    slow_steal: list[tuple[bool, bool]] = []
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
            if steal.windows:
                slow_steal.append(
                    (
                        command[-1] > args.slow_ms,
                        steal.stolen_between(written[stamp], published[stamp][0]),
                    )
                )
            if stamp in first:
                hop.append(command[-1] - 1e3 * first[stamp])
                stamped.append(1e3 * (published[stamp][0] - stamp) - 1e3 * first[stamp])
                if stamp in beside:
                    pairs.append((stamped[-1], 1e3 * beside[stamp]))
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
    stats("the rest: DDS hop to the node's callback and the tick", hop, "ms")
    stats("  from the target's header stamp instead (as the floor below)", stamped, "ms")
    in_publisher = [1e3 * (written[k] - k) for k in stamps]
    stats("  (header stamp -> DDS write, in the publisher)", in_publisher, "ms")
    stats("  the tick's step (Planner.step) at those ticks", step_ms, "ms")
    if floor:
        stats(
            f"floor: the same stream's header stamp -> a bare subscriber's callback "
            f"({args.floor_count} targets, realtime {params.get('realtime', 'off')})",
            [1e3 * x for x in floor],
            "ms",
        )
        a, b = np.percentile(stamped, 99), np.percentile(1e3 * np.asarray(floor), 99)
        print(
            f"  hop + tick p99 / the floor's p99: {a / b:.2f}; the floor plus one period "
            f"({1e3 / float(params.get('rate', 1000.0)):.1f} ms, the longest wait for a tick): "
            f"{b + 1e3 / float(params.get('rate', 1000.0)):.3f} ms"
        )
    if steady:
        mm = [1e3 * d for d in steady]
        stats("flange distance to the last target (steady, while the stream runs)", mm, "mm")
    if beside:  # the same targets' hop to a bare subscriber at the same time
        stats(
            "beside: the same targets' header stamp -> a bare subscriber's callback, during "
            "the planner's run",
            [b for _, b in pairs],
            "ms",
        )
        # over the bound less the longest wait for a tick: the hop and the tick alone
        bound = args.slow_ms - 1e3 / float(params.get("rate", 1000.0))
        slow = [b for a, b in pairs if a > bound]
        print(
            f"  targets whose hop + tick took over {bound:g} ms (the bound less one period): "
            f"{len(slow)} of {len(pairs)}; of them over {bound:g} ms to the bare subscriber "
            f"too: {sum(b > bound for b in slow)}; of the others: "
            f"{sum(b > bound for a, b in pairs if a <= bound)}"
        )
    print(steal.summary())
    if steal.windows:  # the slow targets beside the host's steal at their time
        late = [stolen for slow, stolen in slow_steal if slow]
        rest = [stolen for slow, stolen in slow_steal if not slow]
        print(
            f"  targets over {args.slow_ms:g} ms to their command: {len(late)}, with steal in "
            f"their windows {sum(late)}; the others: {len(rest)}, with steal in theirs "
            f"{sum(rest)} ({100.0 * sum(rest) / max(len(rest), 1):.0f} %)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
