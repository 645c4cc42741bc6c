# SPDX-License-Identifier: Apache-2.0
"""The seven design formulas of Table 2: instantaneous rates against the formulas written out
here, exact flows against fine RK4 integrations, monotonicity, and finite/predefined-time
settling."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from foznn_planner.core.schemes import (
    SCHEMES,
    SchemeParameters,
    make_scheme,
    scheme_names,
)

ALL = ("ptc", "ref11", "ref18", "ref19", "ref20", "ref38", "ref39")
DEFAULT = SchemeParameters()  # gamma 2, t_c 1, r 0.5, kappa 0.5, alpha 1, zeta 0
ODD = SchemeParameters(gamma=3.0, t_c=1.5, r=0.3, kappa=0.4, alpha=0.6, zeta=0.7)
EPS_VECTORS = (
    np.array([0.8, -1.3, 0.25, 2.2, -0.4]),
    np.array([1e-3, -5.0, 0.0, 0.6]),  # includes an exact zero component
)


def sgn(x: np.ndarray) -> np.ndarray:
    return np.sign(x)


def table2_rate(name: str, p: SchemeParameters, e: np.ndarray, t: float) -> np.ndarray:
    """g(t) Pi(epsilon, t) of Table 2, written out independently of schemes.py."""
    g, r, ax = p.gamma, p.r, np.abs(e)
    if name == "ptc":
        v = math.sqrt(float(e @ e))
        unit = e / v
        return (
            math.pi
            / (2 * p.kappa * p.t_c**p.alpha)
            * t ** (p.alpha - 1)
            * (v ** (1 - p.kappa) + v ** (1 + p.kappa))
            * unit
            + p.zeta * unit
        )
    if name == "ref11":
        return g * np.exp(ax**r) * ax ** (1 - r) * sgn(e) / r
    if name == "ref18":
        if t < p.t_c:
            return g * (np.exp(e) - 1) / ((p.t_c - t) * np.exp(e))
        return g * e
    if name == "ref19":
        return g * (e + ax**r * sgn(e) + ax ** (1 / r) * sgn(e))
    if name == "ref20":
        return g * (np.exp(ax**r) * ax ** (1 - r) * sgn(e) / r + p.zeta * sgn(e))
    if name == "ref38":
        return g * (e + ax**r * sgn(e))
    if name == "ref39":
        if t < p.t_c:
            return g * e / (p.t_c - t)
        xi = p.zeta / p.gamma
        return g * (e + ax**r * sgn(e) + xi * sgn(e))
    raise AssertionError(name)


def test_scheme_registry() -> None:
    assert scheme_names() == list(ALL)
    assert set(SCHEMES) == set(ALL)
    for name in ALL:
        s = make_scheme(name)
        assert s.name == name
        assert s.params == DEFAULT
    # noise rejection flags as in the last column of Table 2
    assert {n for n in ALL if make_scheme(n).rejects_noise} == {"ptc", "ref20", "ref39"}


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("params", [DEFAULT, ODD], ids=["default", "odd"])
def test_rate_matches_table2(name: str, params: SchemeParameters) -> None:
    s = make_scheme(name, params)
    times = (0.2, 0.9 * params.t_c, params.t_c, params.t_c + 0.5, 3.7)
    for e in EPS_VECTORS:
        for t in times:
            np.testing.assert_allclose(
                s.rate(e, t),
                table2_rate(name, params, e, t),
                rtol=1e-13,
                atol=1e-13,
                err_msg=f"t={t}",
            )


def test_rate_hand_values() -> None:
    """A few numbers worked out by hand (default parameters)."""
    e = np.array([4.0, -1.0])
    # ref38: 2 (e + sqrt|e| sign e) = (2 (4 + 2), 2 (-1 - 1))
    np.testing.assert_allclose(make_scheme("ref38").rate(e, 0.0), [12.0, -4.0])
    # ref19: 2 (e + sqrt|e| sign e + e^2 sign e) = (2 (4 + 2 + 16), 2 (-1 - 1 - 1))
    np.testing.assert_allclose(make_scheme("ref19").rate(e, 0.0), [44.0, -6.0])
    # ref11: 2 exp(sqrt|e|) sqrt|e| sign e / 0.5 = (4 e^2 2, -4 e^1)
    np.testing.assert_allclose(
        make_scheme("ref11").rate(e, 0.0), [8 * math.exp(2.0), -4 * math.exp(1.0)]
    )
    # ref39 before t_c at t = 0.5: 2 e / 0.5;  after, with zeta = 1 -> xi = 0.5
    np.testing.assert_allclose(make_scheme("ref39").rate(e, 0.5), [16.0, -4.0])
    s39 = make_scheme("ref39", SchemeParameters(zeta=1.0))
    np.testing.assert_allclose(s39.rate(e, 1.0), [2 * (4 + 2 + 0.5), 2 * (-1 - 1 - 0.5)])
    # ref18 after t_c: 2 e; before, at t = 0.75: 2 (1 - e^-e) / 0.25
    s18 = make_scheme("ref18")
    np.testing.assert_allclose(s18.rate(e, 2.0), [8.0, -2.0])
    np.testing.assert_allclose(s18.rate(e, 0.75), 8 * (1 - np.exp(-e)))
    # ptc alpha = 1, kappa = 1/2, t_c = 1: ||e|| = 5 for (3, 4);
    # pi/(2 * 0.5) (sqrt 5 + 5 sqrt 5) e / 5 + zeta e / 5
    e = np.array([3.0, 4.0])
    ptc = make_scheme("ptc", SchemeParameters(zeta=0.5))
    want = (math.pi * 6 * math.sqrt(5.0) + 0.5) * e / 5
    np.testing.assert_allclose(ptc.rate(e, 0.3), want)
    # alpha = 1/2 at t = 0.25: the gain t^(alpha - 1) = 2
    ptc = make_scheme("ptc", SchemeParameters(alpha=0.5))
    np.testing.assert_allclose(ptc.rate(e, 0.25), 2 * math.pi * 6 * math.sqrt(5.0) * e / 5)


def test_rate_of_zero_is_zero() -> None:
    z = np.zeros(3)
    for name in ALL:
        for t in (0.3, 2.0):
            np.testing.assert_array_equal(make_scheme(name, ODD).rate(z, t), 0.0)


# ------------------------------------------------------------------ flows vs RK4


def rk4(
    f: Callable[[np.ndarray, float], np.ndarray], y: np.ndarray, t0: float, t1: float, steps: int
) -> np.ndarray:
    h = (t1 - t0) / steps
    t = t0
    for _ in range(steps):
        k1 = f(y, t)
        k2 = f(y + 0.5 * h * k1, t + 0.5 * h)
        k3 = f(y + 0.5 * h * k2, t + 0.5 * h)
        k4 = f(y + h * k3, t + h)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += h
    return y


def rk4_design_formula(
    name: str, p: SchemeParameters, e: np.ndarray, t0: float, t1: float, steps: int = 100
) -> np.ndarray:
    return rk4(lambda y, t: -table2_rate(name, p, y, t), e, t0, t1, steps)


def is_split(name: str, p: SchemeParameters, t0: float) -> bool:
    """Whether flow() combines several exact flows by Lie splitting (local error O(h^2))."""
    if name == "ref19":
        return True
    if name in ("ptc", "ref20"):
        return p.zeta > 0.0
    if name == "ref39":
        return t0 >= p.t_c and p.zeta > 0.0
    return False


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize(
    "params",
    [DEFAULT, ODD, SchemeParameters(alpha=0.5, zeta=0.3)],
    ids=["default", "odd", "ptc-half"],
)
def test_flow_matches_rk4_over_one_step(name: str, params: SchemeParameters) -> None:
    s = make_scheme(name, params)
    e0 = EPS_VECTORS[0]
    h = 1e-3
    for t0 in (0.3, params.t_c - 5 * h, params.t_c - 2 * h, params.t_c, params.t_c + 0.2, 2.5):
        got = s.flow(e0, t0, t0 + h)
        # 1000 RK4 substeps: near t_c the 1/(t_c - t) gains of [18], [39] vary fast
        ref = rk4_design_formula(name, params, e0, t0, t0 + h, steps=1000)
        err = float(np.abs(got - ref).max())
        if not is_split(name, params, t0):
            # exact flow; the bound is RK4's own error next to t_c (1e-11 elsewhere)
            assert err <= 2e-11 * np.abs(e0).max(), (t0, err)
        else:  # Lie splitting: O(h^2) local error with a constant ~ gamma^2 |e|
            assert err <= 30 * params.gamma**2 * h**2 * np.abs(e0).max(), (t0, err)
            # ... and it is second order: halving the step quarters the error
            got2 = s.flow(e0, t0, t0 + h / 2)
            ref2 = rk4_design_formula(name, params, e0, t0, t0 + h / 2)
            err2 = float(np.abs(got2 - ref2).max())
            assert 3.5 < err / err2 < 4.5, (t0, err, err2)


@pytest.mark.parametrize("name", ALL)
def test_composed_flow_follows_rk4_over_long_windows(name: str) -> None:
    """0.4 s of 1 ms flow steps, before and after t_c, against a fine RK4 of the same ODE."""
    params = SchemeParameters(zeta=0.2, t_c=1.0)
    s = make_scheme(name, params)
    e0 = np.array([0.9, -1.6, 2.0])
    for t0, t1 in ((0.1, 0.5), (1.3, 1.7)):
        e = e0.copy()
        for k in range(400):
            e = s.flow(e, t0 + k * 1e-3, t0 + (k + 1) * 1e-3)
        ref = rk4_design_formula(name, params, e0, t0, t1, steps=4000)
        # exact flows agree to RK4's accuracy (it cannot end exactly at a finite settling time:
        # [11] settles inside the first window); Lie splitting leaves O(h) globally
        tol = 5e-3 if is_split(name, params, t0) else 1e-8
        np.testing.assert_allclose(e, ref, rtol=0, atol=tol * np.abs(e0).max())


def ptc_norm_rk4_in_s(
    p: SchemeParameters, v0: float, t0: float, t1: float, steps: int = 2000
) -> float:
    """||epsilon|| of the PTC flow integrated in s = t^alpha, where the t^(alpha-1) gain is
    smooth: dV/ds = -(pi / (2 kappa alpha t_c^alpha)) (V^(1-k) + V^(1+k)) - zeta s^(1/a-1)/a."""
    a, k = p.alpha, p.kappa

    def f(v: np.ndarray, s: float) -> np.ndarray:
        vv = max(float(v[0]), 0.0)
        power = math.pi / (2 * k * a * p.t_c**a) * (vv ** (1 - k) + vv ** (1 + k))
        return np.array([-power - p.zeta * s ** (1 / a - 1) / a])

    return float(rk4(f, np.array([v0]), t0**a, t1**a, steps)[0])


@pytest.mark.parametrize("alpha", [0.25, 0.5, 0.8])
@pytest.mark.parametrize("zeta", [0.0, 0.5])
@pytest.mark.parametrize("t0", [0.0, 0.01, 0.4])
def test_ptc_flow_matches_integration_in_t_to_the_alpha(
    alpha: float, zeta: float, t0: float
) -> None:
    """Windows starting at t = 0, where t^(alpha-1) is infinite: the flow stays finite."""
    p = SchemeParameters(alpha=alpha, zeta=zeta, kappa=0.5)
    s = make_scheme("ptc", p)
    direction = np.array([0.6, -0.8, 0.0])
    v0 = 1e4  # large enough to survive the first window even for alpha = 1/4
    for h in (1e-4, 1e-3):
        got = s.flow(v0 * direction, t0, t0 + h)
        assert np.isfinite(got).all()
        v_got = float(np.linalg.norm(got))
        v_ref = ptc_norm_rk4_in_s(p, v0, t0, t0 + h)
        assert v_ref > 0.0
        if zeta == 0.0:  # exact flow vs RK4 of a stiff ODE (V falls from 1e4 to ~1)
            assert abs(v_got - v_ref) <= 1e-7 * max(v_ref, 1.0), (h, v_got, v_ref)
        else:  # Lie splitting of the zeta term: never off by more than its own zeta h
            assert abs(v_got - v_ref) <= zeta * h, (h, v_got, v_ref)
        np.testing.assert_allclose(got / v_got, direction, atol=1e-15)


@pytest.mark.parametrize("name", ["ref18", "ref39"])
@pytest.mark.parametrize("gamma", [0.7, 2.0, 3.5])
def test_flow_straddling_tc_reaches_zero_there(name: str, gamma: float) -> None:
    """Before t_c the residual is driven to 0 exactly at t_c, and 0 is an equilibrium after."""
    p = SchemeParameters(gamma=gamma, t_c=1.0, zeta=0.4)
    s = make_scheme(name, p)
    e0 = np.array([0.5, -2.0, 7.0])
    for t0, t1 in ((0.9995, 1.0005), (0.5, 1.0), (0.0, 3.0), (1.0 - 1e-12, 1.0 + 1e-12)):
        np.testing.assert_array_equal(s.flow(e0, t0, t1), 0.0)
    # approaching t_c the residual shrinks like (t_c - t)^gamma ([39]; [18] the same in
    # e^e - 1): a thousand times closer, gamma*3 orders of magnitude smaller
    near = np.abs(s.flow(e0, 0.5, 1.0 - 1e-3))
    nearer = np.abs(s.flow(e0, 0.5, 1.0 - 1e-6))
    assert np.all(nearer <= near * 1e-3**gamma * 10.0)
    # a window ending just before t_c is exact against RK4
    got = s.flow(e0, 0.997, 0.999)
    ref = rk4_design_formula(name, p, e0, 0.997, 0.999, steps=2000)
    np.testing.assert_allclose(got, ref, rtol=1e-8, atol=1e-12)


# ------------------------------------------------------------------ qualitative properties


def random_eps(rng: np.random.Generator, size: int = 6) -> np.ndarray:
    mags = 10.0 ** rng.uniform(-300, 6, size=size)
    e = rng.choice([-1.0, 1.0], size=size) * mags
    e[rng.random(size) < 0.2] = 0.0
    return e


@pytest.mark.parametrize("name", ALL)
def test_flow_is_monotone_and_never_overshoots(name: str) -> None:
    rng = np.random.default_rng(7)
    for params in (DEFAULT, ODD, SchemeParameters(alpha=0.25, zeta=3.0)):
        s = make_scheme(name, params)
        for _ in range(200):
            e = random_eps(rng)
            t0 = float(rng.choice([0.0, rng.uniform(0, 3), params.t_c]))
            t1 = t0 + float(10.0 ** rng.uniform(-6, 0.5))
            out = s.flow(e, t0, t1)
            assert out.shape == e.shape
            assert np.isfinite(out).all(), (e, t0, t1)
            if name == "ptc":  # direction kept, norm shrinks: out = c e with 0 <= c <= 1
                v, v1 = np.linalg.norm(e), np.linalg.norm(out)
                assert v1 <= v
                if v1 > 0.0:
                    np.testing.assert_allclose(out / v1, e / v, atol=1e-12)
            else:
                assert np.all(np.abs(out) <= np.abs(e))
                assert np.all(np.sign(out) * np.sign(e) >= 0.0)
                assert np.all(out[e == 0.0] == 0.0)


@pytest.mark.parametrize("name", ALL)
def test_flow_of_zero_is_zero_and_empty_window_is_identity(name: str) -> None:
    for params in (DEFAULT, ODD):
        s = make_scheme(name, params)
        for t0, t1 in ((0.0, 0.5), (0.7, 2.0), (3.0, 3.001)):
            np.testing.assert_array_equal(s.flow(np.zeros(4), t0, t1), 0.0)
        e = np.array([0.3, -2.0, 5.0])
        for t in (0.4, params.t_c + 0.1):  # zero-length window (not at t_c: there ref18/39 hit 0)
            np.testing.assert_allclose(s.flow(e, t, t), e, rtol=1e-15)


def test_flows_do_not_overflow_for_huge_residuals() -> None:
    e = np.array([1e300, -1e300, 1e-300])
    for name in ALL:
        out = make_scheme(name).flow(e, 0.5, 0.501)
        assert np.isfinite(out).all(), name
        assert np.all(np.abs(out) <= np.abs(e))


# ------------------------------------------------------------------ settling

SETTLING_CASES = [
    ("ptc", SchemeParameters(alpha=1.0)),
    ("ptc", SchemeParameters(alpha=0.75)),
    ("ptc", SchemeParameters(alpha=0.5)),
    ("ptc", SchemeParameters(alpha=0.25)),
    ("ptc", SchemeParameters(alpha=0.6, kappa=0.3, t_c=2.0, zeta=0.5)),
    ("ref11", DEFAULT),
    ("ref11", SchemeParameters(gamma=5.0, r=0.3)),
    ("ref18", DEFAULT),
    ("ref18", SchemeParameters(gamma=0.7, t_c=0.5)),
    ("ref39", DEFAULT),
    ("ref39", SchemeParameters(gamma=0.5, zeta=1.0)),
    ("ref20", SchemeParameters(zeta=0.5)),
    ("ref19", DEFAULT),
]


@pytest.mark.parametrize(
    "name,params", SETTLING_CASES, ids=[f"{n}-{i}" for i, (n, _) in enumerate(SETTLING_CASES)]
)
def test_noise_free_flow_is_exactly_zero_at_the_settling_bound(
    name: str, params: SchemeParameters
) -> None:
    s = make_scheme(name, params)
    bound = s.settling_time_bound()
    assert math.isfinite(bound) and bound > 0.0
    rng = np.random.default_rng(3)
    u = rng.normal(size=6)
    u /= np.linalg.norm(u)
    for v in (1e-3, 1.0, 1e3):
        e0 = v * u
        np.testing.assert_array_equal(s.flow(e0, 0.0, bound), 0.0)
        # the same with 1 ms steps on the grid, up to the first grid point past the bound
        e, k = e0.copy(), 0
        while k * 1e-3 < bound:
            e = s.flow(e, k * 1e-3, (k + 1) * 1e-3)
            k += 1
        np.testing.assert_array_equal(e, 0.0)
        # and it stays at 0 afterwards
        np.testing.assert_array_equal(s.flow(e, k * 1e-3, k * 1e-3 + 5.0), 0.0)


def test_ptc_settling_bound_is_the_exact_worst_case() -> None:
    """t_c alpha^(1/alpha) is where arctan(V^kappa) < pi/2 is used up: a huge residual has not
    settled shortly before, and every residual has settled at the bound (here ~ t_c for
    alpha = 1, far earlier for small alpha; the paper's eq. 15 bound is t_c)."""
    for alpha in (1.0, 0.5, 0.25):
        s = make_scheme("ptc", SchemeParameters(alpha=alpha))
        bound = s.settling_time_bound()
        assert bound == pytest.approx(alpha ** (1 / alpha))
        assert bound <= 1.0
        e0 = np.array([1e12, 0.0])
        assert np.linalg.norm(s.flow(e0, 0.0, 0.99 * bound)) > 0.0
        np.testing.assert_array_equal(s.flow(e0, 0.0, bound), 0.0)


def test_infinite_settling_bound_for_asymptotic_schemes() -> None:
    assert make_scheme("ref38").settling_time_bound() == math.inf
    # ref38 only decays asymptotically at late times: never exactly 0 from a large residual
    # within a short window
    assert np.abs(make_scheme("ref38").flow(np.array([100.0]), 0.0, 0.1)).max() > 0.0


# ------------------------------------------------------------------ validation


def test_make_scheme_rejects_unknown_names() -> None:
    for bad in ("PTC", "ref12", "", "ptc ", "__init__"):
        with pytest.raises(ValueError, match="unknown scheme"):
            make_scheme(bad)


BAD_PARAMS = [
    {"alpha": 0.0},
    {"alpha": -0.5},
    {"alpha": 1.0000001},
    {"alpha": math.nan},
    {"kappa": 1.0},
    {"kappa": 0.0},
    {"kappa": math.nan},
    {"r": 0.0},
    {"r": 1.0},
    {"r": math.nan},
    {"gamma": 0.0},
    {"gamma": -1.0},
    {"gamma": math.nan},
    {"gamma": math.inf},
    {"t_c": 0.0},
    {"t_c": -1.0},
    {"t_c": math.nan},
    {"t_c": math.inf},
    {"zeta": -0.1},
    {"zeta": math.nan},
    {"zeta": math.inf},
]


@pytest.mark.parametrize("change", BAD_PARAMS, ids=[str(c) for c in BAD_PARAMS])
def test_parameters_reject_out_of_range_values(change: dict[str, float]) -> None:
    params = SchemeParameters(**change)
    name = next(iter(change))
    with pytest.raises(ValueError, match=name):
        params.validated()
    with pytest.raises(ValueError):
        make_scheme("ptc", params)
    with pytest.raises(ValueError):
        make_scheme("ref19").with_params(**change)


def test_parameters_accept_edge_values_and_xi() -> None:
    p = SchemeParameters(alpha=1.0, zeta=0.0, kappa=0.999, r=1e-3).validated()
    assert p.alpha == 1.0
    assert SchemeParameters(gamma=4.0, zeta=2.0).xi == 0.5
    s = make_scheme("ref39").with_params(zeta=3.0)
    assert s.params.zeta == 3.0 and s.name == "ref39"


def test_gamma_cancels_out_of_ptc_but_scales_the_others():
    """Eq. 12 holds no gamma: PTC's rate and flow are identical for any gamma, while a
    comparison scheme's ([20]) change with it."""
    from foznn_planner.core.schemes import SchemeParameters, make_scheme

    eps = np.array([0.3, -0.2, 0.05])
    for name, same in (("ptc", True), ("ref20", False)):
        low = make_scheme(name, SchemeParameters(gamma=0.5, alpha=0.5, zeta=0.1))
        high = make_scheme(name, SchemeParameters(gamma=50.0, alpha=0.5, zeta=0.1))
        rates = low.rate(eps, 0.3), high.rate(eps, 0.3)
        flows = low.flow(eps, 0.3, 0.31), high.flow(eps, 0.3, 0.31)
        assert np.array_equal(rates[0], rates[1]) == same, name
        assert np.array_equal(flows[0], flows[1]) == same, name
