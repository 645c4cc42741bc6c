# SPDX-License-Identifier: Apache-2.0
"""foznn_planner: real-time robot motion planning with a predefined-time convergent,
noise-tolerant fractional-order zeroing neural network (PTC-NT-FOZNN).

The solver core lives in :mod:`foznn_planner.core` (numpy and Pinocchio only); experiments in
:mod:`foznn_planner.experiments`; ROS 2 nodes are thin wrappers around the core.
"""

__version__ = "0.1.0"
