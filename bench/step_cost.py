# SPDX-License-Identifier: Apache-2.0
"""Cost of one fixed-step ZNN solver step (PTC-NT-FOZNN, exact discretisation).

Problems: the paper's 7-dimensional example (n=2, m=1, l=4), a 24-dimensional robot-sized
random TVQP (7 variables, 3 equalities, 14 inequalities, dense Omega and C) and eq. 21 itself
(CyclicMotionTVQP on the Rizon, clover, closed loop with an ideal plant), which declares the
"box" structure (Omega = I, C = [I; -I]).  The first two are timed with their own data
callbacks, then tabulated (data precomputed per tick) so that the solver's own cost shows, with
the compiled kernel (numba) and with the pure numpy path; then the numpy path's parts alone.
Eq. 21 is timed with the dense and with the structured compiled step, per solver step and per
whole tick (set_measurement + step), and tabulated; then each part of both steps alone.  Last,
the same tick on the time-scaled problem (TimeScaledTVQP, the planner's default problem) and a
whole Planner.step with the default configuration (time scaling, 1 kHz clover, kinematic plant),
in wall time and in the thread's CPU time (robust on a shared machine), and paced at one
tick per millisecond (sleeping between ticks, as the node's timer does), and paced again with
the CPU idle-latency request of the nodes' ``realtime_idle_latency`` (0 us) held where the
system permits it (root): idle CPUs poll between the ticks.
Prints median and p99 in microseconds.

    python bench/step_cost.py [--steps 20000] [--warmup 1000] [--repeat 20000] [--json OUT.json]

``--warmup`` and ``--repeat`` (the untimed steps before each timed run, the calls each part
is timed over) shorten a smoke run (the test suite's); the defaults are the benchmark's.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from collections.abc import Callable

import numpy as np

from foznn_planner.core import _kernels
from foznn_planner.core.cyclic_motion import CyclicMotionTVQP
from foznn_planner.core.examples import PaperExample, RandomTVQP
from foznn_planner.core.kinematics import ROS_INITIAL_POSE, ArmKinematics
from foznn_planner.core.kkt import KKTWorkspace
from foznn_planner.core.paths import CloverPath
from foznn_planner.core.planner import Planner
from foznn_planner.core.plant import KinematicPlant
from foznn_planner.core.problem import TVQP, QPData
from foznn_planner.core.reference import reference_state
from foznn_planner.core.schemes import SchemeParameters
from foznn_planner.core.solver import SolverConfig, ZNNSolver
from foznn_planner.core.time_scaling import TimeScaledTVQP
from foznn_planner.parameters import planner_config

RATE = 1000.0
#: untimed steps before each timed run and calls each part is timed over (--warmup, --repeat)
WARMUP, REPEAT = 1000, 20000


class Tabulated(TVQP):
    """A problem whose data and rates at the tick times are precomputed (lookups only); it
    keeps the problem's declared structure."""

    def __init__(self, problem: TVQP, steps: int, h: float) -> None:
        self.n, self.m, self.l = problem.n, problem.m, problem.l
        self.structure = getattr(problem, "structure", None)
        self._h = h
        self._data = [problem.data(k * h) for k in range(steps + 2)]
        self._rates = [problem.rates(k * h, np.zeros(problem.n)) for k in range(steps + 2)]

    def _index(self, t: float) -> int:
        return int(round(t / self._h))

    def data(self, t: float) -> QPData:
        return self._data[self._index(t)]

    def rates(self, t: float, y: np.ndarray) -> QPData:
        return self._rates[self._index(t)]


def time_steps(
    problem: TVQP, steps: int, warmup: int | None = None, use_jit: bool = True, z0=None
) -> np.ndarray:
    """Per-step wall times [us] of ZNNSolver.step at 1 kHz (after ``warmup`` steps, default
    :data:`WARMUP`), from z0 (default zeros)."""
    warmup = WARMUP if warmup is None else warmup
    h = 1.0 / RATE
    solver = ZNNSolver(problem, SolverConfig(params=SchemeParameters(alpha=0.5)), use_jit=use_jit)
    if z0 is not None:
        solver.reset(0.0, z0)
    for _ in range(warmup):
        solver.step(h)
    out = np.empty(steps)
    clock = time.perf_counter_ns
    for k in range(steps):
        t0 = clock()
        solver.step(h)
        out[k] = clock() - t0
    return out / 1e3


