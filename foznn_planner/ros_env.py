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
import sys
from collections.abc import MutableMapping

__all__ = [
    "DISCOVERY_RANGE_VARIABLE",
    "KEEP_SHM_VARIABLE",
    "LOCALHOST",
    "PARENT_PID_VARIABLE",
    "UDP_LOCALHOST_PROFILE",
    "end_with_parent",
    "localhost_discovery_default",
    "udp_localhost_transport",
]

#: Set by :class:`~foznn_planner.harness.NodeProcess` for each node it starts: the pid of the
#: starting process, with which the node then ends (see :func:`end_with_parent`).
PARENT_PID_VARIABLE = "FOZNN_PARENT_PID"
_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def end_with_parent(env: MutableMapping[str, str] = os.environ) -> None:
    """If ``$FOZNN_PARENT_PID`` names this process's parent (a test or a demo that started it
    through the harness), have Linux send SIGTERM when that parent ends (``prctl
    PR_SET_PDEATHSIG``): a test process that is killed, or a CI job that times out, leaves no
    node running (the harness starts nodes in their own session, out of reach of a terminal's
    Ctrl-C).  The node's own handler then stops it as for any SIGTERM (zero command, log
    closed).  If the parent is gone already: SIGTERM at once.  The variable is removed from
    ``env``, so processes this one starts do not inherit it.  Not Linux, or no variable:
    nothing happens.
    """
    expected = env.pop(PARENT_PID_VARIABLE, "")
    if not expected.isdigit() or not sys.platform.startswith("linux"):
        return
    import ctypes
    import signal

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):  # no prctl: the node lives on, as without the variable
        return
    if os.getppid() != int(expected):  # the parent ended before prctl took effect
        os.kill(os.getpid(), signal.SIGTERM)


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


#: Fast DDS participant profile: discovery and data on UDPv4 over the loopback interface only
#: (initial peer 127.0.0.1, no multicast, 32 participants per host as rmw's LOCALHOST mode),
#: without the shared-memory transport.
UDP_LOCALHOST_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>foznn_udp_localhost</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
      <maxInitialPeersRange>32</maxInitialPeersRange>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="foznn_udp_localhost" is_default_profile="true">
    <rtps>
      <builtin>
        <metatrafficUnicastLocatorList><locator><udpv4/></locator></metatrafficUnicastLocatorList>
        <initialPeersList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </initialPeersList>
      </builtin>
      <userTransports><transport_id>foznn_udp_localhost</transport_id></userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
"""
PROFILES_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"
#: set to ``1`` to keep rmw's LOCALHOST mode (shared memory + UDP) in a process that would
#: otherwise switch to :data:`UDP_LOCALHOST_PROFILE`
KEEP_SHM_VARIABLE = "FOZNN_KEEP_SHM"


def udp_localhost_transport(
    env: MutableMapping[str, str] = os.environ, directory: str | None = None
) -> bool:
    """LOCALHOST discovery without Fast DDS's shared-memory transport, for one process.

    rmw_fastrtps (Jazzy) always adds the shared-memory transport in LOCALHOST mode.  A send
    over it locks the *receiving* process's port; a receiver stopped (SIGSTOP, a debugger,
    swapped out) while it holds that lock blocks every sender to it -- inside ``rcl_publish``
    with the GIL held, so the whole sending Python process stands still until the receiver
    resumes or the lock times out (measured in the sim_bridge: 0.6-2.0 s standstills while a
    planner was stopped, in synchronous and in asynchronous publication mode).  Over UDP a
    send never waits for the receiver.

    When ``env`` selects LOCALHOST (after :func:`localhost_discovery_default`), the default rmw
    (``RMW_IMPLEMENTATION`` unset or ``rmw_fastrtps_cpp``), no Fast DDS profile file and no
    ``ROS_STATIC_PEERS``, and ``FOZNN_KEEP_SHM`` is not ``1``: writes
    :data:`UDP_LOCALHOST_PROFILE` to ``directory`` (default the temp directory), points
    ``FASTRTPS_DEFAULT_PROFILES_FILE`` at it and sets ``ROS_AUTOMATIC_DISCOVERY_RANGE`` to
    ``SYSTEM_DEFAULT`` so rmw leaves the profile's transports alone.  The process still
    discovers only what is on this host (discovery by unicast to 127.0.0.1, UDP bound to the
    loopback interface: nothing is sent to or received from another host) and talks to LOCALHOST
    peers, which use UDP towards it.  Must run before the first ``rclpy.init``.

    Returns:
        True if the profile is now in force.
    """
    import hashlib
    import tempfile

    if env.get(DISCOVERY_RANGE_VARIABLE) != LOCALHOST:
        return False
    if env.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") not in ("", "rmw_fastrtps_cpp"):
        return False
    if (
        env.get(PROFILES_VARIABLE)
        or env.get("ROS_STATIC_PEERS")
        or env.get(KEEP_SHM_VARIABLE) == "1"
    ):
        return False
    digest = hashlib.sha256(UDP_LOCALHOST_PROFILE.encode()).hexdigest()[:12]
    where = directory or tempfile.gettempdir()
    path = os.path.join(where, f"foznn_udp_localhost_{digest}.xml")
    if not os.path.isfile(path):
        fd, partial = tempfile.mkstemp(dir=where, suffix=".xml")
        with os.fdopen(fd, "w", encoding="utf-8") as stream:
            stream.write(UDP_LOCALHOST_PROFILE)
        os.chmod(partial, 0o644)
        os.replace(partial, path)  # atomic: concurrent starts see a whole file
    env[PROFILES_VARIABLE] = path
    env[DISCOVERY_RANGE_VARIABLE] = "SYSTEM_DEFAULT"
    return True
