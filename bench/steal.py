# SPDX-License-Identifier: Apache-2.0
"""Hypervisor steal time during a benchmark run: the CPU time the host gave to others.

On a shared virtual machine the host takes a virtual CPU away now and then (``steal`` in
``/proc/stat``, Linux); a process that should have run in that time runs later, whatever it
is.  :class:`StealSampler` reads the counters every ``period`` seconds in a thread of its own
(about 20 us a read) and says how much was stolen over the run and whether a given interval
of wall time overlapped a window with steal, so that a latency tail can be set beside it::

    with StealSampler() as steal:
        ...                                    # the run
    print(steal.summary())
    slow_with_steal = sum(steal.stolen_between(t0, t1) for t0, t1 in slow_intervals)

The kernel keeps the counters in USER_HZ ticks (10 ms): a window shows steal once 10 ms of it
have accumulated on a CPU, so a window is counted with steal when its counter moved, and an
interval is matched against the windows within one period of it on either side.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from types import TracebackType

_STAT = Path("/proc/stat")
_STEAL = 7  # the eighth number of a ``cpu`` line: steal (user, nice, system, idle, iowait,
# irq, softirq, steal, guest, guest_nice; guest time is counted in user as well)


def read_counters(text: str | None = None) -> tuple[int, int] | None:
    """(steal, total) [USER_HZ ticks] of all CPUs from ``/proc/stat`` (or ``text``); None where
    there is no such file (not Linux) or no steal field (an old kernel)."""
    try:
        text = _STAT.read_text() if text is None else text
    except OSError:
        return None
    for line in text.splitlines():
        if line.startswith("cpu "):
            values = [int(v) for v in line.split()[1:9]]
            return (values[_STEAL], sum(values)) if len(values) > _STEAL else None
    return None


class StealSampler:
    """Samples :func:`read_counters` every ``period`` [s] while entered (see the module)."""

    def __init__(self, period: float = 0.02) -> None:
        self.period = period
        # (wall time at the end of the window [s, time.time()], steal ticks in it, all ticks)
        self.windows: list[tuple[float, int, int]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="steal-sampler", daemon=True)
        self.available = read_counters() is not None

    def __enter__(self) -> StealSampler:
        if self.available:
            self._thread.start()
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def _run(self) -> None:
        last = read_counters()
        while last is not None and not self._stop.wait(self.period):
            now = read_counters()
            if now is None:
                return
            self.windows.append((time.time(), now[0] - last[0], now[1] - last[1]))
            last = now

    def share(self) -> float:
        """Stolen CPU time over the run / all CPU time (0 without samples)."""
        steal = sum(w[1] for w in self.windows)
        total = sum(w[2] for w in self.windows)
        return steal / total if total > 0 else 0.0

    def windows_with_steal(self) -> float:
        """The share of the windows in which steal was counted (0 without samples)."""
        return sum(w[1] > 0 for w in self.windows) / len(self.windows) if self.windows else 0.0

    def stolen_between(self, t0: float, t1: float) -> bool:
        """Whether a window within one period of [t0, t1] (wall time [s]) counted steal."""
        lo, hi = t0 - self.period, t1 + 2.0 * self.period  # a window ends after what it saw
        return any(steal > 0 and lo <= end <= hi for end, steal, _ in self.windows)

    def summary(self) -> str:
        """One line: the stolen share and the share of windows with steal."""
        if not self.available:
            return "hypervisor steal: not measured (no /proc/stat steal counter)"
        return (
            f"hypervisor steal during the run: {100.0 * self.share():.1f} % of the CPU time, "
            f"counted in {100.0 * self.windows_with_steal():.0f} % of the "
            f"{len(self.windows)} windows of {1e3 * self.period:.0f} ms (/proc/stat)"
        )
