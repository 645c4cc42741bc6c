# SPDX-License-Identifier: Apache-2.0
"""Smoothed joint-velocity bounds d-(theta), d+(theta) of the paper (section 4.2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from foznn_planner.core.joint_bounds import (
    DEFAULT_KAPPA,
    PAPER_LOWER_LIMITS,
    PAPER_UPPER_LIMITS,
    PAPER_VELOCITY_LOWER,
    PAPER_VELOCITY_UPPER,
    JointVelocityBounds,
    blend,
    blend_slope,
    smoothed_velocity_bounds,
)
from foznn_planner.core.kinematics import HARD_LOWER_LIMITS, HARD_UPPER_LIMITS

LOW, HIGH = PAPER_LOWER_LIMITS, PAPER_UPPER_LIMITS
VMAX = 0.65


@pytest.fixture(scope="module")
def bounds() -> JointVelocityBounds:
    return JointVelocityBounds()


def test_paper_constants() -> None:
    np.testing.assert_allclose(
        np.degrees(LOW), [-161, -131.5, -172.5, -107, -172.5, -82.5, -172.5], atol=1e-12
    )
    np.testing.assert_allclose(
        np.degrees(HIGH), [161, 131.5, 172.5, 155, 172.5, 262.5, 172.5], atol=1e-12
    )
    np.testing.assert_array_equal(PAPER_VELOCITY_LOWER, -VMAX)
    np.testing.assert_array_equal(PAPER_VELOCITY_UPPER, VMAX)
    assert np.all(LOW > HARD_LOWER_LIMITS) and np.all(HIGH < HARD_UPPER_LIMITS)
    assert 0.0 < DEFAULT_KAPPA < 1.0


def test_eta_equal_paper_definitions(bounds: JointVelocityBounds) -> None:
    """All paper limits straddle 0, so the eta's are exactly the printed ones."""
    np.testing.assert_allclose(bounds.eta1, DEFAULT_KAPPA * LOW, atol=1e-15)
    np.testing.assert_allclose(bounds.eta2, DEFAULT_KAPPA * HIGH, atol=1e-15)
    np.testing.assert_allclose(bounds.eta3, LOW - bounds.eta1, atol=1e-15)
    np.testing.assert_allclose(bounds.eta4, HIGH - bounds.eta2, atol=1e-15)
    assert np.all(bounds.eta3 < 0.0) and np.all(bounds.eta4 > 0.0)


def test_flat_away_from_limits(bounds: JointVelocityBounds) -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        theta = rng.uniform(bounds.eta1, bounds.eta2)
        result = bounds.evaluate(theta)
        np.testing.assert_array_equal(result.upper, PAPER_VELOCITY_UPPER)
        np.testing.assert_array_equal(result.lower, PAPER_VELOCITY_LOWER)
        np.testing.assert_array_equal(result.upper_slope, 0.0)
        np.testing.assert_array_equal(result.lower_slope, 0.0)
    # d- stays flat up to (and beyond) the upper limit, d+ down to (and beyond) the lower one
    at_upper, at_lower = bounds.evaluate(HIGH), bounds.evaluate(LOW)
    np.testing.assert_array_equal(at_upper.lower, PAPER_VELOCITY_LOWER)
    np.testing.assert_array_equal(at_lower.upper, PAPER_VELOCITY_UPPER)


def test_reaches_zero_exactly_at_each_limit(bounds: JointVelocityBounds) -> None:
    at_upper, at_lower = bounds.evaluate(HIGH), bounds.evaluate(LOW)
    np.testing.assert_array_equal(at_upper.upper, 0.0)
    np.testing.assert_array_equal(at_lower.lower, 0.0)
    # just inside the limit the bound is small but still allows motion
    eps = 1e-4
    near_upper, near_lower = bounds.evaluate(HIGH - eps), bounds.evaluate(LOW + eps)
    assert np.all((near_upper.upper > 0.0) & (near_upper.upper < 1e-3))
    assert np.all((near_lower.lower < 0.0) & (near_lower.lower > -1e-3))


