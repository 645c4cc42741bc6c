# SPDX-License-Identifier: Apache-2.0
"""The Rizon 4 URDF of ``foznn_planner.description`` compiled into MuJoCo.

The same URDF as the Pinocchio planner core is loaded with :class:`mujoco.MjSpec`; a site
``flange_site`` is attached at the flange frame (on the ``flange`` body, or, if MuJoCo fused that
fixed link into ``link7``, at the flange offset on ``link7``), so the flange pose is always
available as ``data.site_xpos`` / ``data.site_xmat``.  Physics actuators come later; this module
only fixes the joint order (joint1..joint7) and provides the flange position.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from foznn_planner.core.robot import RIZON4
from foznn_planner.description import urdf_path

Array = NDArray[np.float64]

__all__ = ["FLANGE_BODY", "FLANGE_SITE", "JOINT_NAMES", "RizonMujocoModel", "load_spec"]

JOINT_NAMES: tuple[str, ...] = RIZON4.joint_names
FLANGE_BODY = RIZON4.flange_frame
FLANGE_SITE = "flange_site"
# link7 -> flange of the URDF (used only if the flange body was fused away):
# xyz [m], quat (w, x, y, z)
_FLANGE_IN_LINK7_POS = (0.0, 0.0, 0.081)
_FLANGE_IN_LINK7_QUAT = (0.0, 0.0, 0.0, -1.0)  # rpy (0, 0, -pi)


def _find_body(spec: mujoco.MjSpec, name: str) -> mujoco.MjsBody | None:
    return next((body for body in spec.bodies if body.name == name), None)


def load_spec(urdf: str | Path | None = None) -> mujoco.MjSpec:
    """Parse the URDF (default: the package's Rizon 4) into an ``MjSpec`` with ``flange_site``.

    Args:
        urdf: path of the URDF; ``None`` uses :func:`foznn_planner.description.urdf_path`.

    Returns:
        An editable spec (not yet compiled) that has a site named ``flange_site`` at the flange.
    """
    path = Path(urdf) if urdf is not None else urdf_path()
    spec = mujoco.MjSpec.from_file(str(path))
    flange = _find_body(spec, FLANGE_BODY)
    if flange is not None:
        flange.add_site(name=FLANGE_SITE, pos=[0.0, 0.0, 0.0], quat=[1.0, 0.0, 0.0, 0.0])
    else:
        link7 = _find_body(spec, "link7")
        if link7 is None:
            raise ValueError(f"{path}: neither body {FLANGE_BODY!r} nor 'link7' found")
        link7.add_site(
            name=FLANGE_SITE, pos=list(_FLANGE_IN_LINK7_POS), quat=list(_FLANGE_IN_LINK7_QUAT)
        )
    return spec


class RizonMujocoModel:
    """Compiled MuJoCo model of the arm with the flange site and the q <-> qpos mapping.

    Args:
        urdf: path of the URDF; ``None`` uses the package's Rizon 4.

    Attributes:
        spec: the ``MjSpec`` it was compiled from; model: ``MjModel``; data: ``MjData``.
        joint_names: joint1..joint7, the order of q.
        joint_ids: MuJoCo joint id of each joint of q, shape (7,).
        qpos_indices: index into ``data.qpos`` of each joint of q, shape (7,).
    """

    def __init__(self, urdf: str | Path | None = None) -> None:
        self.spec = load_spec(urdf)
        self.model: mujoco.MjModel = self.spec.compile()
        self.data: mujoco.MjData = mujoco.MjData(self.model)
        self.joint_names = JOINT_NAMES
        joint_ids, indices = [], []
        for name in JOINT_NAMES:
            joint_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if joint_id < 0:
                raise ValueError(f"joint {name!r} not in the MuJoCo model")
            if self.model.jnt_type[joint_id] != mujoco.mjtJoint.mjJNT_HINGE:
                raise ValueError(f"joint {name!r} is not a hinge")
            joint_ids.append(joint_id)
            indices.append(int(self.model.jnt_qposadr[joint_id]))
        self.joint_ids = np.array(joint_ids, dtype=np.intp)
        self.qpos_indices = np.array(indices, dtype=np.intp)
        self.flange_site_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, FLANGE_SITE)

    def set_configuration(self, q: ArrayLike) -> None:
        """Write joint angles q [rad] (7,) into ``data.qpos`` and run ``mj_kinematics``."""
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (len(JOINT_NAMES),):
            raise ValueError(f"q must have shape ({len(JOINT_NAMES)},), got {q.shape}")
        if not np.isfinite(q).all():
            raise ValueError(f"q must be finite, got {q}")
        self.data.qpos[self.qpos_indices] = q
        mujoco.mj_kinematics(self.model, self.data)

    def flange_position(self, q: ArrayLike) -> Array:
        """Flange origin in the world (= base) frame [m], (3,), at joint angles q [rad] (7,)."""
        self.set_configuration(q)
        return np.array(self.data.site_xpos[self.flange_site_id])

    def flange_rotation(self, q: ArrayLike) -> Array:
        """Flange orientation in the world frame, rotation matrix (3, 3), at q [rad] (7,)."""
        self.set_configuration(q)
        return np.array(self.data.site_xmat[self.flange_site_id]).reshape(3, 3)
