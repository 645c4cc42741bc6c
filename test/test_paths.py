# SPDX-License-Identifier: Apache-2.0
"""Desired paths: derivatives, closure, extent, point-to-point hold."""

from __future__ import annotations

import copy
import math
from collections.abc import Callable

import numpy as np
import pytest

from foznn_planner.core._kernels import AVAILABLE as _COMPILED
from foznn_planner.core.paths import (
    CirclePath,
    CloverPath,
    DesiredPath,
    PointToPointPath,
    RetimedPath,
    tilted_plane_axes,
)

P0 = np.array([0.687, -0.113, 0.327])  # flange at the ROS initial pose [m]
P1 = np.array([0.5, 0.1, 0.45])


def all_paths() -> list[DesiredPath]:
    return [
        CloverPath(P0),
        CloverPath(P0, size=0.08, period=20.0, tilt=0.3),
        CirclePath(P0, radius=0.12, period=7.0),
        PointToPointPath(P0, P1, duration=3.0),
    ]


def interior_times(path: DesiredPath) -> np.ndarray:
    # avoid the cycle boundaries (acceleration of a cyclic path jumps there)
    return np.linspace(0.013, 0.987, 41) * path.duration


@pytest.mark.parametrize("path", all_paths(), ids=lambda p: type(p).__name__)
def test_velocity_and_acceleration_match_finite_differences(path: DesiredPath) -> None:
    step = 1e-5
    for t in interior_times(path):
        sample = path.sample(t)
        before, after = path.sample(t - step), path.sample(t + step)
        np.testing.assert_allclose(
            sample.velocity, (after.position - before.position) / (2 * step), atol=1e-8
        )
        np.testing.assert_allclose(
            sample.acceleration, (after.velocity - before.velocity) / (2 * step), atol=1e-7
        )


@pytest.mark.parametrize("path", all_paths()[:3], ids=lambda p: type(p).__name__)
def test_cyclic_paths_close_at_rest(path: DesiredPath) -> None:
    assert path.is_cyclic
    period = path.period
    for t in (0.0, period, 2 * period):
        sample = path.sample(t)
        np.testing.assert_allclose(sample.position, P0, atol=1e-12)
        np.testing.assert_allclose(sample.velocity, 0.0, atol=1e-12)
    assert np.linalg.norm(path.sample(0.5 * period).position - P0) > 0.05  # it does move


@pytest.mark.parametrize("path", all_paths()[:3], ids=lambda p: type(p).__name__)
def test_cyclic_paths_repeat_with_period(path: DesiredPath) -> None:
    for t in np.linspace(0.1, 0.9, 9) * path.period:
        first, later = path.sample(t), path.sample(t + 3 * path.period)
        np.testing.assert_allclose(later.position, first.position, atol=1e-12)
        np.testing.assert_allclose(later.velocity, first.velocity, atol=1e-12)
        np.testing.assert_allclose(later.acceleration, first.acceleration, atol=1e-12)


def test_clover_matches_fact_sheet_formula() -> None:
    size, period = 0.1, 10.0
    path = CloverPath(P0, size=size, period=period)
    for t in np.linspace(0.0, period, 17):
        phi = 2 * math.pi * math.sin(math.pi * t / (2 * period)) ** 2
        phi_dot = math.pi**2 / period * math.sin(math.pi * t / period)
        expected = P0 + size * np.array(
            [
                math.cos(2 * phi) * math.cos(phi) - 1.0,
                math.cos(math.pi / 6) * math.cos(2 * phi) * math.sin(phi),
                math.sin(math.pi / 6) * math.cos(2 * phi) * math.sin(phi),
            ]
        )
        u_dot = (
            size
            * phi_dot
            * (-2 * math.sin(2 * phi) * math.sin(phi) + math.cos(2 * phi) * math.cos(phi))
        )
        expected_velocity = np.array(
            [
                size
                * phi_dot
                * (-2 * math.sin(2 * phi) * math.cos(phi) - math.cos(2 * phi) * math.sin(phi)),
                math.cos(math.pi / 6) * u_dot,
                math.sin(math.pi / 6) * u_dot,
            ]
        )
        sample = path.sample(t)
        np.testing.assert_allclose(sample.position, expected, atol=1e-12)
        np.testing.assert_allclose(sample.velocity, expected_velocity, atol=1e-12)


