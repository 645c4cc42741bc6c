# SPDX-License-Identifier: Apache-2.0
"""Scaling runs and the profile of our step, for ``bench/compare.py``.

* :func:`random_tvqp_scaling` -- the solver's own cost on ``RandomTVQP(n, round(3n/7), 2n)``
  for growing n: the data of each tick are computed *before* the timed region, then one ZNN step
  (PTC) and one DAQP solve of the same QP are timed, interleaved.
* :func:`chain_scaling` -- the full closed-loop tick (kinematics, data, solve) on generated
  serial chains of N revolute joints (:func:`chain_urdf`): our step and the QP-per-tick
  baseline on CyclicMotionTVQP, and OInK when it is installed, interleaved, each with its own
  ideal plant.
* :func:`fit_exponent` -- least-squares slope of log t against log size.
* :func:`profile_step` -- where the time of one FOZNN tick goes (instrumented run).
"""

from __future__ import annotations

import math
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np
from compare_entries import BENCH_TASK_GAIN
from numpy.typing import NDArray

from foznn_planner.core import _kernels, _problem_kernels
from foznn_planner.core.cyclic_motion import CyclicMotionTVQP
from foznn_planner.core.examples import RandomTVQP
from foznn_planner.core.joint_bounds import JointVelocityBounds
from foznn_planner.core.kinematics import ArmKinematics
from foznn_planner.core.paths import CirclePath
from foznn_planner.core.problem import TVQP, QPData
from foznn_planner.core.reference import reference_state
from foznn_planner.core.schemes import SchemeParameters
from foznn_planner.core.solver import SolverConfig, ZNNSolver
from foznn_planner.experiments.rizon import RizonSpec

Array = NDArray[np.float64]

__all__ = ["chain_scaling", "chain_urdf", "fit_exponent", "profile_step", "random_tvqp_scaling"]

_RATE = 1000.0
_EQUALITY = 5  # DAQP sense flag
_CHAIN_BLOCK = 50  # ticks per interleaving block in the chain runs
_CHAIN_MIN_TICKS = 300  # run at least this many ticks per chain (when asked for as many)


def _daqp_general(data: QPData) -> tuple[Array, int]:
    """DAQP on eq. 2 with A y = b as equality rows and C y <= d as general rows."""
    import daqp

    m, l = data.b.shape[0], data.d.shape[0]
    H = np.array(data.Omega)
    A_all = np.vstack((data.A, data.C))
    upper = np.concatenate((data.b, data.d))
    lower = np.concatenate((data.b, np.full(l, -1e30)))
    sense = np.zeros(m + l, dtype=np.intc)
    sense[:m] = _EQUALITY
    x, _, flag, _ = daqp.solve(H, np.array(data.p), A_all, upper, lower, sense)
    return np.asarray(x), int(flag)


class _Prepared(TVQP):
    """A TVQP whose data and rates at one instant are computed ahead (outside the timing)."""

    def __init__(self, problem: TVQP) -> None:
        self.problem = problem
        self.n, self.m, self.l = problem.n, problem.m, problem.l
        self._t = math.nan
        self._data: QPData | None = None
        self._rates: QPData | None = None

    def prepare(self, t: float) -> None:
        self._data = self.problem.data(t)
        self._rates = self.problem.rates(t, np.zeros(self.n))
        self._t = t

    def data(self, t: float) -> QPData:
        return self._data if t == self._t else self.problem.data(t)

    def rates(self, t: float, y: Array) -> QPData:
        return self._rates if t == self._t else self.problem.rates(t, y)


