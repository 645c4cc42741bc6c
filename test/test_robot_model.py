# SPDX-License-Identifier: Apache-2.0
"""Robot description and kinematics: fact-sheet checks, Pinocchio vs MuJoCo, J and J_dot."""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from foznn_planner import description
from foznn_planner.core.kinematics import (
    EFFORT_LIMITS,
    HARD_LOWER_LIMITS,
    HARD_UPPER_LIMITS,
    JOINT_NAMES,
    VELOCITY_LIMITS,
    ArmKinematics,
)

# Fact sheet: flange origin in the base frame [m].
FACT_SHEET_POSES = [
    ([0, 0, 0, 0, 0, 0, 0], (0.096, -0.113, 1.255)),
    ([0, -40, 0, 90, 0, 40, 0], (0.687, -0.113, 0.327)),  # Flexiv ROS initial pose
    ([0, 0, 0, 90, 0, 0, 0], (0.515, -0.113, 0.684)),  # Menagerie "home"
]
LINK_MASSES = {
    "base_link": 3.8,
    "link1": 3.596,
    "link2": 2.69,
    "link3": 2.354,
    "link4": 2.354,
    "link5": 2.31,
    "link6": 2.223,
    "link7": 0.768,
}


def random_configurations(count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(HARD_LOWER_LIMITS, HARD_UPPER_LIMITS, size=(count, 7))


@pytest.mark.parametrize(("q_deg", "expected"), FACT_SHEET_POSES)
def test_flange_position_matches_fact_sheet(
    kinematics: ArmKinematics, q_deg: list[float], expected: tuple[float, float, float]
) -> None:
    position = kinematics.flange_position(np.radians(q_deg))
    assert position.shape == (3,)
    np.testing.assert_allclose(position, expected, atol=1e-3)


def test_ros_initial_pose_tool_points_down(kinematics: ArmKinematics) -> None:
    rotation = kinematics.flange_rotation(np.radians([0, -40, 0, 90, 0, 40, 0]))
    np.testing.assert_allclose(rotation[:, 2], [0.0, 0.0, -1.0], atol=1e-9)


def test_joint_order_and_limits_equal_hard_limits(kinematics: ArmKinematics) -> None:
    assert kinematics.joint_names == JOINT_NAMES == tuple(f"joint{i}" for i in range(1, 8))
    np.testing.assert_allclose(kinematics.lower_limits, HARD_LOWER_LIMITS, atol=1e-12)
    np.testing.assert_allclose(kinematics.upper_limits, HARD_UPPER_LIMITS, atol=1e-12)
    np.testing.assert_allclose(kinematics.velocity_limits, VELOCITY_LIMITS, atol=1e-12)
    np.testing.assert_allclose(kinematics.effort_limits, EFFORT_LIMITS, atol=1e-12)
    np.testing.assert_allclose(
        np.degrees(HARD_UPPER_LIMITS), [165, 135, 175, 159, 175, 265, 175], atol=1e-12
    )


def test_urdf_text_limits_and_masses() -> None:
    root = ET.fromstring(description.urdf_text())
    joints = {j.get("name"): j for j in root.findall("joint")}
    for index, name in enumerate(JOINT_NAMES):
        limit = joints[name].find("limit")
        assert limit is not None and joints[name].get("type") == "revolute"
        assert float(limit.get("lower")) == pytest.approx(HARD_LOWER_LIMITS[index], abs=1e-12)
        assert float(limit.get("upper")) == pytest.approx(HARD_UPPER_LIMITS[index], abs=1e-12)
    assert joints["flange_joint"].get("type") == "fixed"
    masses = {
        link.get("name"): float(link.find("inertial/mass").get("value"))
        for link in root.findall("link")
        if link.find("inertial") is not None
    }
    assert masses == LINK_MASSES
    assert root.find(".//mesh") is None


def test_masses_sum(kinematics: ArmKinematics) -> None:
    assert kinematics.total_mass == pytest.approx(sum(LINK_MASSES.values()), abs=1e-9)
    assert kinematics.total_mass == pytest.approx(20.095, abs=1e-9)


def test_inertias_are_rotated_principal_inertias(kinematics: ArmKinematics) -> None:
    """Eigenvalues of the link-frame tensors equal the Menagerie principal moments."""
    principal = {
        "link3": (0.0145488, 0.0136885, 0.00376272),
        "link6": (0.0100226, 0.00828177, 0.00339567),
    }
    model = kinematics.model
    for link, moments in principal.items():
        frame = model.frames[model.getFrameId(link)]
        inertia = model.inertias[frame.parentJoint]
        eigenvalues = np.sort(np.linalg.eigvalsh(inertia.inertia))
        np.testing.assert_allclose(eigenvalues, np.sort(moments), rtol=1e-6)


def test_position_jacobian_matches_finite_differences(kinematics: ArmKinematics) -> None:
    step = 1e-6
    for q in random_configurations(10, seed=1):
        jacobian = kinematics.position_jacobian(q)
        assert jacobian.shape == (3, 7)
        numeric = np.empty((3, 7))
        for j in range(7):
            dq = np.zeros(7)
            dq[j] = step
            numeric[:, j] = (
                kinematics.flange_position(q + dq) - kinematics.flange_position(q - dq)
            ) / (2 * step)
        np.testing.assert_allclose(jacobian, numeric, atol=1e-8)


def test_jacobian_dot_matches_finite_differences(kinematics: ArmKinematics) -> None:
    step = 1e-6
    rng = np.random.default_rng(2)
    for q in random_configurations(10, seed=3):
        qd = rng.uniform(-1.0, 1.0, 7)
        jacobian_dot = kinematics.position_jacobian_dot(q, qd)
        forward = kinematics.position_jacobian(q + step * qd)
        backward = kinematics.position_jacobian(q - step * qd)
        numeric = (forward - backward) / (2 * step)
        np.testing.assert_allclose(jacobian_dot, numeric, atol=1e-8)
        assert np.abs(jacobian_dot).max() > 1e-3  # not trivially zero


def test_evaluate_is_consistent_with_separate_calls(kinematics: ArmKinematics) -> None:
    q, qd = random_configurations(1, seed=4)[0], np.linspace(-0.5, 0.5, 7)
    result = kinematics.evaluate(q, qd)
    np.testing.assert_allclose(result.position, kinematics.flange_position(q), rtol=0, atol=1e-15)
    np.testing.assert_allclose(result.jacobian, kinematics.position_jacobian(q), atol=1e-15)
    assert result.jacobian_dot is not None
    np.testing.assert_allclose(
        result.jacobian_dot, kinematics.position_jacobian_dot(q, qd), atol=1e-15
    )
    assert kinematics.evaluate(q).jacobian_dot is None
    # results are fresh arrays, not overwritten by later calls
    saved = result.position.copy()
    kinematics.evaluate(np.zeros(7))
    np.testing.assert_array_equal(result.position, saved)


def test_zero_configuration_jacobian_geometry(kinematics: ArmKinematics) -> None:
    """At q = 0 joint 1 (about base z) moves the flange tangentially about the z-axis."""
    position = kinematics.flange_position(np.zeros(7))
    column = kinematics.position_jacobian(np.zeros(7))[:, 0]
    np.testing.assert_allclose(column, np.cross([0.0, 0.0, 1.0], position), atol=1e-12)


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros(6),
        np.zeros((7, 1)),
        np.array([0, 0, np.nan, 0, 0, 0, 0.0]),
        np.array([0, 0, 0, np.inf, 0, 0, 0.0]),
    ],
)
def test_invalid_inputs_raise(kinematics: ArmKinematics, bad: np.ndarray) -> None:
    with pytest.raises(ValueError):
        kinematics.flange_position(bad)
    with pytest.raises(ValueError):
        kinematics.evaluate(np.zeros(7), bad)


