# SPDX-License-Identifier: Apache-2.0
"""The fixed-step and offline ZNN solvers: predefined-time convergence, noise rejection, the
explicit-Euler pitfall, recovery across jumps of the solution, singular points and a fuzz over
random (also degenerate) TVQPs.  Figures are those of the section 4.1 example at 1 kHz."""

from __future__ import annotations

import math

import numpy as np
import pytest

from foznn_planner.core.examples import PaperExample, RandomTVQP
from foznn_planner.core.noise import parse_noise
from foznn_planner.core.reference import solve_qp
from foznn_planner.core.schemes import SchemeParameters, scheme_names
from foznn_planner.core.solver import SolverConfig, ZNNSolver, integrate_offline

H = 1e-3


def make_solver(problem, scheme="ptc", alpha=0.5, noise="none", **cfg) -> ZNNSolver:
    nm = parse_noise(noise)
    params = SchemeParameters(alpha=alpha, zeta=5.0 * nm.bound)
    return ZNNSolver(problem, SolverConfig(scheme=scheme, params=params, **cfg), nm)


def run(solver: ZNNSolver, duration: float, every: int = 0):
    """Step for duration [s]; residuals per step and |y - y*|_inf every ``every`` steps."""
    steps = int(round(duration / H))
    res, rec, errs = np.empty(steps), np.zeros(steps, bool), []
    for k in range(steps):
        rep = solver.step(H)
        res[k], rec[k] = rep.residual, rep.recovered
        assert np.isfinite(solver.z).all()
        if every and (k + 1) % every == 0:
            y_star = solve_qp(solver.problem.data(solver.t)).y
            errs.append((solver.t, float(np.abs(solver.y - y_star).max())))
    return res, rec, errs


# ------------------------------------------------------------------ convergence


@pytest.mark.parametrize("alpha", [1.0, 0.5, 0.25])
def test_noise_free_residual_vanishes_by_the_predefined_time(alpha: float) -> None:
    solver = make_solver(PaperExample(), alpha=alpha)
    assert solver.report.residual > 0.5  # z0 = 0 is far from the solution
    bound = solver.scheme.settling_time_bound()  # t_c alpha^(1/alpha) <= t_c = 1 s
    res, _, errs = run(solver, 1.5, every=50)
    settled = res[int(math.ceil(bound / H)) + 1 :]
    assert np.median(settled) < 1e-12
    # the primal state is then the QP solution (up to the eps_FB smoothing of the kinks)
    assert max(e for t, e in errs if t >= 1.0) < 1e-3
    assert np.median([e for t, e in errs if t >= 1.0]) < 1e-5


def test_all_schemes_converge_noise_free_and_stay_finite() -> None:
    for name in scheme_names():
        solver = make_solver(PaperExample(), scheme=name)
        res, _, errs = run(solver, 1.6, every=100)
        assert np.median(res[1100:]) < 1e-3, name
        assert np.median([e for t, e in errs if t > 1.1]) < 1e-3, name


def test_alpha_below_one_starts_at_t0_without_inf() -> None:
    """t^(alpha-1) is infinite at t = 0: the first step must still be finite and contract."""
    for alpha in (0.1, 0.5):
        solver = make_solver(PaperExample(), alpha=alpha)
        r0 = solver.report.residual
        rep = solver.step(H)
        assert np.isfinite(solver.z).all() and rep.residual < r0


@pytest.mark.parametrize("name", ["ref18", "ref39"])
def test_steps_landing_on_and_crossing_tc(name: str) -> None:
    """[18] and [39] divide by t_c - t: steps ending exactly at t_c and straddling it."""
    solver = make_solver(PaperExample(), scheme=name)
    for h in (0.3, 0.2, 0.5):  # t = 0.3, 0.5 (not t_c), then exactly t_c = 1.0
        solver.step(h)
    assert solver.t == pytest.approx(1.0)
    assert np.isfinite(solver.z).all()
    assert solver.report.residual < 1e-5  # the QP reference's own FB residual (eps_FB 1e-6)
    solver.reset(0.0)
    solver.step(0.9995)
    solver.step(0.001)  # straddles t_c
    assert np.isfinite(solver.z).all()


def test_starting_on_the_solution_keeps_epsilon_zero() -> None:
    """epsilon / ||epsilon|| is undefined at 0: starting at z* must not produce NaN."""
    problem = PaperExample()
    z_star = solve_qp(problem.data(0.0)).state()
    solver = make_solver(problem)
    solver.reset(0.0, z_star)
    res, _, _ = run(solver, 0.5)
    assert np.isfinite(res).all()
    assert res.max() < 1e-3


# ------------------------------------------------------------------ noise


def test_noise_tolerant_schemes_reject_sine_noise() -> None:
    """Under delta = 0.1 sin t: PTC (and [20], [39]) sit at the discrete floor h |delta|;
    [38] (no noise term) settles where gamma Pi(eps) balances delta, 20x higher."""
    medians = {}
    for name in ("ptc", "ref20", "ref39", "ref38"):
        res, _, _ = run(make_solver(PaperExample(), scheme=name, noise="sine:0.1"), 2.0)
        medians[name] = float(np.median(res[1100:]))
    for name in ("ptc", "ref20", "ref39"):
        assert medians[name] < 5e-4, medians
        assert medians["ref38"] > 10 * medians[name], medians