def random_tvqp_scaling(
    sizes: Sequence[int], budget: float, log: Callable[[str], None] = print
) -> dict:
    """Median cost [µs] of one ZNN step and one DAQP solve against n (see module doc).

    Args:
        sizes: numbers of variables n (m = round(3n/7), l = 2n).
        budget: wall time per size [s] after which the loop stops (at least 5 ticks).
    Returns:
        {"timed": [column names], "rows": [{size, dim, <column>: median µs, notes}]}.
    """
    h = 1.0 / _RATE
    rows = []
    cols = ["FOZNN PTC step", "QP per tick (daqp)"]
    for n in sizes:
        m, l = max(1, round(3 * n / 7)), 2 * n
        prep = _Prepared(RandomTVQP(n, m, l, seed=1))
        solver = ZNNSolver(prep, SolverConfig(scheme="ptc", params=SchemeParameters(alpha=0.5)))
        prep.prepare(0.0)
        solver.reset(0.0, reference_state(prep.data(0.0)))
        znn_us, qp_us, recover, fails = [], [], 0, 0
        clock = time.perf_counter_ns
        start = time.perf_counter()
        k = 0
        while k < 5 or (time.perf_counter() - start < budget and k < 5000):
            t1 = solver.t + h
            prep.prepare(t1)
            tic = clock()
            rep = solver.step(h)
            mid = clock()
            _, flag = _daqp_general(prep.data(t1))
            end = clock()
            if k >= 2:  # warm-up
                znn_us.append((mid - tic) * 1e-3)
                qp_us.append((end - mid) * 1e-3)
            recover += rep.recovered
            fails += flag < 1
            k += 1
        row = {
            "size": n,
            "dim": n + m + l,
            cols[0]: float(np.median(znn_us)),
            cols[1]: float(np.median(qp_us)),
            "ticks": len(znn_us),
            "notes": f"m={m}, l={l}, {len(znn_us)} ticks, ZNN re-inits {recover}, "
            f"DAQP failures {fails}",
        }
        rows.append(row)
        log(
            f"  random n={n}: ZNN {row[cols[0]]:.1f} us, DAQP {row[cols[1]]:.1f} us "
            f"({len(znn_us)} ticks, re-inits {recover})"
        )
    return {"timed": cols, "rows": rows}


def chain_urdf(n_joints: int, length: float = 1.0) -> str:
    """URDF text of a serial chain: n revolute joints joint1..jointN (axes z, y, z, y, ...),
    equal links of ``length / n`` [m] along z, a fixed ``flange`` frame at the tip, limits
    +-2.8 rad and 0.65 rad/s."""
    if n_joints < 3:
        raise ValueError("need at least 3 joints")
    seg = length / n_joints
    parts = ['<?xml version="1.0"?>', f'<robot name="chain{n_joints}">', '  <link name="base"/>']
    inertial = (
        '<inertial><mass value="0.5"/><origin xyz="0 0 {c}"/><inertia ixx="1e-3" '
        'iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>'
    )
    parent = "base"
    for i in range(1, n_joints + 1):
        axis = "0 0 1" if i % 2 == 1 else "0 1 0"
        offset = 0.0 if i == 1 else seg
        parts += [
            f'  <joint name="joint{i}" type="revolute"><parent link="{parent}"/>'
            f'<child link="link{i}"/><origin xyz="0 0 {offset!r}" rpy="0 0 0"/>'
            f'<axis xyz="{axis}"/><limit lower="-2.8" upper="2.8" velocity="0.65" '
            f'effort="10"/></joint>',
            f'  <link name="link{i}">{inertial.format(c=seg / 2)}</link>',
        ]
        parent = f"link{i}"
    parts += [
        f'  <joint name="flange_joint" type="fixed"><parent link="{parent}"/>'
        f'<child link="flange"/><origin xyz="0 0 {seg!r}" rpy="0 0 0"/></joint>',
        '  <link name="flange"/>',
        "</robot>",
    ]
    return "\n".join(parts) + "\n"


def _chain_pose(n_joints: int) -> Array:
    """A generic, well-conditioned start pose: y joints share a 100 deg bend, z joints +-0.2."""
    q = np.empty(n_joints)
    n_y = n_joints // 2
    for i in range(n_joints):
        q[i] = math.radians(100.0) / n_y if i % 2 == 1 else (0.2 if i % 4 == 0 else -0.2)
    return q


def _oink_chain(
    urdf_text: str, theta0: Array, h: float, path: CirclePath, task_gain: float, mu: float
) -> Callable[[float, Array], Array] | str:
    """OInK on a chain (as compare_entries.OinkEntry): command(t, theta) -> y, or "n/a: ..."."""
    try:
        import roboplan.core as rc
        import roboplan.optimal_ik as oi
    except ImportError as err:
        return f"n/a: {err.name} not importable"
    from compare_entries import TASK_COST

    n = len(theta0)
    scene = rc.Scene("chain", rc.loadUrdfSceneDescriptionFromXml(urdf_text, []))
    oink = oi.Oink(scene)
    pose0 = scene.forwardKinematics(theta0, "flange")
    frame = oi.FrameTask(
        oink,
        scene,
        rc.CartesianConfiguration("", "flange", pose0),
        oi.FrameTaskOptions(
            position_cost=TASK_COST, orientation_cost=0.0, task_gain=1.0, lm_damping=0.0
        ),
    )
    posture = oi.ConfigurationTask(
        oink, theta0, np.ones(n), oi.ConfigurationTaskOptions(task_gain=mu * h, lm_damping=0.0)
    )
    constraints = [oi.PositionLimit(oink), oi.VelocityLimit(oink, h, np.full(n, 0.65))]
    tasks = [frame, posture]
    dq = np.zeros(n)

    def command(t: float, theta: Array) -> Array:
        pose = scene.forwardKinematics(theta, "flange")
        ref = path.sample(t)
        p = pose[:3, 3]
        pose[:3, 3] = p + h * (ref.velocity + task_gain * (ref.position - p))
        frame.setTargetFrameTransform(pose)
        oink.solveIk(theta, tasks, constraints, [], dq)
        return dq / h

    return command