def time_call(fn, repeat: int | None = None) -> np.ndarray:
    repeat = REPEAT if repeat is None else repeat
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


def _clover(structure: str | None, compiled_step: bool = True) -> CyclicMotionTVQP:
    """Eq. 21 on the Rizon tracking the clover, with the given declared structure
    (``compiled_step=False``: the solver's separate data / box_step / rates calls)."""
    kin = ArmKinematics()
    theta0 = np.array(ROS_INITIAL_POSE)
    path = CloverPath(kin.evaluate(theta0).position, size=0.10, period=10.0)
    problem = CyclicMotionTVQP.from_path(kin, path, theta0, compiled_step=compiled_step)
    problem.structure = structure  # the instance attribute overrides the class's "box"
    problem.set_measurement(0.0, theta0, np.zeros(7))
    return problem


def _clover_solver(problem: CyclicMotionTVQP) -> ZNNSolver:
    solver = ZNNSolver(problem, SolverConfig(params=SchemeParameters(alpha=0.5)))
    solver.reset(0.0, reference_state(problem.data(0.0)))
    return solver


class Recorded(TVQP):
    """Eq. 21's data and rates as a closed loop asked for them, replayed by tick index (the
    solver replaying them follows the same trajectory, so this is its own cost on eq. 21)."""

    def __init__(self, structure: str | None, steps: int, h: float) -> None:
        problem = _clover("box")
        solver = _clover_solver(problem)
        self.n, self.m, self.l = problem.n, problem.m, problem.l
        self.structure = structure
        self._h = h
        self._data = {0: problem.data(0.0)}
        self._rates = {0: problem.rates(0.0, solver.y)}
        theta = np.array(ROS_INITIAL_POSE)
        for k in range(1, steps + 1):
            y = solver.y.copy()
            theta = theta + h * y
            problem.set_measurement(solver.t + h, theta, y)
            solver.step(h)
            self._data[k] = problem.data(solver.t)
            self._rates[k] = problem.rates(solver.t, solver.y)

    def data(self, t: float) -> QPData:
        return self._data[int(round(t / self._h))]

    def rates(self, t: float, y: np.ndarray) -> QPData:
        return self._rates[int(round(t / self._h))]


def time_clover(
    structure: str | None, steps: int, warmup: int | None = None, compiled_step: bool = True
) -> dict[str, np.ndarray]:
    """Closed loop on eq. 21 (ideal plant theta += h y): per-tick wall times [us] of the solver
    step alone and of the whole tick (set_measurement + step), after ``warmup`` ticks (default
    :data:`WARMUP`)."""
    warmup = WARMUP if warmup is None else warmup
    h = 1.0 / RATE
    problem = _clover(structure, compiled_step)
    solver = _clover_solver(problem)
    theta = np.array(ROS_INITIAL_POSE)
    step_us, tick_us = np.empty(steps), np.empty(steps)
    clock = time.perf_counter_ns
    for k in range(warmup + steps):
        y = solver.y.copy()
        theta = theta + h * y
        t0 = clock()
        problem.set_measurement(solver.t + h, theta, y)
        t1 = clock()
        solver.step(h)
        t2 = clock()
        if k >= warmup:
            step_us[k - warmup], tick_us[k - warmup] = (t2 - t1) / 1e3, (t2 - t0) / 1e3
    return {"step": step_us, "tick": tick_us}


def time_clover_scaled(steps: int, warmup: int | None = None) -> np.ndarray:
    """The time-scaled problem on the clover in closed loop (ideal plant, the phase integrated
    from the applied s_dot as the planner does): per-tick wall times [us] of set_measurement +
    set_phase + step, after ``warmup`` ticks (default :data:`WARMUP`)."""
    warmup = WARMUP if warmup is None else warmup
    h = 1.0 / RATE
    kin = ArmKinematics()
    theta = np.array(ROS_INITIAL_POSE)
    path = CloverPath(kin.evaluate(theta).position, size=0.10, period=10.0)
    problem = TimeScaledTVQP.from_path(kin, path, theta)
    problem.set_measurement(0.0, theta, np.zeros(7))
    solver = _clover_solver(problem)
    s = 0.0
    tick_us = np.empty(steps)
    clock = time.perf_counter_ns
    for k in range(warmup + steps):
        y = solver.y.copy()
        v, s_dot = y[:7], min(max(float(y[7]), 0.0), 1.0)
        t0 = clock()
        problem.set_measurement(solver.t, theta, v)
        problem.set_phase(s, s_dot)
        solver.step(h)
        t1 = clock()
        theta, s = theta + h * v, s + h * s_dot
        if k >= warmup:
            tick_us[k - warmup] = (t1 - t0) / 1e3
    return tick_us


