# SPDX-License-Identifier: Apache-2.0
"""Launch-free harness: run ROS nodes as subprocesses on an isolated domain and talk to them.

For users and for the tests (no ``launch``, no ``ros2`` CLI needed)::

    from foznn_planner.harness import RosClient, isolated_env, start_planner

    env = isolated_env()                      # random ROS_DOMAIN_ID 1..100, LOCALHOST discovery
    with start_planner({"alpha": 0.5}, env=env) as planner, RosClient(env) as ros:
        ros.wait_for_service("/planner/set_parameters")
        print(ros.set_parameters("/planner", {"alpha": 1.0}))   # [(True, "")]
        print(ros.get_parameters("/planner", ["alpha"]))         # {"alpha": 1.0}
        status = ros.subscribe(STATUS_TOPIC, Float64MultiArray)
        status.wait_for(lambda m: m.data[0] > 1.0, timeout=10)
        text = ros.dump_parameters("/planner")                   # like ``ros2 param dump``
    # leaving the blocks: SIGINT to the node (then SIGKILL after a timeout), client shut down

* :func:`isolated_env` -- a copy of the environment with a per-run ``ROS_DOMAIN_ID``
  (random in 1..100 unless given), ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` when unset and
  ``AMENT_PREFIX_PATH`` defaulting to this interpreter's prefix (where the ROS wheels keep
  their ``share/``).
* :class:`NodeProcess` -- a node as a subprocess (output to a log file), context manager;
  :meth:`NodeProcess.stop` sends SIGINT, waits, then kills; a node started from the main
  thread also ends (SIGTERM) when the starting process dies
  (:func:`~foznn_planner.ros_env.end_with_parent`), so a killed test leaves none running.
  Ids from :func:`random_domain_id` do not repeat within a process until all 100 were
  used (or all of this worker's share, :data:`DOMAIN_SLICE_VARIABLE`).  :func:`start_planner` and
  :func:`start_sim_bridge` build the command lines (``-p name:=value`` overrides,
  ``--params-file``, remappings).
* :class:`RosClient` -- an in-process rclpy node on its own context, spun by a background
  executor thread: parameter services (set/get/list/dump), :meth:`RosClient.subscribe`
  (a :class:`MessageQueue` with ``wait_for``), publishers, topic discovery.
* :class:`FakeArm` -- an in-process kinematic arm (own context and thread): integrates the
  planner's velocity commands and publishes ``sensor_msgs/JointState`` at a wall-clock rate.
"""

from __future__ import annotations

import collections
import contextlib
import json
import math
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .ros_env import DISCOVERY_RANGE_VARIABLE, PARENT_PID_VARIABLE, localhost_discovery_default

__all__ = [
    "DOMAIN_SLICE_VARIABLE",
    "FakeArm",
    "MessageQueue",
    "NodeProcess",
    "PlannerGraph",
    "RosClient",
    "domain_slice",
    "isolated_env",
    "namespace_remap",
    "node_command",
    "param_arg",
    "planner_on_fake_arm",
    "random_domain_id",
    "start_planner",
    "start_sim_bridge",
]


_ROOT = str(Path(__file__).resolve().parents[1])


_DOMAIN_IDS: list[int] = []
#: ``"i/n"``: :func:`random_domain_id` gives only the ids k in 1..100 with (k - 1) % n == i, so
#: that n test workers running at the same time (and the processes they start, which inherit
#: it) never draw the same domain; set by the test suite's conftest for pytest-xdist workers.
DOMAIN_SLICE_VARIABLE = "FOZNN_DOMAIN_SLICE"


def domain_slice(value: str | None) -> tuple[int, int]:
    """(i, n) from a :data:`DOMAIN_SLICE_VARIABLE` value ``"i/n"`` (0 <= i < n <= 100);
    (0, 1), all ids, for None, empty or malformed text."""
    try:
        index, _, count = (value or "").partition("/")
        i, n = int(index), int(count)
    except ValueError:
        return 0, 1
    return (i, n) if 0 <= i < n <= 100 else (0, 1)


