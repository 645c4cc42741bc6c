# SPDX-License-Identifier: Apache-2.0
"""A test double for the bridge's tests and benchmarks: a fake planner.

:class:`FakePlanner` is an in-process rclpy node on a given domain that answers each new joint
state with a velocity command and publishes planner-like status/flange/diagnostics messages.
The bridge itself runs as a subprocess through the one launch-free harness,
:func:`foznn_planner.harness.start_sim_bridge` (with :func:`~foznn_planner.harness.isolated_env`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String
from trajectory_msgs.msg import JointTrajectoryPoint

from foznn_planner.interfaces import STATUS_FIELDS, TopicNames

from .node import COMMAND_QOS, DESCRIPTION_QOS, JOINT_STATES_SUB_QOS

__all__ = ["FakePlanner"]


#: the topic names the nodes use (relative, but for /clock and /diagnostics)
TOPIC = TopicNames()


class FakePlanner:
    """In-process stand-in for the planner on its own rclpy context.

    Args:
        domain_id: the bridge's domain.
        command: ``f(state) -> velocities`` (7,) or ``None`` to send nothing for that state.
        lockstep: answer only states with a new stamp (one command per state).
        publish_planner_topics: also publish status / flange / diagnostics per command.
    """

    def __init__(
        self,
        domain_id: int,
        command: Callable[[JointState], Sequence[float] | None] | None = None,
        lockstep: bool = True,
        publish_planner_topics: bool = True,
    ) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("fake_planner", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.command = command
        self.lockstep = lockstep
        self.publish_planner_topics = publish_planner_topics
        self.states: list[tuple[float, JointState]] = []  # (wall receive time [s], msg)
        self.sent: list[list[float]] = []
        self.description: str | None = None
        self._last_stamp: tuple[int, int] | None = None
        self.cmd_pub = self.node.create_publisher(JointTrajectoryPoint, TOPIC.command, COMMAND_QOS)
        reliable = QoSProfile(depth=100)
        self.status_pub = self.node.create_publisher(Float64MultiArray, TOPIC.status, reliable)
        self.desired_pub = self.node.create_publisher(PointStamped, TOPIC.flange_desired, reliable)
        self.actual_pub = self.node.create_publisher(PointStamped, TOPIC.flange_actual, reliable)
        self.diag_pub = self.node.create_publisher(DiagnosticArray, TOPIC.diagnostics, reliable)
        self.node.create_subscription(
            JointState, TOPIC.joint_states, self._on_state, JOINT_STATES_SUB_QOS
        )
        self.node.create_subscription(
            String, TOPIC.robot_description, self._on_description, DESCRIPTION_QOS
        )

    def _on_description(self, msg: String) -> None:
        self.description = msg.data

    def _on_state(self, msg: JointState) -> None:
        self.states.append((time.monotonic(), msg))
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        if self.lockstep and stamp == self._last_stamp:
            return
        self._last_stamp = stamp
        if self.command is None:
            return
        velocities = self.command(msg)
        if velocities is not None:
            self.send(velocities, msg)

    def send(self, velocities: Sequence[float], state: JointState | None = None) -> None:
        """Publish one command (and, if enabled, one status/flange/diagnostics set)."""
        point = JointTrajectoryPoint()
        point.velocities = [float(v) for v in velocities]
        self.cmd_pub.publish(point)
        self.sent.append(list(point.velocities))
        if not self.publish_planner_topics:
            return
        index = len(self.sent)
        status = Float64MultiArray()
        status.layout.dim = [
            MultiArrayDimension(
                label=",".join(STATUS_FIELDS), size=len(STATUS_FIELDS), stride=len(STATUS_FIELDS)
            )
        ]
        values = [0.0] * len(STATUS_FIELDS)
        values[0] = index * 1e-3
        values[1] = 1.0 / index
        values[2] = 1e-4 * (index % 10)
        values[3] = 2e-5
        status.data = values
        self.status_pub.publish(status)
        for pub, offset in ((self.desired_pub, 0.0), (self.actual_pub, 1e-4)):
            point_msg = PointStamped()
            if state is not None:
                point_msg.header.stamp = state.header.stamp
            point_msg.point.x, point_msg.point.y, point_msg.point.z = 0.5 + offset, -0.1, 0.3
            pub.publish(point_msg)
        if index % 500 == 1:
            diag = DiagnosticArray()
            diag.status = [DiagnosticStatus(name="planner", message="ok")]
            self.diag_pub.publish(diag)

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Spin until ``predicate()`` or ``timeout`` [s]; returns the predicate's last value."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return predicate()

    def spin_for(self, duration: float) -> None:
        """Spin for ``duration`` [s]."""
        self.spin_until(lambda: False, duration)

    def wait_for_bridge(self, timeout: float = 15.0) -> bool:
        """Spin until the first joint state arrived."""
        return self.spin_until(lambda: bool(self.states), timeout)

    def close(self) -> None:
        """Destroy the node and shut the context down."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> FakePlanner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
