# SPDX-License-Identifier: Apache-2.0
# ruff: noqa: E402 (the discovery default must be set before rclpy is imported)
"""``sim_bridge`` ROS 2 node: the MuJoCo Rizon on the ROS graph, with an MCAP run log.

Thin: parameters (:mod:`sim_bridge.params`), message conversion, the pure simulator
(:mod:`sim_bridge.simulator`) and the logger (:mod:`sim_bridge.mcap_log`).

* publishes ``JOINT_STATES_TOPIC`` (``sensor_msgs/JointState``, reliable, depth 10, as
  ros2_control's joint_state_broadcaster: a default-QoS subscriber receives it; names,
  positions [rad], velocities [rad/s], efforts [N m], stamped with simulation time) and
  ``CLOCK_TOPIC`` at ``publish_rate``; ``ROBOT_DESCRIPTION_TOPIC`` (URDF, transient local) once;
* names as in :mod:`foznn_planner.interfaces`: relative topics, so ``-r __ns:=/arm1`` moves
  them with the node; ``/clock`` is absolute (remap it per arm, ``-r /clock:=/arm1/clock``);
  the run log records the fully-qualified names the node resolved (remappings included) and
  the namespace (run metadata ``namespace`` and ``topics``);
* subscribes ``COMMAND_TOPIC`` (``trajectory_msgs/JointTrajectoryPoint``, reliable): the
  ``velocities`` [rad/s] in joint order, applied at the next control step; NaN/inf/wrong length
  is rejected (throttled log line) and never reaches the physics;
* ``pacing: realtime``: a control thread steps the simulation every ``control_period`` of wall
  time; ``pacing: lockstep``: one control period per received command, stepped in the command
  callback, a state published after every step (and the initial state at start; re-sent after
  ``lockstep_resend`` s without a command, so a lost best-effort state cannot stall the loop);
* spins with ``rclpy.experimental.EventsExecutor`` (``executor: events``) or the
  ``SingleThreadedExecutor``;
* no valid command for ``command_timeout`` of simulation time, or, in realtime pacing, of wall
  (monotonic) time: hold -- zero velocity, reference frozen -- (logged once, saying which
  clock), resume on the next valid command.  The wall-clock timeout covers a simulation that
  lags (real-time factor < 1) or was frozen (the process stopped or starved): on the first step
  after a freeze the last command is old on the wall clock although only a period old in
  simulation time, and the arm holds instead of executing it.  In lockstep the simulation only
  advances when a command arrives, so it cannot move without one; only the simulation-time
  timeout applies (it fires when the commands that arrive are invalid);
* LOCALHOST discovery over UDP on the loopback interface, without Fast DDS's shared-memory
  transport (:func:`foznn_planner.ros_env.udp_localhost_transport`; ``FOZNN_KEEP_SHM=1``
  keeps rmw's LOCALHOST mode): a subscriber process stopped (SIGSTOP) while it held its
  shared-memory port lock blocked the bridge's publish -- in ``rcl_publish``, with the GIL
  held -- and so the whole bridge, for as long as it stayed stopped or the lock timed out
  (2.0 s measured; found with gdb: ``SharedMemManager::Port::try_push`` ->
  ``interprocess_mutex::lock``).  Fast DDS's asynchronous publication mode did not help (a
  1.0 s standstill measured with it).

Exit status: 0 on a clean stop (SIGINT, SIGTERM, ``duration`` reached) with a complete log;
2 (:data:`foznn_planner.startup.EXIT_BAD_START`) when it did not start: a bad parameter,
params file, ``-p`` rule, URDF or log directory, one line on stderr naming it;
3 (:data:`EXIT_LOG_INCOMPLETE`) when it ran and stopped cleanly but the run log misses
messages: a write error (disk full) stopped the logger -- the simulation went on, holding the
arm without commands as usual -- or the log queue overflowed.  The stop summary says how many
messages the file holds and how many were dropped; after a write error the file has no summary
(``foznn-replay --recover RUN.mcap`` makes a complete copy).
"""

from __future__ import annotations

import json
import math
import os
import queue
import sys
import threading
import time
from datetime import datetime, timezone
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

from foznn_planner.ros_env import (
    end_with_parent,
    localhost_discovery_default,
    udp_localhost_transport,
)
from foznn_planner.startup import EXIT_BAD_START, StartupError