def test_clover_extent_and_plane() -> None:
    size = 0.1
    path = CloverPath(P0, size=size, period=10.0)
    points = np.array([path.sample(t).position for t in np.linspace(0.0, 10.0, 20001)])
    assert points[:, 0].max() - points[:, 0].min() == pytest.approx(2 * size, abs=1e-7)
    _, e2 = tilted_plane_axes(math.pi / 6)
    normal = np.cross([1.0, 0.0, 0.0], e2)
    np.testing.assert_allclose((points - P0) @ normal, 0.0, atol=1e-12)
    length = np.linalg.norm(np.diff(points, axis=0), axis=1).sum()
    assert length == pytest.approx(9.69 * size, rel=2e-3)
    speed = max(np.linalg.norm(path.sample(t).velocity) for t in np.linspace(0, 10, 2001))
    assert speed == pytest.approx(0.19, abs=0.01)  # fact sheet: peak about 0.19 m/s


def test_circle_radius_and_centre() -> None:
    radius = 0.12
    path = CirclePath(P0, radius=radius, period=7.0, tilt=0.4)
    centre = P0 - radius * np.array([1.0, 0.0, 0.0])
    for t in np.linspace(0.0, 7.0, 50):
        assert np.linalg.norm(path.sample(t).position - centre) == pytest.approx(radius, abs=1e-12)
    half = path.sample(3.5).position  # phi = pi: diametrically opposite p0
    np.testing.assert_allclose(half, P0 - 2 * radius * np.array([1.0, 0.0, 0.0]), atol=1e-12)


def test_point_to_point_reaches_and_holds() -> None:
    path = PointToPointPath(P0, P1, duration=3.0)
    assert not path.is_cyclic
    for t in (3.0, 3.5, 100.0):
        sample = path.sample(t)
        np.testing.assert_allclose(sample.position, P1, atol=1e-15)
        np.testing.assert_allclose(sample.velocity, 0.0, atol=0)
        np.testing.assert_allclose(sample.acceleration, 0.0, atol=0)
    np.testing.assert_allclose(path.sample(1.5).position, 0.5 * (P0 + P1), atol=1e-15)
    for t in (1e-9, 3.0 - 1e-9):  # boundary conditions of the quintic
        sample = path.sample(t)
        assert np.linalg.norm(sample.velocity) < 1e-12
        assert np.linalg.norm(sample.acceleration) < 1e-6
    directions = [path.sample(t).velocity for t in np.linspace(0.1, 2.9, 15)]
    for velocity in directions:  # straight line, monotone progress
        assert float(velocity @ (P1 - P0)) > 0.0
        np.testing.assert_allclose(np.cross(velocity, P1 - P0), 0.0, atol=1e-15)


def test_before_start_holds_p0() -> None:
    for path in all_paths():
        sample = path.sample(-1.0)
        np.testing.assert_array_equal(sample.position, P0)
        np.testing.assert_array_equal(sample.velocity, np.zeros(3))


@pytest.mark.parametrize(
    "factory",
    [
        lambda: CloverPath(P0, size=-0.1),
        lambda: CloverPath(P0, period=0.0),
        lambda: CirclePath(np.zeros(2)),
        lambda: CirclePath([0.0, np.nan, 0.0]),
        lambda: PointToPointPath(P0, P1, duration=-1.0),
    ],
)
def test_invalid_parameters_raise(factory: Callable[[], DesiredPath]) -> None:
    with pytest.raises(ValueError):
        factory()


def test_size_parameter_is_named_in_errors_and_shared_by_the_planar_paths() -> None:
    with pytest.raises(ValueError, match="radius must be finite and > 0"):
        CirclePath(P0, radius=0.0)
    with pytest.raises(ValueError, match="size must be finite and > 0"):
        CloverPath(P0, size=math.inf)
    circle = CirclePath(P0, radius=0.07)
    assert circle.radius == circle.size == 0.07
    assert CloverPath(P0, size=0.08).size == 0.08


