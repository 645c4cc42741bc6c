# SPDX-License-Identifier: Apache-2.0
"""The ``planner`` ROS 2 node: one FOZNN step per timer tick (thin wrapper of the core).

``ros2 run foznn_planner planner --ros-args --params-file config/planner.yaml`` (or the
``planner`` console script in a plain venv).  The node

* declares every parameter of :data:`foznn_planner.parameters.PARAMETERS` with a
  ``ParameterDescriptor`` (description, range, read-only) and checks every set request with
  the table's rules (rejections carry the reason; the old values stay); accepted values reach
  the :class:`~foznn_planner.core.planner.Planner` at the next tick;
* uses the names of :mod:`foznn_planner.interfaces`: relative topics (``-r __ns:=/arm1``
  moves them with the node), ``/clock`` and ``/diagnostics`` absolute;
* subscribes :data:`~foznn_planner.interfaces.JOINT_STATES_TOPIC` best-effort
  (:data:`JOINT_STATES_QOS`: matches reliable publishers such as joint_state_broadcaster and
  the sim_bridge, and best-effort ones) and maps joints by name (``joint_prefix`` +
  ``joint_names``, any order; other joints, e.g. a gripper's, are ignored; messages missing
  one of ours or listing one twice are dropped with a throttled log line);
* runs a timer at ``rate`` on the node clock (so ``use_sim_time:=true`` follows the
  sim_bridge's ``/clock``) -- or, with ``trigger: joint_state``, ticks on every joint state at
  the state's stamp (event-driven, lowest latency, required by a lockstep simulator; the timer
  then only runs the hold when the states stop) -- and each tick calls ``Planner.step`` and
  publishes the command
  (``trajectory_msgs/JointTrajectoryPoint`` on COMMAND_TOPIC), the optional ros2_control
  adapters -- each only when its topic parameter is set: velocities
  (``std_msgs/Float64MultiArray``, ``velocity_controller_topic``), the integrated positions
  (``Float64MultiArray``, ``position_controller_topic``) and a one-point
  ``trajectory_msgs/JointTrajectory`` (``trajectory_controller_topic``: zero stamp = start now,
  the point at ``trajectory_horizon``) --, the status vector (STATUS_TOPIC), the desired and
  actual flange positions (``geometry_msgs/PointStamped``) and, at ``diagnostics_rate``, a
  ``diagnostic_msgs/DiagnosticArray`` with the status fields as key-values;
* never lets an exception out of a callback; on SIGINT/SIGTERM it publishes zero velocity
  before it shuts down.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import rclpy
from builtin_interfaces.msg import Duration as DurationMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PoseStamped
from rcl_interfaces.msg import (
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from . import parameters as params
from .cdr import CdrTemplate, JointStateReader
from .core.planner import Planner, warm_up
from .core.status import Status
from .interfaces import (
    COMMAND_TOPIC,
    DIAGNOSTICS_TOPIC,
    FLANGE_ACTUAL_TOPIC,
    FLANGE_DESIRED_TOPIC,
    JOINT_STATES_TOPIC,
    PLANNER_NODE,
    STATUS_FIELDS,
    STATUS_TOPIC,
    TARGET_POINT_TOPIC,
    TARGET_POSE_TOPIC,
    status_index,
)
from .node_main import check_start_arguments, enter_realtime, init_ros
from .paramspec import ParameterError
from .ros_env import end_with_parent, localhost_discovery_default
from .ros_params import declare_table, plain
from .startup import EXIT_BAD_START, StartupError, reported_while_slow

__all__ = ["WATCHDOG_REASON", "PlannerNode", "main"]

BASE_FRAME = "base_link"
_TARGET_STAMP = int(Status.TARGET_STAMP)
#: Joint-state subscription: best-effort matches reliable and best-effort publishers.
JOINT_STATES_QOS = qos_profile_sensor_data
#: Command and ros2_control adapters: reliable, depth 10 (a controller takes the newest).
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: Status and flange points (one per tick, for people and loggers): reliable with a deep
#: writer history, so that a reader that falls behind for a while (``ros2 topic echo``,
#: printing) is not sent gaps ("A message was lost") by a writer that already dropped
#: unacknowledged samples; transient local, so that a logger that subscribes once it has
#: discovered the topic (the sim_bridge's MCAP log) still gets the first ticks (the newest
#: ``depth`` samples).  Volatile subscribers (the default) match it and get live samples only.
MONITOR_QOS = QoSProfile(
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: /diagnostics (about 2 Hz; reliable as diagnostic_updater).
DIAGNOSTICS_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: Diagnostic level of each planner reason: OK for the normal states (running, guarded,
#: waiting for the first state, finished), WARN for a stale state, ERROR for faults.
DIAGNOSTIC_LEVELS: dict[str, bytes] = {
    "ok": DiagnosticStatus.OK,
    "clamped": DiagnosticStatus.OK,
    "waiting": DiagnosticStatus.OK,
    "finished": DiagnosticStatus.OK,
    "stale_state": DiagnosticStatus.WARN,
    "time_scaled": DiagnosticStatus.WARN,  # safe, but the path does not keep its timing
}
_LOG_THROTTLE_S = 2.0
_WATCHDOG_PERIOD_S = 0.05  # wall-clock watchdog period [s]
_WATCHDOG_MIN_TIMEOUT_S = 0.2  # at least this much wall time without a state [s]
#: The diagnostics reason while the command watchdog holds the arm (no tick published a
#: command for ``command_watchdog_periods`` control periods of steady time).
WATCHDOG_REASON = "command_watchdog"
_USE_SIM_TIME_READ_ONLY = (
    "use_sim_time is read-only while the planner runs (the tick timer and the state ages "
    "follow the node clock; switching it without /clock would stop the ticks): set it at "
    "start-up (-p use_sim_time:=true)"
)


def _duration(seconds: float) -> DurationMsg:
    """builtin_interfaces/Duration of a time span in seconds (clamped at 0)."""
    return _set_duration(DurationMsg(), seconds)


def _time_fields(seconds: float) -> tuple[int, int]:
    """(sec, nanosec) of builtin_interfaces/Time for a time in seconds (clamped at 0), to
    write into the hot path's preallocated stamps (no message built per tick)."""
    ns = max(int(round(seconds * 1e9)), 0) if math.isfinite(seconds) else 0
    return ns // 1_000_000_000, ns % 1_000_000_000