def test_within_limits(kinematics: ArmKinematics) -> None:
    assert kinematics.within_limits(np.zeros(7))
    q = np.zeros(7)
    q[5] = math.radians(266.0)
    assert not kinematics.within_limits(q)


def test_urdf_path_package_data(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    path = description.urdf_path()
    assert path.is_file() and path.name == "rizon4.urdf"
    assert path.parent == Path(description.__file__).resolve().parent
    assert "<robot" in description.urdf_text()


def test_urdf_path_ament_index(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    other = tmp_path / "other_prefix"  # a prefix that does not register the package
    (other / "share" / "foznn_planner" / "urdf").mkdir(parents=True)
    (other / "share" / "foznn_planner" / "urdf" / "rizon4.urdf").write_text("<robot name='x'/>")
    prefix = tmp_path / "install" / "foznn_planner"
    marker = prefix / "share" / "ament_index" / "resource_index" / "packages" / "foznn_planner"
    marker.parent.mkdir(parents=True)
    marker.write_text("")
    installed = prefix / "share" / "foznn_planner" / "urdf" / "rizon4.urdf"
    installed.parent.mkdir(parents=True)
    installed.write_text(description.urdf_text())

    monkeypatch.setenv("AMENT_PREFIX_PATH", os.pathsep.join([str(other), str(prefix)]))
    assert description.urdf_path() == installed.resolve()
    assert ArmKinematics().urdf_file == installed.resolve()
    # marker present but file missing: fall back to the package-data copy
    installed.unlink()
    assert description.urdf_path().parent == Path(description.__file__).resolve().parent


def test_pinocchio_and_mujoco_agree() -> None:
    pytest.importorskip("mujoco")
    from sim_bridge.mujoco_model import RizonMujocoModel

    kinematics = ArmKinematics()
    sim = RizonMujocoModel()
    assert sim.joint_names == kinematics.joint_names
    np.testing.assert_allclose(
        sim.model.jnt_range[sim.joint_ids],
        np.column_stack([HARD_LOWER_LIMITS, HARD_UPPER_LIMITS]),
        atol=1e-12,
    )
    assert float(sim.model.body_mass.sum()) == pytest.approx(20.095, abs=1e-9)
    for q in random_configurations(50, seed=5):
        np.testing.assert_allclose(
            sim.flange_position(q), kinematics.flange_position(q), rtol=0, atol=1e-9
        )
        np.testing.assert_allclose(
            sim.flange_rotation(q), kinematics.flange_rotation(q), rtol=0, atol=1e-9
        )
    for q_deg, expected in FACT_SHEET_POSES:
        np.testing.assert_allclose(sim.flange_position(np.radians(q_deg)), expected, atol=1e-3)


def test_mujoco_site_survives_fused_flange(tmp_path: Path) -> None:
    """If MuJoCo fuses the fixed flange into link7, the site is placed at the flange offset."""
    pytest.importorskip("mujoco")
    from sim_bridge.mujoco_model import RizonMujocoModel

    fused = tmp_path / "rizon4_fused.urdf"
    fused.write_text(description.urdf_text().replace('fusestatic="false"', 'fusestatic="true"'))
    sim_fused = RizonMujocoModel(fused)
    assert "flange" not in [sim_fused.model.body(i).name for i in range(sim_fused.model.nbody)]
    sim = RizonMujocoModel()
    for q in random_configurations(5, seed=6):
        np.testing.assert_allclose(
            sim_fused.flange_position(q), sim.flange_position(q), atol=1e-12
        )
        np.testing.assert_allclose(
            sim_fused.flange_rotation(q), sim.flange_rotation(q), atol=1e-12
        )
