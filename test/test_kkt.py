# SPDX-License-Identifier: Apache-2.0
"""KKT residual epsilon (eq. 5), its linearisation P z_dot + Q z + rho (eq. 7), the FB function
(eq. 4), problem shape checks and the finite-difference fallback of FunctionTVQP."""

from __future__ import annotations

import math
import zlib

import numpy as np
import pytest

from foznn_planner.core.examples import PaperExample, RandomTVQP
from foznn_planner.core.kkt import KKTWorkspace, fischer_burmeister, kkt_residual
from foznn_planner.core.problem import TVQP, FunctionTVQP, QPData, check_shapes

EPS_FB = 1e-6


def small_data() -> QPData:
    """n = 2, m = 1, l = 2 with hand-picked numbers."""
    return QPData(
        Omega=np.array([[2.0, 0.5], [0.5, 1.0]]),
        p=np.array([1.0, -1.0]),
        A=np.array([[1.0, 2.0]]),
        b=np.array([0.5]),
        C=np.array([[1.0, 0.0], [1.0, -1.0]]),
        d=np.array([4.0, 1.0]),
    )


def eq5_residual(z: np.ndarray, data: QPData, eps_fb: float) -> np.ndarray:
    """epsilon = E z + f written out block by block as in eq. 5 (independent of kkt.py)."""
    n, m, l = data.sizes
    y, lam2 = z[:n], z[n + m :]
    E = np.zeros((n + m + l, n + m + l))
    E[:n, :n] = data.Omega
    E[:n, n : n + m] = data.A.T
    E[:n, n + m :] = data.C.T
    E[n : n + m, :n] = data.A
    E[n + m :, :n] = -data.C
    E[n + m :, n + m :] = np.eye(l)
    slack = data.d - data.C @ y
    mm = np.sqrt(slack**2 + lam2**2 + eps_fb)
    f = np.concatenate([data.p, -data.b, data.d - mm])
    return E @ z + f


def test_residual_matches_hand_computation() -> None:
    data = small_data()
    # y = (1, -1): C y = (1, 2), slack n = (3, -1); lambda_2 = (4, 0)
    z = np.array([1.0, -1.0, 0.25, 4.0, 0.0])
    eps = kkt_residual(z, data, 0.0)
    # stationarity: Omega y = (1.5, -0.5); + p = (2.5, -1.5); + A^T 0.25 = (2.75, -1.0);
    #               + C^T (4, 0) = (6.75, -1.0)
    # equality: A y - b = -1 - 0.5 = -1.5
    # FB: (3 + 4 - 5, -1 + 0 - 1) = (2, -2)
    np.testing.assert_allclose(eps, [6.75, -1.0, -1.5, 2.0, -2.0], rtol=0, atol=1e-15)
    # with the perturbation the last block is a + b - sqrt(a^2 + b^2 + eps_fb)
    eps = kkt_residual(z, data, 0.01)
    np.testing.assert_allclose(
        eps[3:], [7.0 - math.sqrt(25.01), -1.0 - math.sqrt(1.01)], rtol=0, atol=1e-15
    )
    np.testing.assert_allclose(eps[:3], [6.75, -1.0, -1.5], rtol=0, atol=1e-15)


@pytest.mark.parametrize("seed", range(4))
def test_residual_matches_block_form_of_eq5(seed: int) -> None:
    rng = np.random.default_rng(seed)
    prob = RandomTVQP(5, 2, 7, seed=seed)
    for t in (0.0, 0.37, 2.9):
        data = prob.data(t)
        z = rng.normal(size=prob.dim)
        np.testing.assert_allclose(
            kkt_residual(z, data, EPS_FB), eq5_residual(z, data, EPS_FB), rtol=1e-13, atol=1e-13
        )