# before rclpy is imported: an unset *or empty* value gets LOCALHOST (empty means SUBNET to rmw)
localhost_discovery_default()

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from trajectory_msgs.msg import JointTrajectoryPoint

from foznn_planner.description import urdf_text
from foznn_planner.interfaces import SIM_BRIDGE_NODE, STATUS_FIELDS, TopicNames
from foznn_planner.node_main import check_start_arguments, enter_realtime, init_ros
from foznn_planner.ros_params import declare_table

from .cdr_template import JointStateEncoder
from .mcap_log import RunLogger, git_revision, type_name_of
from .params import TABLE, ParameterError, publish_divider, sim_config
from .simulator import SimState, Simulator

__all__ = [
    "COMMAND_QOS",
    "EXIT_LOG_INCOMPLETE",
    "JOINT_STATES_QOS",
    "JOINT_STATES_SUB_QOS",
    "MONITORED_TOPICS",
    "SimBridge",
    "main",
]


#: the topic names the nodes use (relative, but for /clock and /diagnostics)
TOPIC = TopicNames()

#: Exit status of a run that stopped cleanly with an incomplete run log.
EXIT_LOG_INCOMPLETE = 3

#: QoS of the topics the bridge publishes / subscribes.  Joint states: reliable, as
#: joint_state_broadcaster publishes them, so a default (reliable) subscriber receives them;
#: KEEP_LAST, so a stopped subscriber never blocks a publish (the writer drops its oldest
#: sample instead).
JOINT_STATES_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
#: What a joint-state *subscriber* should use: best-effort matches reliable and best-effort
#: publishers (the planner, FakePlanner).
JOINT_STATES_SUB_QOS = qos_profile_sensor_data
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: The bridge's own command subscription: a deep reader queue, so that a burst of commands
#: while the executor is busy is not dropped (depth 10 lost ~2.5 % of the planner's commands
#: in a 10-minute soak on a loaded machine; the log should hold every command sent).
COMMAND_SUB_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
DESCRIPTION_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
#: Planner topics recorded in the run log (topic -> message type).
MONITORED_TOPICS: dict[str, type] = {
    TOPIC.status: Float64MultiArray,
    TOPIC.diagnostics: DiagnosticArray,
    TOPIC.flange_desired: PointStamped,
    TOPIC.flange_actual: PointStamped,
    TOPIC.target_point: PointStamped,  # the live target (path_kind: target), when published
    TOPIC.target_pose: PoseStamped,
}


def declare_parameters(node: Node) -> dict[str, Any]:
    """Declare every parameter of :data:`sim_bridge.params.TABLE` (the shared parameter layer,
    :func:`foznn_planner.ros_params.declare_table`) and validate them;
    :class:`ParameterError` names the first bad one, also an override that matches no
    parameter of the bridge."""
    overrides = getattr(node, "_parameter_overrides", {}) or {}
    for name in overrides:
        if name not in TABLE and name not in ("use_sim_time", "start_type_description_service"):
            raise ParameterError(name, "unknown parameter of sim_bridge")
    return declare_table(node, TABLE)


class _Throttle:
    """At most one event per ``period`` seconds; counts the suppressed ones."""

    def __init__(self, period: float) -> None:
        self.period, self.last, self.suppressed = period, -math.inf, 0

    def ready(self) -> bool:
        now = time.monotonic()
        if now - self.last >= self.period:
            self.last = now
            return True
        self.suppressed += 1
        return False


