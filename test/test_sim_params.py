# SPDX-License-Identifier: Apache-2.0
"""The sim_bridge parameter table: validation, the shipped YAML, the documented table."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from sim_bridge.params import (
    PARAMETERS,
    TABLE,
    ParameterError,
    defaults,
    publish_divider,
    sim_config,
    validate,
)

ROOT = Path(__file__).resolve().parents[1]


def test_defaults_validate_and_build_the_simulator_config():
    values = validate({})
    config = sim_config(values)
    assert config.substeps == 2 and publish_divider(values) == 1
    assert values["pacing"] == "realtime" and len(values["joint_names"]) == 7


def test_config_file_is_the_generated_defaults():
    text = (ROOT / "config" / "sim_bridge.yaml").read_text()
    assert text == TABLE.render_yaml(), "regenerate: python -m sim_bridge.params --yaml"
    loaded = yaml.safe_load(text)["sim_bridge"]["ros__parameters"]
    assert validate(loaded) == validate({})


def test_docs_table_is_generated_from_the_table():
    doc = (ROOT / "docs" / "sim_bridge.md").read_text()
    assert TABLE.render_markdown() in doc, "regenerate: python -m sim_bridge.params --markdown"


@pytest.mark.parametrize(
    ("values", "name"),
    [
        ({"timestep": "fast"}, "timestep"),
        ({"timestep": 1.0}, "timestep"),
        ({"pacing": "fast"}, "pacing"),
        ({"initial_pose": [0.0] * 6}, "initial_pose"),
        ({"kp": [1.0] * 6 + [float("nan")]}, "kp"),
        ({"joint_names": ["a"] * 7}, "joint_names"),
        ({"command_latency_steps": 1.5}, "command_latency_steps"),
        ({"log_enabled": "yes"}, "log_enabled"),
        ({"control_period": 0.00075}, "control_period"),
        ({"publish_rate": 300.0}, "publish_rate"),
        ({"no_such": 1}, "no_such"),
        ({"sensor_noise_std": -0.1}, "sensor_noise_std"),
    ],
)
def test_bad_values_name_the_parameter(values, name):
    with pytest.raises(ParameterError, match=f"parameter '{name}'") as info:
        validate(values)
    assert info.value.name == name


def test_initial_pose_outside_limits_names_the_parameter_via_the_simulator():
    from sim_bridge.simulator import Simulator

    values = validate({"initial_pose": [0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0]})
    with pytest.raises(ValueError, match="initial_pose"):
        Simulator(sim_config(values))


def test_publish_rate_divides_the_control_rate():
    values = validate({"publish_rate": 250.0})
    assert publish_divider(values) == 4


def test_every_parameter_is_documented_with_a_type():
    names = [spec.name for spec in PARAMETERS]
    assert len(names) == len(set(names))
    for spec in PARAMETERS:
        assert spec.description and spec.type in {
            "double",
            "integer",
            "bool",
            "string",
            "double_array",
            "string_array",
        }
    assert set(defaults()) == set(names)