def test_noise_observer_removes_the_slow_noise_floor() -> None:
    base = make_solver(PaperExample(), noise="constant:0.5")
    observed = make_solver(PaperExample(), noise="constant:0.5", noise_observer_gain=1.0)
    res_base, _, _ = run(base, 1.5)
    res_obs, _, _ = run(observed, 1.5)
    assert np.median(res_base[1100:]) > 1e-4
    assert np.median(res_obs[1100:]) < 1e-8


def test_offline_mode_reproduces_the_continuous_time_sliding_on_zero() -> None:
    """Offline, a noise-tolerant scheme holds epsilon = 0 exactly after t_c under sine noise;
    within the transient the PTC is far ahead of [39] (the paper's comparison)."""
    problem, noise = PaperExample(), parse_noise("sine:0.1")
    out = {}
    for name in ("ptc", "ref39"):
        cfg = SolverConfig(scheme=name, params=SchemeParameters(alpha=0.5, zeta=0.5))
        out[name] = integrate_offline(
            problem, cfg, noise, t_end=1.3, sample_step=1e-2, inner_step=1e-4
        )
    ptc, r39 = out["ptc"], out["ref39"]
    half = int(np.argmin(np.abs(ptc.t - 0.5)))
    assert ptc.residual[half] < 1e-9
    assert r39.residual[half] > 1e-3
    assert ptc.residual[ptc.t > 1.05].max() < 1e-9
    assert r39.residual[r39.t > 1.05].max() < 1e-9
    assert np.isfinite(ptc.z).all()


# ------------------------------------------------------------------ robustness


def test_literal_euler_blows_up_where_the_exact_step_does_not() -> None:
    """The measured pitfall: explicit Euler with a plain solve on the paper's example passes a
    vertex of the feasible set (P singular) and its residual explodes; the exact step stays
    at the smoothing floor."""
    euler = make_solver(PaperExample(), discretisation="euler", recovery=False)
    exact = make_solver(PaperExample())
    res_euler, _, _ = run(euler, 5.0)
    res_exact, _, errs = run(exact, 5.0, every=25)
    assert res_euler[1000:].max() > 1e2
    assert res_exact[1000:].max() < 1e-3
    assert max(e for t, e in errs if t > 1.0) < 1e-3


def test_recovery_after_jumps_of_the_solution_is_immediate() -> None:
    """y* jumps between faces of the box (t ~ pi/2, 3 pi/2): the solver re-initialises from the
    QP reference and is back on the solution at the next sample."""
    solver = make_solver(PaperExample())
    _res, rec, errs = run(solver, 6.5, every=1)
    jumps = np.flatnonzero(rec[1100:]) + 1100
    assert 1 <= len(jumps) <= 6
    err = np.array([e for _, e in errs])
    for k in jumps:
        assert err[k + 1 : k + 4].max() < 1e-3  # back within 1 ms
    assert np.mean(err[1000:] > 1e-3) < 0.005


def test_solver_never_returns_nan_even_without_recovery() -> None:
    solver = make_solver(PaperExample(), noise="paper-robot", recovery=False)
    res, _, _ = run(solver, 2.0)
    assert np.isfinite(res).all()
    assert np.abs(solver.z).max() <= solver.config.max_state


def test_configure_takes_effect_at_the_next_step() -> None:
    solver = make_solver(PaperExample(), scheme="ref38", noise="sine:0.1")
    run(solver, 1.5)
    before = solver.report.residual
    solver.configure(SolverConfig(scheme="ptc", params=SchemeParameters(alpha=0.5, zeta=0.5)))
    assert solver.scheme.name == "ptc"
    res, _, _ = run(solver, 0.3)
    assert np.median(res[100:]) < before / 10


def test_bad_arguments_are_rejected_with_clear_errors() -> None:
    solver = make_solver(PaperExample())
    for h in (0.0, -1e-3, math.nan, math.inf):
        with pytest.raises(ValueError, match="step"):
            solver.step(h)
    with pytest.raises(ValueError, match="z0"):
        solver.reset(0.0, np.full(solver.ws.dim, np.nan))
    with pytest.raises(ValueError, match="z0"):
        solver.reset(0.0, np.zeros(3))
    with pytest.raises(ValueError):
        SolverConfig(scheme="nope").validated()


@pytest.mark.parametrize("seed", range(8))
def test_fuzz_random_and_degenerate_problems(seed: int) -> None:
    """Random TVQPs up to n = 30 (degenerate ones with weakly active, repeated constraint rows),
    random schemes and noise: finite, bounded, and on the QP solution after t_c."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 31))
    m = int(rng.integers(0, max(1, n // 3) + 1))
    l = int(rng.integers(0, 2 * n + 1))
    problem = RandomTVQP(n, m, l, seed=seed, degenerate=bool(seed % 2))
    name = scheme_names()[seed % 7]
    noise = ("none", "constant:0.2", "sine:0.3")[seed % 3]
    solver = make_solver(problem, scheme=name, noise=noise)
    res, _, errs = run(solver, 1.4, every=100)
    assert np.isfinite(res).all()
    assert np.abs(solver.z).max() <= solver.config.max_state
    if name in ("ptc", "ref20", "ref39") or noise == "none":
        late = [e for t, e in errs if t > 1.1]
        assert np.median(late) < 5e-2, (n, m, l, name, noise, late)