class SimBridge(Node):
    """The bridge node; :meth:`start` launches the control thread (see the module docstring).

    Raises :class:`ParameterError` from the constructor for a bad parameter.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(SIM_BRIDGE_NODE, **kwargs)
        self.values = declare_parameters(self)
        try:
            self.sim = Simulator(sim_config(self.values))
        except ParameterError:
            raise
        except ValueError as exc:  # e.g. the initial pose outside the model's joint limits
            name = str(exc).split(":", 1)[0]
            raise ParameterError(name if name in TABLE else "model", str(exc)) from None
        self.joint_names = list(self.values["joint_names"])
        # the per-period JointState and Clock as CDR bytes from a template (checked against
        # rclpy's serialisation here; without a match, it builds and serialises messages)
        self._encoder = JointStateEncoder(self.joint_names)
        self.lockstep = self.values["pacing"] == "lockstep"
        self.divider = 1 if self.lockstep else publish_divider(self.values)
        self.done = threading.Event()
        self._commands: queue.SimpleQueue = queue.SimpleQueue()
        self._reject_throttle = _Throttle(1.0)
        self.rejected = 0
        self.received = 0
        self.overruns = 0
        self._wall_start = 0.0
        self._wall_end = 0.0
        self._last_state: SimState | None = None
        self._holding = True
        self._sim_lock = threading.Lock()
        self._stepped = threading.Event()
        self._first_step_wall: float | None = None
        self._last_step_wall = 0.0
        self._last_command_wall: float | None = None  # monotonic time of the last valid command
        self._wall_expired_age: float | None = None  # set when the wall-clock timeout fired
        self._loop_start = -math.inf  # monotonic time the real-time loop started
        self._state_pub = self.create_publisher(JointState, TOPIC.joint_states, JOINT_STATES_QOS)
        self._clock_pub = self.create_publisher(Clock, TOPIC.clock, CLOCK_QOS)
        self._description_pub = self.create_publisher(
            String, TOPIC.robot_description, DESCRIPTION_QOS
        )
        # raw: the bytes as received are logged, and decoded once here
        self._command_sub = self.create_subscription(
            JointTrajectoryPoint, TOPIC.command, self._on_command, COMMAND_SUB_QOS, raw=True
        )
        #: logical topic (:mod:`foznn_planner.interfaces`) -> the fully-qualified name rcl
        #: resolved for this node (namespace and remappings applied): what the log records
        self.topic_names: dict[str, str] = {
            TOPIC.joint_states: self._state_pub.topic_name,
            TOPIC.clock: self._clock_pub.topic_name,
            TOPIC.robot_description: self._description_pub.topic_name,
            TOPIC.command: self._command_sub.topic_name,
            **{t: self.resolve_topic_name(t) for t in MONITORED_TOPICS},
        }
        # /diagnostics is global: in a namespace only this namespace's statuses are logged
        ns = self.get_namespace().strip("/")
        self._diagnostics_prefix = ns + "/" if ns else ""
        self._monitor_subs: dict[str, Any] = {}
        self.logger: RunLogger | None = None
        self._log_complete = True
        if self.values["log_enabled"]:
            try:
                self.logger = self._open_log()
            except OSError as exc:
                raise ParameterError("log_dir", f"cannot write the run log: {exc}") from None
        self._discovery_timer = self.create_timer(0.25, self._discover)
        self._thread = threading.Thread(target=self._control_loop, name="sim-control", daemon=True)

    # ------------------------------------------------------------------ log
    def _open_log(self) -> RunLogger:
        stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S")
        path = Path(self.values["log_dir"]).expanduser() / f"run_{stamp}_{os.getpid()}.mcap"
        try:
            version = importlib_metadata.version("foznn_planner")
        except importlib_metadata.PackageNotFoundError:
            version = "unknown"
        meta = {
            "parameters": json.dumps(self.values),
            "package_version": version,
            "git_revision": git_revision(),
            "node": SIM_BRIDGE_NODE,
            "start_time_utc": datetime.now(timezone.utc).isoformat(),
            "joint_names": json.dumps(self.joint_names),
            "joint_lower_limits": json.dumps(self.sim.lower_limits.tolist()),
            "joint_upper_limits": json.dumps(self.sim.upper_limits.tolist()),
            "velocity_limits": json.dumps(list(self.values["velocity_limits"])),
            "effort_limits": json.dumps(list(self.values["effort_limits"])),
            "status_fields": ",".join(STATUS_FIELDS),
            "ros_distro": os.environ.get("ROS_DISTRO", "jazzy"),
            "namespace": self.get_namespace(),
            "node_name": self.get_fully_qualified_name(),
            "topics": json.dumps(self.topic_names, sort_keys=True),
        }
        logger = RunLogger(
            path,
            flush_period=self.values["log_flush_period"],
            run_metadata=meta,
            compression=self.values["log_compression"],
            on_failure=self._on_log_failure,
        )
        names = self.topic_names
        logger.add_topic(names[TOPIC.joint_states], type_name_of(JointState), [JOINT_STATES_QOS])
        logger.add_topic(names[TOPIC.clock], type_name_of(Clock), [CLOCK_QOS])
        logger.add_topic(names[TOPIC.robot_description], type_name_of(String), [DESCRIPTION_QOS])
        self.get_logger().info(f"run log: {path}")
        return logger

    def _on_log_failure(self, message: str) -> None:
        """Writer thread: a write error stopped the log (the control loop is not affected)."""
        self.get_logger().error(message + "; the simulation goes on")

    @property
    def log_complete(self) -> bool:
        """After :meth:`stop`: True if there was no log or it holds every message."""
        return self._log_complete

    def _offered(self, topic: str) -> list[Any]:
        try:
            return [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
        except Exception:  # graph query failed: no offers known
            return []

    def _discover(self) -> None:
        """Subscribe each monitored planner topic once a publisher exists (QoS from offers)."""
        try:
            if self.logger is None:
                return
            for topic, msg_type in MONITORED_TOPICS.items():
                if topic in self._monitor_subs:
                    continue
                full = self.topic_names[topic]
                offers = self._offered(full)
                if not offers:
                    continue
                reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offers)
                latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offers)
                qos = QoSProfile(
                    history=HistoryPolicy.KEEP_LAST,
                    depth=1000,
                    reliability=ReliabilityPolicy.RELIABLE
                    if reliable
                    else ReliabilityPolicy.BEST_EFFORT,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL
                    if latched
                    else DurabilityPolicy.VOLATILE,
                )
                self.logger.add_topic(full, type_name_of(msg_type), offers)
                self._monitor_subs[topic] = self.create_subscription(
                    msg_type, topic, self._make_raw_logger(topic), qos, raw=True
                )
            if len(self._monitor_subs) == len(MONITORED_TOPICS):
                self._discovery_timer.cancel()
        except Exception as exc:  # never raise out of a timer
            self.get_logger().error(f"topic discovery failed: {exc!r}")

    def _own_diagnostics(self, data: bytes) -> bool:
        """True if a /diagnostics message has a status of a node in this bridge's namespace
        (always true without a namespace)."""
        if not self._diagnostics_prefix:
            return True
        msg = deserialize_message(data, DiagnosticArray)
        return any(st.name.startswith(self._diagnostics_prefix) for st in msg.status)

    def _make_raw_logger(self, topic: str):
        full = self.topic_names[topic]
        diagnostics = topic == TOPIC.diagnostics

        def callback(data: bytes) -> None:
            try:
                if diagnostics and not self._own_diagnostics(data):
                    return
                if self.logger is not None:
                    self.logger.write(full, data)
            except Exception as exc:
                self.get_logger().error(
                    f"logging {topic} failed: {exc!r}", throttle_duration_sec=1.0
                )

        return callback

    # ------------------------------------------------------------------ commands
    def _on_command(self, data: bytes) -> None:
        try:
            self.received += 1
            if self.logger is not None:
                full = self.topic_names[TOPIC.command]
                if not self.logger.has_topic(full):
                    self.logger.add_topic(
                        full,
                        type_name_of(JointTrajectoryPoint),
                        self._offered(full) or [COMMAND_QOS],
                    )
                self.logger.write(full, data)
            try:
                msg = deserialize_message(data, JointTrajectoryPoint)
                velocities = self.sim.validate_command(msg.velocities)
            except ValueError as exc:
                self.rejected += 1
                if self._reject_throttle.ready():
                    self.get_logger().warning(f"rejected command ({self.rejected} so far): {exc}")
                return
            if self.lockstep:
                self._lockstep_command(velocities)
            else:
                # the time first: the control thread never sees a queued command as old
                self._last_command_wall = time.monotonic()
                self._commands.put(velocities)
        except Exception as exc:  # never raise out of a callback
            self.get_logger().error(f"command callback failed: {exc!r}", throttle_duration_sec=1.0)

    # ------------------------------------------------------------------ publishing
    def _publish(self, state: SimState) -> None:
        seconds = state.step * self.sim.config.control_period
        sec = int(math.floor(seconds))
        nanosec = int(round((seconds - sec) * 1e9))
        if nanosec >= 1_000_000_000:
            sec, nanosec = sec + 1, nanosec - 1_000_000_000
        # serialise once: the same bytes are published and logged (no second serialisation
        # on the writer thread)
        state_data = self._encoder.encode(
            sec, nanosec, state.positions, state.velocities, state.efforts
        )
        clock_data = self._encoder.clock(sec, nanosec)
        self._state_pub.publish(state_data)
        self._clock_pub.publish(clock_data)
        if self.logger is not None:
            now = time.time_ns()
            self.logger.write(self.topic_names[TOPIC.joint_states], state_data, now)
            self.logger.write(self.topic_names[TOPIC.clock], clock_data, now)

    # ------------------------------------------------------------------ control loop
    def start(self) -> None:
        """Publish the URDF and start the control thread."""
        description = String(data=urdf_text())
        self._description_pub.publish(description)
        if self.logger is not None:
            self.logger.write(self.topic_names[TOPIC.robot_description], description)
        self._thread.start()

    def _apply_pending(self) -> None:
        while True:
            try:
                velocities = self._commands.get_nowait()
            except queue.Empty:
                return
            self.sim.apply_command(velocities)

    def _step(self) -> SimState:
        """One control period; log hold transitions; publish every ``divider`` periods."""
        state = self.sim.step_control_period()
        now = time.perf_counter()
        if self._first_step_wall is None:
            self._first_step_wall = now
        self._last_step_wall = now
        if state.holding and not self._holding:
            timeout = self.sim.config.command_timeout
            if self._wall_expired_age is not None:
                clock = (
                    f"of wall time ({self._wall_expired_age:.3f} s, simulation time lagging or "
                    "frozen)"
                )
            else:
                clock = "of simulation time"
            self.get_logger().warning(
                f"no command for more than {timeout} s {clock}: holding position "
                f"(t = {state.time:.3f} s)"
            )
        elif self._holding and not state.holding:
            self.get_logger().info(f"command received: moving (t = {state.time:.3f} s)")
        self._holding = state.holding
        if not state.holding:
            self._wall_expired_age = None
        if state.step % self.divider == 0:
            self._publish(state)
        self._last_state = state
        return state

    def _finished(self, state: SimState) -> bool:
        duration = self.values["duration"]
        return duration > 0 and state.time >= duration - 1e-12

    def _lockstep_command(self, velocities: Any) -> None:
        """Lockstep: step right here, in the subscription callback (no thread hand-off)."""
        with self._sim_lock:
            if self.done.is_set():
                return
            self.sim.apply_command(velocities)
            state = self._step()
            self._stepped.set()
            if self._finished(state):
                self.done.set()

    def _control_loop(self) -> None:
        try:
            self._wall_start = time.perf_counter()
            with self._sim_lock:
                initial = self.sim.state()
                self._publish(initial)
                self._last_state = initial
            self.get_logger().info(
                f"pacing {self.values['pacing']}: waiting for commands on "
                f"{self.topic_names[TOPIC.command]} (holding)"
            )
            if self.lockstep:
                self._lockstep_watch()
            else:
                self._realtime_loop()
        except Exception as exc:
            self.get_logger().error(f"control loop failed: {exc!r}")
        finally:
            self._wall_end = time.perf_counter()
            self.done.set()

    def _realtime_loop(self) -> None:
        period = self.sim.config.control_period
        self._loop_start = time.monotonic()
        deadline = time.perf_counter()
        while not self.done.is_set():
            self._expire_on_wall_clock()
            self._apply_pending()
            state = self._step()
            if self._finished(state):
                return
            deadline += period
            delay = deadline - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            elif delay < -10 * period:  # far behind (suspended, overloaded): do not catch up
                self.overruns += 1
                deadline = time.perf_counter()

    def _expire_on_wall_clock(self) -> None:
        """Realtime: hold when the last valid command is older than ``command_timeout`` of
        wall (monotonic) time, whatever the simulation time says."""
        last = self._last_command_wall
        if last is None or self.sim.holding or self._wall_expired_age is not None:
            return
        # a command that came while the loop was still starting is as old as the loop: a slow
        # start (130 ms seen) must not read as a stale command right after the first step
        age = time.monotonic() - max(last, self._loop_start)
        if age > self.sim.config.command_timeout:
            self._wall_expired_age = age
            self.sim.expire_command()

    def _lockstep_watch(self) -> None:
        """Lockstep: re-send the latest state when no command came for ``lockstep_resend``."""
        resend = self.values["lockstep_resend"]
        while not self.done.is_set():
            if self._stepped.wait(resend):
                self._stepped.clear()
                continue
            with self._sim_lock:
                if self._last_state is not None and not self.done.is_set():
                    self._publish(self._last_state)  # the state may have been lost

    def stop(self) -> None:
        """Stop the control thread and finish the log (idempotent)."""
        self.done.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
        logger, self.logger = self.logger, None
        if logger is not None:
            logger.close()
            self._log_complete = logger.complete
        self._report(logger)

    def summary(self) -> dict[str, Any]:
        """Counters of the run: steps, simulation time [s], wall time of the run [s], the
        real-time factor while stepping (simulated / wall time from the first to the last
        step), commands received / rejected, hold events, overruns."""
        wall = max(1e-9, (self._wall_end or time.perf_counter()) - self._wall_start)
        steps = self.sim.state().step
        if self._first_step_wall is not None and steps > 1:
            # from the first to the last step: (steps - 1) periods
            stepping = max(1e-9, self._last_step_wall - self._first_step_wall)
            factor = (steps - 1) * self.sim.config.control_period / stepping
        else:
            factor = 0.0
        return {
            "steps": steps,
            "sim_time": self.sim.time,
            "wall_time": wall,
            "real_time_factor": factor,
            "commands_received": self.received,
            "commands_rejected": self.rejected,
            "hold_events": self.sim.hold_events,
            "overruns": self.overruns,
        }

    def _report(self, logger: RunLogger | None) -> None:
        """One summary line on stderr (the ROS context may already be shut down)."""
        s = self.summary()
        if logger is None:
            log = "no log"
        elif logger.complete:
            log = f"log {logger.stats.messages} messages, 0 errors -> {logger.path}"
        else:
            st = logger.stats
            cause = f"; write error {st.write_error}" if st.write_error else ""
            log = (
                f"log INCOMPLETE: {st.messages} messages kept, {st.dropped} dropped "
                f"({st.dropped_queue_full} queue full, {st.dropped_write_error} write error, "
                f"{st.errors} bad){cause} -> {logger.path}"
                + (f" (recover: foznn-replay --recover {logger.path})" if st.write_error else "")
            )
        print(
            f"[sim_bridge] stopped: {s['steps']} steps, sim {s['sim_time']:.3f} s in "
            f"{s['wall_time']:.3f} s wall (real-time factor {s['real_time_factor']:.2f}), "
            f"commands {s['commands_received']} ({s['commands_rejected']} rejected), "
            f"overruns {s['overruns']}, {log}",
            file=sys.stderr,
            flush=True,
        )


def _make_executor(context: Any, kind: str) -> Any:
    if kind == "events":
        try:
            from rclpy.experimental import EventsExecutor

            return EventsExecutor(context=context)
        except Exception:  # not available in this rclpy
            pass
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor(context=context)


def main(argv: list[str] | None = None) -> int:
    """Console script ``sim_bridge`` (``--ros-args --params-file config/sim_bridge.yaml``)."""
    args = sys.argv if argv is None else argv
    end_with_parent()  # started by the harness: ends with the process that started it
    # a bad params file, -p rule or log directory: one line and exit 2, before anything starts
    if not check_start_arguments(args, SIM_BRIDGE_NODE):
        return EXIT_BAD_START
    # a publish must never block the control thread on a stopped subscriber (module docstring);
    # in main only: importing this module must not change another process's transports
    udp_localhost_transport()
    # own SIGINT/SIGTERM handlers: stop the control thread and finish the log *before* the
    # ROS context goes away (rclpy's handler shut the context down under the control thread:
    # the last stepped state was neither published nor logged, and an error line appeared)
    stop = init_ros(list(args), SIM_BRIDGE_NODE)
    if stop is None:
        return EXIT_BAD_START
    node: SimBridge | None = None
    status = 0
    try:
        try:
            node = SimBridge()
        except ParameterError as exc:
            print(f"sim_bridge: bad {StartupError(str(exc))}", file=sys.stderr)
            return EXIT_BAD_START
        enter_realtime(node, node.values)
        executor = _make_executor(node.context, node.values["executor"])
        executor.add_node(node)
        node.start()
        while rclpy.ok(context=node.context) and not node.done.is_set() and not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.stop()
            if not node.log_complete:
                status = EXIT_LOG_INCOMPLETE
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())