def _znn_tick(
    problem: CyclicMotionTVQP,
    solver: ZNNSolver,
    h: float,
    counts: dict[str, int],
    key: str,
    t: float,
    theta: Array,
    y: Array,
) -> Array:
    """Our chain tick: measure theta [rad] (n,) under the command y [rad/s] (n,), one solver
    step of h [s]; counts[key] += 1 on a re-initialisation.  Returns the new y (n,)."""
    problem.set_measurement(solver.t + h, theta, y)
    counts[key] += solver.step(h).recovered
    return solver.y.copy()


def _qp_tick(
    problem: CyclicMotionTVQP, counts: dict[str, int], t: float, theta: Array, y: Array
) -> Array:
    """The chain's QP per tick (DAQP) at t [s], theta [rad] (n,), y [rad/s] (n,); a failure
    (counts["fails"] += 1) keeps y clipped to +-0.65 rad/s."""
    problem.set_measurement(t, theta, y)
    x, flag = _daqp_general(problem.data(t))
    counts["fails"] += flag < 1
    return x if flag >= 1 else np.clip(y, -0.65, 0.65)


def chain_scaling(
    sizes: Sequence[int], ticks: int, budget: float, log: Callable[[str], None] = print
) -> dict:
    """Median closed-loop tick [µs] of our step and the DAQP QP per tick on N-joint chains.

    Each chain tracks a 5 cm circle (T = 5 s) at 1 kHz from :func:`_chain_pose`; up to
    ``ticks`` ticks, stopping early after ``budget`` [s] of wall time (at least 300 ticks).
    The methods are interleaved in blocks of 50 ticks (order rotated), as in compare.py.
    Ours runs twice: with the structured solve CyclicMotionTVQP declares ("box") and with the
    dense P of eq. 7 (structure overridden to None), each on its own problem and plant.
    """
    h = 1.0 / _RATE
    spec = replace(RizonSpec(), noise="none", task_gain=BENCH_TASK_GAIN)
    cols = [
        "FOZNN PTC tick (structured)",
        "QP per tick (daqp) tick",
        "OInK tick",
        "FOZNN PTC tick (dense P)",
    ]
    rows = []
    oink_note = ""
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            urdf = Path(tmp) / f"chain{n}.urdf"
            urdf.write_text(chain_urdf(n))
            names = tuple(f"joint{i}" for i in range(1, n + 1))
            theta0 = _chain_pose(n)
            problems = []
            for _ in range(3):
                kin = ArmKinematics(urdf, joint_names=names)
                path = CirclePath(kin.evaluate(theta0).position, radius=0.05, period=5.0)
                bounds = JointVelocityBounds(np.full(n, -2.8), np.full(n, 2.8), -0.65, 0.65)
                problems.append(
                    CyclicMotionTVQP.from_path(
                        kin, path, theta0, bounds=bounds, mu=spec.mu, task_gain=spec.task_gain
                    )
                )
            znn_p, qp_p, dense_p = problems
            dense_p.structure = None  # the instance attribute overrides the class's "box"
            solvers = []
            for prob in (znn_p, dense_p):
                prob.set_measurement(0.0, theta0, np.zeros(n))
                solvers.append(ZNNSolver(prob, spec.solver_config()))
                solvers[-1].reset(0.0, reference_state(prob.data(0.0)))
            solver, dense_solver = solvers
            oink = _oink_chain(urdf.read_text(), theta0, h, znn_p.path, spec.task_gain, spec.mu)
            if isinstance(oink, str):
                oink_note = oink
                oink = None
            counts = {"recov": 0, "recov_dense": 0, "fails": 0}

            znn_cmd = partial(_znn_tick, znn_p, solver, h, counts, "recov")
            dense_cmd = partial(_znn_tick, dense_p, dense_solver, h, counts, "recov_dense")
            qp_cmd = partial(_qp_tick, qp_p, counts)

            runners = [
                {"name": "ZNN", "cmd": znn_cmd, "y": solver.y.copy()},
                {"name": "ZNN dense", "cmd": dense_cmd, "y": dense_solver.y.copy()},
                {"name": "QP", "cmd": qp_cmd, "y": np.zeros(n)},
            ]
            if oink is not None:
                runners.append(
                    {"name": "OInK", "cmd": lambda t, th, y, f=oink: f(t, th), "y": np.zeros(n)}
                )
            check = ArmKinematics(urdf, joint_names=names)
            for r in runners:
                r.update(theta=theta0.copy(), us=[], err=0.0)
            clock = time.perf_counter_ns
            start = time.perf_counter()
            done = 0
            for b, k0 in enumerate(range(1, ticks + 1, _CHAIN_BLOCK)):
                if done >= min(ticks, _CHAIN_MIN_TICKS) and time.perf_counter() - start > budget:
                    break
                k1 = min(k0 + _CHAIN_BLOCK, ticks + 1)
                shift = b % len(runners)
                for r in runners[shift:] + runners[:shift]:
                    cmd, theta, y = r["cmd"], r["theta"], r["y"]
                    for k in range(k0, k1):
                        t = k * h
                        theta = theta + h * y  # the ideal plant
                        tic = clock()
                        y = cmd(t, theta, y)
                        r["us"].append((clock() - tic) * 1e-3)
                        w_d = znn_p.desired(t).position
                        r["err"] = max(
                            r["err"], float(np.linalg.norm(check.flange_position(theta) - w_d))
                        )
                    r["theta"], r["y"] = theta, y
                done = k1 - 1
            med = {r["name"]: float(np.median(r["us"][1:])) for r in runners}
            errs = " / ".join(f"{r['name']} {r['err']:.1e} m" for r in runners)
            row = {
                "size": n,
                "dim": 3 * n + 3,
                cols[0]: med["ZNN"],
                cols[1]: med["QP"],
                cols[2]: med.get("OInK", math.nan),
                cols[3]: med["ZNN dense"],
                "ticks": done,
                "notes": f"{done} ticks, structured ÷ DAQP {med['ZNN'] / med['QP']:.2f}, "
                f"max err {errs}, ZNN re-inits {counts['recov']} (dense "
                f"{counts['recov_dense']}), QP failures {counts['fails']}",
            }
            rows.append(row)
            log(
                f"  chain N={n}: ZNN structured {row[cols[0]]:.1f} us, dense "
                f"{row[cols[3]]:.1f} us, QP {row[cols[1]]:.1f} us, OInK {row[cols[2]]:.1f} us "
                f"({row['notes']})"
            )
    if oink_note:  # OInK missing: drop its column, say why
        cols = [c for c in cols if c != "OInK tick"]
        for r in rows:
            r.pop("OInK tick")
    return {"timed": cols, "rows": rows, "missing": oink_note}


