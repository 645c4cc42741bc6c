# SPDX-License-Identifier: Apache-2.0
"""Flange kinematics of the Flexiv Rizon 4 with Pinocchio.

Quantities of the cyclic-motion problem (paper eq. 21): the flange position ``w(theta)`` in the
base (world) frame, its position Jacobian ``J(theta) = dw/dtheta`` (the linear rows of the
LOCAL_WORLD_ALIGNED frame Jacobian, so ``w_dot = J theta_dot``) and ``J_dot``, the time
derivative of ``J`` along the joint velocity ``theta_dot`` (needed by the rates of the TVQP,
``A_dot = J_dot``).

:class:`ArmKinematics` keeps one Pinocchio ``Model`` and one preallocated ``Data``; every call
runs a single forward pass on that ``Data``.  An instance is therefore *not* thread-safe: use one
per thread.  :meth:`ArmKinematics.evaluate` is the combined call for the real-time loop.

:meth:`ArmKinematics.evaluate_pass` is the one-pass variant: a single Pinocchio pass at q gives
the position, J and the world-frame joint motion subspaces S (6, n), from which
:meth:`FlangePass.jacobian_dot` gives J_dot(q, y) for *any* joint velocity y later, without
another pass:  with V_j = sum of S_i y_i over the joints i supporting joint j (j included), the
spatial velocity of the link joint j moves,

    d S_j / dt = V_j x S_j                   (motion cross product, world frame)
    J_j = v_j + omega_j x w,   S_j = [v_j; omega_j]
    J_dot_j = v_dot_j + omega_dot_j x w + omega_j x (J y)

for every joint j that supports the flange (zero columns elsewhere).

The real-time passes (:meth:`ArmKinematics.evaluate_pass`,
:meth:`ArmKinematics.flange_position_into`) run compiled (:func:`_chain_pass`, numba) when
every joint of the model is revolute: the joint placements and axes are read from the
Pinocchio model once, so the URDF stays the one source; the results equal Pinocchio's to
rounding (``test/test_kinematics_pass.py``).  Any other model, or ``FOZNN_PURE_NUMPY=1``,
takes Pinocchio for every pass.  Measured on this 2-core VM: ``evaluate_pass`` 25 -> 3.8 µs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from foznn_planner.description import urdf_path

from ._kernels import AVAILABLE as _COMPILED
from ._kernels import kernel
from .robot import RIZON4

Array = NDArray[np.float64]

__all__ = [
    "EFFORT_LIMITS",
    "FLANGE_FRAME",
    "HARD_LOWER_LIMITS",
    "HARD_UPPER_LIMITS",
    "JOINT_NAMES",
    "ROS_INITIAL_POSE",
    "ROS_INITIAL_POSE_DEG",
    "VELOCITY_LIMITS",
    "ArmKinematics",
    "FlangeKinematics",
    "FlangePass",
]

#: Aliases of the one robot-facts table (:mod:`.robot`); arrays where the maths wants them.
JOINT_NAMES: tuple[str, ...] = RIZON4.joint_names
ROS_INITIAL_POSE_DEG: tuple[float, ...] = RIZON4.initial_pose_deg
ROS_INITIAL_POSE: tuple[float, ...] = RIZON4.initial_pose
FLANGE_FRAME = RIZON4.flange_frame
HARD_LOWER_LIMITS: Array = np.array(RIZON4.hard_lower)
HARD_UPPER_LIMITS: Array = np.array(RIZON4.hard_upper)
VELOCITY_LIMITS: Array = np.array(RIZON4.hardware_velocity)
EFFORT_LIMITS: Array = np.array(RIZON4.effort)

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class FlangeKinematics:
    """Result of one forward pass at a configuration q.

    Attributes:
        position: flange origin w in the base frame [m], shape (3,).
        jacobian: position Jacobian J = dw/dq [m/rad], shape (3, 7).
        jacobian_dot: dJ/dt along the given joint velocity [m/(rad s)], shape (3, 7), or ``None``
            when no joint velocity was given.
    """

    position: Array
    jacobian: Array
    jacobian_dot: Array | None


@kernel
def _flange_jacobian_dot(S, parent, support, w, J, y, V, out):  # pragma: no cover - numba
    """J_dot (3, n) into out, from S (6, n) [v; omega] world frame, parent (n,) int (column of
    the parent joint, -1 at the root; parents come first), support (n,) 1.0/0.0, flange
    position w (3,), J (3, n), joint velocity y (n,); V (6, n) scratch."""
    n = S.shape[1]
    wd0 = 0.0
    wd1 = 0.0
    wd2 = 0.0
    for j in range(n):  # w_dot = J y
        wd0 += J[0, j] * y[j]
        wd1 += J[1, j] * y[j]
        wd2 += J[2, j] * y[j]
    for j in range(n):
        par = parent[j]
        for r in range(6):
            V[r, j] = S[r, j] * y[j] if par < 0 else V[r, par] + S[r, j] * y[j]
    for j in range(n):
        if support[j] == 0.0:
            out[0, j] = 0.0
            out[1, j] = 0.0
            out[2, j] = 0.0
            continue
        vx, vy, vz, ox, oy, oz = V[0, j], V[1, j], V[2, j], V[3, j], V[4, j], V[5, j]
        sx, sy, sz, ax, ay, az = S[0, j], S[1, j], S[2, j], S[3, j], S[4, j], S[5, j]
        # S_dot = V x S: linear omega_V x v_S + v_V x omega_S, angular omega_V x omega_S
        lx = oy * sz - oz * sy + vy * az - vz * ay
        ly = oz * sx - ox * sz + vz * ax - vx * az
        lz = ox * sy - oy * sx + vx * ay - vy * ax
        gx = oy * az - oz * ay
        gy = oz * ax - ox * az
        gz = ox * ay - oy * ax
        # J_dot_j = v_dot + omega_dot x w + omega x w_dot
        out[0, j] = lx + (gy * w[2] - gz * w[1]) + (ay * wd2 - az * wd1)
        out[1, j] = ly + (gz * w[0] - gx * w[2]) + (az * wd0 - ax * wd2)
        out[2, j] = lz + (gx * w[1] - gy * w[0]) + (ax * wd1 - ay * wd0)


@kernel
def _fill_pass(Jw, w, support, position, jacobian, motion):  # pragma: no cover - numba
    """position = w; motion = support-masked WORLD joint Jacobian Jw (6, n); jacobian (3, n) =
    its linear rows moved to w: v - w x omega (as Pinocchio's LOCAL_WORLD_ALIGNED frame
    Jacobian)."""
    n = Jw.shape[1]
    for r in range(3):
        position[r] = w[r]
    for j in range(n):
        keep = support[j] != 0.0
        for r in range(6):
            motion[r, j] = Jw[r, j] if keep else 0.0
        if keep:
            ox, oy, oz = Jw[3, j], Jw[4, j], Jw[5, j]
            jacobian[0, j] = Jw[0, j] - (w[1] * oz - w[2] * oy)
            jacobian[1, j] = Jw[1, j] - (w[2] * ox - w[0] * oz)
            jacobian[2, j] = Jw[2, j] - (w[0] * oy - w[1] * ox)
        else:
            jacobian[0, j] = 0.0
            jacobian[1, j] = 0.0
            jacobian[2, j] = 0.0


@kernel
def _chain_pass(
    q,
    parent,
    rot0,
    pos0,
    axis,
    frame_joint,
    frame_rot,
    frame_pos,
    support,
    oR,
    op,
    position,
    rotation,
    jacobian,
    motion,
    with_jacobian,
):  # pragma: no cover - numba
    """Forward kinematics of a tree of revolute joints (Pinocchio's model, compiled).

    Joint i (parents first, q[i] its angle [rad], column i of the velocity) sits at the
    placement (rot0[i] (3, 3), pos0[i] (3,)) in its parent's frame (parent[i], -1: the base)
    and turns about the unit axis[i] (3,) of its own frame.  oR (n, 3, 3), op (n, 3): the
    joints' world placements (scratch).  The flange frame is (frame_rot, frame_pos) in joint
    frame_joint's frame: its position (3,) [m] and rotation (3, 3) are written; with
    with_jacobian, also the WORLD joint motion subspaces S = [p x a; a] (6, n) of the joints
    that support the flange (support 1.0, zero columns else; Pinocchio's WORLD joint Jacobian)
    and J (3, n) = v - w x omega, as :func:`_fill_pass` forms it.
    """
    n = q.shape[0]
    for i in range(n):
        par = parent[i]
        c, s = math.cos(q[i]), math.sin(q[i])
        ax, ay, az = axis[i, 0], axis[i, 1], axis[i, 2]
        t = 1.0 - c
        # Rodrigues: the joint's rotation about its unit axis
        j00, j01, j02 = c + t * ax * ax, t * ax * ay - s * az, t * ax * az + s * ay
        j10, j11, j12 = t * ax * ay + s * az, c + t * ay * ay, t * ay * az - s * ax
        j20, j21, j22 = t * ax * az - s * ay, t * ay * az + s * ax, c + t * az * az
        for r in range(3):
            if par < 0:
                m0, m1, m2 = rot0[i, r, 0], rot0[i, r, 1], rot0[i, r, 2]
                op[i, r] = pos0[i, r]
            else:  # (parent rotation) x (placement rotation), row r
                m0 = oR[par, r, 0] * rot0[i, 0, 0] + oR[par, r, 1] * rot0[i, 1, 0]
                m0 += oR[par, r, 2] * rot0[i, 2, 0]
                m1 = oR[par, r, 0] * rot0[i, 0, 1] + oR[par, r, 1] * rot0[i, 1, 1]
                m1 += oR[par, r, 2] * rot0[i, 2, 1]
                m2 = oR[par, r, 0] * rot0[i, 0, 2] + oR[par, r, 1] * rot0[i, 1, 2]
                m2 += oR[par, r, 2] * rot0[i, 2, 2]
                op[i, r] = op[par, r] + (
                    oR[par, r, 0] * pos0[i, 0]
                    + oR[par, r, 1] * pos0[i, 1]
                    + oR[par, r, 2] * pos0[i, 2]
                )
            oR[i, r, 0] = m0 * j00 + m1 * j10 + m2 * j20
            oR[i, r, 1] = m0 * j01 + m1 * j11 + m2 * j21
            oR[i, r, 2] = m0 * j02 + m1 * j12 + m2 * j22
    f = frame_joint
    for r in range(3):
        position[r] = op[f, r] + (
            oR[f, r, 0] * frame_pos[0] + oR[f, r, 1] * frame_pos[1] + oR[f, r, 2] * frame_pos[2]
        )
        for k in range(3):
            rotation[r, k] = (
                oR[f, r, 0] * frame_rot[0, k]
                + oR[f, r, 1] * frame_rot[1, k]
                + oR[f, r, 2] * frame_rot[2, k]
            )
    if not with_jacobian:
        return
    for i in range(n):  # the WORLD joint Jacobian S = [p x a; a]
        # the world axis: the joint's rotation keeps its own axis
        ox = oR[i, 0, 0] * axis[i, 0] + oR[i, 0, 1] * axis[i, 1] + oR[i, 0, 2] * axis[i, 2]
        oy = oR[i, 1, 0] * axis[i, 0] + oR[i, 1, 1] * axis[i, 1] + oR[i, 1, 2] * axis[i, 2]
        oz = oR[i, 2, 0] * axis[i, 0] + oR[i, 2, 1] * axis[i, 1] + oR[i, 2, 2] * axis[i, 2]
        px, py, pz = op[i, 0], op[i, 1], op[i, 2]
        motion[0, i], motion[1, i], motion[2, i] = (
            py * oz - pz * oy,
            pz * ox - px * oz,
            px * oy - py * ox,
        )
        motion[3, i], motion[4, i], motion[5, i] = ox, oy, oz
    # masked to the flange's supports and J formed as from Pinocchio's WORLD Jacobian
    _fill_pass(motion, position, support, position, jacobian, motion)


class FlangePass:
    """Flange kinematics at one configuration q from one Pinocchio pass (see the module doc).

    Attributes:
        position: flange origin w in the base frame [m], shape (3,).
        jacobian: position Jacobian J = dw/dq [m/rad], shape (3, n).
        motion: world-frame joint motion subspaces S = [v; omega] (Pinocchio's WORLD joint
            Jacobian) of the joints supporting the flange [m/rad; 1/rad], shape (6, n); zero
            columns for the other joints.  Its angular rows are the angular rows of the
            LOCAL_WORLD_ALIGNED frame Jacobian (omega = motion[3:] y).
        rotation: flange orientation in the base frame (3, 3).

    Filled by :meth:`ArmKinematics.evaluate_pass` (arrays owned by this object, overwritten
    when it is passed back as ``out``).
    """

    __slots__ = (
        "_parent",
        "_scratch",
        "_support",
        "jacobian",
        "motion",
        "position",
        "rotation",
    )

    def __init__(self, n: int, parent: NDArray[np.int64], support: Array) -> None:
        self.position: Array = np.zeros(3)
        self.rotation: Array = np.eye(3)
        self.jacobian: Array = np.zeros((3, n))
        self.motion: Array = np.zeros((6, n))
        self._parent = parent
        self._support = support
        self._scratch = np.zeros((6, n))

    def jacobian_dot(self, y: Array, out: Array | None = None) -> Array:
        """J_dot(q, y) = dJ(q + s y)/ds at s = 0 [m/(rad s)], shape (3, n), for joint velocity
        y [rad/s] (n,) float64, at the q of the pass; into ``out`` (3, n) if given (else a
        fresh array).  No Pinocchio call; non-finite y gives non-finite entries."""
        if out is None:
            out = np.empty_like(self.jacobian)
        _flange_jacobian_dot(
            self.motion,
            self._parent,
            self._support,
            self.position,
            self.jacobian,
            y,
            self._scratch,
            out,
        )
        return out

    def angular_jacobian_dot(self, y: Array, out: Array | None = None) -> Array:
        """d/dt of the angular rows motion[3:] along y [rad/s] (n,), shape (3, n) [1/s]: the
        angular part of V_j x S_j, omega_V_j x omega_S_j (module docstring).  Uses the V that
        the last :meth:`jacobian_dot` call left in the scratch: call it first with the same y."""
        V, S = self._scratch, self.motion
        if out is None:
            out = np.empty((3, S.shape[1]))
        out[0] = V[4] * S[5] - V[5] * S[4]
        out[1] = V[5] * S[3] - V[3] * S[5]
        out[2] = V[3] * S[4] - V[4] * S[3]
        return out


@dataclass(frozen=True)
class _RevoluteChain:
    """The constants of :func:`_chain_pass`, read from a Pinocchio model once."""

    parent: NDArray[np.int64]  # (n,) parent column, -1 at the base
    rotation: Array  # (n, 3, 3) joint placements in the parent's frame
    translation: Array  # (n, 3)
    axis: Array  # (n, 3) unit joint axes in the joint frame
    frame_joint: int  # column of the flange frame's joint
    frame_rotation: Array  # (3, 3) flange frame placement in that joint's frame
    frame_translation: Array  # (3,)


_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0)}
_AXES["JointModelRZ"] = (0.0, 0.0, 1.0)


def _revolute_chain(model: pin.Model, frame_id: int) -> _RevoluteChain | None:
    """The compiled pass's constants for a model whose joints are all revolute, one DoF
    each, joint id j at q and velocity column j - 1; ``None`` for any other model (Pinocchio
    then does every pass)."""
    n = model.njoints - 1
    parent = np.full(n, -1, dtype=np.int64)
    rotation, translation, axis = np.zeros((n, 3, 3)), np.zeros((n, 3)), np.zeros((n, 3))
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        kind = joint.shortname()
        if joint.idx_q != jid - 1 or joint.idx_v != jid - 1 or joint.nq != 1:
            return None
        if kind in _AXES:
            axis[jid - 1] = _AXES[kind]
        elif kind == "JointModelRevoluteUnaligned":
            axis[jid - 1] = np.asarray(joint.extract().axis, dtype=float)
        else:
            return None
        parent[jid - 1] = model.parents[jid] - 1
        placement = model.jointPlacements[jid]
        rotation[jid - 1], translation[jid - 1] = placement.rotation, placement.translation
    frame = model.frames[frame_id]
    if frame.parentJoint < 1:
        return None
    return _RevoluteChain(
        parent,
        rotation,
        translation,
        axis,
        int(frame.parentJoint - 1),
        np.array(frame.placement.rotation),
        np.array(frame.placement.translation),
    )


class ArmKinematics:
    """Pinocchio kinematics of the 7-DoF arm, from a URDF (default: the package's Rizon 4).

    Args:
        urdf: path of the URDF file; ``None`` uses :func:`foznn_planner.description.urdf_path`.
        flange_frame: name of the end-effector frame (a link or fixed-joint frame of the URDF).
        joint_names: expected joint names, in the order of q; the URDF must contain exactly these
            single-DoF joints, in this tree order.

    Attributes:
        joint_names: the 7 joint names in the order of q.
        lower_limits, upper_limits: joint position limits of the URDF (the hard limits) [rad],
            shape (7,).
        velocity_limits: [rad/s], effort_limits: [N m], shape (7,).
    """

    def __init__(
        self,
        urdf: str | Path | None = None,
        *,
        flange_frame: str = FLANGE_FRAME,
        joint_names: tuple[str, ...] = JOINT_NAMES,
    ) -> None:
        path = Path(urdf) if urdf is not None else urdf_path()
        if not path.is_file():
            raise FileNotFoundError(f"URDF not found: {path}")
        self._model: pin.Model = pin.buildModelFromUrdf(str(path))
        self._data: pin.Data = self._model.createData()
        self.urdf_file = path
        self.joint_names = tuple(joint_names)
        self.n_joints = len(self.joint_names)

        model = self._model
        if model.nq != self.n_joints or model.nv != self.n_joints:
            raise ValueError(
                f"{path}: expected {self.n_joints} single-DoF joints, got nq={model.nq}, "
                f"nv={model.nv}"
            )
        for index, name in enumerate(self.joint_names):
            if not model.existJointName(name):
                raise ValueError(f"{path}: joint {name!r} not found")
            joint = model.joints[model.getJointId(name)]
            if joint.idx_q != index or joint.nq != 1:
                raise ValueError(
                    f"{path}: joint {name!r} sits at q index {joint.idx_q}, expected {index}"
                )
        if not model.existFrame(flange_frame):
            raise ValueError(f"{path}: frame {flange_frame!r} not found")
        self.flange_frame = flange_frame
        self._flange_id: int = model.getFrameId(flange_frame)

        # tree of the velocity columns and the flange's supporting joints (for FlangePass)
        self._pass_parent = np.full(self.n_joints, -1, dtype=np.int64)
        self._pass_support = np.zeros(self.n_joints)
        supports = set(model.supports[model.frames[self._flange_id].parentJoint])
        for jid in range(1, model.njoints):
            col, parent = model.joints[jid].idx_v, model.parents[jid]
            if parent > 0:
                self._pass_parent[col] = model.joints[parent].idx_v
            self._pass_support[col] = 1.0 if jid in supports else 0.0

        self._chain = _revolute_chain(model, self._flange_id)
        self._compiled = _COMPILED and self._chain is not None
        self._chain_R = np.zeros((self.n_joints, 3, 3))  # the joints' world placements
        self._chain_p = np.zeros((self.n_joints, 3))
        self._chain_rotation = np.zeros((3, 3))
        self._no_jacobian = np.zeros((0, 0))
        # _chain_pass's arguments from parent to op (the constants and the scratch)
        chain = self._chain
        self._chain_args: tuple = (
            ()
            if chain is None
            else (
                chain.parent,
                chain.rotation,
                chain.translation,
                chain.axis,
                chain.frame_joint,
                chain.frame_rotation,
                chain.frame_translation,
                self._pass_support,
                self._chain_R,
                self._chain_p,
            )
        )

        self.lower_limits: Array = np.array(model.lowerPositionLimit, dtype=float)
        self.upper_limits: Array = np.array(model.upperPositionLimit, dtype=float)
        self.velocity_limits: Array = np.array(model.velocityLimit, dtype=float)
        self.effort_limits: Array = np.array(model.effortLimit, dtype=float)

    @property
    def model(self) -> pin.Model:
        """The Pinocchio model (do not modify)."""
        return self._model

    @property
    def total_mass(self) -> float:
        """Sum of all link masses of the URDF, including the fixed base (on the universe) [kg]."""
        return math.fsum(inertia.mass for inertia in self._model.inertias)

    def _joint_vector(self, values: ArrayLike, name: str) -> Array:
        """``values`` as a float64 (7,) array; ValueError if the shape is wrong or non-finite."""
        vector = np.asarray(values, dtype=np.float64)
        if vector.shape != (self.n_joints,):
            raise ValueError(f"{name} must have shape ({self.n_joints},), got {vector.shape}")
        if not np.isfinite(vector).all():
            raise ValueError(f"{name} must be finite, got {vector}")
        return vector

    def within_limits(self, q: ArrayLike, margin: float = 0.0) -> bool:
        """True if ``lower + margin <= q <= upper - margin`` for every joint (q, margin in rad)."""
        q = self._joint_vector(q, "q")
        return bool(
            np.all(q >= self.lower_limits + margin) and np.all(q <= self.upper_limits - margin)
        )

    def flange_position(self, q: ArrayLike) -> Array:
        """Flange origin w(q) in the base frame [m], shape (3,), for joint angles q [rad] (7,)."""
        return self.flange_position_into(self._joint_vector(q, "q"), np.empty(3))

    def flange_position_into(self, q: Array, out: Array) -> Array:
        """:meth:`flange_position` for the real-time tick: position-only forward kinematics at
        q [rad], float64 shape (n,), already validated by the caller (non-finite q gives
        non-finite results), written into ``out`` (3,) [m], which is returned.  Compiled
        (:func:`_chain_pass`) for a tree of revolute joints when numba is there, else
        Pinocchio."""
        if self._compiled:
            self._run_chain(q, out, self._chain_rotation, self._no_jacobian, self._no_jacobian)
            return out
        pin.forwardKinematics(self._model, self._data, q)
        out[:] = pin.updateFramePlacement(self._model, self._data, self._flange_id).translation
        return out

    def flange_rotation(self, q: ArrayLike) -> Array:
        """Flange orientation in the base frame, rotation matrix (3, 3), at q [rad] (7,)."""
        q = self._joint_vector(q, "q")
        pin.forwardKinematics(self._model, self._data, q)
        placement = pin.updateFramePlacement(self._model, self._data, self._flange_id)
        return np.array(placement.rotation)

    def position_jacobian(self, q: ArrayLike) -> Array:
        """Position Jacobian J(q) = dw/dq in the base frame [m/rad], shape (3, 7).

        The linear rows of Pinocchio's LOCAL_WORLD_ALIGNED frame Jacobian of the flange, so that
        the flange velocity is w_dot = J(q) q_dot.
        """
        return self.evaluate(q).jacobian

    def position_jacobian_dot(self, q: ArrayLike, qd: ArrayLike) -> Array:
        """Time derivative of J along the joint velocity, dJ(q + s qd)/ds at s = 0, shape (3, 7).

        Args:
            q: joint angles [rad], shape (7,).
            qd: joint velocities [rad/s], shape (7,).

        Returns:
            J_dot [m/(rad s)], shape (3, 7); the flange acceleration is J q_dd + J_dot qd.
        """
        jacobian_dot = self.evaluate(q, qd).jacobian_dot
        assert jacobian_dot is not None
        return jacobian_dot

    def evaluate(self, q: ArrayLike, qd: ArrayLike | None = None) -> FlangeKinematics:
        """Flange position, J and (if ``qd`` is given) J_dot from one forward pass.

        This is the call for the real-time loop: with ``qd`` it runs
        ``computeJointJacobiansTimeVariation`` (kinematics, joint Jacobians and their time
        variation at once), without it ``computeJointJacobians``, both on the preallocated Data.

        Args:
            q: joint angles [rad], shape (7,).
            qd: joint velocities [rad/s], shape (7,), or ``None`` to skip J_dot.

        Returns:
            :class:`FlangeKinematics` with fresh arrays (not aliased to internal buffers).
        """
        q = self._joint_vector(q, "q")
        model, data, frame_id = self._model, self._data, self._flange_id
        if qd is None:
            pin.computeJointJacobians(model, data, q)
            jacobian_dot = None
        else:
            qd = self._joint_vector(qd, "qd")
            pin.computeJointJacobiansTimeVariation(model, data, q, qd)
            jacobian_dot = pin.getFrameJacobianTimeVariation(model, data, frame_id, _LWA)[:3]
        placement = pin.updateFramePlacement(model, data, frame_id)
        jacobian = pin.getFrameJacobian(model, data, frame_id, _LWA)[:3]
        return FlangeKinematics(np.array(placement.translation), jacobian, jacobian_dot)

    def _run_chain(
        self, q: Array, position: Array, rotation: Array, jacobian: Array, motion: Array
    ) -> None:
        """:func:`_chain_pass` at q [rad] (n,) into the given buffers; J and S only when
        ``jacobian`` is (3, n)."""
        assert self._chain is not None
        _chain_pass(
            q, *self._chain_args, position, rotation, jacobian, motion, jacobian.shape[0] == 3
        )

    def compiled_pass_operands(self) -> tuple[tuple, NDArray[np.int64]] | None:
        """What a compiled caller needs to run this model's pass itself (as
        :meth:`evaluate_pass` does, then :meth:`FlangePass.jacobian_dot`): (the arguments of
        ``_chain_pass`` from ``parent`` to ``op`` as one tuple (parent, rotation, translation,
        axis, frame_joint, frame_rotation, frame_translation, the support mask (n,), joint
        rotations (n, 3, 3), joint positions (n, 3)), the pass's parent columns (n,) int);
        ``None`` when the passes run through Pinocchio."""
        if not self._compiled or self._chain is None:
            return None
        return self._chain_args, self._pass_parent

    @property
    def compiled(self) -> bool:
        """True when the real-time passes (:meth:`evaluate_pass`,
        :meth:`flange_position_into`) run compiled instead of through Pinocchio."""
        return self._compiled

    def new_pass(self) -> FlangePass:
        """Empty :class:`FlangePass` buffers for :meth:`evaluate_pass`."""
        return FlangePass(self.n_joints, self._pass_parent, self._pass_support)

    def evaluate_pass(self, q: Array, out: FlangePass | None = None) -> FlangePass:
        """One Pinocchio pass at q: position, J and what J_dot(q, y) needs for any y.

        Runs ``computeJointJacobians`` once and writes into ``out`` (or fresh buffers from
        :meth:`new_pass`); ``out.jacobian_dot(y)`` then costs no further pass.  J is formed
        from the WORLD joint Jacobian as Pinocchio forms its LOCAL_WORLD_ALIGNED one (equal to
        :meth:`evaluate`'s to rounding, 1e-16).

        Args:
            q: joint angles [rad], float64 shape (n,) (checked for shape only: the real-time
                caller has validated it; non-finite q gives non-finite results).
            out: buffers to fill.

        Returns:
            ``out`` (or the new buffers), filled.
        """
        if q.shape != (self.n_joints,):
            raise ValueError(f"q must have shape ({self.n_joints},), got {q.shape}")
        fp = out if out is not None else self.new_pass()
        if self._compiled:  # the same pass compiled (a tree of revolute joints)
            self._run_chain(q, fp.position, fp.rotation, fp.jacobian, fp.motion)
            return fp
        model, data, frame_id = self._model, self._data, self._flange_id
        pin.computeJointJacobians(model, data, q)
        placement = pin.updateFramePlacement(model, data, frame_id)
        _fill_pass(data.J, placement.translation, fp._support, fp.position, fp.jacobian, fp.motion)
        fp.rotation[:] = placement.rotation
        return fp
