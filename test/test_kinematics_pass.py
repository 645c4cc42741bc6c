# SPDX-License-Identifier: Apache-2.0
"""One Pinocchio pass per configuration: ArmKinematics.evaluate_pass, FlangePass.jacobian_dot."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from foznn_planner.core.cyclic_motion import CyclicMotionTVQP
from foznn_planner.core.kinematics import ROS_INITIAL_POSE, ArmKinematics
from foznn_planner.core.paths import CloverPath
from foznn_planner.core.solver import ZNNSolver

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from compare_scaling import chain_urdf

Q0 = np.array(ROS_INITIAL_POSE)


@pytest.fixture(scope="module")
def kinematics() -> ArmKinematics:
    return ArmKinematics()


def _fd_jacobian_dot(kin: ArmKinematics, q: np.ndarray, y: np.ndarray, h: float = 1e-6):
    """Central difference of J along y: (J(q + h y) - J(q - h y)) / 2h, O(h^2)."""
    return (kin.evaluate(q + h * y).jacobian - kin.evaluate(q - h * y).jacobian) / (2 * h)


def test_one_pass_matches_evaluate_and_finite_differences(kinematics):
    rng = np.random.default_rng(0)
    fp = kinematics.new_pass()
    for _ in range(50):
        q = Q0 + rng.uniform(-1.5, 1.5, 7)
        out = kinematics.evaluate_pass(q, fp)
        assert out is fp
        ref = kinematics.evaluate(q)
        np.testing.assert_allclose(fp.position, ref.position, rtol=0, atol=1e-15)
        np.testing.assert_allclose(fp.jacobian, ref.jacobian, rtol=0, atol=1e-15)
        for _ in range(3):  # any number of y from the one pass
            y = rng.normal(size=7)
            jd = fp.jacobian_dot(y)
            np.testing.assert_allclose(
                jd, kinematics.evaluate(q, y).jacobian_dot, rtol=0, atol=1e-10
            )
            np.testing.assert_allclose(
                jd, _fd_jacobian_dot(kinematics, q, y), rtol=0, atol=1e-8 * np.abs(jd).max()
            )


def test_jacobian_dot_writes_into_the_given_array(kinematics):
    q, y = Q0 + 0.1, np.linspace(-1.0, 1.0, 7)
    fp = kinematics.evaluate_pass(q)
    out = np.full((3, 7), np.nan)
    assert fp.jacobian_dot(y, out) is out
    np.testing.assert_allclose(out, kinematics.evaluate(q, y).jacobian_dot, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(fp.jacobian_dot(np.zeros(7)), np.zeros((3, 7)))


def test_a_pass_is_independent_of_later_passes(kinematics):
    """The buffers belong to the FlangePass, not to the shared Pinocchio Data."""
    q1, q2, y = Q0 + 0.2, Q0 - 0.3, np.full(7, 0.5)
    first = kinematics.evaluate_pass(q1)
    kinematics.evaluate_pass(q2)
    kinematics.evaluate(q2, y)
    np.testing.assert_allclose(
        first.jacobian_dot(y), kinematics.evaluate(q1, y).jacobian_dot, rtol=0, atol=1e-12
    )
    with pytest.raises(ValueError, match="shape"):
        kinematics.evaluate_pass(np.zeros(6))


def _pinocchio_twin(urdf=None, **options) -> ArmKinematics:
    """The same model with every pass through Pinocchio (the compiled chain off)."""
    kin = ArmKinematics(urdf, **options)
    kin._compiled = False
    return kin


def _assert_passes_equal(kin: ArmKinematics, twin: ArmKinematics, qs) -> None:
    for q in qs:
        got, want = kin.evaluate_pass(q), twin.evaluate_pass(q)
        for name in ("position", "rotation", "jacobian", "motion"):
            np.testing.assert_allclose(
                getattr(got, name), getattr(want, name), rtol=0, atol=1e-14, err_msg=name
            )
        out = np.empty(3)
        assert kin.flange_position_into(q, out) is out
        np.testing.assert_allclose(out, want.position, rtol=0, atol=1e-14)


def test_the_compiled_pass_equals_pinocchio(kinematics, tmp_path):
    """The compiled revolute chain (ArmKinematics.compiled) gives Pinocchio's position,
    rotation, J and WORLD joint Jacobian to rounding: the Rizon, a branched tree with rotated
    joint origins and an unaligned axis; a model with a prismatic joint stays on Pinocchio."""
    from foznn_planner.core import _kernels

    if not _kernels.AVAILABLE:
        pytest.skip("numba not available")
    assert kinematics.compiled
    rng = np.random.default_rng(11)
    _assert_passes_equal(
        kinematics, _pinocchio_twin(), [Q0 + rng.uniform(-3, 3, 7) for _ in range(100)]
    )
    urdf = tmp_path / "tree.urdf"
    urdf.write_text(
        _branched_urdf()
        .replace('type="prismatic"', 'type="revolute"')
        .replace('axis xyz="1 0 0"', 'axis xyz="0.6 0.8 0"', 1)
    )
    names = ("joint1", "joint2", "joint3", "joint4")
    tree = ArmKinematics(urdf, joint_names=names)
    assert tree.compiled
    _assert_passes_equal(
        tree, _pinocchio_twin(urdf, joint_names=names), [rng.uniform(-2, 2, 4) for _ in range(50)]
    )
    prismatic = tmp_path / "prismatic.urdf"
    prismatic.write_text(_branched_urdf())
    assert not ArmKinematics(prismatic, joint_names=names).compiled


def _branched_urdf() -> str:
    """joint1 -> joint2 -> joint3 -> flange, plus a side branch joint4 on link1 (not a support of
    the flange), and a prismatic joint2."""
    inertial = (
        '<inertial><mass value="0.5"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" '
        'ixz="0" iyz="0"/></inertial>'
    )
    lim = '<limit lower="-2" upper="2" velocity="1" effort="10"/>'

    def joint(name, kind, parent, child, xyz, axis):
        return (
            f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="0.1 0.2 0.3"/><axis xyz="{axis}"/>{lim}</joint>'
        )

    links = "".join(f'<link name="{n}">{inertial}</link>' for n in ("l1", "l2", "l3", "l4"))
    return (
        '<?xml version="1.0"?><robot name="branched"><link name="base"/>'
        + links
        + joint("joint1", "revolute", "base", "l1", "0 0 0.1", "0 0 1")
        + joint("joint2", "prismatic", "l1", "l2", "0.1 0 0.2", "1 0 0")
        + joint("joint3", "revolute", "l2", "l3", "0 0.1 0.3", "0 1 0")
        + joint("joint4", "revolute", "l1", "l4", "0 0.2 0", "1 0 0")
        + '<link name="flange"/><joint name="fj" type="fixed"><parent link="l3"/>'
        '<child link="flange"/><origin xyz="0.05 0 0.1" rpy="0 0 0"/></joint></robot>'
    )


def test_tree_with_a_branch_and_a_prismatic_joint(tmp_path):
    urdf = tmp_path / "branched.urdf"
    urdf.write_text(_branched_urdf())
    model = pin.buildModelFromUrdf(str(urdf))
    names = tuple(model.names[i] for i in sorted(range(1, model.njoints), key=lambda i: i))
    names = tuple(sorted(names, key=lambda n: model.joints[model.getJointId(n)].idx_q))
    kin = ArmKinematics(urdf, joint_names=names)
    rng = np.random.default_rng(3)
    branch = names.index("joint4")
    for _ in range(10):
        q, y = rng.uniform(-1, 1, 4), rng.normal(size=4)
        fp = kin.evaluate_pass(q)
        jd = fp.jacobian_dot(y)
        np.testing.assert_allclose(jd, kin.evaluate(q, y).jacobian_dot, rtol=0, atol=1e-12)
        np.testing.assert_allclose(jd, _fd_jacobian_dot(kin, q, y), rtol=0, atol=1e-8)
        assert not fp.jacobian[:, branch].any() and not jd[:, branch].any()


@pytest.mark.parametrize("n_joints", [3, 12, 30])
def test_serial_chains(tmp_path, n_joints):
    urdf = tmp_path / f"chain{n_joints}.urdf"
    urdf.write_text(chain_urdf(n_joints))
    kin = ArmKinematics(urdf, joint_names=tuple(f"joint{i}" for i in range(1, n_joints + 1)))
    rng = np.random.default_rng(n_joints)
    q, y = rng.uniform(-1, 1, n_joints), rng.normal(size=n_joints)
    jd = kin.evaluate_pass(q).jacobian_dot(y)
    np.testing.assert_allclose(jd, kin.evaluate(q, y).jacobian_dot, rtol=0, atol=1e-10)


def test_the_problem_runs_one_kinematics_pass_per_tick(kinematics):
    path = CloverPath(kinematics.evaluate(Q0).position, size=0.1, period=10.0)
    problem = CyclicMotionTVQP.from_path(kinematics, path, Q0, task_gain=200.0)
    problem.set_measurement(0.0, Q0, np.zeros(7))
    solver = ZNNSolver(problem)
    theta, h = Q0.copy(), 1e-3
    calls0 = problem.kinematics_calls
    ticks = 200
    for _ in range(ticks):
        y = solver.y.copy()
        theta = theta + h * y
        problem.set_measurement(solver.t + h, theta, y)
        solver.step(h)
        rates = problem.rates(solver.t, y)  # the rates at any y: no further pass
        np.testing.assert_allclose(
            rates.A, kinematics.evaluate(theta, y).jacobian_dot, rtol=0, atol=1e-12
        )
    # one pass per new theta (the first tick starts at rest at Q0: a cache hit), none for J_dot;
    # the compiled step (data, step and rates in one call) runs its own pass every tick
    assert problem.kinematics_calls - calls0 == (ticks if solver.fused else ticks - 1)
