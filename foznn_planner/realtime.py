# SPDX-License-Identifier: Apache-2.0
"""Process settings for a real-time loop: CPU affinity, SCHED_FIFO and the garbage collector.

Both nodes call these once, after start-up and before they spin.  Nothing here is fatal: a
system that refuses a setting (no CAP_SYS_NICE, a container's CPU set, a non-Linux OS) leaves
the process as it was, and the refusal comes back as a line for the node's log.

* :func:`apply_realtime` -- ``mode`` "off" (nothing) or "auto": pin the calling thread (the
  executor's) and the process's other threads to one CPU and give the calling thread
  SCHED_FIFO at ``priority`` and the middleware's threads SCHED_FIFO one below (a joint state
  reaches the executor through them), each where permitted, and
  shorten the interpreter's thread switch interval to :data:`SWITCH_INTERVAL_S` (the GIL:
  a thread whose sleep ended waits at most about that long for a thread running Python
  code, instead of the default 5 ms -- the simulator's control thread shares the process
  with its executor and its MCAP writer);
  and, with ``idle_latency_us`` >= 0, ask the kernel's PM QoS for that CPU wake-up latency
  (``/dev/cpu_dma_latency``, held while the process runs): at 0 an idle CPU polls instead of
  halting, so the next tick starts on a CPU that did not sleep (as ``cyclictest`` does);
* :func:`quiet_garbage_collector` -- collect once, freeze what start-up built (``gc.freeze``)
  and turn automatic collection off; the node then calls :func:`collect_garbage` from a slow
  timer, between ticks, so a collection never lands inside a tick.

Both nodes declare the same five parameters, :func:`realtime_parameters` (one definition for
the two parameter tables).  No ROS imports: the functions are tested in-process.
"""

from __future__ import annotations

import gc
import os
import struct
import sys
import threading
import time

from .paramspec import ParamSpec

__all__ = [
    "MIDDLEWARE_THREAD_PREFIXES",
    "REALTIME_MODES",
    "SWITCH_INTERVAL_S",
    "apply_realtime",
    "collect_garbage",
    "quiet_garbage_collector",
    "realtime_parameters",
    "release_idle_latency",
    "request_idle_latency",
]

#: values of the nodes' ``realtime`` parameter
REALTIME_MODES = ("off", "auto")
#: the interpreter's thread switch interval [s] with ``realtime: auto`` (Python's default 5e-3)
SWITCH_INTERVAL_S = 2e-4
#: name prefixes of the middleware's threads that get SCHED_FIFO one below the executor's
#: (Fast DDS, the rmw this package installs, names its receive, event and watchdog threads
#: ``dds.*``)
MIDDLEWARE_THREAD_PREFIXES = ("dds.",)
#: values of the nodes' ``garbage_collection`` parameter
GARBAGE_COLLECTION_MODES = ("scheduled", "automatic")
#: the kernel's PM QoS interface for the CPU wake-up latency (Linux): a request holds while
#: its file stays open, and the kernel honours the smallest one of all processes
CPU_LATENCY_DEVICE = "/dev/cpu_dma_latency"
_LATENCY_REQUEST: list[int] = []  # the open request's file descriptor (this process's life)


def realtime_parameters(cpu_default: int, group: str = "") -> tuple[ParamSpec, ...]:
    """The parameters :func:`~foznn_planner.node_main.enter_realtime` reads, read-only (set at
    start): ``realtime``, ``realtime_priority``, ``realtime_cpu`` (default ``cpu_default``, an
    index into the allowed CPUs), ``realtime_idle_latency`` and ``garbage_collection``;
    ``group``: their docs heading."""
    other = "the simulator's default is the first" if cpu_default < 0 else "the planner's: -1"
    return (
        ParamSpec(
            "realtime",
            "string",
            "off",
            "auto: pin the process's threads to one CPU and run the executor thread "
            "SCHED_FIFO (the middleware's threads one priority below) where the system "
            "permits (a refusal is logged, never fatal), a "
            "0.2 ms interpreter thread switch interval and the CPU idle latency "
            "realtime_idle_latency; off: the default scheduler",
            group=group,
            read_only=True,
            choices=REALTIME_MODES,
        ),
        ParamSpec(
            "realtime_priority",
            "integer",
            80,
            "SCHED_FIFO priority with realtime: auto",
            group=group,
            minimum=1,
            maximum=99,
            read_only=True,
        ),
        ParamSpec(
            "realtime_cpu",
            "integer",
            int(cpu_default),
            "CPU for the executor thread with realtime: auto, an index into the CPUs the "
            f"process may use (0 = the first, -1 = the last; {other})",
            group=group,
            minimum=-1024,
            maximum=1023,
            read_only=True,
        ),
        ParamSpec(
            "realtime_idle_latency",
            "integer",
            0,
            "with realtime: auto, the CPU wake-up latency requested from the kernel "
            f"({CPU_LATENCY_DEVICE}, held while the node runs; needs root, a refusal is "
            "logged): 0 = idle CPUs poll instead of sleeping, so a tick never starts on a CPU "
            "waking up (costs power, and on a VM host CPU time); -1 = no request",
            unit="us",
            group=group,
            minimum=-1,
            maximum=2_000_000_000,
            read_only=True,
        ),
        ParamSpec(
            "garbage_collection",
            "string",
            "scheduled",
            "scheduled: freeze start-up objects, automatic collection off, one collection per "
            "second between callbacks (no collector pause inside a tick); automatic: Python's "
            "default",
            group=group,
            read_only=True,
            choices=GARBAGE_COLLECTION_MODES,
        ),
    )


