# SPDX-License-Identifier: Apache-2.0
"""The declarative parameter table: validation, cross rules, config building, YAML and docs."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from foznn_planner import parameters as P
from foznn_planner.core.config import PlannerConfig
from foznn_planner.interfaces import PLANNER_NODE

ROOT = Path(__file__).resolve().parents[1]


def test_table_covers_every_planner_setting_once():
    names = [p.name for p in P.PARAMETERS]
    assert len(names) == len(set(names))
    # every field a parameter sets exists in the nested config
    cfg = PlannerConfig()
    for spec in P.PARAMETERS:
        if spec.field:
            obj = cfg
            for part in spec.field.split("."):
                assert hasattr(obj, part), spec.field
                obj = getattr(obj, part)
    for required in (
        "scheme",
        "alpha",
        "gamma",
        "t_c",
        "kappa",
        "r",
        "zeta",
        "eps_fb",
        "mu",
        "task_gain",
        "path_kind",
        "path_size",
        "path_period",
        "path_tilt_deg",
        "path_cycles",
        "rate",
        "joint_names",
        "joint_lower_limits",
        "joint_upper_limits",
        "velocity_lower",
        "velocity_upper",
        "state_timeout",
        "noise",
        "velocity_controller_topic",
        "trajectory_controller_topic",
        "use_events_executor",
    ):
        assert required in names
    assert P.by_name("rate").read_only and P.by_name("joint_names").read_only
    assert not P.by_name("alpha").read_only and not P.by_name("path_period").read_only
    assert P.by_name("noise").default == "none"
    for spec in P.PARAMETERS:
        assert spec.type in P.TYPES and spec.description
        assert P.validate_value(spec.name, P.defaults()[spec.name]) is None, spec.name


def test_defaults_build_the_default_config():
    assert P.build_config(P.defaults()) == PlannerConfig()
    assert P.validate(P.defaults()) is None


@pytest.mark.parametrize(
    "name, value, words",
    [
        ("alpha", 1.5, "above the maximum 1"),
        ("alpha", 0.0, "below the minimum"),
        ("alpha", True, "type double"),  # a bool is no number
        ("alpha", "0.5", "type double"),
        ("alpha", math.nan, "finite"),
        ("path_cycles", 2.0, "type integer"),
        ("path_cycles", True, "type integer"),
        ("path_cycles", -1, "below the minimum"),
        ("scheme", "pid", "one of ptc"),
        ("path_kind", "square", "one of clover"),
        ("start_pose", [0.0] * 6, "7 elements"),
        ("velocity_upper", [0.65] * 6 + [11.0], "above the maximum"),
        ("joint_names", ["a"] * 7, "distinct"),
        ("use_events_executor", 1, "type bool"),
        ("no_such", 1.0, "unknown parameter"),
    ],
)
def test_validate_value_rejects_with_a_reason(name, value, words):
    reason = P.validate_value(name, value)
    assert reason is not None and words in reason, reason


def test_an_integer_is_accepted_for_a_double():
    """A params file writes 1 for 1.0: the one validator takes it, as start-up always did."""
    assert P.validate_value("alpha", 1) is None
    assert P.build_config({"alpha": 1}).znn.alpha == 1.0


def test_a_bad_noise_spec_is_a_rule_with_a_reason():
    reason = P.validate(P.defaults() | {"noise": "gauss:1"})
    assert reason is not None and "noise" in reason and "gauss" in reason


@pytest.mark.parametrize(
    "change, words",
    [
        (
            {"joint_lower_limits": [1.0] * 7, "joint_upper_limits": [0.5] * 7},
            "joint_lower_limits must be < joint_upper_limits",
        ),
        ({"task_gain": 2000.0}, "task_gain / rate"),
        ({"task_gain": 300.0, "rate": 100.0}, "task_gain / rate"),
        ({"start_pose": [3.0] * 7}, "start_pose joints"),
        ({"velocity_upper": [0.0] * 7}, "velocity_upper"),
    ],
)
def test_cross_rules(change, words):
    values = P.defaults() | change
    for name, value in change.items():
        assert P.validate_value(name, value) is None  # each value alone is in range
    reason = P.check_rules(values)
    assert reason is not None and words in reason, reason
    assert P.validate(values) == reason
    with pytest.raises(ValueError):
        P.build_config(values)


def test_build_config_maps_values():
    cfg = P.build_config(
        {
            "alpha": 0.75,
            "path_period": 20.0,
            "start_pose": [0.1] * 7,
            "joint_names": [f"arm_j{i}" for i in range(7)],
            "use_events_executor": False,
        }
    )
    assert cfg.znn.alpha == 0.75 and cfg.path.period == 20.0
    assert cfg.path.start_pose == (0.1,) * 7 and cfg.joint_names[0] == "arm_j0"
    assert cfg.solver_config().params.alpha == 0.75


def test_config_yaml_matches_the_table():
    text = (ROOT / "config" / "planner.yaml").read_text()
    assert text == P.render_yaml()
    data = yaml.safe_load(text)
    assert list(data) == [PLANNER_NODE]
    values = data[PLANNER_NODE]["ros__parameters"]
    assert values == P.defaults()
    for name, value in values.items():  # YAML types are the ROS types (floats stay floats)
        assert P.validate_value(name, value) is None, name


def test_docs_carry_the_rendered_table():
    assert P.render_markdown() in (ROOT / "docs" / "planner.md").read_text()


def test_markdown_lists_every_parameter():
    md = P.render_markdown()
    for spec in P.PARAMETERS:
        assert f"| `{spec.name}` |" in md
