# SPDX-License-Identifier: Apache-2.0
"""The bridge's per-period messages as exact CDR bytes from a template (no message object).

Every control period the bridge publishes a ``sensor_msgs/JointState`` (the same joint names,
n positions, velocities and efforts) and a ``rosgraph_msgs/Clock``, and logs the same bytes.
Building the message, serialising it and cutting it to its exact length
(:func:`~sim_bridge.mcap_log.serialize_exact`) costs tens of microseconds of Python per
message, on the control thread.  Only the stamp and the three arrays change between periods,
and in CDR they sit at fixed offsets once the names are fixed, so :class:`JointStateEncoder`
serialises one probe message with ``serialize_exact`` at construction, finds where the stamp
and the arrays landed (by their distinct probe values), and then writes each period's values
into a copy of those bytes.

The encoder checks itself at construction: a second, different message encoded both ways must
give the same bytes; :attr:`JointStateEncoder.exact` is False otherwise (a middleware with
another encoding), and then :meth:`~JointStateEncoder.encode` and
:meth:`~JointStateEncoder.clock` build and serialise every message as before.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

import numpy as np

from .mcap_log import serialize_exact

__all__ = ["JointStateEncoder", "clock_bytes"]

#: XCDR1 little-endian encapsulation header (what rmw_fastrtps writes)
_CDR_LE = b"\x00\x01\x00\x00"
_STAMP = struct.Struct("<iI")
_CLOCK = struct.Struct("<4siI")


def clock_bytes(sec: int, nanosec: int) -> bytes:
    """The CDR bytes of ``rosgraph_msgs/Clock`` at (sec, nanosec): header, int32, uint32."""
    return _CLOCK.pack(_CDR_LE, sec, nanosec)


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
    empty frame id, and of ``rosgraph_msgs/Clock``, from per-period values.

    Args:
        names: the joint names, in message order (n of them).

    Attributes:
        exact: the template (and :func:`clock_bytes`) reproduced ``serialize_exact`` on
            the self-check: :meth:`encode` and :meth:`clock` write the bytes themselves;
            otherwise they build the messages and serialise them with rclpy.
    """

    def __init__(self, names: Sequence[str]) -> None:
        self.names = list(names)
        n = self.n = len(self.names)
        # distinct probe values: each array's bytes (and the stamp's) occur exactly once
        probe = [np.arange(n) * 1.25 + base for base in (1.0e3 + 0.125, 2.0e3 + 0.375, 3.0e3)]
        sec, nanosec = 0x1234567, 0x2345678
        self._buffer = bytearray(serialize_exact(_joint_state(self.names, sec, nanosec, probe)))
        offsets = [self._find(_STAMP.pack(sec, nanosec))]
        offsets += [self._find(np.asarray(a, dtype="<f8").tobytes()) for a in probe]
        self._stamp_offset = offsets[0]
        self._views = [
            np.frombuffer(self._buffer, dtype="<f8", count=n, offset=o) for o in offsets[1:]
        ]
        self.exact = None not in offsets and self._check()

    def _find(self, needle: bytes) -> int | None:
        at = self._buffer.find(needle)
        if at < 0 or self._buffer.find(needle, at + 1) >= 0:
            return None  # absent or ambiguous: no template
        return at

    def _check(self) -> bool:
        rng = np.random.default_rng(7)
        arrays = [rng.normal(size=self.n) for _ in range(3)]
        sec, nanosec = 98_765, 432_109_876
        expected = serialize_exact(_joint_state(self.names, sec, nanosec, arrays))
        return self._from_template(sec, nanosec, *arrays) == expected and clock_bytes(
            sec, nanosec
        ) == _clock_serialized(sec, nanosec)

    def encode(
        self, sec: int, nanosec: int, positions: Any, velocities: Any, efforts: Any
    ) -> bytes:
        """The JointState's CDR bytes: stamp (sec, nanosec), positions [rad], velocities
        [rad/s] and efforts [N m], (n,) each (float64)."""
        if self.exact:
            return self._from_template(sec, nanosec, positions, velocities, efforts)
        arrays = (positions, velocities, efforts)
        return serialize_exact(_joint_state(self.names, sec, nanosec, arrays))

    def clock(self, sec: int, nanosec: int) -> bytes:
        """The Clock's CDR bytes at (sec, nanosec)."""
        return clock_bytes(sec, nanosec) if self.exact else _clock_serialized(sec, nanosec)

    def _from_template(
        self, sec: int, nanosec: int, positions: Any, velocities: Any, efforts: Any
    ) -> bytes:
        buffer = self._buffer
        _STAMP.pack_into(buffer, self._stamp_offset, sec, nanosec)
        position_view, velocity_view, effort_view = self._views
        position_view[:] = positions
        velocity_view[:] = velocities
        effort_view[:] = efforts
        return bytes(buffer)
