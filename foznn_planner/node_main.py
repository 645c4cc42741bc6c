# SPDX-License-Identifier: Apache-2.0
"""The start of a node's console script, shared by ``planner`` and ``sim_bridge``.

Both ``main`` functions do the same before they build their node: check the ROS arguments
(:func:`check_start_arguments`), then start rclpy without its signal handlers and warn of
params-file sections that match no node of theirs (:func:`init_ros`); once the node is built
and before it spins, :func:`enter_realtime` applies its ``realtime`` and
``garbage_collection`` parameters.  Every problem is one
line on stderr, ``<node>: ...``, and the caller returns
:data:`~foznn_planner.startup.EXIT_BAD_START`.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Sequence
from typing import Any

import rclpy
from rclpy.signals import SignalHandlerOptions

from .params_file import unmatched_params_file_sections
from .realtime import apply_realtime, collect_garbage, quiet_garbage_collector
from .startup import StartupError, check_ros_args

__all__ = ["check_start_arguments", "enter_realtime", "init_ros"]


def check_start_arguments(args: Sequence[str], node_name: str) -> bool:
    """Check the params files, ``-p`` rules and the ROS log directory of ``args``
    (:func:`~foznn_planner.startup.check_ros_args`) before anything starts (rcl would end in a
    traceback and exit 1 from inside ``rclpy.init``).

    Returns:
        True if they are fine; False after printing the problem as one line on stderr.
    """
    try:
        check_ros_args(list(args), node_name)
    except StartupError as err:
        print(f"{node_name}: {err}", file=sys.stderr, flush=True)
        return False
    return True


def init_ros(args: list[str], node_name: str) -> threading.Event | None:
    """``rclpy.init(args)`` with the process's own SIGINT/SIGTERM handlers instead of rclpy's:
    a signal only sets the returned event, so that the caller stops its node in order (last
    command, log) *before* the ROS context goes away.  Then one warning on stderr for each
    params-file section that matches no node called ``node_name`` (rcl ignores it silently).

    Returns:
        The stop event; None after printing, as one line, why rclpy did not start.
    """
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as err:  # RCLError: what the argument checks do not catch, still one line
        print(f"{node_name}: cannot start ROS: {StartupError(str(err))}", file=sys.stderr)
        rclpy.try_shutdown()
        return None
    stop = threading.Event()

    def _on_signal(signum: int, frame: Any) -> None:
        stop.set()

    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    for path, section in unmatched_params_file_sections(list(args), node_name):
        print(
            f"[WARN] {node_name}: params file {path}: section '{section}' matches no node "
            f"named '{node_name}' (ignored)",
            file=sys.stderr,
            flush=True,
        )
    return stop


def enter_realtime(node: Any, values: dict[str, Any]) -> None:
    """Once, after start-up, on the thread that will spin ``node``: ``garbage_collection``
    ("scheduled": collect and freeze what start-up built, automatic collection off, one
    collection a second from a steady-clock timer of the node, so between its callbacks), then
    ``realtime`` (CPU affinity, SCHED_FIFO and the CPU idle latency,
    :func:`~foznn_planner.realtime.apply_realtime`; each outcome logged, a refusal as a
    warning).  The start-up collection comes first because it is long (about 60 ms in a node)
    and must not run at the raised priority.

    Args:
        node: an rclpy Node; values: its parameters by name (``realtime``,
            ``realtime_priority``, ``realtime_cpu``, ``realtime_idle_latency``,
            ``garbage_collection``).
    """
    from rclpy.clock import Clock, ClockType

    logger = node.get_logger()
    if values["garbage_collection"] == "scheduled":
        # first, at the normal priority: the start-up collection takes about 60 ms; under
        # SCHED_FIFO it would starve the middleware's threads pinned beside it, which then
        # hand over the /clock messages of those 60 ms one by one, each a late timer tick
        quiet_garbage_collector()
        node.create_timer(1.0, collect_garbage, clock=Clock(clock_type=ClockType.STEADY_TIME))
    for applied, line in apply_realtime(
        values["realtime"],
        int(values["realtime_priority"]),
        int(values["realtime_cpu"]),
        int(values["realtime_idle_latency"]),
    ):
        if applied:
            logger.info(f"realtime: {line}")
        else:
            logger.warning(f"realtime: {line}")