def random_domain_id() -> int:
    """A ROS domain id in 1..100, random (other workers may run tests at the same time) but not
    repeated within this process until all were given out: a node that outlives its
    test (or is still going away) then never shares a graph with the next tests' nodes.
    Only this worker's share of the ids when :data:`DOMAIN_SLICE_VARIABLE` is set."""
    if not _DOMAIN_IDS:
        i, n = domain_slice(os.environ.get(DOMAIN_SLICE_VARIABLE))
        ids = [k for k in range(1, 101) if (k - 1) % n == i]
        random.SystemRandom().shuffle(ids)
        _DOMAIN_IDS.extend(ids)
    return _DOMAIN_IDS.pop()


def isolated_env(
    domain_id: int | None = None, base: Mapping[str, str] | None = None, **overrides: str
) -> dict[str, str]:
    """Environment for an isolated ROS graph: ROS_DOMAIN_ID (random 1..100 unless given),
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (when unset or empty), AMENT_PREFIX_PATH
    (sys.prefix unless set), unbuffered Python output, this source tree on PYTHONPATH; then
    ``overrides`` (variable=value, applied last: a test may set the range empty on purpose)."""
    env = dict(os.environ if base is None else base)
    env["ROS_DOMAIN_ID"] = str(domain_id if domain_id is not None else random_domain_id())
    localhost_discovery_default(env)
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env["PYTHONUNBUFFERED"] = "1"
    # children run in other directories: this source tree stays importable without an install
    paths = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    env["PYTHONPATH"] = os.pathsep.join([_ROOT, *(p for p in paths if p != _ROOT)])
    env.update(overrides)
    return env