def time_planner(
    steps: int,
    warmup: int | None = None,
    clock: Callable[[], int] = time.perf_counter_ns,
    paced: bool = False,
) -> np.ndarray:
    """Per-tick times [us] of Planner.step with the default configuration (time scaling,
    1 kHz clover) on a kinematic plant from the ROS initial pose, after ``warmup`` ticks;
    ``clock`` [ns]: wall time (default) or ``time.thread_time_ns``, the CPU time of this
    thread (what the tick costs, not what the other processes of a shared machine take).
    ``paced``: one tick per period (sleeping until the next, as the node's timer does)
    instead of back to back.  The clover repeats (``path_cycles: 0``): a 10 s path would end
    after 10 000 ticks, and the ticks after it (a zero command, ``finished``) cost a fraction
    of a solver tick.  ``warmup``: default :data:`WARMUP`."""
    warmup = WARMUP if warmup is None else warmup
    planner = Planner(planner_config(path_cycles=0), ArmKinematics())
    plant = KinematicPlant(np.array(ROS_INITIAL_POSE), planner.config.period)
    out_us = np.empty(steps)
    period_ns = round(1e9 * planner.config.period)
    next_ns = time.perf_counter_ns()
    for k in range(warmup + steps):
        if paced:
            next_ns += period_ns
            pause = next_ns - time.perf_counter_ns()
            if pause > 0:
                time.sleep(pause * 1e-9)
        t0 = clock()
        out = planner.step(plant.t, plant.theta, None, 0.0)
        t1 = clock()
        plant.step(out.velocities)
        if k >= warmup:
            out_us[k - warmup] = (t1 - t0) / 1e3
            if not out.commanded:  # a hold or a fault is not the tick this times
                raise RuntimeError(f"tick {k}: no command ({out.reason}): not a solver tick")
    return out_us


def clover_parts(steps: int) -> dict[str, np.ndarray]:
    """Each part of one eq. 21 tick alone on the state after 1.5 s of the closed loop; the
    compiled kernels of both steps as the solver calls them over ``steps`` steps."""
    h = 1.0 / RATE
    problem = _clover("box")
    solver = _clover_solver(problem)
    theta = np.array(ROS_INITIAL_POSE)
    for _ in range(1500):
        y = solver.y.copy()
        theta = theta + h * y
        problem.set_measurement(solver.t + h, theta, y)
        solver.step(h)
    z, t, y = solver.z.copy(), solver.t, solver.y.copy()
    t1 = t + h
    data, rates = problem.data(t1), problem.rates(t1, y)
    ws = KKTWorkspace(problem.n, problem.m, problem.l)
    ws.evaluate(z, data, 1e-6, rates)
    eps = ws.eps.copy()
    kin = problem.kinematics
    fp = kin.new_pass()
    return {
        "scheme.flow (ptc, numpy)": time_call(lambda: solver.scheme.flow(eps, t, t1)),
        **kernel_calls(steps),
        "problem.set_measurement": time_call(lambda: problem.set_measurement(t1, theta, y)),
        "set_measurement + problem.data at a new theta": _time_fresh_data(problem, theta, y, t1),
        "ArmKinematics.evaluate_pass": time_call(lambda: kin.evaluate_pass(theta, fp)),
        "FlangePass.jacobian_dot": time_call(lambda: fp.jacobian_dot(y)),
        "ArmKinematics.evaluate(q, qd) (the former second pass)": time_call(
            lambda: kin.evaluate(theta, y)
        ),
        "problem.rates (cached theta)": time_call(lambda: problem.rates(t1, y)),
        "path.sample (clover)": time_call(lambda: problem.path.sample(t1)),
    }