def test_workspace_reuse_overwrites_and_kkt_residual_returns_copy() -> None:
    prob = RandomTVQP(4, 1, 5, seed=9)
    ws = KKTWorkspace(prob.n, prob.m, prob.l)
    rng = np.random.default_rng(1)
    z1, z2 = rng.normal(size=(2, prob.dim))
    first = kkt_residual(z1, prob.data(0.3), EPS_FB)
    ws.evaluate(z2, prob.data(1.1), EPS_FB, prob.rates(1.1, z2[:4]))
    ws.evaluate(z1, prob.data(0.3), EPS_FB)
    np.testing.assert_allclose(ws.eps, first, rtol=0, atol=1e-14)
    first[0] += 1.0  # a copy: changing it leaves the workspace alone
    assert ws.eps[0] != first[0]


# ------------------------------------------------------------------ FB function (eq. 4)


def test_fischer_burmeister_zero_set() -> None:
    eps = 1e-6
    # phi(a, b) = 0  <=>  a > 0, b > 0, a b = eps / 2
    a = np.array([1.0, 5e-7, 1e-3, 2.0, 1e-6])
    b = eps / (2.0 * a)
    np.testing.assert_allclose(fischer_burmeister(a, b, eps), 0.0, atol=1e-15)
    np.testing.assert_allclose(fischer_burmeister(b, a, eps), 0.0, atol=1e-15)
    # points that violate one of the three conditions are not zeros
    bad_a = np.array([1.0, 1.0, -1.0, 0.0, 0.0, 2.0, -eps / 2])
    bad_b = np.array([0.0, 2 * eps, -eps / 2, 0.0, 1.0, 1e-7, -1.0])
    assert np.all(np.abs(fischer_burmeister(bad_a, bad_b, eps)) > 1e-8)
    # exact complementarity at eps = 0: zero iff a >= 0, b >= 0, a b = 0
    np.testing.assert_allclose(
        fischer_burmeister(np.array([0.0, 3.0, 0.0]), np.array([2.0, 0.0, 0.0]), 0.0), 0.0
    )
    assert fischer_burmeister(np.array([-1.0]), np.array([0.0]), 0.0)[0] == -2.0
    # sign: positive when ab > eps/2 (both positive), negative when 0 < ab < eps/2
    assert fischer_burmeister(np.array([1.0]), np.array([1.0]), eps)[0] > 0.0
    assert fischer_burmeister(np.array([1e-4]), np.array([1e-4]), eps)[0] < 0.0


# ------------------------------------------------------------------ P and Q z + rho (eq. 7)


def central_eps_rate(
    prob: TVQP, z0: np.ndarray, zdot: np.ndarray, t: float, eps_fb: float, h: float = 1e-5
) -> np.ndarray:
    """d/dt epsilon(z0 + (s - t) zdot, s) at s = t by a fourth-order central difference."""

    def e(s: float) -> np.ndarray:
        return kkt_residual(z0 + (s - t) * zdot, prob.data(s), eps_fb)

    return (8 * (e(t + h) - e(t - h)) - (e(t + 2 * h) - e(t - 2 * h))) / (12 * h)


def problems() -> list[tuple[str, TVQP]]:
    out: list[tuple[str, TVQP]] = [("paper", PaperExample())]
    for seed, (n, m, l) in enumerate([(3, 1, 4), (6, 2, 12), (9, 4, 5), (4, 0, 6), (5, 2, 0)]):
        out.append((f"random{n}-{m}-{l}", RandomTVQP(n, m, l, seed=seed)))
    out.append(("random-degenerate", RandomTVQP(6, 2, 9, seed=11, degenerate=True)))
    return out


def _scale(v: np.ndarray) -> float:
    return max(1.0, float(np.abs(v).max()))