def fit_exponent(sizes: Sequence[float], values: Sequence[float]) -> dict:
    """Slope p of log t = p log size + c over all sizes and over the upper half (>= 2 points)."""
    x = np.log(np.asarray(sizes, dtype=float))
    y = np.log(np.asarray(values, dtype=float))
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(x) < 2:
        return {"exponent_all": math.nan, "exponent_upper": math.nan}
    half = max(2, math.ceil(len(x) / 2))
    return {
        "exponent_all": float(np.polyfit(x, y, 1)[0]),
        "exponent_upper": float(np.polyfit(x[-half:], y[-half:], 1)[0]),
    }


class _Timers:
    """Accumulating wrappers around callables (restored by :meth:`restore`)."""

    def __init__(self) -> None:
        self.ns: dict[str, int] = {}
        self._undo: list[Callable[[], None]] = []

    def wrap(self, owner: object, attr: str, key: str, instance: bool) -> None:
        orig = getattr(owner, attr)
        self.ns[key] = 0
        clock = time.perf_counter_ns
        acc = self.ns

        def timed(*args, **kwargs):
            t0 = clock()
            try:
                return orig(*args, **kwargs)
            finally:
                acc[key] += clock() - t0

        setattr(owner, attr, timed)
        if instance:
            self._undo.append(lambda: delattr(owner, attr))
        else:
            self._undo.append(lambda: setattr(owner, attr, orig))

    def restore(self) -> None:
        for undo in reversed(self._undo):
            undo()
        self._undo.clear()