_INT32_MAX = 2**31 - 1


def _duration_fields(seconds: float) -> tuple[int, int]:
    """(sec, nanosec) of builtin_interfaces/Duration for ``seconds`` (clamped to [0, 2^31 - 1]
    s: the int32 seconds field)."""
    seconds = min(max(0.0, seconds), _INT32_MAX) if math.isfinite(seconds) else 0.0
    sec = int(seconds)
    return sec, min(int(round((seconds - sec) * 1e9)), 999_999_999)


def _set_duration(msg: DurationMsg, seconds: float) -> DurationMsg:
    """Write the Duration of ``seconds`` (clamped at 0) into ``msg``."""
    msg.sec, msg.nanosec = _duration_fields(seconds)
    return msg


def _command_point(arrays: Sequence[Any], fields: Sequence[tuple[int, int]]) -> Any:
    """The command message: positions [rad] and velocities [rad/s] (arrays[0], arrays[1])
    at time_from_start (sec, nanosec) = fields[0] (the command template's ``build``)."""
    point = JointTrajectoryPoint()
    point.positions = [float(x) for x in arrays[0]]
    point.velocities = [float(x) for x in arrays[1]]
    point.time_from_start.sec, point.time_from_start.nanosec = fields[0]
    return point


class PlannerNode(Node):
    """The planner node (see the module docstring).  ``node_kwargs`` go to ``rclpy.Node``
    (e.g. ``parameter_overrides``, ``context``)."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(PLANNER_NODE, **node_kwargs)
        # without sim time the ROS clock is the system clock (_now reads it directly)
        self._wall_clock = not self.get_parameter("use_sim_time").value
        # one validation: the table checks each value, building the config checks the rules
        values = declare_table(self, params.TABLE, rules=False)
        config = params.build_config(values)
        self._values = values
        # the first start after an install compiles the numba kernels (35-60 s on the
        # 2-core reference machine; later starts load them from numba's cache in 1 s or less)
        with reported_while_slow(
            self.get_logger().info,
            "preparing the compiled solver step",
            "the first start after an install compiles it, about a minute on 2 cores; later "
            "starts load it from numba's cache",
        ):
            self.planner = Planner(config)
            self._warm_up(config)
        # the names on joint_states and in the trajectory: joint_prefix + joint_names
        self._joint_names = tuple(values["joint_prefix"] + n for n in values["joint_names"])
        self._lock = threading.Lock()
        self._map_key: tuple[str, ...] | None = None
        self._map: np.ndarray | None = None  # index in the names of each of our joints
        self._state_reader = JointStateReader()
        self._map_error = ""
        self._q: np.ndarray | None = None
        self._qd: np.ndarray | None = None
        self._stamp = math.nan  # stamp (or receive time) of the latest accepted state [s]
        self._last_log: dict[str, float] = {}
        self._last_reason = ""
        self._last_latched = ""
        self.ticks = 0
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._cmd_pub = self.create_publisher(JointTrajectoryPoint, COMMAND_TOPIC, COMMAND_QOS)
        self._status_pub = self.create_publisher(Float64MultiArray, STATUS_TOPIC, MONITOR_QOS)
        self._des_pub = self.create_publisher(PointStamped, FLANGE_DESIRED_TOPIC, MONITOR_QOS)
        self._act_pub = self.create_publisher(PointStamped, FLANGE_ACTUAL_TOPIC, MONITOR_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        # the ros2_control adapters: a publisher only for a configured topic
        vtopic, ptopic, ttopic = (
            values["velocity_controller_topic"],
            values["position_controller_topic"],
            values["trajectory_controller_topic"],
        )
        self._vel_pub = (
            self.create_publisher(Float64MultiArray, vtopic, COMMAND_QOS) if vtopic else None
        )
        self._pos_pub = (
            self.create_publisher(Float64MultiArray, ptopic, COMMAND_QOS) if ptopic else None
        )
        self._traj_pub = (
            self.create_publisher(JointTrajectory, ttopic, COMMAND_QOS) if ttopic else None
        )
        self._adapters = bool(vtopic or ptopic or ttopic)
        # raw: the bytes are read without a message object (rclpy's conversion of a 7-joint
        # JointState costs tens of microseconds a message)
        self.create_subscription(
            JointState, JOINT_STATES_TOPIC, self._on_joint_state_raw, JOINT_STATES_QOS, raw=True
        )
        # the live target (path_kind: target): checked and stored in the planner's slot
        self.create_subscription(
            PointStamped, TARGET_POINT_TOPIC, self._on_target, qos_profile_sensor_data
        )
        self.create_subscription(
            PoseStamped, TARGET_POSE_TOPIC, self._on_target, qos_profile_sensor_data
        )
        self.create_service(Trigger, "~/restart", self._on_restart)
        # preallocated messages, refilled every tick
        n = self.planner.n
        self._cmd_template = CdrTemplate(_command_point, (n, n), ("<iI",))
        self._status_msg = Float64MultiArray()
        self._status_msg.layout.dim = [
            MultiArrayDimension(
                label=",".join(STATUS_FIELDS), size=len(STATUS_FIELDS), stride=len(STATUS_FIELDS)
            )
        ]
        self._vel_msg = Float64MultiArray()
        self._pos_msg = Float64MultiArray()
        # one point at trajectory_horizon; the header stamp stays zero: "start now" for
        # joint_trajectory_controller (a stamp of ours would be in the past on arrival, or on
        # another clock, and the controller drops trajectories that end in the past)
        self._horizon = float(values["trajectory_horizon"])
        # the positions are the reference one period ahead; the point is at the horizon
        self._extrapolate = max(0.0, self._horizon - 1.0 / float(values["rate"]))
        self._traj_msg = JointTrajectory(joint_names=list(self._joint_names))
        self._traj_msg.points = [JointTrajectoryPoint(time_from_start=_duration(self._horizon))]
        self._diag_name = f"{self.get_fully_qualified_name().lstrip('/')}: FOZNN planner"
        self._des_msg = PointStamped()
        self._act_msg = PointStamped()
        self._des_msg.header.frame_id = self._act_msg.header.frame_id = BASE_FRAME
        self._event_driven = values["trigger"] == "joint_state"
        self._last_event_stamp = math.nan  # own stamp of the last state that ticked [s]
        self._last_unstamped_q: Any = None  # its positions, where that stamp was 0 [rad]
        rate = float(values["telemetry_rate"])
        self._telemetry_period = 1.0 / rate if rate > 0.0 else 0.0
        self._last_telemetry = -math.inf
        self._status_stamp = 0.0  # the target stamp in the last status published
        self._timer = self.create_timer(1.0 / float(values["rate"]), self._on_tick)
        # wall-clock watchdog: with use_sim_time the tick timer stops with the simulator's
        # /clock, so a dead simulator would leave the last command standing
        self._wall_last_state = time.monotonic()
        self._watchdog_fired = False
        self._watchdog = self.create_timer(
            _WATCHDOG_PERIOD_S, self._on_watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        # diagnostics on the steady clock: they report even when the node clock stops
        self._diag_timer = self.create_timer(
            1.0 / float(values["diagnostics_rate"]),
            self._on_diagnostics,
            clock=Clock(clock_type=ClockType.STEADY_TIME),
        )
        # the command watchdog: a thread on the steady clock, independent of the executor,
        # its callbacks and the ROS clock (see _command_watchdog_loop)
        self._cmd_lock = threading.Lock()  # one command publisher at a time
        self._last_cmd_wall = time.monotonic()  # when a tick last published [s, steady]
        self._last_cmd_moving = False  # that command was a non-zero velocity
        self._watchdog_reason = ""  # set while the command watchdog holds the arm
        self._watchdog_stop = threading.Event()
        self._watchdog_thread = threading.Thread(
            target=self._command_watchdog_loop, name="command_watchdog", daemon=True
        )
        self._watchdog_thread.start()
        self.get_logger().info(
            f"planner up: {values['scheme']} alpha={values['alpha']} at {values['rate']:g} Hz, "
            f"path {values['path_kind']} {values['path_size']:g} m / {values['path_period']:g} s"
            f" x {values['path_cycles']}; command on {self._cmd_pub.topic_name}"
        )

    # ------------------------------------------------------------------ helpers
    def _warm_up(self, config) -> None:
        """A few throwaway steps so the compiled kernels (numba) and the QP reference are
        ready before the first real tick (their first call loads them from numba's cache, or
        compiles them on the first start after an install)."""
        try:
            warm_up(config, self.planner.kinematics)
        except Exception as err:
            self.get_logger().warning(f"warm-up failed: {err!r}")

    def _now(self) -> float:
        """The node clock's time [s]: the ROS clock with ``use_sim_time`` (read-only while the
        node runs), else the system time it equals, read without building an rclpy Time
        (``Clock.now()`` costs about 8 us here, three times a tick)."""
        if self._wall_clock:
            return time.time_ns() * 1e-9
        return self.get_clock().now().nanoseconds * 1e-9

    def _log(self, text: str, level: str = "info") -> None:
        """Log at ``level`` (rclpy wants one severity per call site: one site per level)."""
        logger = self.get_logger()
        if level == "error":
            logger.error(text)
        elif level == "warning":
            logger.warning(text)
        else:
            logger.info(text)

    def _log_throttled(self, key: str, text: str, level: str = "warning") -> None:
        now = time.monotonic()
        if now - self._last_log.get(key, -math.inf) >= _LOG_THROTTLE_S:
            self._last_log[key] = now
            self._log(text, level)

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        """Validate a set request (types, ranges, choices, cross rules); apply at next tick."""
        try:
            new = dict(self._values)
            for p in parameters:
                spec = params.by_name(p.name) if p.name in self._values else None
                if spec is None:
                    if p.name == "use_sim_time":
                        if p.value != self.get_parameter("use_sim_time").value:
                            return SetParametersResult(
                                successful=False, reason=_USE_SIM_TIME_READ_ONLY
                            )
                        continue
                    return SetParametersResult(
                        successful=False, reason=f"unknown parameter {p.name!r}"
                    )
                value = plain(p.value)
                if spec.read_only and value != self._values[p.name]:
                    return SetParametersResult(
                        successful=False, reason=f"{p.name} is read-only (structural)"
                    )
                new[p.name] = value
            # one validation per set: each value against the table, then the config's own
            # construction checks the cross-parameter rules
            config = params.build_config(params.TABLE.normalise(new, rules=False))
            self.planner.reconfigure(config)
            self._values = new
            changed = ", ".join(f"{p.name}={plain(p.value)}" for p in parameters)
            self.get_logger().info(f"parameters accepted (next tick): {changed}")
            return SetParametersResult(successful=True, reason="")
        except ParameterError as err:
            return SetParametersResult(successful=False, reason=str(err))
        except Exception as err:
            return SetParametersResult(successful=False, reason=f"{type(err).__name__}: {err}")

    def _on_restart(
        self, request: Trigger.Request, response: Trigger.Response
    ) -> Trigger.Response:
        """``~/restart`` (std_srvs/Trigger): clear a latched fault or a finished path; the path
        starts again from the measured pose at the next tick."""
        try:
            previous = self.planner.out.reason
            self.planner.restart()
            response.success = True
            response.message = (
                f"restarting the path from the measured pose at the next tick (was: {previous})"
            )
            self.get_logger().info(response.message)
        except Exception as err:
            response.success = False
            response.message = f"{type(err).__name__}: {err}"
        return response

    # ------------------------------------------------------------------ joint states
    def _on_target(self, msg: PointStamped | PoseStamped) -> None:
        """Hand a target message to the core's slot (it checks frame, values, quaternion)."""
        try:
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            if isinstance(msg, PoseStamped):
                p, o = msg.pose.position, msg.pose.orientation
                quat: tuple[float, ...] | None = (o.x, o.y, o.z, o.w)
            else:
                p, quat = msg.point, None
            reason = self.planner.targets.offer(
                self._now(), stamp, msg.header.frame_id, (p.x, p.y, p.z), quat
            )
            if reason is not None:
                self._log_throttled("target", f"target rejected: {reason}")
        except Exception as err:  # never out of a callback
            self._log_throttled("target", f"target callback failed: {err!r}", "error")

    def _joint_map(self, names: Sequence[str]) -> np.ndarray | None:
        """Index in ``names`` of each of our joints (joint_names order), or None when one of
        ours is missing or listed twice.  Other joints (a gripper: joint_state_broadcaster
        publishes every joint) are ignored, said once per new name list."""
        key = names if type(names) is tuple else tuple(names)
        if key is not self._map_key and key != self._map_key:
            self._map_key = key
            ours = set(self._joint_names)
            index = {n: i for i, n in enumerate(key) if n in ours}
            missing = [n for n in self._joint_names if n not in index]
            unknown = [n for n in key if n not in ours]
            duplicate = sorted({n for n in key if n in ours and key.count(n) > 1})
            if missing or duplicate:
                self._map = None
                self._map_error = (
                    f"joint state rejected: missing joints {missing}, unknown "
                    f"joints {unknown}, duplicate joints {duplicate} (expected "
                    f"{list(self._joint_names)})"
                )
            else:
                self._map = np.array([index[n] for n in self._joint_names], dtype=np.intp)
                self._map_error = ""
                if unknown:
                    self._log_throttled(
                        "extra",
                        f"joint states carry other joints {unknown}: ignored (ours taken by name)",
                        "info",
                    )
        return self._map

    def _on_joint_state_raw(self, data: bytes) -> None:
        """The joint-state subscription's bytes (``raw=True``): read without a message object
        (:class:`~foznn_planner.cdr.JointStateReader`), or deserialised where the reader does
        not take them."""
        try:
            values = self._state_reader.read(data)
            if values is None:
                self._on_joint_state(deserialize_message(data, JointState))
                return
            self._accept_state(
                values.names, values.position, values.velocity, values.sec, values.nanosec
            )
        except Exception as err:
            self._log_throttled("js", f"joint state callback failed: {err!r}", "error")

    def _on_joint_state(self, msg: JointState) -> None:
        """A joint state as a message object."""
        try:
            stamp = msg.header.stamp
            self._accept_state(
                msg.name,
                np.asarray(msg.position, dtype=float),
                np.asarray(msg.velocity, dtype=float),
                stamp.sec,
                stamp.nanosec,
            )
        except Exception as err:
            self._log_throttled("js", f"joint state callback failed: {err!r}", "error")

    def _accept_state(
        self, names: Sequence[str], position: Any, velocity: Any, sec: int, nanosec: int
    ) -> None:
        """Our joints' positions [rad] and velocities [rad/s] (float64 arrays in the order of
        ``names``; a velocity of another length is left out) stamped (sec, nanosec): stored for
        the tick, and the tick itself when joint states drive it."""
        index = self._joint_map(names)
        if index is None:
            self._log_throttled("map", self._map_error)
            return
        if len(position) != len(names):
            self._log_throttled(
                "len",
                f"joint state rejected: {len(position)} positions for {len(names)} names",
            )
            return
        q = position[index]  # (a new array: the tick owns it)
        qd = velocity[index] if len(velocity) == len(names) else None
        sent = sec + 1e-9 * nanosec  # the state's own stamp [s]
        stamp = sent
        now = self._now()
        # unset, or from a clock ahead of ours; but before the first /clock message our
        # simulated clock reads 0 and the stamp is the only time there is (a lockstep
        # simulator's states often come before the planner has matched its /clock)
        if stamp <= 0.0 or (stamp > now + 0.01 and now > 0.0):
            stamp = now
        # event-driven: tick at the state's own time (lockstep simulators), fresh by
        # definition, nothing to compensate; once per stamp: a state re-sent with the
        # stamp of one already answered (a lockstep simulator's resend after a slow
        # answer) would make a second command, and the simulator one step too many.  The
        # state's own stamp says which state it is: two states whose stamps were both
        # replaced by one clock reading are still two states.  A lockstep simulator's first
        # state, at simulated time 0, has the stamp 0, as an unstamped one: re-sent before
        # the answer reached the simulator (a planner that starts late, under load) it is the
        # same message again, the same positions to the bit, and gets no second command
        # either -- a second one stepped the simulation a period ahead of the planner for the
        # whole run.  Unstamped states of a moving arm differ in their positions: each is new.
        repeat = (
            self._event_driven
            and sent == self._last_event_stamp
            and (sent > 0.0 or np.array_equal(q, self._last_unstamped_q))
        )
        with self._lock:
            self._q, self._qd, self._stamp = q, qd, stamp
            if not repeat:  # answered already: the watchdogs still wait for a new one
                self._wall_last_state = time.monotonic()
                self._watchdog_fired = False
        if self._event_driven and not repeat:
            self._last_event_stamp = sent
            self._last_unstamped_q = q.copy() if sent <= 0.0 else None
            self._tick(stamp, q, qd, 0.0)

    # ------------------------------------------------------------------ tick
    def _on_tick(self) -> None:
        """Timer tick: the latest joint state (or none) at the node clock's time."""
        try:
            now = self._now()
            with self._lock:
                q, qd, stamp = self._q, self._qd, self._stamp
            if (
                self._event_driven
                and q is not None
                and now - stamp <= self.planner.config.safety.state_timeout
            ):
                return  # joint states drive the ticks; the timer only catches a silent arm
            age = now - stamp if q is not None else math.inf
            self._tick(now, q, qd, age)
        except Exception as err:
            self._log_throttled("tick", f"tick failed: {err!r}; publishing zero", "error")
            self.publish_zero()

    def watchdog_timeout(self) -> float:
        """Wall time without a joint state after which the watchdog stops the arm [s]."""
        return max(self.planner.config.safety.state_timeout, _WATCHDOG_MIN_TIMEOUT_S)

    def _on_watchdog(self) -> None:
        """Steady-clock check: no joint state for watchdog_timeout() of wall time while the
        last command moved the arm -> one stale-state tick (zero velocity, hold), logged."""
        try:
            with self._lock:
                silent = time.monotonic() - self._wall_last_state
                q, qd = self._q, self._qd
                fired = self._watchdog_fired
            if fired or silent <= self.watchdog_timeout() or not self.planner.out.commanded:
                return
            self._watchdog_fired = True
            self._log(
                f"no joint state for {silent:.2f} s of wall time: zero velocity, holding "
                "(the simulation clock may have stopped)",
                "warning",
            )
            # older than state_timeout: a stale hold (not a resumption of the ticks)
            self._tick(self._now(), q, qd, silent, watchdog=True)
            if self.planner.out.commanded:  # never leave a moving command standing
                self.publish_zero()
        except Exception as err:
            self._log_throttled("watchdog", f"watchdog failed: {err!r}; publishing zero", "error")
            self.publish_zero()

    def command_watchdog_timeout(self) -> float:
        """Steady time without a published command after which the command watchdog
        publishes zero [s]: ``command_watchdog_periods`` / ``rate``."""
        return float(self._values["command_watchdog_periods"]) / float(self._values["rate"])

    def _command_watchdog_loop(self) -> None:
        """The command watchdog's thread: every fifth of the timeout (at least 1 ms), on the
        steady clock, :meth:`_check_commands`; it never raises."""
        while not self._watchdog_stop.wait(max(self.command_watchdog_timeout() / 5.0, 1e-3)):
            try:
                self._check_commands()
            except Exception as err:  # the context may be gone at shutdown
                if self._watchdog_stop.is_set():
                    return
                self._log_throttled("cmd_watchdog", f"command watchdog failed: {err!r}", "error")

    def _check_commands(self) -> None:
        """No tick published a command for command_watchdog_timeout() of steady time while
        the last one moved the arm (the ticks stopped: use_sim_time without /clock, a /clock
        that died, a blocked executor) -> zero velocity, a status with commanded = 0 and the
        diagnostics reason ``command_watchdog``, one warning per outage."""
        timeout = self.command_watchdog_timeout()
        with self._cmd_lock:
            silent = time.monotonic() - self._last_cmd_wall
            if not self._last_cmd_moving or silent <= timeout:
                return
            if self._event_driven and self._wall_last_state <= self._last_cmd_wall:
                # ticks follow the joint states here: no state came since the last command,
                # so nothing is unanswered (a silent arm is the stale-state watchdog's case,
                # and a lockstep simulation waits for us; a zero from here would step it)
                return
            self._last_cmd_moving = False
            self._watchdog_reason = (
                f"no command for {silent * 1e3:.0f} ms of steady time (> "
                f"{self._values['command_watchdog_periods']:g} periods): zero velocity"
            )
            self.publish_zero()
            status = self.planner.out.status.copy()
            status[status_index("commanded")] = 0.0
            msg = Float64MultiArray(layout=self._status_msg.layout, data=status.tolist())
            self._status_pub.publish(msg)
        self._log(
            f"{self._watchdog_reason}; the ticks stopped (use_sim_time without /clock?), "
            "holding until they resume",
            "warning",
        )
        self._on_diagnostics()

    def stop_command_watchdog(self) -> None:
        """Stop the command watchdog's thread (idempotent; before the final zero commands)."""
        self._watchdog_stop.set()
        if self._watchdog_thread.is_alive() and threading.current_thread() is not (
            self._watchdog_thread
        ):
            self._watchdog_thread.join(timeout=2.0)

    def destroy_node(self) -> None:
        """Stop the command watchdog's thread, then destroy the node."""
        self.stop_command_watchdog()
        super().destroy_node()

    def _tick(self, now: float, q, qd, age: float, watchdog: bool = False) -> None:
        """One Planner.step and its messages; never raises.  ``watchdog``: the joint-state
        watchdog's hold tick (it leaves the command watchdog's state alone)."""
        try:
            out = self.planner.step(now, q, qd, age)
            with self._cmd_lock:
                self._publish(out, now)
                self._last_cmd_wall = time.monotonic()
                # (a list's any: numpy's reduction costs 1.5 us a tick, this 0.13 us)
                self._last_cmd_moving = any(out.velocities.tolist())
                resumed = ""
                if not watchdog:
                    resumed, self._watchdog_reason = self._watchdog_reason, ""
            if resumed:
                self._log("ticks again: the command watchdog releases the arm", "warning")
            self.ticks += 1
            if out.reason != self._last_reason:
                self._last_reason = out.reason
                level = (
                    "info"
                    if out.reason in ("ok", "clamped", "finished", "waiting", "time_scaled")
                    else "warning"
                )
                detail = f" ({out.detail})" if out.detail else ""
                self._log_throttled(
                    f"state:{out.reason}", f"planner state: {out.reason}{detail}", level
                )
            latched = self.planner.latched
            if latched != self._last_latched:  # a fault latched (or a restart cleared it)
                self._last_latched = latched
                if latched:
                    self._log(f"planner fault latched: {latched} ({out.detail})", "error")
        except Exception as err:
            self._log_throttled("tick", f"tick failed: {err!r}; publishing zero", "error")
            self.publish_zero()

    def _publish_adapters(self, velocities: list[float], positions: list[float]) -> None:
        """The configured ros2_control adapters (preallocated messages): velocities [rad/s],
        the integrated reference positions [rad] (only when all are finite: a position
        controller must never get a NaN) and the one-point trajectory, whose positions are
        extrapolated from the reference one period ahead to ``trajectory_horizon``."""
        if self._vel_pub is not None:
            self._vel_msg.data = velocities
            self._vel_pub.publish(self._vel_msg)
        if self._pos_pub is None and self._traj_pub is None:
            return
        if len(positions) != len(velocities) or not all(math.isfinite(x) for x in positions):
            return
        if self._pos_pub is not None:
            self._pos_msg.data = positions
            self._pos_pub.publish(self._pos_msg)
        if self._traj_pub is not None:
            point = self._traj_msg.points[0]
            h = self._extrapolate
            point.positions = [q + h * v for q, v in zip(positions, velocities, strict=True)]
            point.velocities = velocities
            self._traj_pub.publish(self._traj_msg)

    def _publish(self, out, now: float) -> None:
        # the command's bytes from its template (rclpy's conversion and serialisation of the
        # message cost about 30 us a tick; the template's bytes 3 us)
        data = self._cmd_template.encode(
            (out.positions, out.velocities), (_duration_fields(out.time_from_start),)
        )
        self._cmd_pub.publish(data)
        if self._adapters:
            self._publish_adapters(out.velocities.tolist(), out.positions.tolist())
        if self._telemetry_period > 0.0:  # telemetry_rate: the command alone on most ticks
            # (but the first tick that uses a new live target publishes its status: a
            # client sees when each target took effect, as at every tick)
            stamp = out.status[_TARGET_STAMP]
            if now - self._last_telemetry < self._telemetry_period and stamp == self._status_stamp:
                return
            self._last_telemetry = now
            self._status_stamp = stamp
        self._status_msg.data = out.status.tolist()
        self._status_pub.publish(self._status_msg)
        # both flange points carry the tick's own time (in event-driven ticks several ticks
        # can share one node-clock reading): a log pairs desired and actual by stamp
        sec, nanosec = _time_fields(now)
        for msg, pub, xyz in (
            (self._des_msg, self._des_pub, out.flange_desired),
            (self._act_msg, self._act_pub, out.flange_actual),
        ):
            if math.isfinite(xyz[0]):
                stamp = msg.header.stamp
                stamp.sec, stamp.nanosec = sec, nanosec
                point = msg.point
                point.x, point.y, point.z = xyz.tolist()
                pub.publish(msg)

    def publish_zero(self) -> None:
        """Publish a zero-velocity command (hold at the integrated reference); never raises."""
        try:
            cmd = JointTrajectoryPoint()
            cmd.velocities = [0.0] * 7
            cmd.positions = self.planner.out.positions.tolist()
            cmd.time_from_start = _duration(self.planner.tau)
            self._cmd_pub.publish(cmd)
            # the adapters hold too: zero velocity, the positions at the reference
            self._publish_adapters(cmd.velocities, cmd.positions)
        except Exception as err:
            self._log_throttled("zero", f"zero command failed: {err!r}", "error")

    def _on_diagnostics(self) -> None:
        """/diagnostics at ``diagnostics_rate``: one status named ``<ns/planner>: FOZNN
        planner``, level by :data:`DIAGNOSTIC_LEVELS` (unknown reasons: ERROR), every status
        field as a key-value, the reason and the main settings."""
        try:
            out = self.planner.out
            s = out.status
            reason, detail = out.reason, out.detail
            watchdog = self._watchdog_reason
            if watchdog:
                reason, detail = WATCHDOG_REASON, watchdog
            level = DIAGNOSTIC_LEVELS.get(reason, DiagnosticStatus.ERROR)
            values = [
                KeyValue(key=name, value=f"{s[status_index(name)]:.6g}") for name in STATUS_FIELDS
            ]
            values.append(KeyValue(key="reason", value=reason))
            cfg = self.planner.config
            values += [
                KeyValue(key="scheme", value=cfg.znn.scheme),
                KeyValue(key="alpha", value=f"{cfg.znn.alpha:g}"),
                KeyValue(key="t_c", value=f"{cfg.znn.t_c:g}"),
                KeyValue(key="path_period", value=f"{cfg.path.period:g}"),
                KeyValue(key="path_time", value=f"{self.planner.path_time:.3f}"),
            ]
            status = DiagnosticStatus(
                level=level,
                name=self._diag_name,
                message=reason + (f": {detail}" if detail else ""),
                hardware_id="foznn_planner",
                values=values,
            )
            msg = DiagnosticArray(status=[status])
            msg.header.stamp = self.get_clock().now().to_msg()
            self._diag_pub.publish(msg)
        except Exception as err:
            self._log_throttled("diag", f"diagnostics failed: {err!r}", "error")


