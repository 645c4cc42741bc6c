# SPDX-License-Identifier: Apache-2.0
"""The bridge's per-period messages as exact CDR bytes from a template (no message object).

Every control period the bridge publishes a ``sensor_msgs/JointState`` (the same joint names,
n positions, velocities and efforts) and a ``rosgraph_msgs/Clock``, and logs the same bytes.
Building the message, serialising it and cutting it to its exact length
(:func:`foznn_planner.cdr.serialize_exact`) costs tens of microseconds of Python per
message, on the control thread.  Only the stamp and the three arrays change between periods,
and in CDR they sit at fixed offsets once the names are fixed, so :class:`JointStateEncoder`
is a :class:`foznn_planner.cdr.CdrTemplate`: one probe message serialised at construction,
the stamp and the arrays found by their distinct probe values, each period's values written
into a copy of those bytes (the planner node sends its command the same way).

The encoder checks itself at construction: two other messages written into the template must
read back (rclpy's ``deserialize_message``) as built, at their exact length, and the Clock's
bytes must be rclpy's; :attr:`JointStateEncoder.exact` is False otherwise (a middleware with
another encoding), and then :meth:`~JointStateEncoder.encode` (where the template failed) and
:meth:`~JointStateEncoder.clock` (where the Clock's check failed) build and serialise every
message as before.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

import numpy as np

from foznn_planner.cdr import CDR_LE, CdrTemplate, serialize_exact

__all__ = ["JointStateEncoder", "clock_bytes"]

_CLOCK = struct.Struct("<4siI")


def clock_bytes(sec: int, nanosec: int) -> bytes:
    """The CDR bytes of ``rosgraph_msgs/Clock`` at (sec, nanosec): header, int32, uint32."""
    return _CLOCK.pack(CDR_LE, sec, nanosec)


def _clock_serialized(sec: int, nanosec: int) -> bytes:
    """rclpy's bytes of ``rosgraph_msgs/Clock`` at (sec, nanosec)."""
    from rosgraph_msgs.msg import Clock

    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = sec, nanosec
    return serialize_exact(msg)


def _joint_state(names: Sequence[str], sec: int, nanosec: int, arrays: Sequence[Any]) -> Any:
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    msg.name = list(names)
    msg.position, msg.velocity, msg.effort = (
        [float(v) for v in np.asarray(a, dtype=float)] for a in arrays
    )
    return msg


class JointStateEncoder:
    """Exact CDR bytes of ``sensor_msgs/JointState`` with fixed ``names`` (n joints) and an
    empty frame id, and of ``rosgraph_msgs/Clock``, from per-period values (a
    :class:`foznn_planner.cdr.CdrTemplate`: the stamp and three arrays).

    Args:
        names: the joint names, in message order (n of them).

    Attributes:
        exact: the template passed its self-check and :func:`clock_bytes` reproduced
            ``serialize_exact``: :meth:`encode` and :meth:`clock` write the bytes themselves;
            otherwise the one that failed builds its messages and serialises them with rclpy.
    """

    def __init__(self, names: Sequence[str]) -> None:
        self.names = list(names)
        n = self.n = len(self.names)

        def build(arrays: Sequence[Any], fields: Sequence[tuple[int, ...]]) -> Any:
            return _joint_state(self.names, *fields[0], arrays)

        self._template = CdrTemplate(build, (n, n, n), ("<iI",))
        sec, nanosec = 98_765, 432_109_876
        self.exact = self._template.exact and clock_bytes(sec, nanosec) == _clock_serialized(
            sec, nanosec
        )

    def encode(
        self, sec: int, nanosec: int, positions: Any, velocities: Any, efforts: Any
    ) -> bytes:
        """The JointState's CDR bytes: stamp (sec, nanosec), positions [rad], velocities
        [rad/s] and efforts [N m], (n,) each (float64)."""
        # (the template serialises the message itself where its check failed)
        return self._template.encode((positions, velocities, efforts), ((sec, nanosec),))

    def clock(self, sec: int, nanosec: int) -> bytes:
        """The Clock's CDR bytes at (sec, nanosec)."""
        return clock_bytes(sec, nanosec) if self.exact else _clock_serialized(sec, nanosec)