def _allowed_cpus() -> list[int]:
    if not hasattr(os, "sched_getaffinity"):
        return []
    return sorted(os.sched_getaffinity(0))


def apply_realtime(
    mode: str, priority: int = 80, cpu: int = -1, idle_latency_us: int = -1
) -> list[tuple[bool, str]]:
    """Pin the calling thread to one CPU and schedule it SCHED_FIFO, where the system permits.

    Args:
        mode: "off" (do nothing) or "auto" (try both settings below).
        priority: SCHED_FIFO priority, 1..99.
        cpu: which of the CPUs the process may run on, as a Python index into their sorted
            list: 0 the first, -1 the last (the planner takes the last, the simulator the
            first, so that the two stay apart on a 2-core machine).
        idle_latency_us: the CPU wake-up latency [us] to request (:func:`request_idle_latency`);
            -1: none.

    Returns:
        (applied, line) per setting: whether it took effect, and what was applied or why not
        (empty for "off").

    Raises:
        ValueError: an unknown mode or a priority outside 1..99 (a configuration error, caught
            by the parameter table before this is called).
    """
    if mode not in REALTIME_MODES:
        raise ValueError(f"realtime mode {mode!r} is not one of {REALTIME_MODES}")
    if mode == "off":
        return []
    if not 1 <= int(priority) <= 99:
        raise ValueError(f"realtime priority {priority} is outside 1..99")
    lines: list[tuple[bool, str]] = []
    allowed = _allowed_cpus()
    if not allowed:
        lines.append((False, "CPU affinity: not supported on this system; left as it was"))
    elif not -len(allowed) <= cpu < len(allowed):
        lines.append(
            (
                False,
                f"CPU affinity: no CPU number {cpu} among the {len(allowed)} allowed "
                f"({allowed}); left as it was",
            )
        )
    else:
        target = allowed[cpu]
        try:
            os.sched_setaffinity(0, {target})
            others = _pin_other_threads(target)
            lines.append(
                (
                    True,
                    f"CPU affinity: pinned to CPU {target} (of {allowed}), with the "
                    f"process's {others} other threads",
                )
            )
        except OSError as err:
            lines.append((False, f"CPU affinity: refused ({err.strerror or err}); left as it was"))
    if not hasattr(os, "sched_setscheduler"):
        lines.append((False, "SCHED_FIFO: not supported on this system; default scheduler"))
    else:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
            lines.append((True, f"SCHED_FIFO: priority {int(priority)}"))
            lines.append(_raise_middleware_threads(max(int(priority) - 1, 1)))
        except OSError as err:
            lines.append(
                (
                    False,
                    f"SCHED_FIFO: refused ({err.strerror or err}; needs CAP_SYS_NICE or an "
                    "rtprio limit); default scheduler",
                )
            )
    if int(idle_latency_us) >= 0:
        lines.append(request_idle_latency(int(idle_latency_us)))
    before = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    lines.append(
        (
            True,
            f"thread switch interval: {1e3 * SWITCH_INTERVAL_S:.1f} ms (was "
            f"{1e3 * before:.1f} ms)",
        )
    )
    return lines