def _make_executor(use_events: bool):
    if use_events:
        try:
            from rclpy.experimental import EventsExecutor

            return EventsExecutor()
        except Exception:
            pass
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor()


def main(argv: Sequence[str] | None = None) -> int:
    """The ``planner`` console script: spin until SIGINT/SIGTERM, then publish zero and exit.

    A start-up problem (a params file missing, unreadable, not YAML or without
    ``ros__parameters``; a malformed ``-p``; an unwritable ROS log directory; a parameter value
    or rule the table rejects; a URDF that cannot be loaded) prints one line naming the file,
    parameter or path and returns :data:`~foznn_planner.startup.EXIT_BAD_START` (2); the
    argument checks run before ``rclpy.init``, so nothing is started."""
    args = list(sys.argv if argv is None else argv)
    localhost_discovery_default()  # unset or empty: LOCALHOST (rmw reads empty as SUBNET)
    end_with_parent()  # started by the harness: ends with the process that started it
    if not check_start_arguments(args, PLANNER_NODE):
        return EXIT_BAD_START
    stop = init_ros(args, PLANNER_NODE)
    if stop is None:
        return EXIT_BAD_START
    node = None
    code = 0
    try:
        try:
            node = PlannerNode()
        except (
            ValueError,
            ParameterException,
            InvalidParameterTypeException,
            InvalidParameterValueException,
        ) as err:
            print(f"{PLANNER_NODE}: bad parameter: {StartupError(str(err))}", file=sys.stderr)
            return EXIT_BAD_START
        except Exception as err:  # anything else while building the node: still one line
            print(
                f"{PLANNER_NODE}: cannot start: {type(err).__name__}: {StartupError(str(err))}",
                file=sys.stderr,
            )
            return EXIT_BAD_START
        enter_realtime(node, node._values)
        executor = _make_executor(bool(node.get_parameter("use_events_executor").value))
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    finally:
        if node is not None:
            node.stop_command_watchdog()  # the ticks end here: no watchdog warning
            for _ in range(3):  # zero velocity before going away (reliable QoS)
                node.publish_zero()
            time.sleep(0.05)
            node.get_logger().info("planner stopped: zero velocity published")
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
