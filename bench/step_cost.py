# SPDX-License-Identifier: Apache-2.0
"""Cost of one fixed-step ZNN solver step (PTC-NT-FOZNN, exact discretisation).

Problems: the paper's 7-dimensional example (n=2, m=1, l=4) and a 24-dimensional robot-sized
TVQP (7 variables, 3 equalities, 14 inequalities).  Each is timed with its own data callbacks,
then tabulated (data precomputed per tick) so that the solver's own cost shows, with the
compiled kernel (numba) and with the pure numpy path.  Then the numpy path's parts are timed
alone.  Prints median and p99 in microseconds.

    python bench/step_cost.py [--steps 20000] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

from foznn_planner.core import _kernels
from foznn_planner.core.examples import PaperExample, RandomTVQP
from foznn_planner.core.kkt import KKTWorkspace
from foznn_planner.core.problem import TVQP, QPData
from foznn_planner.core.schemes import SchemeParameters
from foznn_planner.core.solver import SolverConfig, ZNNSolver

RATE = 1000.0


class Tabulated(TVQP):
    """A problem whose data and rates at the tick times are precomputed (lookups only)."""

    def __init__(self, problem: TVQP, steps: int, h: float) -> None:
        self.n, self.m, self.l = problem.n, problem.m, problem.l
        self._h = h
        self._data = [problem.data(k * h) for k in range(steps + 2)]
        self._rates = [problem.rates(k * h, np.zeros(problem.n)) for k in range(steps + 2)]

    def _index(self, t: float) -> int:
        return int(round(t / self._h))

    def data(self, t: float) -> QPData:
        return self._data[self._index(t)]

    def rates(self, t: float, y: np.ndarray) -> QPData:
        return self._rates[self._index(t)]


def time_steps(problem: TVQP, steps: int, warmup: int = 1000, use_jit: bool = True) -> np.ndarray:
    """Per-step wall times [us] of ZNNSolver.step at 1 kHz (after ``warmup`` steps)."""
    h = 1.0 / RATE
    solver = ZNNSolver(problem, SolverConfig(params=SchemeParameters(alpha=0.5)), use_jit=use_jit)
    for _ in range(warmup):
        solver.step(h)
    out = np.empty(steps)
    clock = time.perf_counter_ns
    for k in range(steps):
        t0 = clock()
        solver.step(h)
        out[k] = clock() - t0
    return out / 1e3


def time_call(fn, repeat: int = 20000) -> np.ndarray:
    out = np.empty(repeat)
    clock = time.perf_counter_ns
    for k in range(repeat):
        t0 = clock()
        fn()
        out[k] = clock() - t0
    return out / 1e3


def parts(problem: TVQP) -> dict[str, np.ndarray]:
    """Time the pieces of one step alone on representative data."""
    solver = ZNNSolver(problem, SolverConfig(params=SchemeParameters(alpha=0.5)), use_jit=False)
    for _ in range(1500):
        solver.step(1e-3)
    z, t = solver.z.copy(), solver.t
    data, rates = problem.data(t), problem.rates(t, z[: problem.n])
    ws = KKTWorkspace(problem.n, problem.m, problem.l)
    ws.evaluate(z, data, 1e-6, rates)
    rhs = np.random.default_rng(0).normal(size=ws.dim)
    eps = ws.eps.copy()
    return {
        "scheme.flow (ptc)": time_call(lambda: solver.scheme.flow(eps, t, t + 1e-3)),
        "KKT evaluate (eps, P)": time_call(lambda: ws.evaluate(z, data, 1e-6)),
        "KKT evaluate_rates (Qz+rho)": time_call(lambda: ws.evaluate_rates(z, rates)),
        "np.linalg.solve P": time_call(lambda: np.linalg.solve(ws.P, rhs)),
        "problem.data + rates": time_call(lambda: (problem.data(t), problem.rates(t, z))),
    }


def _row(problem: str, what: str, us: np.ndarray) -> dict:
    return {
        "problem": problem,
        "what": what,
        "median_us": float(np.median(us)),
        "p99_us": float(np.percentile(us, 99)),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--json", default=None, help="also write the figures here")
    args = parser.parse_args()
    problems = {
        "paper example (dim 7)": PaperExample(),
        "robot-sized (dim 24: n=7, m=3, l=14)": RandomTVQP(7, 3, 14, seed=1),
    }
    print(
        f"machine: {platform.processor() or platform.machine()}, python "
        f"{platform.python_version()}, numpy {np.__version__}; {args.steps} steps at 1 kHz"
    )
    rows = []
    for name, problem in problems.items():
        tab = Tabulated(problem, args.steps + 1000, 1.0 / RATE)
        runs = [
            ("with data callbacks", problem, True),
            ("solver only (tabulated)", tab, True),
            ("solver only, pure numpy path", tab, False),
        ]
        for kind, prob, jit in runs:
            if jit and not _kernels.AVAILABLE:
                kind += " (numba missing: numpy path)"
            us = time_steps(prob, args.steps, use_jit=jit)
            rows.append(_row(name, f"step, {kind}", us))
        for part, us in parts(problem).items():
            rows.append(_row(name, f"  numpy part: {part}", us))
    width = max(len(r["what"]) for r in rows)
    current = None
    for r in rows:
        if r["problem"] != current:
            current = r["problem"]
            print(f"\n{current}\n{'':{width}s}  median [us]   p99 [us]")
        print(f"{r['what']:{width}s}  {r['median_us']:10.1f} {r['p99_us']:10.1f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