def request_idle_latency(microseconds: int) -> tuple[bool, str]:
    """Ask the kernel (PM QoS, :data:`CPU_LATENCY_DEVICE`) to keep every CPU's wake-up latency
    at or below ``microseconds`` [us] while this process runs: the request is this process's
    open file, released when it exits (a second call replaces the first).  At 0 the idle
    governor keeps to its polling state: the CPU spins in the kernel's idle loop until work
    comes, where it would halt (on a VM the host then takes the virtual CPU away and hands it
    back late, and cold).  Returns (applied, line for the log); a system without the device,
    or a user without the permission (root), leaves the CPUs as they were.

    Measured (2-core VM, cpuidle driver haltpoll, ``Planner.step`` paced at 1 kHz on a kinematic
    plant, alternating runs): p99 136-155 us without the request and 75-88 us with 0, median
    40-57 us against 20-42 us; back to back (no idle between ticks) 17-24 us either way.
    """
    value = struct.pack("i", int(microseconds))
    try:
        if _LATENCY_REQUEST:
            os.write(_LATENCY_REQUEST[0], value)
        else:
            fd = os.open(CPU_LATENCY_DEVICE, os.O_WRONLY | os.O_CLOEXEC)
            try:
                os.write(fd, value)
            except OSError:
                os.close(fd)
                raise
            _LATENCY_REQUEST.append(fd)
    except OSError as err:
        return (
            False,
            f"CPU idle latency: {CPU_LATENCY_DEVICE} refused ({err.strerror or err}; needs root "
            "and Linux PM QoS); CPUs left as they were",
        )
    return (
        True,
        f"CPU idle latency: {int(microseconds)} us requested from {CPU_LATENCY_DEVICE} (held "
        "while this process runs" + ("; idle CPUs poll)" if microseconds == 0 else ")"),
    )


def release_idle_latency() -> None:
    """Withdraw this process's :func:`request_idle_latency` (close its file), if it holds one."""
    while _LATENCY_REQUEST:
        os.close(_LATENCY_REQUEST.pop())


def _pin_other_threads(cpu: int) -> int:
    """Pin the process's other threads (the middleware's, the node's helpers, those started
    before) to ``cpu`` too; returns how many took it (Linux: ``/proc/self/task``; 0 elsewhere).

    Measured with both nodes on ``realtime: auto`` (`bench/realtime_loop.py`, two runs each,
    alternating): with only the executor thread pinned the planner missed 13-84 deadlines in
    16 000 ticks and 98.8-98.9 % of the bridge's state periods were on time; with every thread
    of each process on its node's CPU, 1 and 1 and 99.4-99.8 %.  The likely reason (not
    measured thread by thread): a helper that floats onto the other node's CPU waits there
    behind that node's SCHED_FIFO thread, and a thread handing it the GIL waits with it; on
    the node's own CPU it runs while the node's thread waits, as a helper should.
    """
    try:
        tasks = os.listdir("/proc/self/task")
    except OSError:
        return 0
    own, pinned = threading.get_native_id(), 0
    for name in tasks:
        tid = int(name)
        if tid == own:
            continue
        try:
            os.sched_setaffinity(tid, {cpu})
            pinned += 1
        except OSError:  # (a thread that ended meanwhile)
            pass
    return pinned


def _raise_middleware_threads(priority: int) -> tuple[bool, str]:
    """SCHED_FIFO at ``priority`` for the process's middleware threads
    (:data:`MIDDLEWARE_THREAD_PREFIXES`), the others left as they are; the line for the log.

    A joint state reaches the executor through the middleware's receive thread.  Left at the
    default scheduler, in the closed loop the states came in bursts, several ms late at once,
    and those bursts were the loop's latency tail; most likely the thread waited behind other
    tasks of its CPU (not traced task by task).  With the ``dds.*`` threads at the
    executor's priority - 1, state -> command p99 0.50-0.53 ms against 0.67-0.72 ms
    (`bench/realtime_loop.py`, three runs each, alternating).  One below the executor, so
    that they never preempt a tick.  The Python helper threads (the command watchdog, the
    run log's writer) keep the default scheduler: a long write must not hold a real-time
    priority.
    """
    try:
        tasks = os.listdir("/proc/self/task")
    except OSError:
        return (False, "middleware threads: not found (no /proc/self/task); left as they were")
    raised, refused = 0, ""
    for name in tasks:
        try:
            with open(f"/proc/self/task/{name}/comm") as f:
                comm = f.read().strip()
            if comm.startswith(MIDDLEWARE_THREAD_PREFIXES):
                os.sched_setscheduler(int(name), os.SCHED_FIFO, os.sched_param(priority))
                raised += 1
        except OSError as err:  # (a thread that ended meanwhile, or a refusal)
            refused = refused or (err.strerror or str(err))
    if refused and not raised:
        return (False, f"middleware threads: SCHED_FIFO refused ({refused}); left as they were")
    return (raised > 0, f"middleware threads: {raised} at SCHED_FIFO priority {priority}")


def quiet_garbage_collector() -> None:
    """Collect once, move every object start-up built to the permanent generation
    (``gc.freeze``) and switch automatic collection off: from here on only
    :func:`collect_garbage` collects, at a time the caller picks."""
    gc.collect()
    gc.freeze()
    gc.disable()


def collect_garbage() -> float:
    """One full collection of what was built since the freeze; returns its duration [s].
    Reference counting frees everything acyclic at once; this reclaims cycles."""
    t0 = time.perf_counter()
    gc.collect()
    return time.perf_counter() - t0
