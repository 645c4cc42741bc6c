# SPDX-License-Identifier: Apache-2.0
"""Run independent experiment specs on all cores, reporting each result as it lands."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import TypeVar

S = TypeVar("S")
R = TypeVar("R")

__all__ = ["run_parallel"]


def run_parallel(
    run: Callable[[S], R],
    specs: Sequence[S],
    jobs: int | None,
    on_done: Callable[[int, R, float], None],
) -> list[R]:
    """``run(spec)`` for every spec on ``jobs`` processes (default: all cores).

    ``run`` must be a picklable module-level function.  ``on_done(count, result, elapsed_s)``
    is called in the parent as each run finishes (for progress output and per-run files).
    Returns the results in the order of ``specs``.
    """
    jobs = jobs or os.cpu_count() or 1
    start = time.perf_counter()
    results: dict[int, R] = {}
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(run, spec): i for i, spec in enumerate(specs)}
        for done, future in enumerate(as_completed(futures), 1):
            result = future.result()
            results[futures[future]] = result
            on_done(done, result, time.perf_counter() - start)
    return [results[i] for i in range(len(specs))]
