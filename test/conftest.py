# SPDX-License-Identifier: Apache-2.0
"""Test-session defaults: DDS discovery stays on loopback, a per-run ROS domain, and the ament
index pointed at this environment (the ROS wheels install their share/ tree into sys.prefix)."""

import os
import sys

from foznn_planner.ros_env import localhost_discovery_default

localhost_discovery_default(os.environ)  # unset or empty (empty means SUBNET to rmw)
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
os.environ.setdefault("MPLBACKEND", "Agg")
