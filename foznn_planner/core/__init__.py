# SPDX-License-Identifier: Apache-2.0
"""The pure solver core: numpy (and Pinocchio for kinematics); no rclpy, no mujoco.

Main entry points::

    from foznn_planner.core import (
        TVQP, FunctionTVQP, QPData,          # problems (eq. 2)
        SolverConfig, SchemeParameters,      # frozen configuration
        ZNNSolver, integrate_offline,        # fixed-step real-time and accurate offline
        parse_noise, scheme_names, solve_qp,
    )
"""

from .noise import NoiseModel, parse_noise
from .problem import TVQP, FunctionTVQP, QPData
from .reference import QPSolution, solve_qp
from .schemes import SchemeParameters, make_scheme, scheme_names
from .solver import SolverConfig, StepReport, ZNNSolver, integrate_offline

__all__ = [
    "TVQP",
    "FunctionTVQP",
    "NoiseModel",
    "QPData",
    "QPSolution",
    "SchemeParameters",
    "SolverConfig",
    "StepReport",
    "ZNNSolver",
    "integrate_offline",
    "make_scheme",
    "parse_noise",
    "scheme_names",
    "solve_qp",
]
