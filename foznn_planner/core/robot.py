# SPDX-License-Identifier: Apache-2.0
"""The Flexiv Rizon 4's facts, in one table (pure: no Pinocchio, no MuJoCo, no rclpy).

Every number here comes from ``shared/robot/rizon4.md`` (the fact sheet) or from the paper's
robot experiment (section 4.2); the core (kinematics, bounds, planner config), the sim_bridge
(simulator, parameters) and the benchmarks read them from :data:`RIZON4` (or the module-level
names below, which are the same objects).  The URDF (``foznn_planner/description/rizon4.urdf``)
carries the same hard limits; ``test/test_robot_model.py`` keeps the two equal.

Shapes: every per-joint vector is (n,) = (7,), in the order of :attr:`RobotFacts.joint_names`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "EFFORT_LIMITS",
    "FLANGE_FRAME",
    "HARDWARE_VELOCITY_LIMITS",
    "HARD_LOWER_LIMITS",
    "HARD_UPPER_LIMITS",
    "INITIAL_POSE",
    "INITIAL_POSE_DEG",
    "JOINT_NAMES",
    "PAPER_LOWER_LIMITS",
    "PAPER_UPPER_LIMITS",
    "PAPER_VELOCITY_BOUND",
    "RIZON4",
    "RobotFacts",
]


def _rad(degrees: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(math.radians(d) for d in degrees)


@dataclass(frozen=True)
class RobotFacts:
    """Kinematic and limit facts of one arm (tuples: immutable, shared freely).

    Attributes:
        name: robot name; joint_names: actuated joints in the order of q (n,);
        flange_frame: the tool-mounting frame of the URDF;
        hard_lower / hard_upper: hardware joint-angle limits [rad] (n,);
        paper_lower / paper_upper: the paper's joint-angle limits [rad] (n,) (hard limits less a
        margin; the planner's defaults);
        paper_velocity_bound: the paper's symmetric joint-velocity bound [rad/s];
        hardware_velocity: joint-velocity limits of the arm [rad/s] (n,) (the ros2_control
        description); effort: joint torque limits [N m] (n,);
        initial_pose_deg / initial_pose: Flexiv's ROS initial pose [deg] / [rad] (n,) (flange
        at (0.687, -0.113, 0.327) m, tool pointing down);
        armature: rotor armature [kg m^2] (n,); servo_kp [N m/rad], servo_kv [N m s/rad]: the
        MuJoCo Menagerie model's joint servo gains (n,) (the simulator's defaults).
    """

    name: str
    joint_names: tuple[str, ...]
    flange_frame: str
    hard_lower: tuple[float, ...]
    hard_upper: tuple[float, ...]
    paper_lower: tuple[float, ...]
    paper_upper: tuple[float, ...]
    paper_velocity_bound: float
    hardware_velocity: tuple[float, ...]
    effort: tuple[float, ...]
    initial_pose_deg: tuple[float, ...]
    armature: tuple[float, ...]
    servo_kp: tuple[float, ...]
    servo_kv: tuple[float, ...]

    @property
    def n(self) -> int:
        """Number of actuated joints."""
        return len(self.joint_names)

    @property
    def initial_pose(self) -> tuple[float, ...]:
        """The ROS initial pose [rad] (n,)."""
        return _rad(self.initial_pose_deg)


#: The Flexiv Rizon 4 (fact sheet; paper section 4.2 for the paper's limits).
RIZON4 = RobotFacts(
    name="rizon4",
    joint_names=tuple(f"joint{i}" for i in range(1, 8)),
    flange_frame="flange",
    hard_lower=_rad((-165.0, -135.0, -175.0, -112.0, -175.0, -85.0, -175.0)),
    hard_upper=_rad((165.0, 135.0, 175.0, 159.0, 175.0, 265.0, 175.0)),
    paper_lower=_rad((-161.0, -131.5, -172.5, -107.0, -172.5, -82.5, -172.5)),
    paper_upper=_rad((161.0, 131.5, 172.5, 155.0, 172.5, 262.5, 172.5)),
    paper_velocity_bound=0.65,
    hardware_velocity=(2.0944, 2.0944, 2.4435, 2.4435, 4.8869, 4.8869, 4.8869),
    effort=(123.0, 123.0, 64.0, 64.0, 39.0, 39.0, 39.0),
    initial_pose_deg=(0.0, -40.0, 0.0, 90.0, 0.0, 40.0, 0.0),
    armature=(3.17, 3.17, 1.38, 1.38, 0.13, 0.13, 0.13),
    servo_kp=(289.0, 673.0, 224.0, 373.0, 237.0, 232.0, 186.0),
    servo_kv=(61.0, 143.0, 36.0, 59.0, 13.0, 12.0, 9.9),
)

JOINT_NAMES = RIZON4.joint_names
FLANGE_FRAME = RIZON4.flange_frame
HARD_LOWER_LIMITS = RIZON4.hard_lower
HARD_UPPER_LIMITS = RIZON4.hard_upper
PAPER_LOWER_LIMITS = RIZON4.paper_lower
PAPER_UPPER_LIMITS = RIZON4.paper_upper
PAPER_VELOCITY_BOUND = RIZON4.paper_velocity_bound
HARDWARE_VELOCITY_LIMITS = RIZON4.hardware_velocity
EFFORT_LIMITS = RIZON4.effort
INITIAL_POSE_DEG = RIZON4.initial_pose_deg
INITIAL_POSE = RIZON4.initial_pose
