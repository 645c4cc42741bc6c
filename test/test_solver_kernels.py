# SPDX-License-Identifier: Apache-2.0
"""The compiled step (numba) and the numpy path compute the same thing."""

import math

import numpy as np
import pytest

from foznn_planner.core import _kernels
from foznn_planner.core.examples import PaperExample, RandomTVQP
from foznn_planner.core.kkt import KKTWorkspace
from foznn_planner.core.noise import parse_noise
from foznn_planner.core.problem import FunctionTVQP
from foznn_planner.core.schemes import SchemeParameters
from foznn_planner.core.solver import SolverConfig, ZNNSolver

pytestmark = pytest.mark.skipif(not _kernels.AVAILABLE, reason="numba not installed")


def _trajectory(problem, use_jit, steps, noise="none", scheme="ptc"):
    nm = parse_noise(noise)
    cfg = SolverConfig(scheme=scheme, params=SchemeParameters(alpha=0.5, zeta=5 * nm.bound))
    solver = ZNNSolver(problem, cfg, nm, use_jit=use_jit)
    out = np.empty((steps, problem.dim))
    for k in range(steps):
        solver.step(1e-3)
        out[k] = solver.z
    return out


@pytest.mark.parametrize("noise", ["none", "sine:0.1"])
def test_kernel_and_numpy_paths_agree_on_the_paper_example(noise):
    problem = PaperExample()
    fast = _trajectory(problem, True, 1400, noise)  # before the first jump of y* (t = 1.57 s)
    slow = _trajectory(problem, False, 1400, noise)
    np.testing.assert_allclose(fast, slow, atol=1e-8, rtol=1e-8)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kernel_and_numpy_paths_agree_on_random_problems(seed):
    problem = RandomTVQP(7, 3, 14, seed=seed)
    fast = _trajectory(problem, True, 300, scheme="ref38")
    slow = _trajectory(problem, False, 300, scheme="ref38")
    np.testing.assert_allclose(fast, slow, atol=1e-7, rtol=1e-7)


def test_kernel_evaluate_matches_the_numpy_workspace():
    problem = RandomTVQP(5, 2, 8, seed=4)
    rng = np.random.default_rng(0)
    z = rng.normal(size=problem.dim)
    data, rates = problem.data(0.3), problem.rates(0.3, z[:5])
    ref = KKTWorkspace(5, 2, 8)
    ref.evaluate(z, data, 1e-6, rates)
    eps, P = np.zeros(problem.dim), np.zeros((problem.dim, problem.dim))
    lam1, lam2, qzr = np.zeros(8), np.zeros(8), np.zeros(problem.dim)
    _kernels.evaluate(
        z, data.Omega, data.p, data.A, data.b, data.C, data.d, 1e-6, 5, 2, 8, eps, P, lam1, lam2
    )
    _kernels.rates(z, rates.Omega, rates.p, rates.A, rates.b, rates.C, rates.d, 5, 2, 8, lam1, qzr)
    np.testing.assert_allclose(eps, ref.eps, atol=1e-14)
    np.testing.assert_allclose(P, ref.P, atol=1e-14)
    np.testing.assert_allclose(qzr, ref.qz_rho, atol=1e-14)


def test_lu_solve_reports_a_singular_matrix_and_solves_a_regular_one():
    rng = np.random.default_rng(1)
    N = 9
    LU, piv, out = np.zeros((N, N)), np.zeros(N, dtype=np.int64), np.zeros(N)
    M = rng.normal(size=(N, N))
    rhs = rng.normal(size=N)
    assert _kernels.lu_solve(M, rhs, LU, piv, out)
    np.testing.assert_allclose(M @ out, rhs, atol=1e-10)
    M[3] = M[5]  # rank deficient
    assert not _kernels.lu_solve(M, rhs, LU, piv, out)


def test_singular_kkt_matrix_falls_back_and_stays_finite():
    # two identical equality rows: A is rank deficient, so P is exactly singular
    problem = FunctionTVQP(
        Omega=lambda t: np.eye(2),
        p=lambda t: np.array([math.cos(t), 1.0]),
        A=lambda t: np.array([[1.0, 1.0], [1.0, 1.0]]),
        b=lambda t: np.array([math.sin(t), math.sin(t)]),
        C=lambda t: np.zeros((0, 2)),
        d=lambda t: np.zeros(0),
    )
    solver = ZNNSolver(problem, SolverConfig(), use_jit=True)
    for _ in range(200):
        solver.step(1e-3)
        assert np.isfinite(solver.z).all()
    assert solver.report.fallback_solves > 0
    y = solver.y
    assert abs(y[0] + y[1] - math.sin(solver.t)) < 1e-6


#: The compiled functions that open a native record (a numba structref: its fields need
#: numba's runtime), with the runtime; every other kernel of the tick is compiled without it.
RECORD_KERNELS = {
    "make_step_operands",
    "arm_box_step_packed",
    "make_measured_step_operands",
    "measured_step",
    "make_tick_operands",
    "gate_measure_guard",
    "planner_tick",
    "make_target_tick_operands",
    "planner_target_tick",
    "_solver_step",
}


def _compiled_functions():
    from numba.core.registry import CPUDispatcher

    from foznn_planner.core import (
        _path_kernels,
        _planner_kernels,
        _problem_kernels,
        _target_kernels,
        kinematics,
    )

    modules = (_kernels, _path_kernels, _planner_kernels, _problem_kernels, _target_kernels)
    found = {}
    for module in (*modules, kinematics):
        for name, value in vars(module).items():
            if isinstance(value, CPUDispatcher) and value.py_func.__module__ == module.__name__:
                found[f"{module.__name__}.{name}"] = value
    return found


def _holds_an_array(typ) -> bool:
    from numba.core import types

    if isinstance(typ, types.Array):
        return True
    return isinstance(typ, types.BaseTuple) and any(_holds_an_array(t) for t in typ.types)


def test_the_ticks_kernels_run_without_numbas_runtime_and_return_no_array():
    """The kernels count no references and allocate nothing (``_kernels.kernel``); one that
    handed an array back to a caller with the runtime would free it a reference early (a
    heap corruption, not an error), so none may return one, after the ticks that compile
    them: clover, time-scaled clover, a position and a pose target."""
    from foznn_planner.core.kinematics import ArmKinematics
    from foznn_planner.core.planner import warm_up
    from foznn_planner.parameters import planner_config

    kinematics = ArmKinematics()
    for values in (
        {},
        {"time_scaling": True},
        {"path_kind": "target"},
        {"path_kind": "target", "task": "pose"},
    ):
        warm_up(planner_config(**values), kinematics)
    functions = _compiled_functions()
    assert {name.rsplit(".", 1)[1] for name in functions} >= RECORD_KERNELS | {
        "box_step",
        "arm_box_step",
        "_chain_pass",
        "history_integral",
    }
    for name, dispatcher in functions.items():
        with_runtime = dispatcher.targetoptions.get("_nrt", True)
        assert with_runtime == (name.rsplit(".", 1)[1] in RECORD_KERNELS), name
        if with_runtime:
            continue
        for signature in dispatcher.nopython_signatures:
            assert not _holds_an_array(signature.return_type), (name, signature)
    # the ticks bound these (each has its own signatures, loaded from the cache or compiled)
    for bound in ("_planner_kernels.history_integral", "_kernels.box_step", "_kernels.ptc_flow"):
        assert functions[f"foznn_planner.core.{bound}"].nopython_signatures, bound
