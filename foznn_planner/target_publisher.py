# SPDX-License-Identifier: Apache-2.0
"""``foznn-target``: publish a target stream for ``path_kind: target``.

    foznn-target --shape circle --rate 50                  # PointStamped, circle 0.1 m at 0.1 m/s
    foznn-target --shape eight --pose --angular-speed 0.2  # PoseStamped with a rotation
    foznn-target --shape steps --size 0.2 --hold 2         # 0.2 m jumps
    foznn-target --csv stream.csv                          # replay a recorded stream
    foznn-target --shape circle --write stream.csv         # write the stream, no ROS

The stream is a :func:`~foznn_planner.core.target_shapes.target_stream` (from ``--center``, by
default the flange at the ROS initial pose, where the simulated arm starts) or a recorded CSV
(t, x, y, z[, qx, qy, qz, qw]; :func:`~foznn_planner.core.targets.read_stream_csv`).  Row i is
published at start + t_i on the wall clock (``header.stamp`` = the node clock at publication,
``frame_id`` = ``--frame``) on :data:`~foznn_planner.interfaces.TARGET_POINT_TOPIC`, or on
:data:`~foznn_planner.interfaces.TARGET_POSE_TOPIC` with ``--pose`` (rows without an
orientation: the flange orientation at the ROS initial pose).  ``--loop`` repeats the stream
(shifted to continue from its last row); otherwise the node exits after the last row.
``--sim-time`` schedules and stamps the rows on the node clock following ``/clock``
(``use_sim_time``; the stream starts at the first clock message), for a lockstep simulation.
``--wait-subscribers N`` holds the first row until N subscribers matched (the targets are best
effort: rows written before discovery reach nobody); exit code 1 when they do not within
``--wait-timeout``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence

import numpy as np

from .core.target_shapes import SHAPES, target_stream, write_stream_csv
from .core.targets import BASE_FRAME, read_stream_csv
from .ros_env import end_with_parent

__all__ = ["build_stream", "main", "parser"]


#: The command-line options passed to :func:`target_stream` as they are (same names, units).
_STREAM_OPTIONS = ("size", "speed", "angular_speed", "axis", "duration", "rate", "hold")


#: after ``--wait-subscribers`` matched [s]: the readers' side of the match, which the
#: writer's subscription count does not show (without it a reader lost the first row now
#: and then)
WAIT_GRACE_S = 0.25


def _point(text: str) -> tuple[float, float, float]:
    values = tuple(float(v) for v in text.split(","))
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected 'x,y,z' [m], got {text!r}")
    return values  # type: ignore[return-value]


def parser() -> argparse.ArgumentParser:
    """The command line of ``foznn-target``."""
    p = argparse.ArgumentParser(prog="foznn-target", description=__doc__.split("\n")[0])
    source = p.add_mutually_exclusive_group()
    source.add_argument("--shape", choices=SHAPES, default="circle", help="generated stream")
    source.add_argument("--csv", default=None, help="recorded stream to replay (CSV)")
    p.add_argument("--write", default=None, help="write the stream to this CSV and exit")
    p.add_argument("--rate", type=float, default=50.0, help="rows per second [Hz]")
    p.add_argument("--size", type=float, default=0.1, help="shape size [m]")
    p.add_argument("--speed", type=float, default=0.1, help="shape speed [m/s]")
    p.add_argument("--angular-speed", type=float, default=0.0, help="peak rotation [rad/s]")
    p.add_argument("--duration", type=float, default=20.0, help="stream length [s]")
    p.add_argument("--hold", type=float, default=2.0, help="steps: time per corner [s]")
    p.add_argument("--tilt-deg", type=float, default=0.0, help="shape plane tilt about x")
    p.add_argument("--center", type=_point, default=None, help="start point 'x,y,z' [m]")
    p.add_argument(
        "--axis", type=_point, default=(0.0, 0.0, 1.0), help="rotation axis 'x,y,z' (world)"
    )
    p.add_argument("--pose", action="store_true", help="publish PoseStamped (target_pose)")
    p.add_argument("--frame", default=BASE_FRAME, help="header.frame_id")
    p.add_argument("--loop", action="store_true", help="repeat the stream")
    p.add_argument(
        "--sim-time",
        action="store_true",
        help="schedule rows and stamp them on /clock (use_sim_time; e.g. a lockstep simulator)",
    )
    p.add_argument(
        "--wait-subscribers",
        type=int,
        default=0,
        metavar="N",
        help="before the first row, wait (up to --wait-timeout) until N subscribers matched "
        "the topic (the targets are best effort: rows written before discovery are lost); "
        "default 0: start at once",
    )
    p.add_argument("--wait-timeout", type=float, default=30.0, help="for --wait-subscribers [s]")
    return p


def build_stream(args: argparse.Namespace) -> np.ndarray:
    """The stream (N, 4) or (N, 8) the arguments describe (ValueError on bad values)."""
    if args.csv is not None:
        return read_stream_csv(args.csv)
    from .core.kinematics import ROS_INITIAL_POSE, ArmKinematics

    kin = ArmKinematics()
    q0 = np.asarray(ROS_INITIAL_POSE)
    p0 = np.asarray(args.center) if args.center is not None else kin.flange_position(q0)
    R0 = kin.flange_rotation(q0) if (args.pose or args.angular_speed > 0.0) else None
    options = {name: getattr(args, name) for name in _STREAM_OPTIONS}
    return target_stream(args.shape, p0, R0, tilt=math.radians(args.tilt_deg), **options)


def _publish(stream: np.ndarray, args: argparse.Namespace) -> int:
    import rclpy
    from geometry_msgs.msg import PointStamped, PoseStamped
    from rclpy.qos import qos_profile_sensor_data

    from .core.kinematics import ROS_INITIAL_POSE, ArmKinematics
    from .core.target_shapes import rotation_quaternion
    from .interfaces import TARGET_POINT_TOPIC, TARGET_POSE_TOPIC

    if args.pose and stream.shape[1] == 4:
        R0 = ArmKinematics().flange_rotation(np.asarray(ROS_INITIAL_POSE))
        quat = rotation_quaternion(R0)
        stream = np.column_stack((stream, np.tile(quat, (len(stream), 1))))
    from rclpy.parameter import Parameter

    rclpy.init()
    overrides = [Parameter("use_sim_time", value=True)] if args.sim_time else []
    node = rclpy.create_node("foznn_target", parameter_overrides=overrides)
    clock = node.get_clock()

    def now() -> float:
        return clock.now().nanoseconds * 1e-9

    if args.sim_time:
        while rclpy.ok() and clock.now().nanoseconds == 0:  # the first /clock
            rclpy.spin_once(node, timeout_sec=0.05)
    else:
        now = time.monotonic
    msg_type, topic = (
        (PoseStamped, TARGET_POSE_TOPIC) if args.pose else (PointStamped, TARGET_POINT_TOPIC)
    )
    pub = node.create_publisher(msg_type, topic, qos_profile_sensor_data)
    if args.wait_subscribers > 0:
        deadline = time.monotonic() + args.wait_timeout
        while pub.get_subscription_count() < args.wait_subscribers:
            if time.monotonic() > deadline:
                node.get_logger().error(
                    f"{pub.get_subscription_count()} of {args.wait_subscribers} subscribers "
                    f"on {topic} after {args.wait_timeout:g} s"
                )
                node.destroy_node()
                rclpy.shutdown()
                return 1
            rclpy.spin_once(node, timeout_sec=0.02)
        # the count is this writer's match; each reader matches the writer a moment later
        # (until then it drops the writer's best-effort rows): a short grace before the first
        time.sleep(WAIT_GRACE_S)
    msg = msg_type()
    msg.header.frame_id = args.frame
    span = float(stream[-1, 0] - stream[0, 0]) + (1.0 / args.rate if len(stream) > 1 else 0.0)
    start = now() - float(stream[0, 0])
    i, offset, sent = 0, 0.0, 0
    node.get_logger().info(f"publishing {len(stream)} targets on {topic} ({args.frame})")
    try:
        while rclpy.ok():
            if i >= len(stream):
                if not args.loop:
                    break
                i, offset = 0, offset + span
            row = stream[i]
            due = start + offset + float(row[0])
            if args.sim_time:
                while rclpy.ok() and now() < due:
                    rclpy.spin_once(node, timeout_sec=0.002)
            else:
                delay = due - now()
                if delay > 0.0:
                    time.sleep(delay)
            msg.header.stamp = node.get_clock().now().to_msg()
            if args.pose:
                p, o = msg.pose.position, msg.pose.orientation
                p.x, p.y, p.z = (float(v) for v in row[1:4])
                o.x, o.y, o.z, o.w = (float(v) for v in row[4:8])
            else:
                msg.point.x, msg.point.y, msg.point.z = (float(v) for v in row[1:4])
            pub.publish(msg)
            sent += 1
            i += 1
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    print(f"foznn-target: published {sent} targets on {topic}", file=sys.stderr)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``foznn-target``; 0 on success, 2 on bad arguments."""
    end_with_parent()  # started by the harness (the demo): ends with the process that did
    args = parser().parse_args(argv)
    try:
        if not (math.isfinite(args.rate) and args.rate > 0.0):
            raise ValueError(f"--rate must be > 0, got {args.rate}")
        stream = build_stream(args)
    except (ValueError, OSError) as err:
        print(f"foznn-target: error: {err}", file=sys.stderr)
        return 2
    if args.write is not None:
        write_stream_csv(args.write, stream)
        print(f"foznn-target: wrote {len(stream)} rows to {args.write}", file=sys.stderr)
        return 0
    return _publish(stream, args)


if __name__ == "__main__":
    sys.exit(main())
