# SPDX-License-Identifier: Apache-2.0
"""Noise models delta(t) of eqs. 8 and 11: values, bounds, seeding, and safe spec parsing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from foznn_planner.core.noise import NOISE_SPECS, parse_noise


def test_deterministic_models_have_the_paper_values() -> None:
    assert np.all(parse_noise("none").sample(1.3, 4) == 0.0)
    np.testing.assert_array_equal(parse_noise("constant:0.5").sample(7.0, 3), 0.5)
    np.testing.assert_allclose(parse_noise("sine:0.1").sample(2.0, 5), 0.1 * math.sin(2.0))
    assert parse_noise("constant:-0.5").bound == 0.5
    assert parse_noise("sine:2").bound == 2.0
    assert parse_noise("none").bound == 0.0


def test_waveform_models_keep_their_amplitude_and_spec() -> None:
    constant, sine = parse_noise("constant:-0.25"), parse_noise("sine:1.5")
    assert (constant.c, constant.amplitude, constant.spec) == (-0.25, -0.25, "constant:-0.25")
    assert (sine.amplitude, sine.spec) == (1.5, "sine:1.5")
    assert sine.sample(0.0, 2).tolist() == [0.0, 0.0]
    assert repr(constant) == "ConstantNoise('constant:-0.25')"


def test_paper_robot_noise_is_bounded_seeded_and_rate_independent() -> None:
    noise = parse_noise("paper-robot")
    assert noise.bound == pytest.approx(math.sqrt(2.0) + 2.0)
    ts = np.arange(0.0, 20.0, 1e-3)
    samples = np.array([noise.sample(t, 7) for t in ts])
    smooth = (np.sin(ts) + np.cos(ts))[:, None]
    white = samples - smooth
    assert np.abs(white).max() <= 2.0
    assert np.abs(white).max() > 1.9  # uniform on [-2, 2]: the bound is reached
    assert abs(white.mean()) < 0.02
    assert np.abs(samples).max() <= noise.bound
    # rows differ (independent per component), a sample depends only on (seed, t)
    assert np.std(white[:, 0] - white[:, 1]) > 1.0
    again = parse_noise("paper-robot")
    np.testing.assert_array_equal(again.sample(12.3456, 7), noise.sample(12.3456, 7))
    # held over 1 ms: a 10 kHz caller sees the same white part as a 1 kHz caller
    np.testing.assert_allclose(
        noise.sample(0.0051, 7) - (math.sin(0.0051) + math.cos(0.0051)),
        noise.sample(0.0050, 7) - (math.sin(0.005) + math.cos(0.005)),
        rtol=0,
        atol=1e-15,
    )
    other = parse_noise("paper-robot:3")
    assert not np.array_equal(other.sample(1.0, 7), noise.sample(1.0, 7))


@pytest.mark.parametrize(
    "bad",
    [
        "",
        "gauss",
        "constant",
        "constant:",
        "constant:abc",
        "sine:inf",
        "constant:nan",
        "paper-robot:x",
        "__import__('os').system('true')",
        "sine:1+1",
        "none:3",
    ],
)
def test_bad_specs_are_rejected_without_evaluation(bad: str) -> None:
    with pytest.raises(ValueError, match="noise spec"):
        parse_noise(bad)


def test_documented_spec_forms_parse() -> None:
    assert NOISE_SPECS  # listed in --help
    for spec in ("none", "constant:1e-2", "sine:0.1", "paper-robot", "paper-robot:7"):
        model = parse_noise(spec)
        assert model.sample(0.5, 3).shape == (3,)