@pytest.mark.parametrize("name,prob", problems(), ids=[p[0] for p in problems()])
@pytest.mark.parametrize("eps_fb", [1e-6, 0.1])
def test_linearisation_matches_finite_differences(name: str, prob: TVQP, eps_fb: float) -> None:
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    ws = KKTWorkspace(prob.n, prob.m, prob.l)
    for t in rng.uniform(0.0, 6.0, size=4):
        z = rng.normal(size=prob.dim)
        z[prob.n + prob.m :] = rng.uniform(0.2, 2.0, size=prob.l)  # away from the FB kink
        zdot = rng.normal(size=prob.dim)
        ws.evaluate(z, prob.data(t), eps_fb, prob.rates(t, z[: prob.n]))
        # combined: d epsilon/dt = P z_dot + Q z + rho
        fd = central_eps_rate(prob, z, zdot, t, eps_fb)
        lin = ws.P @ zdot + ws.qz_rho
        np.testing.assert_allclose(lin, fd, rtol=0, atol=1e-7 * _scale(fd))
        # separately: z fixed -> Q z + rho; t frozen -> P is the Jacobian
        fd_t = central_eps_rate(prob, z, np.zeros_like(z), t, eps_fb)
        np.testing.assert_allclose(ws.qz_rho, fd_t, rtol=0, atol=1e-7 * _scale(fd_t))
        data = prob.data(t)
        jac = np.empty((prob.dim, prob.dim))
        h = 1e-6
        for j in range(prob.dim):
            dz = np.zeros(prob.dim)
            dz[j] = h
            jac[:, j] = (
                kkt_residual(z + dz, data, eps_fb) - kkt_residual(z - dz, data, eps_fb)
            ) / (2 * h)
        np.testing.assert_allclose(ws.P, jac, rtol=0, atol=1e-7 * _scale(jac))


def test_linearisation_near_the_fb_kink() -> None:
    """Slack and multiplier both ~ sqrt(eps_fb): the FB curvature is large, eq. 7 still holds."""
    prob = PaperExample()
    ws = KKTWorkspace(2, 1, 4)
    t = 0.8
    z = np.array([1.0 - 3e-4, 0.2, 0.1, 5e-4, 0.0, 0.0, 2e-4])  # slack of row 0 is 3e-4
    zdot = np.array([0.3, -0.1, 0.2, -0.4, 0.0, 0.1, 0.2])
    ws.evaluate(z, prob.data(t), EPS_FB, prob.rates(t, z[:2]))
    fd = central_eps_rate(prob, z, zdot, t, EPS_FB, h=1e-7)
    np.testing.assert_allclose(ws.P @ zdot + ws.qz_rho, fd, rtol=0, atol=1e-6)


def test_jacobian_false_leaves_fb_rows_of_p_untouched() -> None:
    prob = PaperExample()
    ws = KKTWorkspace(2, 1, 4)
    z = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7])
    ws.evaluate(z, prob.data(0.5), EPS_FB)
    saved = ws.P[3:].copy()
    ws.evaluate(z * 2, prob.data(0.5), EPS_FB, jacobian=False)
    np.testing.assert_array_equal(ws.P[3:], saved)
    np.testing.assert_allclose(ws.eps, kkt_residual(z * 2, prob.data(0.5), EPS_FB), atol=1e-15)


# ------------------------------------------------------------------ FunctionTVQP


def paper_as_functions(analytic: tuple[str, ...] = ()) -> FunctionTVQP:
    pe = PaperExample()
    names = ("Omega", "p", "A", "b", "C", "d")
    fns = [lambda t, k=k: getattr(pe.data(t), k) for k in names]
    dots = {f"{k}_dot": (lambda t, k=k: getattr(pe.rates(t, np.zeros(2)), k)) for k in analytic}
    return FunctionTVQP(*fns, **dots)


@pytest.mark.parametrize("analytic", [(), ("Omega", "b"), ("Omega", "p", "A", "b", "C", "d")])
def test_function_tvqp_finite_difference_rates_match_analytic(analytic: tuple[str, ...]) -> None:
    pe = PaperExample()
    prob = paper_as_functions(analytic)
    assert (prob.n, prob.m, prob.l, prob.dim) == (2, 1, 4, 7)
    for t in np.linspace(0.0, 7.0, 23):
        got, want = prob.rates(t, np.zeros(2)), pe.rates(t, np.zeros(2))
        for name in ("Omega", "p", "A", "b", "C", "d"):
            np.testing.assert_allclose(
                getattr(got, name),
                getattr(want, name),
                rtol=0,
                atol=1e-8,
                err_msg=f"{name} at t={t}",
            )
        d_got, d_want = prob.data(t), pe.data(t)
        for name in ("Omega", "p", "A", "b", "C", "d"):
            np.testing.assert_array_equal(getattr(d_got, name), getattr(d_want, name))