def profile_step(seconds: float = 0.7, repeats: int = 3) -> dict:
    """Where one FOZNN tick (PTC, no noise, clover at 1 kHz) spends its time.

    Runs ``repeats`` x ``seconds`` of simulated time plain (mean tick), then as many
    instrumented (each part of the tick wrapped by a timer), keeping the least disturbed repeat
    of each.  Shares are of the instrumented tick; nested parts (Pinocchio, the bounds) are
    inside problem.data / problem.rates.
    """
    from compare_entries import Scenario, ZNNEntry

    scenario = Scenario(rate=_RATE, duration=(2 * repeats + 1) * seconds)
    entry = ZNNEntry(scenario, "ptc", "none")
    theta = np.asarray(scenario.start_pose, dtype=float)
    y = entry.start(theta)
    steps = max(10, round(seconds * _RATE))
    clock = time.perf_counter_ns

    def run(k0: int) -> float:
        nonlocal theta, y
        total = 0
        for k in range(k0, k0 + steps):
            theta = theta + entry.h * y
            tic = clock()
            y = entry.command(k * entry.h, theta)
            total += clock() - tic
        return total * 1e-3 / steps

    run(1)  # warm-up (binds the planner's one-call tick)
    timers = _Timers()
    problem, solver = entry.planner.problem, entry.planner.solver
    planner = entry.planner
    # the planner's one-call tick (bound at its first commanding tick: the solver's step in
    # the planner's compiled call), else the solver's bound step (wrapping that would hide
    # the record the one-call tick reads from it)
    one_call = (
        planner,
        "_step_tick",
        "one compiled call: the planner's tick (gate, measurement, guards) with the "
        "solver's step (data + structured step + rates), Planner._tick_in_one_call",
        False,  # the planner's own attribute
    )
    bound_step = (
        solver,
        "_bound_step",
        "one compiled call: the solver's bound step, MeasuredArmTVQP.bound_box_step "
        "(data + structured step + rates)",
        False,  # the solver's own attribute (the problem's step with its arrays bound)
    )
    top = [
        one_call if planner._step_tick is not None else bound_step,
        (problem, "set_measurement", "CyclicMotionTVQP.set_measurement", True),
        (problem, "data", "CyclicMotionTVQP.data (QP data at t_k+1, separate calls)", True),
        (problem, "rates", "CyclicMotionTVQP.rates (data rates, J_dot, separate calls)", True),
        (problem, "velocity_bounds_into", "command guard: velocity_bounds_into", True),
        (solver.scheme, "flow_into", "scheme.flow_into (exact design-formula flow)", True),
        (solver.noise, "sample", "noise.sample", True),
        (_kernels, "exact_step", "compiled predictor + corrector kernel, dense (numba)", False),
        (_kernels, "rates", "compiled Q z + rho kernel, dense (numba)", False),
        (_kernels, "box_step", "compiled predictor + corrector kernel, structured (numba)", False),
        (_kernels, "rates_box", "compiled Q z + rho kernel, structured (numba)", False),
    ]
    nested = [
        (
            _problem_kernels,
            "arm_box_step",
            "  of which _problem_kernels.arm_box_step (the compiled call itself)",
            False,
        ),
        (problem, "_path", "  of which the path sample (cached DesiredPath.sample)", True),
        (
            problem.kinematics,
            "evaluate_pass",
            "  of which ArmKinematics.evaluate_pass (separate calls' kinematics pass)",
            True,
        ),
        (problem.bounds, "evaluate", "  of which JointVelocityBounds.evaluate", True),
    ]
    best: dict[str, int] = {}
    plain = instrumented = math.inf
    k0 = 1 + steps
    for _ in range(repeats):  # plain and instrumented alternate; keep the least disturbed
        plain = min(plain, run(k0))
        k0 += steps
        for owner, attr, key, inst in top + nested:
            timers.wrap(owner, attr, key, inst)
        try:
            mean = run(k0)
        finally:
            timers.restore()
        k0 += steps
        if mean < instrumented:
            instrumented, best = mean, dict(timers.ns)
    timers.ns = best
    parts = []
    top_keys = [k for _, _, k, _ in top]
    covered = 0.0
    for key, ns in timers.ns.items():
        us = ns * 1e-3 / steps
        if key in top_keys:
            covered += us
        parts.append(
            {
                "part": key,
                "us_per_step": us,
                "share": us / instrumented,
                "top_level": key in top_keys,
            }
        )
    glue = max(0.0, instrumented - covered)
    parts.append(
        {
            "part": "rest of Planner.step, ZNNSolver + entry glue (Python)",
            "us_per_step": glue,
            "share": glue / instrumented,
            "top_level": True,
        }
    )
    return {
        "scenario": scenario.label,
        "steps": steps,
        "repeats": repeats,
        "step_us_plain": plain,
        "step_us_instrumented": instrumented,
        "parts": parts,
    }