def test_endless_path_and_the_default_of_is_cyclic() -> None:
    from foznn_planner.core.paths import EndlessPath, PathSample

    class Hold(EndlessPath):
        def __init__(self) -> None:
            self.p0 = np.array(P0, dtype=float)

        def sample(self, t: float) -> PathSample:
            return self._at_rest(self.p0)

    hold = Hold()
    assert hold.duration == math.inf and hold.period == math.inf
    assert not hold.is_cyclic
    assert CirclePath(P0).is_cyclic and not PointToPointPath(P0, P1, 1.0).is_cyclic


def test_non_finite_time_raises() -> None:
    with pytest.raises(ValueError):
        CloverPath(P0).sample(float("nan"))


def test_make_path_builds_every_kind_from_p0() -> None:
    from foznn_planner.core.paths import PATH_KINDS, make_path

    p0 = np.array([0.5, -0.1, 0.4])
    for kind in PATH_KINDS:
        path = make_path(kind, p0, 0.05, 4.0, math.pi / 6)
        np.testing.assert_allclose(path.sample(0.0).position, p0, atol=1e-15)
    np.testing.assert_allclose(
        make_path("p2p", p0, 0.05, 4.0, 0.0).sample(4.0).position,
        p0 + [0.05, 0.0, 0.0],
        atol=1e-12,
    )
    np.testing.assert_allclose(
        make_path("p2p", p0, 0.05, 4.0, 0.0, goal=[0, 0, 1]).sample(9.0).position,
        [0, 0, 1],
        atol=1e-12,
    )
    with pytest.raises(ValueError, match="path kind"):
        make_path("spiral", p0, 0.05, 4.0, 0.0)


def _sample_times(period: float) -> list[float]:
    """Before the start, the start, cycle boundaries and their neighbours, interior times."""
    times = [-1.0, -0.0, 0.0, period, 2 * period, 3 * period + 1e-12, 7 * period - 1e-9]
    times += list(np.random.default_rng(3).uniform(0.0, 5 * period, 60))
    times += [k * 1e-3 for k in range(0, 25_000, 997)]  # the ticks of a 1 kHz loop
    return times


@pytest.mark.parametrize(
    "path",
    [CloverPath(P0), CloverPath(P0, size=0.08, period=4.0, tilt=0.3), CirclePath(P0, 0.12, 3.0)],
    ids=["clover", "clover-fast", "circle"],
)
def test_the_compiled_planar_sample_is_the_python_one_bit_for_bit(path: DesiredPath) -> None:
    """The compiled closed form (_path_kernels.planar_sample_at: the cycle logic and the
    curve) gives the Python formulas' bits, at every kind of time."""
    python = copy.copy(path)
    python._sample_call = None  # type: ignore[attr-defined]  # the Python formulas
    for t in _sample_times(path.period):
        for got, expected in zip(path.sample(t), python.sample(t), strict=True):
            np.testing.assert_array_equal(got, expected)


@pytest.mark.skipif(not _COMPILED, reason="the planar form is the compiled sample")
def test_the_compiled_form_of_a_retimed_path_samples_the_same_bits() -> None:
    """What the compiled solver step samples in its own call (planar_sample_at(t - shift)):
    the re-timed path's sample, bit for bit; a second re-timing has no planar form."""
    from foznn_planner.core._path_kernels import planar_sample_at

    clover = CloverPath(P0, size=0.09, period=6.0)
    retimed = RetimedPath(clover, 1.234)
    form = retimed.compiled_form()
    assert form is not None and form.kind == 0 and form.shift == 1.234
    assert clover.compiled_form().shift == 0.0  # type: ignore[union-attr]
    out = np.empty((3, 3))
    for t in _sample_times(6.0):
        planar_sample_at(t - form.shift, form.period, form.kind, form.size, form.frame, out)
        np.testing.assert_array_equal(out, np.array(retimed.sample(t)))
    assert RetimedPath(retimed, 0.5).compiled_form() is None
    assert PointToPointPath(P0, P1, 3.0).compiled_form() is None
