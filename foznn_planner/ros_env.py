# SPDX-License-Identifier: Apache-2.0
"""ROS environment defaults shared by the nodes, the harness and the tests (pure Python).

``ROS_AUTOMATIC_DISCOVERY_RANGE`` decides how far DDS discovery reaches.  rmw treats an
*empty* value like an unset one and falls back to its own default (``SUBNET``): a shell line
such as ``ROS_AUTOMATIC_DISCOVERY_RANGE= python -m sim_bridge.node`` or an env file with
``ROS_AUTOMATIC_DISCOVERY_RANGE=`` would let the nodes discover (and be commanded by) every
ROS 2 process on the subnet.  ``os.environ.setdefault`` keeps the empty value, so every entry
point calls :func:`localhost_discovery_default` instead.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping

__all__ = ["DISCOVERY_RANGE_VARIABLE", "LOCALHOST", "localhost_discovery_default"]

DISCOVERY_RANGE_VARIABLE = "ROS_AUTOMATIC_DISCOVERY_RANGE"
LOCALHOST = "LOCALHOST"


def localhost_discovery_default(env: MutableMapping[str, str] = os.environ) -> str:
    """Set ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` in ``env`` when it is unset, empty or
    only whitespace; keep any other value (``SUBNET``, ``OFF``, ``SYSTEM_DEFAULT``).

    Args:
        env: the environment to edit in place (default ``os.environ``; a child's env dict).

    Returns:
        The value in force afterwards.
    """
    value = env.get(DISCOVERY_RANGE_VARIABLE)
    if value is None or not value.strip():
        env[DISCOVERY_RANGE_VARIABLE] = LOCALHOST
    return env[DISCOVERY_RANGE_VARIABLE]
