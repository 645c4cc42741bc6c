# SPDX-License-Identifier: Apache-2.0
"""Load every core with busy processes, for a bounded time or around a command.

::

    python bench/load_cores.py [--workers N] [--duty F] [--duration S]
    python bench/load_cores.py [--workers N] [--duty F] [--duration S] -- CMD [ARG ...]

Without ``CMD``: ``N`` worker processes (default: one per core, ``os.cpu_count()``) spin for
``--duration`` seconds (default 600, at most 86 400) or until SIGINT / SIGTERM.  With ``CMD``:
the same load runs while ``CMD`` runs; the load stops when ``CMD`` exits (or at the duration,
whichever comes first) and the exit status is ``CMD``'s, so the test suite runs under load with
one line::

    python bench/load_cores.py -- python -m pytest -q

Each worker is busy ``--duty`` of every 10 ms (default 1.0: 100 % of a core; 0.5 leaves
half) and stops by itself at the deadline or as soon as its parent is gone (checked every
10 ms), so even a SIGKILLed ``load_cores.py`` leaves nothing running.  At the end one line on
stderr: workers, wall time [s], CPU time the workers used [s].
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import signal
import subprocess
import sys
import time
from typing import Any

MAX_DURATION = 86_400.0  # s: the hard bound of one run
SLICE = 0.01  # s: the duty-cycle period and the stop-check interval of a worker


def _burn(deadline: float, duty: float, parent: int, cpu: Any, index: int) -> None:
    """Worker: busy ``duty`` of every :data:`SLICE` until ``deadline`` (monotonic, [s]), until
    SIGTERM or until the parent process ``parent`` is gone; stores its CPU time [s] in
    ``cpu[index]``."""
    stopping = {"now": False}

    def _on_term(signum: int, frame: object) -> None:
        stopping["now"] = True

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides
    signal.signal(signal.SIGTERM, _on_term)
    x = 1
    while not stopping["now"] and time.monotonic() < deadline and os.getppid() == parent:
        end = time.perf_counter() + duty * SLICE
        while time.perf_counter() < end:
            for _ in range(200):
                x = (x * 1103515245 + 12345) & 0xFFFFFFFF
        if duty < 1.0:
            time.sleep((1.0 - duty) * SLICE)
    cpu[index] = time.process_time()


def _stop(workers: list[Any]) -> None:
    """Terminate (SIGTERM: each stops within one slice) and reap the workers."""
    for w in workers:
        if w.is_alive():
            w.terminate()
    for w in workers:
        w.join(5.0)
        if w.is_alive():
            w.kill()
            w.join(5.0)


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns ``CMD``'s exit status, or 0."""
    args_in = list(sys.argv[1:] if argv is None else argv)
    command: list[str] = []
    if "--" in args_in:
        cut = args_in.index("--")
        args_in, command = args_in[:cut], args_in[cut + 1 :]
    parser = argparse.ArgumentParser(prog="load_cores.py", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--workers", type=int, default=os.cpu_count() or 1, help="busy processes (cores)"
    )
    parser.add_argument("--duty", type=float, default=1.0, help="busy share of each worker")
    parser.add_argument(
        "--duration", type=float, default=600.0, help=f"seconds, at most {MAX_DURATION:.0f}"
    )
    args = parser.parse_args(args_in)
    if not 1 <= args.workers <= 256:
        parser.error("--workers: 1..256")
    if not 0.0 < args.duty <= 1.0:
        parser.error("--duty: in (0, 1]")
    if not 0.0 < args.duration <= MAX_DURATION:
        parser.error(f"--duration: in (0, {MAX_DURATION:.0f}] s")
    deadline = time.monotonic() + args.duration
    stop = {"now": False}

    def _on_signal(signum: int, frame: object) -> None:
        stop["now"] = True

    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    ctx = mp.get_context("fork")
    cpu = ctx.Array("d", args.workers)
    workers = [
        ctx.Process(target=_burn, args=(deadline, args.duty, os.getpid(), cpu, i), daemon=True)
        for i in range(args.workers)
    ]
    begin = time.monotonic()
    for w in workers:
        w.start()
    print(
        f"load_cores: {args.workers} workers at duty {args.duty:g} for at most "
        f"{args.duration:g} s (pids {' '.join(str(w.pid) for w in workers)})",
        file=sys.stderr,
        flush=True,
    )
    child: subprocess.Popen | None = None
    try:
        if command:
            child = subprocess.Popen(command)
        while not stop["now"] and time.monotonic() < deadline:
            if child is not None and child.poll() is not None:
                break
            time.sleep(0.05)
        if child is not None and stop["now"] and child.poll() is None:
            child.send_signal(signal.SIGINT)
    finally:
        _stop(workers)
        wall = time.monotonic() - begin
        late = child is not None and child.poll() is None
        print(
            f"load_cores: stopped: {args.workers} workers, {wall:.1f} s wall, "
            f"{sum(cpu):.1f} s CPU used by the workers"
            + ("; the command runs on without load" if late else ""),
            file=sys.stderr,
            flush=True,
        )
    return child.wait() if child is not None else 0


if __name__ == "__main__":
    sys.exit(main())