def kernel_calls(steps: int) -> dict[str, np.ndarray]:
    """Wall time [us] of each compiled-kernel call as the solver makes it (solver-only runs on
    recorded eq. 21 data, dense and structured; includes ~0.1 us of the timing wrapper)."""
    names = {
        "exact_step": "dense predictor + corrector kernel (in the solver)",
        "rates": "dense Q z + rho kernel (in the solver)",
        "box_step": "structured predictor + corrector kernel (in the solver)",
        "rates_box": "structured Q z + rho kernel (in the solver)",
    }
    times: dict[str, list[float]] = {label: [] for label in names.values()}
    originals = {name: getattr(_kernels, name) for name in names}
    clock = time.perf_counter_ns

    def timed(name: str):
        fn, out = originals[name], times[names[name]]

        def call(*args):
            t0 = clock()
            fn(*args)
            out.append((clock() - t0) / 1e3)

        return call

    recordings = [Recorded(structure, steps + 200, 1.0 / RATE) for structure in (None, "box")]
    try:
        for name in names:
            setattr(_kernels, name, timed(name))
        for rec in recordings:
            time_steps(rec, steps, warmup=200, z0=reference_state(rec.data(0.0)))
    finally:
        for name, fn in originals.items():
            setattr(_kernels, name, fn)
    return {label: np.array(v[200:]) for label, v in times.items()}


def _time_fresh_data(problem: CyclicMotionTVQP, theta: np.ndarray, y, t1: float) -> np.ndarray:
    """problem.data at a new theta every call (a kinematics pass, the bounds, no path cache)."""
    rng = np.random.default_rng(0)
    offsets = 1e-9 * rng.normal(size=(64, theta.shape[0]))
    count = [0]

    def one() -> None:
        count[0] += 1
        problem.set_measurement(t1, theta + offsets[count[0] % 64], y)
        problem.data(t1 + 1e-9 * count[0])

    return time_call(one)


def _row(problem: str, what: str, us: np.ndarray) -> dict:
    return {
        "problem": problem,
        "what": what,
        "median_us": float(np.median(us)),
        "p99_us": float(np.percentile(us, 99)),
    }


def main() -> int:
    global WARMUP, REPEAT
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--warmup", type=int, default=WARMUP, help="untimed steps before each run")
    parser.add_argument("--repeat", type=int, default=REPEAT, help="calls each part is timed over")
    parser.add_argument("--json", default=None, help="also write the figures here")
    args = parser.parse_args()
    WARMUP, REPEAT = args.warmup, args.repeat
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
        tab = Tabulated(problem, args.steps + WARMUP, 1.0 / RATE)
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
    if _kernels.AVAILABLE:
        name = "eq. 21 clover closed loop (dim 24: n=7, m=3, l=14; Omega = I, C = [I; -I])"
        for label, structure, compiled in (
            ("dense", None, False),
            ("structured (box), separate calls", "box", False),
            ("structured (box), one compiled call", "box", True),
        ):
            times = time_clover(structure, args.steps, compiled_step=compiled)
            rows.append(_row(name, f"step, {label}", times["step"]))
            rows.append(_row(name, f"tick (set_measurement + step), {label}", times["tick"]))
        for label, structure in (("dense", None), ("structured (box)", "box")):
            rec = Recorded(structure, args.steps + WARMUP, 1.0 / RATE)
            us = time_steps(rec, args.steps, z0=reference_state(rec.data(0.0)))
            rows.append(_row(name, f"step, {label}, solver only (recorded data)", us))
        for part, us in clover_parts(args.steps).items():
            rows.append(_row(name, f"  part: {part}", us))
        rows.append(
            _row(
                name,
                "tick (set_measurement + set_phase + step), time-scaled (TimeScaledTVQP, box)",
                time_clover_scaled(args.steps),
            )
        )
        rows.append(
            _row(
                name,
                "Planner.step, default configuration (time scaling)",
                time_planner(args.steps),
            )
        )
        rows.append(
            _row(
                name,
                "Planner.step, default configuration (time scaling), thread CPU time",
                time_planner(args.steps, clock=time.thread_time_ns),
            )
        )
        rows.append(
            _row(
                name,
                "Planner.step, default configuration, one tick per 1 ms (sleeping between)",
                time_planner(min(args.steps, 5000), warmup=min(WARMUP, 500), paced=True),
            )
        )
        # the same with the nodes' realtime_idle_latency request (0 us) held: idle CPUs poll
        # between the ticks (last: the request holds until this process exits)
        from foznn_planner.realtime import request_idle_latency

        if request_idle_latency(0)[0]:
            rows.append(
                _row(
                    name,
                    "Planner.step, one tick per 1 ms, CPU idle latency 0 held (idle CPUs poll)",
                    time_planner(min(args.steps, 5000), warmup=min(WARMUP, 500), paced=True),
                )
            )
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