def test_function_tvqp_uses_analytic_derivative_when_given() -> None:
    """A deliberately wrong analytic b_dot must be returned as is (no silent FD)."""
    pe = PaperExample()
    fns = [lambda t, k=k: getattr(pe.data(t), k) for k in ("Omega", "p", "A", "b", "C", "d")]
    prob = FunctionTVQP(*fns, b_dot=lambda t: np.array([123.0]))
    assert prob.rates(0.4, np.zeros(2)).b[0] == 123.0


def test_function_tvqp_rejects_bad_input() -> None:
    pe = PaperExample()
    fns = [lambda t, k=k: getattr(pe.data(t), k) for k in ("Omega", "p", "A", "b", "C", "d")]
    for step in (0.0, -1e-6, math.nan):
        with pytest.raises(ValueError, match="fd_step"):
            FunctionTVQP(*fns, fd_step=step)
    bad = list(fns)
    bad[0] = lambda t: np.eye(3)  # Omega 3x3 with n = 2
    with pytest.raises(ValueError, match="Omega"):
        FunctionTVQP(*bad)
    bad = list(fns)
    bad[4] = lambda t: np.ones((4, 3))  # C with the wrong number of columns
    with pytest.raises(ValueError, match="C"):
        FunctionTVQP(*bad)


# ------------------------------------------------------------------ shapes


def test_check_shapes_names_the_offending_array() -> None:
    good = small_data()
    check_shapes(good, 2, 1, 2)  # fits: no exception
    cases = {
        "Omega": np.eye(3),
        "p": np.ones(3),
        "A": np.ones((2, 2)),
        "b": np.ones(2),
        "C": np.ones((2, 3)),
        "d": np.ones((2, 1)),
    }
    for name, wrong in cases.items():
        arrays = {k: getattr(good, k) for k in ("Omega", "p", "A", "b", "C", "d")}
        arrays[name] = wrong
        with pytest.raises(ValueError, match=rf"\b{name}\b"):
            check_shapes(QPData(**arrays), 2, 1, 2)
    with pytest.raises(ValueError):
        check_shapes(good, 2, 1, 3)  # sizes that do not fit the data
    with pytest.raises(ValueError):
        check_shapes(good, 3, 1, 2)


def test_qpdata_sizes_and_finiteness() -> None:
    data = small_data()
    assert data.sizes == (2, 1, 2)
    assert data.is_finite()
    data.d = np.array([1.0, math.inf])
    assert not data.is_finite()
    data.d = np.array([1.0, 1.0])
    data.Omega = np.array([[math.nan, 0.0], [0.0, 1.0]])
    assert not data.is_finite()


@pytest.mark.parametrize("sizes", [(0, 0, 0), (0, 1, 1), (-1, 0, 0), (2, -1, 0), (2, 0, -1)])
def test_workspace_rejects_bad_sizes(sizes: tuple[int, int, int]) -> None:
    with pytest.raises(ValueError):
        KKTWorkspace(*sizes)


def test_workspace_accepts_problems_without_constraints() -> None:
    ws = KKTWorkspace(3, 0, 0)
    data = QPData(
        np.eye(3), np.ones(3), np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)), np.zeros(0)
    )
    eps = ws.evaluate(np.array([1.0, 2.0, 3.0]), data, EPS_FB)
    np.testing.assert_allclose(eps, [2.0, 3.0, 4.0])
    np.testing.assert_allclose(ws.P, np.eye(3))