def test_monotone_and_continuous_across_buffer(bounds: JointVelocityBounds) -> None:
    for joint in range(7):
        grid = np.linspace(bounds.eta2[joint] - 0.05, HIGH[joint] + 0.05, 4001)
        theta = np.zeros((grid.size, 7))
        theta[:, joint] = grid
        upper = np.array([bounds.evaluate(row).upper[joint] for row in theta])
        assert np.all(np.diff(upper) <= 0.0)  # non-increasing towards theta+
        assert np.abs(np.diff(upper)).max() < 2e-3  # no jumps (continuity on a fine grid)
        assert upper[0] == VMAX and upper[-1] == 0.0

        grid = np.linspace(LOW[joint] - 0.05, bounds.eta1[joint] + 0.05, 4001)
        theta = np.zeros((grid.size, 7))
        theta[:, joint] = grid
        lower = np.array([bounds.evaluate(row).lower[joint] for row in theta])
        assert np.all(np.diff(lower) <= 0.0)  # from 0 at theta- down to -0.65 past eta1
        assert np.abs(np.diff(lower)).max() < 2e-3
        assert lower[0] == 0.0 and lower[-1] == -VMAX


def test_blend_function_shape() -> None:
    s = np.linspace(0.0, 1.0, 1001)
    values = blend(s)
    assert values[0] == 0.0 and values[-1] == pytest.approx(1.0, abs=1e-15)
    assert np.all(np.diff(values) > 0.0)
    assert blend_slope(np.array([0.0, 1.0])) == pytest.approx([0.0, 0.0], abs=1e-15)
    step = 1e-6
    inner = s[1:-1]
    numeric = (blend(inner + step) - blend(inner - step)) / (2 * step)
    np.testing.assert_allclose(blend_slope(inner), numeric, atol=1e-8)


def test_slopes_match_finite_differences(bounds: JointVelocityBounds) -> None:
    step = 1e-7
    rng = np.random.default_rng(1)
    for _ in range(100):
        # sample inside both buffers (and a few flat points) for every joint
        choice = rng.integers(0, 3, 7)
        theta = np.where(
            choice == 0,
            rng.uniform(LOW, bounds.eta1),
            np.where(
                choice == 1, rng.uniform(bounds.eta2, HIGH), rng.uniform(bounds.eta1, bounds.eta2)
            ),
        )
        result = bounds.evaluate(theta)
        plus, minus = bounds.evaluate(theta + step), bounds.evaluate(theta - step)
        np.testing.assert_allclose(
            result.upper_slope, (plus.upper - minus.upper) / (2 * step), atol=1e-6
        )
        np.testing.assert_allclose(
            result.lower_slope, (plus.lower - minus.lower) / (2 * step), atol=1e-6
        )
    assert np.abs(result.upper_slope).max() + np.abs(result.lower_slope).max() > 0.0


def test_slopes_have_expected_signs(bounds: JointVelocityBounds) -> None:
    mid_upper = 0.5 * (bounds.eta2 + HIGH)
    mid_lower = 0.5 * (bounds.eta1 + LOW)
    assert np.all(bounds.evaluate(mid_upper).upper_slope < 0.0)  # d+ decreases towards theta+
    assert np.all(bounds.evaluate(mid_lower).lower_slope < 0.0)  # d- rises to 0 as theta -> theta-


def test_beyond_limits_is_zero_not_sign_flipped(bounds: JointVelocityBounds) -> None:
    for excess in (1e-9, 0.01, 0.3, 2.0):
        above, below = bounds.evaluate(HIGH + excess), bounds.evaluate(LOW - excess)
        np.testing.assert_array_equal(above.upper, 0.0)
        np.testing.assert_array_equal(above.upper_slope, 0.0)
        np.testing.assert_array_equal(below.lower, 0.0)
        np.testing.assert_array_equal(below.lower_slope, 0.0)
        # the way back into the range stays open with the full bound
        np.testing.assert_array_equal(above.lower, -VMAX)
        np.testing.assert_array_equal(below.upper, VMAX)
    rng = np.random.default_rng(2)
    theta = rng.uniform(LOW - 1.0, HIGH + 1.0, size=(500, 7))
    for row in theta:
        result = bounds.evaluate(row)
        assert np.all((result.upper >= 0.0) & (result.upper <= VMAX))
        assert np.all((result.lower <= 0.0) & (result.lower >= -VMAX))


