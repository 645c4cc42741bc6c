# SPDX-License-Identifier: Apache-2.0
"""Test-session defaults and shared fixtures.

DDS discovery stays on loopback (LOCALHOST also when the variable is set but empty), a
per-run ROS domain, and the ament index pointed at this environment (the ROS wheels install
their share/ tree into sys.prefix).  Fixtures shared by the modules: ``kinematics`` (the Rizon 4
Pinocchio model, one per session), ``simulator`` (a factory of MuJoCo Rizons) and ``plant`` (a
factory of the ideal kinematic plant every closed-loop test uses).  Markers: ``ros`` (starts
ROS nodes, subprocesses or an rclpy context) and ``slow``; ``pytest -m "not ros"`` runs the
pure tests alone.  Plots and MuJoCo render headless (Agg, EGL).
"""

import os
import sys

import pytest

from foznn_planner.ros_env import localhost_discovery_default

localhost_discovery_default(os.environ)  # unset or empty (empty means SUBNET to rmw)
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
os.environ.setdefault("MPLBACKEND", "Agg")
# offscreen MuJoCo rendering (the run video): EGL, chosen before any test imports mujoco
os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="session")
def kinematics():
    """The package's Rizon 4 kinematics (Pinocchio), shared by the session: read-only use."""
    from foznn_planner.core.kinematics import ArmKinematics

    return ArmKinematics()


@pytest.fixture(scope="session")
def plant():
    """Factory of :class:`~foznn_planner.core.plant.KinematicPlant` (theta0, period[, t0])."""
    from foznn_planner.core.plant import KinematicPlant

    return KinematicPlant


@pytest.fixture(scope="session")
def simulator():
    """Factory of MuJoCo Rizons: ``simulator(**SimConfig fields)``."""
    from sim_bridge.simulator import SimConfig, Simulator

    return lambda **config: Simulator(SimConfig(**config))
