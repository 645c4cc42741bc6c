# SPDX-License-Identifier: Apache-2.0
"""Test-session defaults: DDS discovery stays on loopback, a per-run ROS domain, and the ament
index pointed at this environment (the ROS wheels install their share/ tree into sys.prefix),
headless plotting and rendering."""

import os
import sys

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
os.environ.setdefault("MPLBACKEND", "Agg")
# offscreen MuJoCo rendering (the run video): EGL, chosen before any test imports mujoco
os.environ.setdefault("MUJOCO_GL", "egl")