def param_arg(name: str, value: Any) -> str:
    """A ``name:=value`` override for ``--ros-args -p`` (YAML syntax: floats keep a '.')."""

    def show(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            text = repr(v)
            mantissa, e, exponent = text.partition("e")
            return (mantissa if "." in mantissa else mantissa + ".0") + e + exponent
        if isinstance(v, str):
            return "'" + v.replace("'", "''") + "'"
        if isinstance(v, (list, tuple)):
            return "[" + ",".join(show(x) for x in v) + "]"
        return str(v)

    return f"{name}:={show(value)}"


def node_command(
    module: str,
    params: Mapping[str, Any] | None = None,
    params_file: str | Path | None = None,
    remap: Mapping[str, str] | None = None,
    executable: Sequence[str] | None = None,
) -> list[str]:
    """Command line that runs ``python -m module --ros-args ...`` (or ``executable``)."""
    cmd = list(executable) if executable else [sys.executable, "-m", module]
    ros_args: list[str] = []
    if params_file is not None:
        ros_args += ["--params-file", str(params_file)]
    for name, value in (params or {}).items():
        ros_args += ["-p", param_arg(name, value)]
    for old, new in (remap or {}).items():
        ros_args += ["-r", f"{old}:={new}"]
    return cmd + (["--ros-args", *ros_args] if ros_args else [])


class NodeProcess:
    """A node running as a subprocess; stdout+stderr go to ``log_path``.

    Args:
        cmd: the command line; env: its environment (use :func:`isolated_env`); name: label;
        log_path: where output goes (default: a temporary file); cwd: working directory.
    """

    def __init__(
        self,
        cmd: Sequence[str],
        env: Mapping[str, str],
        name: str = "node",
        log_path: str | Path | None = None,
        cwd: str | Path | None = None,
    ) -> None:
        self.cmd, self.env, self.name = list(cmd), dict(env), name
        # the node ends with the process that started it (ros_env.end_with_parent); Linux
        # ties that to the starting *thread*, so only a start from the main thread asks for it
        self.env.pop(PARENT_PID_VARIABLE, None)
        if threading.current_thread() is threading.main_thread():
            self.env[PARENT_PID_VARIABLE] = str(os.getpid())
        self.cwd = Path(cwd) if cwd is not None else Path.cwd()
        self.cwd.mkdir(parents=True, exist_ok=True)
        if log_path is None:
            fd, log_path = tempfile.mkstemp(prefix=f"{name}-", suffix=".log")
            os.close(fd)
        self.log_path = Path(log_path)
        self._log = open(self.log_path, "wb")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(
            self.cmd,
            env=self.env,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            cwd=cwd,
            start_new_session=True,
        )

    @property
    def pid(self) -> int:
        """Process id."""
        return self.proc.pid

    @property
    def returncode(self) -> int | None:
        """Exit status (None while running)."""
        return self.proc.poll()

    def running(self) -> bool:
        """True while the process runs."""
        return self.proc.poll() is None

    def output(self) -> str:
        """Everything the process printed so far."""
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def wait(self, timeout: float) -> int | None:
        """Exit status, or ``None`` if still running after ``timeout`` [s]."""
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def logs(self) -> list[Path]:
        """MCAP run logs written under the working directory, oldest name first."""
        return sorted(self.cwd.rglob("*.mcap"))

    def wait_for_output(self, text: str, timeout: float = 20.0) -> bool:
        """Wait until ``text`` appears in the output (False on timeout or exit)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.output():
                return True
            if not self.running():
                return text in self.output()
            time.sleep(0.05)
        return False

    def stop(self, timeout: float = 10.0, sig: int = signal.SIGINT) -> int:
        """Send ``sig`` (default SIGINT) to the process, wait ``timeout`` s, then SIGKILL it.

        Returns the exit status (negative: killed by that signal)."""
        if self.proc.poll() is None:
            try:
                self.proc.send_signal(sig)
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5.0)
            except ProcessLookupError:
                pass
        self._log.close()
        return self.proc.returncode

    def __enter__(self) -> NodeProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def namespace_remap(namespace: str) -> dict[str, str]:
    """The ``-r`` rules that put a node into ``namespace`` (``""``: none): ``__ns`` and the
    absolute ``/clock`` (each simulated arm has its own clock; see
    :mod:`foznn_planner.interfaces`)."""
    from .launch_support import namespace_remappings, normalize_namespace

    ns = normalize_namespace(namespace)
    if not ns:
        return {}
    return {"__ns": ns, **dict(namespace_remappings(ns))}


def start_planner(
    params: Mapping[str, Any] | None = None,
    *,
    env: Mapping[str, str],
    params_file: str | Path | None = None,
    log_path: str | Path | None = None,
    executable: Sequence[str] | None = None,
    namespace: str = "",
) -> NodeProcess:
    """Start the planner node (``python -m foznn_planner.planner_node``) as a subprocess, in
    ``namespace`` (:func:`namespace_remap`)."""
    cmd = node_command(
        "foznn_planner.planner_node",
        params,
        params_file,
        remap=namespace_remap(namespace),
        executable=executable,
    )
    return NodeProcess(cmd, env, "planner", log_path)


def start_sim_bridge(
    params: Mapping[str, Any] | None = None,
    *,
    env: Mapping[str, str],
    params_file: str | Path | None = None,
    log_path: str | Path | None = None,
    cwd: str | Path | None = None,
    namespace: str = "",
) -> NodeProcess:
    """Start the sim_bridge node (``python -m sim_bridge.node``) as a subprocess, in ``cwd``
    (its relative ``log_dir`` lands there; output in ``cwd/sim_bridge.log`` by default), in
    ``namespace`` (:func:`namespace_remap`)."""
    cmd = node_command("sim_bridge.node", params, params_file, remap=namespace_remap(namespace))
    if log_path is None and cwd is not None:
        log_path = Path(cwd) / "sim_bridge.log"
    return NodeProcess(cmd, env, "sim_bridge", log_path, cwd)


class MessageQueue:
    """Messages of one subscription (most recent ``maxlen``), thread-safe."""

    def __init__(self, maxlen: int = 100_000) -> None:
        self.messages: collections.deque = collections.deque(maxlen=maxlen)
        self.times: collections.deque = collections.deque(maxlen=maxlen)  # receive [s]
        self._cond = threading.Condition()
        self.count = 0  # messages received in total

    def _push(self, msg: Any) -> None:
        with self._cond:
            self.count += 1
            self.messages.append(msg)
            self.times.append(time.perf_counter())
            self._cond.notify_all()

    def __len__(self) -> int:
        return len(self.messages)

    def latest(self) -> Any | None:
        """The newest message (None if none yet)."""
        with self._cond:
            return self.messages[-1] if self.messages else None

    def snapshot(self) -> list[Any]:
        """A copy of the stored messages, oldest first."""
        with self._cond:
            return list(self.messages)

    def received(self) -> list[tuple[Any, float]]:
        """The stored messages with their receive times (``time.perf_counter`` [s]), oldest
        first; one copy under the lock, so each message keeps its own time."""
        with self._cond:
            return list(zip(self.messages, self.times, strict=True))

    def clear(self) -> None:
        """Forget the stored messages."""
        with self._cond:
            self.messages.clear()
            self.times.clear()

    def wait_for(
        self, predicate: Callable[[Any], bool] = lambda m: True, timeout: float = 10.0
    ) -> Any:
        """The first stored or arriving message with ``predicate(msg)``; TimeoutError."""
        deadline = time.monotonic() + timeout
        checked = self.count - len(self.messages)  # every stored message is still unchecked
        with self._cond:
            while True:
                new = min(self.count - checked, len(self.messages))
                if new > 0:
                    for msg in list(self.messages)[-new:]:
                        if predicate(msg):
                            return msg
                checked = self.count
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(
                        f"no matching message within {timeout} s ({self.count} received)"
                    )
                self._cond.wait(min(left, 0.1))


class RosClient:
    """An in-process rclpy node on its own context, spun by a background thread.

    Args:
        env: environment whose ROS_DOMAIN_ID is used (default: os.environ);
        name: node name.
    """

    def __init__(self, env: Mapping[str, str] | None = None, name: str = "harness") -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        env = os.environ if env is None else env
        # this process's discovery range: the graph's (env) when ours is unset or empty, and
        # LOCALHOST when both are (rmw reads an empty value as SUBNET)
        wanted = env.get(DISCOVERY_RANGE_VARIABLE, "")
        if not os.environ.get(DISCOVERY_RANGE_VARIABLE, "").strip() and wanted.strip():
            os.environ[DISCOVERY_RANGE_VARIABLE] = wanted
        localhost_discovery_default(os.environ)
        self.domain_id = int(env.get("ROS_DOMAIN_ID", "0"))
        self.context = Context()
        # args: the program name only -- rclpy's default (sys.argv) would read the calling
        # script's own options as ROS arguments (a bench's "--planner-param realtime:=auto"
        # became a deprecated remap rule of this client's node, with a warning)
        rclpy.init(args=sys.argv[:1], context=self.context, domain_id=self.domain_id)
        self.node = rclpy.create_node(
            f"{name}_{os.getpid()}_{random.randint(0, 99999)}", context=self.context
        )
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._extra: list[Any] = []
        self._clients: dict[tuple[str, str], Any] = {}
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except (ExternalShutdownException, Exception):
            pass

    def add_node(self, node: Any) -> None:
        """Spin another node of :attr:`context` on the client's executor."""
        self.executor.add_node(node)
        self._extra.append(node)

    def close(self) -> None:
        """Shut the client down (idempotent)."""
        if self.context.ok():
            self.context.shutdown()
        self._thread.join(timeout=5.0)
        for node in self._extra:
            node.destroy_node()
        self.node.destroy_node()

    def __enter__(self) -> RosClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ topics
    def subscribe(
        self, topic: str, msg_type: Any, qos: Any = 10, maxlen: int = 100_000
    ) -> MessageQueue:
        """Subscribe ``topic``; messages collect in the returned :class:`MessageQueue`."""
        queue = MessageQueue(maxlen)
        self.node.create_subscription(msg_type, topic, queue._push, qos)
        return queue

    def publisher(self, topic: str, msg_type: Any, qos: Any = 10) -> Any:
        """A publisher on the client node."""
        return self.node.create_publisher(msg_type, topic, qos)

    def wait_for_topic(self, topic: str, timeout: float = 20.0) -> bool:
        """Wait until ``topic`` has a publisher in the graph."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.node.count_publishers(topic) > 0:
                return True
            time.sleep(0.05)
        return False

    # ------------------------------------------------------------------ services
    def _client(self, srv_type: Any, name: str) -> Any:
        key = (srv_type.__name__, name)
        if key not in self._clients:
            self._clients[key] = self.node.create_client(srv_type, name)
        return self._clients[key]

    def wait_for_service(self, name: str, timeout: float = 20.0, srv_type: Any = None) -> bool:
        """Wait until service ``name`` is available.  ``srv_type`` defaults to the rcl
        parameter service type its name ends with (``.../get_parameters`` -> GetParameters)."""
        if srv_type is None:
            from rcl_interfaces import srv

            kinds = {
                "get_parameters": srv.GetParameters,
                "set_parameters": srv.SetParameters,
                "list_parameters": srv.ListParameters,
                "describe_parameters": srv.DescribeParameters,
                "get_parameter_types": srv.GetParameterTypes,
                "set_parameters_atomically": srv.SetParametersAtomically,
            }
            srv_type = kinds.get(name.rsplit("/", 1)[-1])
            if srv_type is None:
                raise ValueError(f"give srv_type for service {name}")
        return self._client(srv_type, name).wait_for_service(timeout_sec=timeout)

    def call(self, srv_type: Any, name: str, request: Any, timeout: float = 10.0) -> Any:
        """Call a service and return the response (TimeoutError on no answer)."""
        client = self._client(srv_type, name)
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f"service {name} not available")
        future = client.call_async(request)
        done = threading.Event()
        future.add_done_callback(lambda _f: done.set())
        if not done.wait(timeout):
            raise TimeoutError(f"service {name} did not answer within {timeout} s")
        return future.result()

    def set_parameters(
        self, node: str, values: Mapping[str, Any], timeout: float = 10.0
    ) -> list[tuple[bool, str]]:
        """``ros2 param set`` for each value (one SetParameters call): [(successful, reason)]."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        request = SetParameters.Request()
        request.parameters = [Parameter(n, value=v).to_parameter_msg() for n, v in values.items()]
        response = self.call(SetParameters, f"{node}/set_parameters", request, timeout)
        return [(r.successful, r.reason) for r in response.results]

    def get_parameters(
        self, node: str, names: Iterable[str], timeout: float = 10.0
    ) -> dict[str, Any]:
        """``ros2 param get``: {name: value} (None for an undeclared name)."""
        from rcl_interfaces.msg import ParameterType
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        names = list(names)
        response = self.call(
            GetParameters, f"{node}/get_parameters", GetParameters.Request(names=names), timeout
        )
        out = {}
        for n, v in zip(names, response.values, strict=True):
            out[n] = (
                None
                if v.type == ParameterType.PARAMETER_NOT_SET
                else _plain(parameter_value_to_python(v))
            )
        return out

    def list_parameters(self, node: str, timeout: float = 10.0) -> list[str]:
        """``ros2 param list``: the declared parameter names, sorted."""
        from rcl_interfaces.srv import ListParameters

        response = self.call(
            ListParameters, f"{node}/list_parameters", ListParameters.Request(), timeout
        )
        return sorted(response.result.names)

    def describe_parameters(
        self, node: str, names: Iterable[str], timeout: float = 10.0
    ) -> dict[str, Any]:
        """``ros2 param describe``: {name: ParameterDescriptor}."""
        from rcl_interfaces.srv import DescribeParameters

        names = list(names)
        response = self.call(
            DescribeParameters,
            f"{node}/describe_parameters",
            DescribeParameters.Request(names=names),
            timeout,
        )
        return dict(zip(names, response.descriptors, strict=True))

    def dump_parameters(self, node: str, timeout: float = 10.0) -> str:
        """``ros2 param dump``: YAML ``{node: {ros__parameters: {...}}}`` of every parameter."""
        import yaml

        names = self.list_parameters(node, timeout)
        values = self.get_parameters(node, names, timeout)
        key = node if node.startswith("/") else "/" + node
        return yaml.safe_dump(
            {key: {"ros__parameters": values}}, default_flow_style=None, sort_keys=True
        )


def _plain(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return list(value)
    return value


class FakeArm:
    """In-process kinematic arm: q <- q + dt v on each tick of a wall-clock timer.

    Runs on its own :class:`RosClient` (own context and executor thread, so a busy test client
    cannot starve it).  Subscribes the planner's COMMAND_TOPIC (velocities in ``joint_names``
    order) and publishes JOINT_STATES_TOPIC (sensor-data QoS, stamped with the wall clock) at
    ``rate`` Hz, the joints listed in ``order`` (a permutation of joint_names, optionally with
    the names of ``extra_joints``; default: reversed, to exercise the mapping by name; extra
    joints not in ``order`` come last).  Context manager; :meth:`close`.

    Args:
        env: environment of the graph (ROS_DOMAIN_ID); q0: start pose [rad] (7,); rate:
        publish rate [Hz]; joint_names: the planner's joint names; order: published order;
        command_timeout: a command moves the arm for at most this long after it arrived [s];
        extra_joints: {name: position [rad or m]} of joints that are not the planner's (a
        gripper, as joint_state_broadcaster publishes every joint), published unchanged;
        history: how many published poses :attr:`published` keeps.

    Attributes:
        q: current joint angles [rad] (7,) in joint_names order; commands: number received;
        paused: while True no joint state is published (the arm keeps integrating);
        readings: {joint index: reading [rad]} published instead of the true angles of those
        joints while set (a faulty encoder: the arm's own writer sends it, in order with its
        true states); reading_since: perf_counter time of the first state published with the
        current ``readings`` (None before);
        published: the joint angles [rad] (7,) of the last ``history`` joint states sent (read
        it with :meth:`published_poses`).
    """

    def __init__(
        self,
        env: Mapping[str, str],
        q0: Sequence[float],
        rate: float = 500.0,
        joint_names: Sequence[str] | None = None,
        order: Sequence[str] | None = None,
        command_timeout: float = 0.02,
        extra_joints: Mapping[str, float] | None = None,
        history: int = 2000,
    ) -> None:
        from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
        from sensor_msgs.msg import JointState
        from trajectory_msgs.msg import JointTrajectoryPoint

        from .core.kinematics import JOINT_NAMES
        from .interfaces import COMMAND_TOPIC, JOINT_STATES_TOPIC

        self.joint_names = list(joint_names or JOINT_NAMES)
        self.extra_joints = {str(k): float(v) for k, v in (extra_joints or {}).items()}
        self.order = list(order or reversed(self.joint_names))
        self.order += [n for n in self.extra_joints if n not in self.order]
        # index into q, or -1 for an extra joint
        self._perm = [
            self.joint_names.index(n) if n in self.joint_names else -1 for n in self.order
        ]
        self.q = [float(v) for v in q0]
        self.v = [0.0] * len(self.q)
        self.commands = 0
        self.paused = False
        self._readings: dict[int, float] = {}
        self.reading_since: float | None = None
        self.published: collections.deque[list[float]] = collections.deque(maxlen=int(history))
        self._lock = threading.Lock()
        self._JointState = JointState
        self.client = RosClient(env, name="fake_arm")
        self.node = self.client.node
        self._pub = self.node.create_publisher(
            JointState, JOINT_STATES_TOPIC, qos_profile_sensor_data
        )
        self.node.create_subscription(
            JointTrajectoryPoint,
            COMMAND_TOPIC,
            self._on_command,
            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE),
        )
        self.command_timeout = float(command_timeout)
        self._last = self._t_cmd = time.perf_counter()
        self.node.create_timer(1.0 / rate, self._on_tick)

    def close(self) -> None:
        """Stop the arm's node."""
        self.client.close()

    def __enter__(self) -> FakeArm:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _on_command(self, msg: Any) -> None:
        if len(msg.velocities) == len(self.q) and all(math.isfinite(v) for v in msg.velocities):
            with self._lock:
                self._integrate(time.perf_counter())
                self.v = list(msg.velocities)
                self._t_cmd = time.perf_counter()
                self.commands += 1

    def _integrate(self, now: float) -> None:
        """q += v over [last, now], the command counting only until command_timeout after it
        arrived (then the arm holds, as a real velocity interface does)."""
        dt = max(0.0, min(now, self._t_cmd + self.command_timeout) - self._last)
        self._last = now
        if dt > 0.0:
            self.q = [q + dt * v for q, v in zip(self.q, self.v, strict=True)]

    def _on_tick(self) -> None:
        with self._lock:
            self._integrate(time.perf_counter())
            q, v = list(self.q), list(self.v)
            readings = self._readings
        if self.paused:
            return
        if readings:
            for joint, reading in readings.items():
                q[joint] = reading
        msg = self._JointState()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.name = self.order
        msg.position = [
            q[i] if i >= 0 else self.extra_joints[n]
            for i, n in zip(self._perm, self.order, strict=True)
        ]
        msg.velocity = [v[i] if i >= 0 else 0.0 for i in self._perm]
        sent = time.perf_counter()
        self._pub.publish(msg)
        with self._lock:
            self.published.append(q)
            if readings and readings is self._readings and self.reading_since is None:
                self.reading_since = sent

    @property
    def readings(self) -> dict[int, float]:
        """The joint readings published instead of the true angles (a copy)."""
        with self._lock:
            return dict(self._readings)

    @readings.setter
    def readings(self, value: Mapping[int, float]) -> None:
        with self._lock:
            self._readings = {int(k): float(v) for k, v in value.items()}
            self.reading_since = None

    def published_poses(self) -> np.ndarray:
        """The joint angles [rad] of the last published joint states, oldest first (n, 7)."""
        with self._lock:
            return np.array(self.published, dtype=float).reshape(-1, len(self.q))


@dataclass
class PlannerGraph:
    """What :func:`planner_on_fake_arm` yields: the planner process, the client, the arm and
    the client's status queue (subscribed before the arm moved)."""

    planner: NodeProcess
    ros: RosClient
    arm: FakeArm
    status: MessageQueue


@contextlib.contextmanager
def planner_on_fake_arm(
    params: Mapping[str, Any] | None = None,
    *,
    env: Mapping[str, str] | None = None,
    log_path: str | Path | None = None,
    q0: Sequence[float] | None = None,
    arm_rate: float = 500.0,
    order: Sequence[str] | None = None,
    timeout: float = 30.0,
    extra_joints: Mapping[str, float] | None = None,
) -> Iterator[PlannerGraph]:
    """A planner subprocess driving a :class:`FakeArm` on one isolated graph, yielded once it
    tracks (a status with planner time > 1 s and a FOZNN command); everything is stopped on
    exit (``order`` and ``extra_joints`` go to the :class:`FakeArm`).  RuntimeError (with the
    planner's output) when it does not track within ``timeout`` [s]."""
    from std_msgs.msg import Float64MultiArray

    from .core.robot import RIZON4
    from .core.status import Status
    from .interfaces import PLANNER_NODE, STATUS_TOPIC

    env = isolated_env() if env is None else dict(env)
    planner = start_planner(params, env=env, log_path=log_path)
    ros = RosClient(env)
    arm = None
    try:
        if not ros.wait_for_service(f"/{PLANNER_NODE}/list_parameters", timeout):
            raise RuntimeError("the planner offers no parameter services:\n" + planner.output())
        # a deep reader: one status a tick, read by a test process that a loaded machine stalls
        status = ros.subscribe(STATUS_TOPIC, Float64MultiArray, qos=1000)
        arm = FakeArm(
            env,
            q0 if q0 is not None else RIZON4.initial_pose,
            rate=arm_rate,
            order=order,
            extra_joints=extra_joints,
        )
        try:
            status.wait_for(
                lambda m: m.data[Status.T] > 1.0 and m.data[Status.COMMANDED] == 1.0, timeout
            )
        except TimeoutError:
            last = status.latest()
            raise RuntimeError(
                f"the planner is not tracking: last status {last and list(last.data)}\n"
                + planner.output()[-3000:]
            ) from None
        yield PlannerGraph(planner, ros, arm, status)
    finally:
        if arm is not None:
            arm.close()
        ros.close()
        planner.stop()


def python_json(
    code: str,
    *args: str,
    env: Mapping[str, str] | None = None,
    cwd: str | Path | None = None,
    timeout: float = 60.0,
) -> Any:
    """Run ``code`` with this Python in a process of its own (``python -c code args``; ``env``
    None: this one's) and return the JSON value on the last line of its output, for what
    must not run in the calling process (another rclpy context, a fresh numba dispatcher).
    RuntimeError with the end of its stderr when it exits non-zero."""
    out = subprocess.run(
        [sys.executable, "-c", code, *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=None if env is None else dict(env),
        cwd=cwd,
    )
    if out.returncode != 0:
        raise RuntimeError(f"exit {out.returncode}:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def wait_until(predicate: Callable[[], bool], timeout: float, interval: float = 0.05) -> bool:
    """Poll ``predicate()`` every ``interval`` [s] until it holds or ``timeout`` [s] of wall time
    passed; returns its last value (for conditions no ROS executor has to spin for)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(interval)
    return predicate()


#: planner parameters of a small, slow clover that never finishes (3 cm, 4 s a cycle,
#: path_cycles 0): a planner that keeps commanding while a test feeds it bad input
ENDLESS_CLOVER: dict[str, Any] = {"path_period": 4.0, "path_size": 0.03, "path_cycles": 0}


def joint_state(
    now: Any, q: Sequence[float], names: Sequence[str] | None = None, stamp_offset: float = 0.0
) -> Any:
    """A ``sensor_msgs/JointState`` at rest, as a test publishes it in place of an arm:
    positions ``q`` [rad] (n,), zero velocities (n,), the joint ``names`` (default the Rizon's
    joint1..joint7), stamped ``now`` (an rclpy Time) + ``stamp_offset`` [s]."""
    from sensor_msgs.msg import JointState

    from .core.robot import RIZON4

    msg = JointState()
    stamp_ns = now.nanoseconds + round(stamp_offset * 1e9)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.name = list(names or RIZON4.joint_names)
    msg.position = [float(v) for v in q]
    msg.velocity = [0.0] * len(msg.position)
    return msg


def assert_fake_arm_tracks(error: ArrayLike) -> None:
    """AssertionError unless the tracking errors [m] (k,) of a planner driving the
    :class:`FakeArm` are finite, of median < 2 mm and 95th percentile < 1 cm.

    A wall-clock arm in the test process on a shared 2-core machine: latency and jitter give
    mm, not um, and a stall of the test process holds the arm (``command_timeout``) while the
    path runs on: measured under load, one tick 4.6 cm off with the median at 0.3 mm.  So a
    quantile, not the max; a planner that maps joints wrongly or does not track is off by
    centimetres on most ticks."""
    error = np.asarray(error, dtype=float)
    assert error.size > 0 and np.isfinite(error).all(), error
    median, p95 = float(np.median(error)), float(np.percentile(error, 95))
    assert median < 2e-3 and p95 < 1e-2, f"median {median:.3g} m, p95 {p95:.3g} m"


__all__ += ["ENDLESS_CLOVER", "assert_fake_arm_tracks", "joint_state", "python_json", "wait_until"]
