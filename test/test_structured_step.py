# SPDX-License-Identifier: Apache-2.0
"""The structured ("box") solve of eq. 7 gives the dense step, and falls back safely."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from foznn_planner.core import _kernels
from foznn_planner.core._path_kernels import PIECE, PIECE_POSE
from foznn_planner.core.cyclic_motion import CyclicMotionTVQP
from foznn_planner.core.follow import shoulder_position
from foznn_planner.core.kinematics import ROS_INITIAL_POSE, ArmKinematics
from foznn_planner.core.kkt import KKTWorkspace
from foznn_planner.core.paths import CloverPath, DesiredPath, PathSample
from foznn_planner.core.pose_task import FlangePoseTask, PoseMotionTVQP
from foznn_planner.core.problem import FunctionTVQP, QPData, check_structure
from foznn_planner.core.reference import reference_state
from foznn_planner.core.schemes import SchemeParameters
from foznn_planner.core.solver import SolverConfig, ZNNSolver
from foznn_planner.core.targets import (
    OrientationSample,
    TargetConfig,
    TargetReference,
    TargetSlot,
)

pytestmark = pytest.mark.skipif(not _kernels.AVAILABLE, reason="numba not installed")

EPS_FB = 1e-6
THETA0 = np.radians([0.0, -40.0, 0.0, 90.0, 0.0, 40.0, 0.0])


def _box_data(rng: np.random.Generator, n: int, m: int, om_scale: float = 1.0) -> QPData:
    eye = np.eye(n)
    return QPData(
        Omega=np.diag(om_scale * rng.uniform(0.5, 2.0, n)),
        p=rng.normal(size=n),
        A=rng.normal(size=(m, n)),
        b=rng.normal(size=m),
        C=np.vstack((eye, -eye)),
        d=rng.uniform(0.1, 1.0, 2 * n),
    )


class _Buffers:
    def __init__(self, n: int, m: int) -> None:
        dim = 3 * n + m
        self.out = np.zeros(dim)
        self.hd = np.zeros(dim)
        self.S = np.zeros((m, m))
        self.LU = np.zeros((m, m))
        self.piv = np.zeros(m, dtype=np.int64)
        self.sv = np.zeros(m)
        self.sw = np.zeros(m)


def _structured(data: QPData, ws: KKTWorkspace, r: np.ndarray) -> np.ndarray | None:
    n, m = ws.n, ws.m
    b = _Buffers(n, m)
    ok = _kernels.box_solve(
        np.diagonal(data.Omega).copy(),
        data.A,
        ws.lambda1,
        ws.lambda2,
        r,
        n,
        m,
        b.out,
        b.hd,
        b.S,
        b.LU,
        b.piv,
        b.sv,
        b.sw,
    )
    return b.out if ok else None


def _refined(P: np.ndarray, r: np.ndarray) -> np.ndarray:
    """P^-1 r to full double accuracy: LU solve plus iterative refinement with the residual in
    extended precision (converges while cond(P) * 1e-16 << 1)."""
    x = np.linalg.solve(P, r)
    Pl, rl = P.astype(np.longdouble), r.astype(np.longdouble)
    for _ in range(4):
        res = (rl - Pl @ x.astype(np.longdouble)).astype(np.float64)
        x = (x.astype(np.longdouble) + np.linalg.solve(P, res).astype(np.longdouble)).astype(
            np.float64
        )
    return x


def _compare(data: QPData, z: np.ndarray, rng: np.random.Generator) -> dict[str, float]:
    """Errors of the structured and the dense step against the refined one, relative to
    max(1, |dz|_inf), their difference, and cond(P)."""
    n, m, l = data.sizes
    ws = KKTWorkspace(n, m, l)
    ws.evaluate(z, data, EPS_FB)
    r = rng.normal(size=ws.dim)
    dense = np.linalg.solve(ws.P, r)
    fast = _structured(data, ws, r)
    assert fast is not None
    ref = _refined(ws.P, r)
    scale = max(1.0, float(np.abs(ref).max()))
    return {
        "structured": float(np.abs(fast - ref).max()) / scale,
        "dense": float(np.abs(dense - ref).max()) / scale,
        "diff": float(np.abs(fast - dense).max()) / scale,
        "cond": float(np.linalg.cond(ws.P)),
    }


def _state(rng, n, m, slack_target=None, lam=None):
    z = np.concatenate([rng.normal(size=n), rng.normal(size=m), np.abs(rng.normal(size=2 * n))])
    if lam is not None:
        z[n + m :] = lam
    return z


def _evaluated(rng: np.random.Generator, n: int, m: int):
    """Random box data, a random state and the KKT workspace evaluated there."""
    data = _box_data(rng, n, m)
    z = _state(rng, n, m)
    ws = KKTWorkspace(n, m, 2 * n)
    ws.evaluate(z, data, EPS_FB)
    return data, z, ws


@pytest.mark.parametrize("seed", range(20))
def test_structured_and_dense_steps_agree_on_random_states(seed):
    rng = np.random.default_rng(seed)
    n, m = (7, 3) if seed % 2 == 0 else (int(rng.integers(2, 12)), int(rng.integers(0, 4)))
    data = _box_data(rng, n, m)
    z = _state(rng, n, m)
    err = _compare(data, z, rng)
    assert err["diff"] <= 1e-10
    assert err["structured"] <= 1e-12


def _degenerate(kind: str, rng: np.random.Generator) -> tuple[QPData, np.ndarray]:
    n, m = 7, 3
    data = _box_data(rng, n, m)
    z = _state(rng, n, m)
    y, lam = z[:n], z[n + m :]
    if kind == "fb-kink":  # slack and multiplier both ~ sqrt(eps_fb): the kink of phi_FB
        y[:] = data.d[:n] - rng.uniform(-1e-3, 1e-3, n)
        lam[:] = rng.uniform(-1e-3, 1e-3, 2 * n)
    elif kind == "active":  # s = 0 exactly, lambda > 0: 1 - lambda_2 ~ eps_fb / (2 lambda^2)
        y[:] = data.d[:n]
        lam[:n] = rng.uniform(0.5, 2.0, n)
    elif kind == "large-lambda":  # lambda ~ 1e3: D = 1 / (1 - lambda_2) ~ 1e12
        y[:] = data.d[:n]
        lam[:n] = 1e3 * rng.uniform(0.5, 2.0, n)
        lam[n:] = -1e3 * rng.uniform(0.5, 2.0, n)  # and large negative ones
    elif kind == "skewed-J":  # two rows of J at 1e-5 rad: cond(J J^T) ~ 1e10
        data.A[2] = data.A[1] + 1e-5 * rng.normal(size=n)
    elif kind == "near-singular-J":  # two rows of J at 1e-9 rad
        data.A[2] = data.A[1] + 1e-9 * rng.normal(size=n)
    elif kind == "inactive":  # far from the bounds: lambda_1 -> 1, H -> Omega
        y[:] = 0.0
        data.d[:] = 1e3
        lam[:] = 0.0
    return data, z


@pytest.mark.parametrize("kind", ["fb-kink", "active", "large-lambda", "inactive", "skewed-J"])
@pytest.mark.parametrize("seed", range(5))
def test_structured_and_dense_steps_agree_near_degenerate_states(kind, seed):
    """The same step as the dense LU up to rounding: both within max(1e-12, cond(P) 1e-15) of
    the exact step (relative), so within 1e-10 of each other wherever cond(P) < 1e5.  Where P
    is ill-conditioned only by the FB rows (active constraints, large lambda: cond ~ 1e7 and
    1e13), the structured step stays within 1e-12 of the exact one (the elimination solves
    the well-scaled reduced system) while the dense LU loses cond(P) 1e-16."""
    rng = np.random.default_rng(100 + seed)
    data, z = _degenerate(kind, rng)
    err = _compare(data, z, rng)
    bound = max(1e-12, 1e-15 * err["cond"])
    assert err["structured"] <= bound, err
    assert err["dense"] <= bound, err
    assert err["diff"] <= max(1e-10, 2e-15 * err["cond"]), err
    if kind != "skewed-J":  # skewed J: S = A H^-1 A^T carries cond(J)^2 like P itself
        assert err["structured"] <= 1e-12, err


def test_near_singular_jacobian_falls_back_to_the_dense_solve():
    """Two rows of J at 1e-9 rad: S = A H^-1 A^T is singular to working precision, the
    structured solve gives up, and the kernel's dense fallback (then least squares in the
    solver) takes over: finite, and solving P dz = r to the conditioning."""
    rng = np.random.default_rng(9)
    data, z = _degenerate("near-singular-J", rng)
    n, m, l = data.sizes
    ws = KKTWorkspace(n, m, l)
    ws.evaluate(z, data, EPS_FB)
    r = rng.normal(size=ws.dim)
    assert _structured(data, ws, r) is None
    b = _Buffers(n, m)
    dim = ws.dim
    P, LU, piv, st = (
        np.zeros((dim, dim)),
        np.zeros((dim, dim)),
        np.zeros(dim, np.int64),
        np.zeros(7),
    )
    om = np.diagonal(data.Omega).copy()
    args = (om, data.A, ws.lambda1, ws.lambda2, r, n, m, b.out, b.hd, b.S, b.LU, b.piv, b.sv)
    ok = _kernels._box_or_dense(*args, b.sw, P, LU, piv, st)
    assert st[4] == 1.0
    np.testing.assert_array_equal(P, ws.P)
    if ok:
        assert np.isfinite(b.out).all()


def test_structured_solve_gives_up_instead_of_dividing_by_zero():
    rng, n, m = np.random.default_rng(7), 5, 2
    data, z, ws = _evaluated(rng, n, m)
    r = rng.normal(size=ws.dim)
    ws.lambda2[3] = 1.0  # lambda = 1e9: 1 - lambda_2 rounds to 0
    assert _structured(data, ws, r) is None
    ws.evaluate(z, data, EPS_FB)
    data.A[1] = data.A[0]  # rank-deficient J: S = A H^-1 A^T singular
    assert _structured(data, ws, r) is None


def test_box_fill_P_is_the_dense_P():
    rng, n, m = np.random.default_rng(3), 6, 3
    data, _z, ws = _evaluated(rng, n, m)
    P = np.full((ws.dim, ws.dim), np.nan)
    _kernels.box_fill_P(np.diagonal(data.Omega).copy(), data.A, ws.lambda1, ws.lambda2, n, m, P)
    np.testing.assert_array_equal(P, ws.P)


def test_evaluate_box_matches_the_dense_evaluation():
    rng, n, m = np.random.default_rng(5), 7, 3
    data, z, ws = _evaluated(rng, n, m)
    eps, lam1, lam2 = np.zeros(ws.dim), np.zeros(2 * n), np.zeros(2 * n)
    om = np.diagonal(data.Omega).copy()
    _kernels.evaluate_box(z, om, data.p, data.A, data.b, data.d, EPS_FB, n, m, eps, lam1, lam2)
    np.testing.assert_allclose(eps, ws.eps, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(lam1, ws.lambda1)
    np.testing.assert_array_equal(lam2, ws.lambda2)


# ---------------------------------------------------------------- through the solver
class _BoxFunctionTVQP(FunctionTVQP):
    structure = "box"


def _moving_box_problem(seed: int, n: int = 6, m: int = 2, singular: bool = False):
    rng = np.random.default_rng(seed)
    om, A0, A1 = rng.uniform(0.5, 2.0, n), rng.normal(size=(m, n)), rng.normal(size=(m, n))
    if singular:
        A0[1], A1[1] = A0[0], A1[0]
    p0, b0, d0 = rng.normal(size=n), rng.normal(size=m), rng.uniform(0.2, 0.6, 2 * n)
    eye = np.eye(n)
    C = np.vstack((eye, -eye))
    fns = {
        "Omega": lambda t: np.diag(om * (1.0 + 0.3 * math.sin(t))),
        "p": lambda t: p0 * math.cos(2 * t) + 0.5,
        "A": lambda t: A0 + math.sin(t) * A1,
        "b": lambda t: 0.05 * b0 * math.cos(t),
        "C": lambda t: C,
        "d": lambda t: d0 * (1.0 + 0.2 * math.sin(3 * t)),
    }
    return fns


def _run(problem, steps: int, z0=None) -> tuple[np.ndarray, ZNNSolver]:
    solver = ZNNSolver(problem, SolverConfig(params=SchemeParameters(alpha=0.5)))
    if z0 is not None:
        solver.reset(0.0, z0)
    out = np.empty((steps, problem.dim))
    for k in range(steps):
        solver.step(1e-3)
        out[k] = solver.z
    return out, solver


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_box_and_dense_solvers_give_the_same_trajectory(seed):
    fns = _moving_box_problem(seed)
    box, dense = _BoxFunctionTVQP(**fns), FunctionTVQP(**fns)
    z0 = reference_state(box.data(0.0))
    zb, sb = _run(box, 1500, z0)
    zd, sd = _run(dense, 1500, z0)
    assert sb._box is not None and sd._box is None
    np.testing.assert_allclose(zb, zd, rtol=0, atol=1e-9 * max(1.0, np.abs(zd).max()))
    assert sb.report.dense_fallbacks == 0


def test_singular_box_problem_falls_back_and_stays_finite():
    fns = _moving_box_problem(4, singular=True)  # J rank deficient at every t: P singular
    problem = _BoxFunctionTVQP(**fns)
    zb, solver = _run(problem, 300)
    assert np.isfinite(zb).all()
    assert solver.report.dense_fallbacks > 0  # the structured solve gave up ...
    assert solver.report.fallback_solves > 0  # ... the dense LU too: least squares


def test_a_broken_structure_promise_is_refused():
    fns = _moving_box_problem(5)
    fns["Omega"] = lambda t: np.ones((6, 6)) + np.eye(6)
    with pytest.raises(ValueError, match="diagonal Omega"):
        ZNNSolver(_BoxFunctionTVQP(**fns))
    fns = _moving_box_problem(5)
    fns["C"] = lambda t: np.vstack((np.eye(6), -2.0 * np.eye(6)))
    with pytest.raises(ValueError, match=r"C = \[I; -I\]"):
        ZNNSolver(_BoxFunctionTVQP(**fns))
    with pytest.raises(ValueError, match="unknown"):
        check_structure(_BoxFunctionTVQP(**_moving_box_problem(5)).data(0.0), "banded")


def test_structured_path_on_the_clover_matches_the_dense_one():
    """The whole closed loop (ideal plant, set_measurement every tick) with both paths."""
    kin = ArmKinematics()
    trajectories = []
    for structure in ("box", None):
        path = CloverPath(kin.evaluate(THETA0).position, size=0.1, period=10.0)
        problem = CyclicMotionTVQP.from_path(kin, path, THETA0, task_gain=200.0)
        problem.structure = structure  # the instance attribute overrides the class's "box"
        problem.set_measurement(0.0, THETA0, np.zeros(7))
        solver = ZNNSolver(problem, SolverConfig(params=SchemeParameters(alpha=0.5)))
        assert (solver._box is not None) == (structure == "box")
        solver.reset(0.0, reference_state(problem.data(0.0)))
        theta, h = THETA0.copy(), 1e-3
        rows = []
        for _ in range(2500):
            y = solver.y.copy()
            theta = theta + h * y
            problem.set_measurement(solver.t + h, theta, y)
            solver.step(h)
            rows.append(solver.z.copy())
        assert solver.report.recovered is False
        trajectories.append(np.array(rows))
    box, dense = trajectories
    assert np.isfinite(box).all()
    np.testing.assert_allclose(box, dense, rtol=0, atol=1e-10 * np.abs(dense).max())


@pytest.mark.parametrize("seed", range(6))
def test_fuzz_box_problems_with_schemes_and_noise(seed):
    """Random box TVQPs up to n = 30, random schemes and noise (and the noise observer): the
    structured solver is finite, bounded, on the QP solution after t_c, and follows the dense
    solver's trajectory while neither re-initialises."""
    from foznn_planner.core.noise import parse_noise
    from foznn_planner.core.schemes import scheme_names

    rng = np.random.default_rng(1000 + seed)
    n = int(rng.integers(2, 31))
    m = int(rng.integers(0, max(1, n // 3) + 1))
    fns = _moving_box_problem(1000 + seed, n=n, m=m)
    name = scheme_names()[seed % 7]
    noise = ("none", "constant:0.2", "sine:0.3")[seed % 3]
    runs = []
    for cls in (_BoxFunctionTVQP, FunctionTVQP):
        nm = parse_noise(noise)
        cfg = SolverConfig(
            scheme=name,
            params=SchemeParameters(alpha=0.5, zeta=5 * nm.bound),
            noise_observer_gain=0.5 if seed == 5 else 0.0,
        )
        solver = ZNNSolver(cls(**fns), cfg, nm)
        zs, rec, errs = [], [], []
        for k in range(1400):
            rep = solver.step(1e-3)
            zs.append(solver.z.copy())
            rec.append(rep.recovered)
            if k % 100 == 99:
                ref = reference_state(solver.problem.data(solver.t))
                errs.append((solver.t, float(np.abs(solver.y - ref[:n]).max())))
        runs.append((np.array(zs), np.array(rec), errs, solver))
    (zb, rb, errs, sb), (zd, rd, _, _) = runs
    assert sb._box is not None
    assert np.isfinite(zb).all() and np.abs(zb).max() <= sb.config.max_state
    if name in ("ptc", "ref20", "ref39") or noise == "none":
        assert np.median([e for t, e in errs if t > 1.1]) < 5e-2
    first = np.flatnonzero(rb | rd)
    upto = int(first[0]) if first.size else len(rb)
    np.testing.assert_allclose(zb[:upto], zd[:upto], rtol=1e-7, atol=1e-7)


def test_huge_and_nonfinite_box_data_never_raise():
    """d = 1e300 and NaN data in the middle of a run: no exception, finite, bounded."""
    fns = _moving_box_problem(11)
    base_d = fns["d"]
    fns["d"] = lambda t: base_d(t) * (1e300 if 0.2 < t < 0.25 else 1.0)
    base_p = fns["p"]
    fns["p"] = lambda t: base_p(t) * (math.nan if 0.4 < t < 0.41 else 1.0)
    for recovery in (True, False):
        solver = ZNNSolver(_BoxFunctionTVQP(**fns), SolverConfig(recovery=recovery))
        assert solver._box is not None
        with np.errstate(all="ignore"):
            for _ in range(600):
                solver.step(1e-3)
                assert np.isfinite(solver.z).all()
                assert np.abs(solver.z).max() <= solver.config.max_state


class _StridedPath(DesiredPath):
    """The clover with its samples as strided views (not C-ordered) after the first 2 ms (the
    compiled step binds at its first call, on C-ordered arrays): such a path's arrays go
    through numba's dispatch instead of the compiled step's bound call."""

    def __init__(self, inner: CloverPath) -> None:
        self.inner, self.p0 = inner, inner.p0

    @property
    def duration(self) -> float:
        return self.inner.duration

    def sample(self, t: float) -> PathSample:
        if t < 2e-3:
            return self.inner.sample(t)
        spread = np.zeros((3, 6))
        spread[:, ::2] = np.array(self.inner.sample(t))
        return PathSample(spread[0, ::2], spread[1, ::2], spread[2, ::2])


class _TurningOrientation:
    """R_d(t) = exp3(t omega) R0 at a constant angular velocity omega [rad/s] (3,)."""

    def __init__(self, R0, omega) -> None:
        self.R0, self.omega = np.array(R0), np.array(omega, dtype=float)

    def orientation(self, t: float) -> OrientationSample:
        return OrientationSample(pin.exp3(t * self.omega) @ self.R0, self.omega, np.zeros(3))


def _clover_loop(
    compiled_step: bool,
    theta0,
    size,
    period,
    ticks,
    alpha=0.5,
    jump_at=None,
    strided=False,
    pose=False,
    tiny_at=None,
    noise=None,
    packed=True,
    reset_at=None,
):
    """The closed loop of eq. 21 (ideal plant; ``pose``: the pose task, turning at 0.2 rad/s)
    with or without the compiled step; rows of z, the residual and the recovery flag per tick,
    and the solver.  ``tiny_at``: at that tick the residual is set to 1e-170 (below the range
    of the compiled flow's plain sum); ``noise``: the solver's noise, assigned after it was
    built; ``packed`` False: the problem offers no bound step (the solver calls
    ``fused_box_step`` with its arrays every step); ``reset_at``: at that tick the solver is
    reset to its own state (a new z array)."""
    kin = ArmKinematics()
    path = CloverPath(kin.evaluate(theta0).position, size=size, period=period)
    if strided:
        path = _StridedPath(path)
    if pose:
        turning = _TurningOrientation(kin.flange_rotation(theta0), (0.0, 0.12, 0.16))
        task = FlangePoseTask(path, turning, 200.0)
        problem = PoseMotionTVQP.with_task(kin, task, theta0, compiled_step=compiled_step)
    else:
        problem = CyclicMotionTVQP.from_path(
            kin, path, theta0, task_gain=200.0, compiled_step=compiled_step
        )
    problem.set_measurement(0.0, theta0, np.zeros(7))
    if not packed:
        problem.bound_box_step = None  # (shadows the method: the solver finds none to call)
    solver = ZNNSolver(problem, SolverConfig(params=SchemeParameters(alpha=alpha)))
    solver.reset(0.0, reference_state(problem.data(0.0)))
    if noise is not None:
        solver.noise = noise
    theta, h = np.array(theta0, dtype=float), 1e-3
    zs, residuals, recovered = [], [], []
    for k in range(ticks):
        y = solver.y.copy()
        theta = theta + h * y
        if jump_at is not None and k == jump_at:
            theta = theta + 0.05  # a measured jump: the step is not healthy, recovery runs
        problem.set_measurement(solver.t + h, theta, y)
        if tiny_at is not None and k == tiny_at:
            solver.ws.eps[:] = 1e-170
        if reset_at is not None and k == reset_at:
            solver.reset(solver.t, solver.z.copy())
        rep = solver.step(h)
        zs.append(solver.z.copy())
        residuals.append(rep.residual)
        recovered.append(rep.recovered)
    return np.array(zs), np.array(residuals), np.array(recovered), solver


def _assert_same_run(zf, zs, flags_f, flags_s, residuals=None) -> int:
    """Two runs of the same loop (z rows, recovery flags, optionally residuals (f, s)) are the
    same to rounding up to the first tick whose recovery decision differs, and the decisions
    agree on 98 % of the ticks.  On an infeasible QP the recovery is a least-squares answer,
    and whether the next step is healthy is a threshold that rounding can flip: from there
    the runs may part.  Returns the number of ticks compared."""
    differ = np.flatnonzero(flags_f != flags_s)
    end = int(differ[0]) if differ.size else len(flags_f)
    assert np.isfinite(zf).all()
    scale = max(1.0, np.abs(zs[:end]).max())
    np.testing.assert_allclose(zf[:end], zs[:end], rtol=0, atol=1e-9 * scale)
    if residuals is not None:
        np.testing.assert_allclose(residuals[0][:end], residuals[1][:end], rtol=1e-6, atol=1e-12)
    assert np.mean(flags_f == flags_s) >= 0.98
    return end


@pytest.mark.skipif(not _kernels.AVAILABLE, reason="the compiled step needs numba")
@pytest.mark.parametrize(
    ("case", "start", "size", "period", "jump_at"),
    [
        ("clover, flat bounds", THETA0, 0.1, 10.0, None),
        # joint 4 at 2.47 rad, in its upper buffer (2.43 .. 2.71 rad): smoothed bounds, slopes
        ("joint 4 in its buffer", THETA0 + np.array([0, 0, 0, 0.9, 0, 0, 0]), 0.1, 10.0, None),
        # faster than the bounds allow: the bounds are active, the task cannot be met
        ("clover too fast", THETA0, 0.2, 1.5, None),
        ("a measured jump", THETA0, 0.1, 10.0, 300),
    ],
)
def test_the_compiled_step_equals_the_separate_calls(case, start, size, period, jump_at):
    """CyclicMotionTVQP.fused_box_step (data, structured step and rates in one compiled call)
    follows the solver's separate data / box_step / rates calls to rounding (the plain sums of
    ||epsilon||^2 and J y may differ from BLAS's in the last bit), healthy or not."""
    fused = _clover_loop(True, start, size, period, 1500, jump_at=jump_at)
    separate = _clover_loop(False, start, size, period, 1500, jump_at=jump_at)
    assert fused[3].fused and not separate[3].fused
    end = _assert_same_run(fused[0], separate[0], fused[2], separate[2], (fused[1], separate[1]))
    assert end >= 500  # (all 1500 where every tick is healthy)
    if not separate[2].any():
        assert end == 1500
    if jump_at is not None:  # the recovery ran on the compiled call's data
        assert fused[2][: end + 1].any()


@pytest.mark.skipif(not _kernels.AVAILABLE, reason="the compiled step needs numba")
@pytest.mark.parametrize(
    ("case", "start", "size", "period", "jump_at"),
    [
        ("clover, flat bounds", THETA0, 0.1, 10.0, None),
        ("joint 4 in its buffer", THETA0 + np.array([0, 0, 0, 0.9, 0, 0, 0]), 0.1, 10.0, None),
        ("a measured jump", THETA0, 0.1, 10.0, 300),
    ],
)
def test_the_compiled_pose_step_equals_the_separate_calls(case, start, size, period, jump_at):
    """The pose task (m = 6) through the compiled step: log3 / Jlog3 of the orientation rows
    compiled instead of Pinocchio's, the same trajectory to rounding, healthy or not."""
    fused = _clover_loop(True, start, size, period, 1500, jump_at=jump_at, pose=True)
    separate = _clover_loop(False, start, size, period, 1500, jump_at=jump_at, pose=True)
    assert fused[3].fused and not separate[3].fused
    assert fused[3].problem.m == 6
    end = _assert_same_run(fused[0], separate[0], fused[2], separate[2], (fused[1], separate[1]))
    if not separate[2].any():
        assert end == 1500
    if jump_at is not None:  # recovery ticks compared: the jump's own and some after it
        assert end > jump_at + 20 and fused[2][jump_at : jump_at + 20].all()


@pytest.mark.skipif(not _kernels.AVAILABLE, reason="the compiled step needs numba")
@pytest.mark.parametrize("pose", [False, True], ids=["eq. 21", "pose task"])
def test_the_packed_step_equals_the_unpacked_one_across_a_reset(pose):
    """The solver's bound step (its arrays passed as one StepOperands record) gives the
    trajectory of fused_box_step with the arrays passed one by one, bit for bit, through a
    measured jump (recovery) and a reset, which makes a new z: a bound step still holding the
    old one would leave the solver's state frozen after it."""
    kwargs = dict(jump_at=200, reset_at=500, pose=pose)
    packed = _clover_loop(True, THETA0, 0.1, 10.0, 900, **kwargs)
    unpacked = _clover_loop(True, THETA0, 0.1, 10.0, 900, packed=False, **kwargs)
    assert packed[3]._bound_step is not None and unpacked[3]._bound_step is None
    np.testing.assert_array_equal(packed[0], unpacked[0])
    np.testing.assert_array_equal(packed[2], unpacked[2])
    assert packed[2][200]  # the jump's recovery ran
    assert np.abs(np.diff(packed[0][500:, :7], axis=0)).max() > 0.0  # moving after the reset


def test_the_pose_problem_from_a_path_holds_the_start_orientation():
    kin = ArmKinematics()
    path = CloverPath(kin.evaluate(THETA0).position, size=0.1, period=10.0)
    problem = PoseMotionTVQP.from_path(kin, path, THETA0, task_gain=80.0, mu=1.0)
    assert (problem.n, problem.m) == (7, 6) and problem.task_gain == 80.0
    for t in (0.0, 3.0):
        sample = problem.desired_orientation(t)
        np.testing.assert_allclose(sample.rotation, kin.flange_rotation(THETA0), atol=1e-14)
        assert not sample.angular_velocity.any()


@pytest.mark.skipif(not _kernels.AVAILABLE, reason="the compiled step needs numba")
def test_the_compiled_log3_and_jlog3_match_pinocchio():
    """The pose rows' log3 and Jlog3 against Pinocchio's, from 1e-9 rad to pi (near pi the
    rotation vector is compared through exp3: its sign is ambiguous at pi)."""
    from foznn_planner.core._problem_kernels import jlog3_into, log3_into

    rng = np.random.default_rng(3)
    log, J = np.zeros(3), np.zeros((3, 3))
    for angle in (1e-9, 1e-6, 1e-4, 1e-3, 0.01, 0.5, 1.5, 2.5, 3.0, 3.1, math.pi - 1e-6, math.pi):
        for _ in range(50):
            axis = rng.normal(size=3)
            R = pin.exp3(angle * axis / np.linalg.norm(axis))
            theta = log3_into(R, log)
            assert theta == pytest.approx(np.linalg.norm(log), abs=1e-12)
            np.testing.assert_allclose(pin.exp3(log), R, rtol=0, atol=1e-12)
            if angle <= 3.1:
                np.testing.assert_allclose(log, pin.log3(R), rtol=0, atol=1e-12)
                jlog3_into(theta, log, J)
                # (Pinocchio's closed form loses ~1e-10 to cancellation near 1e-3 rad, where
                # the compiled one takes the Taylor series)
                np.testing.assert_allclose(J, pin.Jlog3(R), rtol=0, atol=1e-9)


@pytest.mark.skipif(not _kernels.AVAILABLE, reason="the compiled step needs numba")
def test_a_path_of_other_array_layouts_takes_the_dispatched_call():
    """The compiled step is bound to C-ordered float64 path samples; a path whose samples are
    strided views is typed by numba's dispatch instead and gives the same trajectory."""
    plain = _clover_loop(True, THETA0, 0.1, 10.0, 300)
    strided = _clover_loop(True, THETA0, 0.1, 10.0, 300, strided=True)
    assert strided[3].fused
    sample = strided[3].problem._path(0.5)
    assert not sample.position.flags.c_contiguous
    np.testing.assert_array_equal(strided[0], plain[0])
    # the planner's measurement reads the desired point as a plain vector (the bound call's)
    position = strided[3].problem.desired_position(0.5)
    assert position.flags.c_contiguous and position.dtype == np.float64
    np.testing.assert_array_equal(position, sample.position)


@pytest.mark.skipif(not _kernels.AVAILABLE, reason="the compiled step needs numba")
def test_the_compiled_step_samples_a_built_in_path_in_its_call_and_hands_out_copies():
    """The clover is sampled inside the compiled call (its planar form): the problem's desired
    sample at the step's time is the path's own, bit for bit, handed out as a copy that the
    next step does not overwrite.  (That the trajectory is a Python-sampled path's, bit for
    bit: the strided path's test above.)"""
    solver = _clover_loop(True, THETA0, 0.1, 10.0, 200)[3]
    problem = solver.problem
    assert problem._compiled_path is not None and solver.fused
    t1 = solver.t
    path = problem.task.path
    assert problem._path_sample.held(t1) is not None  # the call's sample, not Python's
    position = problem.desired_position(t1)  # read in place: the call's buffer
    assert np.shares_memory(position, problem._fused.sample)
    np.testing.assert_array_equal(position, path.sample(t1).position)
    position = position.copy()
    sample = problem.desired(t1)
    assert problem._path_sample.held(t1) is None  # handed out: a copy from now on
    assert problem.desired_position(t1) is sample.position
    np.testing.assert_array_equal(sample.position, position)
    for got, expected in zip(sample, path.sample(t1), strict=True):
        np.testing.assert_array_equal(got, expected)
    kept = [a.copy() for a in sample]
    problem.set_measurement(t1, problem.theta_meas, solver.y)
    solver.step(1e-3)
    for got, expected in zip(sample, kept, strict=True):  # not the call's buffer
        np.testing.assert_array_equal(got, expected)
    assert problem.desired(solver.t).position[0] != kept[0][0]
    np.testing.assert_array_equal(problem.desired(solver.t).position, path.sample(solver.t)[0])


@pytest.mark.skipif(not _kernels.AVAILABLE, reason="the compiled step needs numba")
def test_an_infeasible_qp_goes_straight_to_the_recovery(monkeypatch):
    """A clover faster than the bounds: its QP has no solution on most ticks.  After a
    recovery that found none (the relaxed state: solver.infeasible), the next failed step
    does not run the numpy Newton corrector (which has no solution to find either, about
    0.45 ms a tick) but the recovery, whose QP reference tells when a solution exists again."""
    calls = {"correct": 0, "infeasible recoveries": 0}
    real_correct, real_recover = ZNNSolver.correct, ZNNSolver.recover_state

    def correct(self, *args):
        calls["correct"] += 1
        return real_correct(self, *args)

    def recover_state(self, data, fallback):
        z = real_recover(self, data, fallback)
        calls["infeasible recoveries"] += self.infeasible
        return z

    monkeypatch.setattr(ZNNSolver, "correct", correct)
    monkeypatch.setattr(ZNNSolver, "recover_state", recover_state)
    zs, _, recovered, solver = _clover_loop(True, THETA0, 0.2, 1.5, 1500)
    assert solver.fused and np.isfinite(zs).all() and recovered.sum() > 500
    assert calls["infeasible recoveries"] > 0.9 * recovered.sum()
    assert calls["correct"] < 0.05 * recovered.sum(), calls
    assert np.abs(zs[:, :7]).max() <= 0.65 + 1e-4  # (the FB smoothing: ~1e-5 over)


class _PythonSampledTarget:
    """A target reference without a compiled form: its samples come from Python (the
    compiled step then takes them as arguments, as for any other path)."""

    def __init__(self, reference: TargetReference) -> None:
        self.reference, self.p0 = reference, reference.p0
        self.duration, self.is_cyclic = math.inf, False

    def sample(self, t: float) -> PathSample:
        return self.reference.sample(t)

    def orientation(self, t: float) -> OrientationSample:
        return self.reference.orientation(t)

    def compiled_form(self) -> None:
        return None


def _target_loop(mode: str, pose: bool, ticks: int = 1500):
    """The closed loop (ideal plant) on a live target: a 0.05 m/s point moving and turning
    at 0.2 rad/s, then a 0.03 m jump with a 0.05 rad turn at tick 600 (the pose task's QP
    infeasible for a while: recovery ticks), the reference advanced once per tick as the
    planner does (with its leash on the measured flange).  mode: "in-call" (the compiled step
    samples the piece in its call), "python" (the compiled step with the samples from Python),
    "separate" (no compiled step).  Rows of z, the recovery flags and the solver."""
    kin = ArmKinematics()
    p0, R0 = kin.evaluate(THETA0).position, kin.flange_rotation(THETA0)
    reference = TargetReference(p0, R0, TargetConfig(), shoulder_position(kin))
    desired = _PythonSampledTarget(reference) if mode == "python" else reference
    compiled = mode != "separate"
    if pose:
        task = FlangePoseTask(desired, desired, 200.0)
        problem = PoseMotionTVQP.with_task(kin, task, THETA0, compiled_step=compiled)
    else:
        problem = CyclicMotionTVQP.from_path(
            kin, desired, THETA0, task_gain=200.0, compiled_step=compiled
        )
    slot, h = TargetSlot(), 1e-3
    axis = np.array([0.0, 0.6, 0.8])
    problem.set_measurement(0.0, THETA0, np.zeros(7))
    reference.advance(0.0, h, 0.0, None)
    solver = ZNNSolver(problem, SolverConfig())
    solver.reset(0.0, reference_state(problem.data(0.0)))
    theta, zs, recovered = THETA0.copy(), [], []
    for k in range(ticks):
        t = solver.t
        jump = k >= 600
        position = p0 + np.array([0.05 * t + 0.03 * jump, 0.0, 0.0])
        rotation = pin.exp3((0.2 * t + 0.05 * jump) * axis) @ R0
        quaternion = pin.Quaternion(rotation).coeffs() if pose else None
        slot.offer(t, t, "base_link", position, quaternion)
        y = solver.y.copy()
        theta = theta + h * y
        problem.set_measurement(t + h, theta, y)
        # the leash as the planner has it: the flange measured at theta
        measured = kin.evaluate_pass(theta)
        reference.advance(t, h, t, slot.latest(), measured.position, measured.rotation)
        recovered.append(solver.step(h).recovered)
        zs.append(solver.z.copy())
    return np.array(zs), np.array(recovered), solver


@pytest.mark.skipif(not _kernels.AVAILABLE, reason="the compiled step needs numba")
@pytest.mark.parametrize("pose", [False, True], ids=["point target", "pose target"])
def test_the_compiled_step_samples_a_live_target_in_its_call(pose):
    """A live target's piece (and, for the pose task, its orientation) is sampled inside the
    compiled call: the same trajectory, bit for bit, as the compiled step given the samples
    from Python, and to rounding as the separate data / step / rates calls, through a moving,
    turning target and a jump."""
    in_call, flags, solver = _target_loop("in-call", pose)
    problem = solver.problem
    assert solver.fused and problem._compiled_path is not None
    assert problem._compiled_path.kind == (PIECE_POSE if pose else PIECE)
    assert not problem._step_orients  # no orientation sample in Python per tick
    python, python_flags, python_solver = _target_loop("python", pose)
    assert python_solver.fused and python_solver.problem._compiled_path is None
    np.testing.assert_array_equal(in_call, python)
    np.testing.assert_array_equal(flags, python_flags)
    separate, separate_flags, separate_solver = _target_loop("separate", pose)
    assert not separate_solver.fused
    end = _assert_same_run(in_call, separate, flags, separate_flags)
    assert end > 600 and not flags[-100:].any()  # healthy again at the end: the same state
    np.testing.assert_allclose(in_call[-1], separate[-1], rtol=0, atol=1e-8)
    # the problem's desired sample at the last step's time is the piece's
    t1 = solver.t
    np.testing.assert_array_equal(
        problem.desired_position(t1), problem.task.path.sample(t1).position
    )
    if pose:  # and its orientation, read in place from the call's buffer
        rotation = problem.desired_rotation(t1)
        assert np.shares_memory(rotation, problem._fused.orientation[0])
        np.testing.assert_array_equal(rotation, problem.task.orientation.orientation(t1)[0])
        np.testing.assert_array_equal(rotation, problem.desired_orientation(t1).rotation)


@pytest.mark.skipif(not _kernels.AVAILABLE, reason="the compiled step needs numba")
def test_the_flow_runs_in_the_compiled_call_and_the_numpy_flow_takes_a_tiny_residual(
    monkeypatch,
):
    """Without noise the PTC flow (step 1) runs inside the compiled step's call: the solver's
    own flow is not called, except at the tick whose residual is below the compiled sum's
    range, where the call gives up and the numpy flow answers; the trajectory is the separate
    calls' (which take the numpy flow at that tick too)."""
    calls = []
    original = ZNNSolver._goal

    def counted(self, h):
        calls.append(self.t)
        return original(self, h)

    monkeypatch.setattr(ZNNSolver, "_goal", counted)
    fused = _clover_loop(True, THETA0, 0.1, 10.0, 400, tiny_at=250)
    assert fused[3]._flow_in_call is not None
    assert len(calls) == 1  # the tiny tick only
    calls.clear()
    separate = _clover_loop(False, THETA0, 0.1, 10.0, 400, tiny_at=250)
    assert len(calls) == 400
    np.testing.assert_allclose(fused[0], separate[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(fused[1], separate[1], rtol=1e-6, atol=1e-12)


def test_noise_assigned_after_construction_is_injected():
    """A solver built noiseless and given a noise model later injects it (the planner assigns
    its noise to a solver it keeps): the flow leaves the compiled call, and the trajectory is
    that of a solver built with the noise."""
    from foznn_planner.core.noise import ConstantNoise

    later = _clover_loop(True, THETA0, 0.1, 10.0, 300, noise=ConstantNoise(0.5))
    assert later[3]._flow_in_call is None
    kin = ArmKinematics()
    path = CloverPath(kin.evaluate(THETA0).position, size=0.1, period=10.0)
    problem = CyclicMotionTVQP.from_path(kin, path, THETA0, task_gain=200.0, compiled_step=True)
    problem.set_measurement(0.0, THETA0, np.zeros(7))
    built = ZNNSolver(
        problem, SolverConfig(params=SchemeParameters(alpha=0.5)), noise=ConstantNoise(0.5)
    )
    built.reset(0.0, reference_state(problem.data(0.0)))
    theta, h = np.array(THETA0, dtype=float), 1e-3
    for _ in range(300):
        y = built.y.copy()
        theta = theta + h * y
        problem.set_measurement(built.t + h, theta, y)
        built.step(h)
    np.testing.assert_array_equal(later[3].z, built.z)
    noiseless = _clover_loop(True, THETA0, 0.1, 10.0, 300)
    assert np.abs(noiseless[3].z - built.z).max() > 1e-6  # the noise made a difference


@pytest.mark.skipif(not _kernels.AVAILABLE, reason="the compiled flow needs numba")
def test_the_compiled_ptc_flow_equals_the_numpy_flow():
    from foznn_planner.core.schemes import make_scheme

    rng = np.random.default_rng(7)
    out = np.empty(24)
    for alpha, zeta in ((1.0, 0.0), (0.5, 3.0), (0.25, 17.0)):
        scheme = make_scheme("ptc", SchemeParameters(alpha=alpha, zeta=zeta, t_c=1.0))
        for scale in (1e-9, 1e-3, 1.0, 50.0, 1e100):
            eps = rng.normal(size=24) * scale
            for t0 in (0.0, 0.3, 2.0):
                expected = scheme.flow(eps, t0, t0 + 1e-3)
                got = scheme.flow_into(eps, t0, t0 + 1e-3, out)
                assert got is out
                np.testing.assert_allclose(got, expected, rtol=1e-13, atol=0)
    tiny = np.full(24, 1e-160)  # outside the plain sum's range: the numpy flow answers
    assert scheme.flow_into(tiny, 0.0, 1e-3, out) is not out
    np.testing.assert_array_equal(scheme.flow_into(np.zeros(24), 0.0, 1e-3, out), np.zeros(24))


@pytest.mark.parametrize("time_scaling", [False, True], ids=["eq. 21", "time-scaled"])
def test_measure_and_step_equals_set_measurement_and_step(time_scaling):
    """ZNNSolver.measure_and_step (the measurement and the step as one compiled call) gives
    the state of set_measurement (+ set_phase) and step to the last bit; a list reading takes
    the calls in turn, a non-finite one is named by them (ValueError) on both."""
    from foznn_planner.core.planner import Planner
    from foznn_planner.parameters import planner_config

    pairs = []
    for _ in range(2):
        planner = Planner(planner_config(time_scaling=time_scaling))
        planner.start(0.0, np.array(ROS_INITIAL_POSE))
        pairs.append((planner.problem, planner.solver))
    (_, s_fast), (p_slow, s_slow) = pairs
    h = 1e-3
    theta = np.array(ROS_INITIAL_POSE)
    phase = 0.0
    for k in range(600):
        y = s_slow.z[:7].copy()
        s_dot = min(max(float(s_slow.z[7]), 0.0), 1.0) if time_scaling else 1.0
        reading = theta.tolist() if k % 50 == 7 else theta  # a list: the calls in turn
        s_fast.measure_and_step(h, reading, y.copy(), phase, s_dot)
        p_slow.set_measurement(s_slow.t, theta, y)
        if time_scaling:
            p_slow.set_phase(phase, s_dot)
        s_slow.step(h)
        assert np.array_equal(s_fast.z, s_slow.z), k
        assert s_fast.t == s_slow.t and s_fast.report.residual == s_slow.report.residual
        theta = theta + h * y
        phase += h * s_dot
    assert s_fast._measured_call is not None
    bad = theta.copy()
    bad[2] = np.nan
    with pytest.raises(ValueError):
        s_fast.measure_and_step(h, bad, s_fast.z[:7].copy(), phase, 1.0)
    with pytest.raises(ValueError):
        p_slow.set_measurement(s_slow.t, bad, s_slow.z[:7].copy())