def test_inequality_rhs_and_rate(bounds: JointVelocityBounds) -> None:
    rng = np.random.default_rng(3)
    theta = 0.5 * (bounds.eta2 + HIGH)
    theta_dot = rng.uniform(-0.5, 0.5, 7)
    d, d_dot = bounds.inequality_rhs(theta, theta_dot)
    result = bounds.evaluate(theta)
    np.testing.assert_array_equal(d, np.concatenate([result.upper, -result.lower]))
    step = 1e-7
    d_plus, _ = bounds.inequality_rhs(theta + step * theta_dot, theta_dot)
    d_minus, _ = bounds.inequality_rhs(theta - step * theta_dot, theta_dot)
    np.testing.assert_allclose(d_dot, (d_plus - d_minus) / (2 * step), atol=1e-6)
    assert d.shape == d_dot.shape == (14,)


def test_function_form_and_custom_kappa() -> None:
    theta = 0.95 * HIGH
    default = smoothed_velocity_bounds(theta)
    np.testing.assert_array_equal(default.upper, JointVelocityBounds().evaluate(theta).upper)
    # with kappa2 = 0.5 the buffer starts at half the limit; 0.95 theta+ is deep in it
    wide = smoothed_velocity_bounds(theta, kappa2=0.5)
    assert np.all(wide.upper < default.upper)
    s = (0.95 - 0.5) / 0.5
    expected = VMAX * (1 - math.sin(0.5 * math.pi * math.sin(0.5 * math.pi * s) ** 2) ** 2)
    np.testing.assert_allclose(wide.upper, expected, rtol=1e-12)


def test_limits_not_straddling_zero_use_mid_range() -> None:
    """Deviation from the printed formula: for theta- >= 0 the buffer is measured from the
    mid-range, so d- still reaches 0 at theta- and is flat in the middle."""
    low, high = np.array([0.2, 0.0]), np.array([1.0, 1.0])
    bounds = JointVelocityBounds(low, high, -1.0, 1.0, kappa1=0.8, kappa2=0.8)
    np.testing.assert_allclose(bounds.reference, [0.6, 0.5])
    np.testing.assert_allclose(bounds.eta1, [0.6 - 0.8 * 0.4, 0.5 - 0.8 * 0.5])
    np.testing.assert_array_equal(bounds.evaluate(low).lower, 0.0)
    np.testing.assert_array_equal(bounds.evaluate(high).upper, 0.0)
    middle = bounds.evaluate(0.5 * (low + high))
    np.testing.assert_array_equal(middle.lower, -1.0)
    np.testing.assert_array_equal(middle.upper, 1.0)
    explicit = JointVelocityBounds(low, high, -1.0, 1.0, reference=[0.3, 0.1])
    np.testing.assert_array_equal(explicit.evaluate(low).lower, 0.0)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"kappa1": 0.0},
        {"kappa2": 1.0},
        {"velocity_lower": 0.1},
        {"velocity_upper": -0.1},
        {"theta_upper": PAPER_LOWER_LIMITS},
        {"theta_upper": np.zeros(6)},
        {"reference": PAPER_UPPER_LIMITS},
    ],
)
def test_invalid_parameters_raise(kwargs: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        JointVelocityBounds(**kwargs)  # type: ignore[arg-type]


def test_invalid_theta_raises(bounds: JointVelocityBounds) -> None:
    with pytest.raises(ValueError):
        bounds.evaluate(np.zeros(6))
    with pytest.raises(ValueError):
        bounds.evaluate(np.array([0, 0, 0, np.nan, 0, 0, 0.0]))


def test_is_flat_marks_exactly_the_region_outside_both_buffers() -> None:
    bounds = JointVelocityBounds()
    q = np.radians([0.0, -40.0, 0.0, 90.0, 0.0, 40.0, 0.0])
    assert bounds.is_flat(q)
    b = bounds.evaluate(q)
    np.testing.assert_array_equal(b.upper, bounds.velocity_upper)
    np.testing.assert_array_equal(b.upper_slope, 0.0)
    q_buffer = q.copy()
    q_buffer[3] = 0.5 * (bounds.eta2[3] + bounds.theta_upper[3])
    assert not bounds.is_flat(q_buffer)
    assert bounds.evaluate(q_buffer).upper[3] < bounds.velocity_upper[3]
    assert not bounds.is_flat(np.full(7, np.nan)) and not bounds.is_flat(q[:6])
