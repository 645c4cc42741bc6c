# SPDX-License-Identifier: Apache-2.0
"""The bridge's template-encoded JointState and Clock bytes are rclpy's bytes: the same CDR as
``serialize_exact`` of the built message, for any values, stamps and joint names, and they
read back as the values; a template that does not reproduce rclpy's bytes says so, and the
encoder then serialises with rclpy."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from foznn_planner import cdr
from sim_bridge import cdr_template
from sim_bridge.cdr_template import JointStateEncoder, clock_bytes
from sim_bridge.mcap_log import serialize_exact

NAME_SETS = [
    [f"joint{i}" for i in range(1, 8)],
    [f"rizon4s_062147/joint{i}" for i in range(1, 8)],  # a driver's prefix
    ["a", "bb", "ccc", "dddd", "eeeee"],  # every string padding of CDR's 4-byte alignment
    ["j"],
]


def _message(names, sec, nanosec, p, v, e) -> JointState:
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    msg.name = list(names)
    msg.position, msg.velocity, msg.effort = (a.tolist() for a in (p, v, e))
    return msg


def _zeroed(data: bytes, msg) -> bytes:
    """``data`` with the message's alignment padding zeroed: rmw_fastrtps skips those bytes
    without writing them, so its own bytes there are whatever its buffer held (a loaded run
    saw 0x40 in one)."""
    out = bytearray(data)
    for i in cdr.cdr_padding(msg):
        out[i] = 0
    return bytes(out)


def _built(names, sec, nanosec, p, v, e) -> bytes:
    """rclpy's bytes of the message, its padding zeroed (as the template writes it)."""
    msg = _message(names, sec, nanosec, p, v, e)
    return _zeroed(serialize_exact(msg), msg)


@pytest.mark.parametrize("names", NAME_SETS, ids=lambda n: f"{len(n)} joints, {n[0]!r}")
def test_the_template_gives_rclpys_bytes_for_any_values(names):
    encoder = JointStateEncoder(names)
    assert encoder.exact
    rng = np.random.default_rng(len(names))
    n = len(names)
    for k in range(60):
        p, v, e = (rng.normal(scale=10.0 ** rng.integers(-8, 8), size=n) for _ in range(3))
        if k == 0:
            p, v, e = np.zeros(n), np.full(n, -0.0), np.full(n, np.inf)
        sec, nanosec = int(rng.integers(0, 2**31 - 1)), int(rng.integers(0, 10**9))
        data = encoder.encode(sec, nanosec, p, v, e)
        assert data == _built(names, sec, nanosec, p, v, e)  # the padding zero, as the template's
        back = deserialize_message(data, JointState)
        assert list(back.name) == names
        assert (back.header.stamp.sec, back.header.stamp.nanosec) == (sec, nanosec)
        for got, want in zip((back.position, back.velocity, back.effort), (p, v, e), strict=True):
            np.testing.assert_array_equal(np.asarray(got), want)


def test_encoded_bytes_are_a_snapshot():
    """Each call returns its own bytes (the logger's queue keeps them after the next call)."""
    encoder = JointStateEncoder(NAME_SETS[0])
    first = encoder.encode(1, 2, np.ones(7), np.ones(7), np.ones(7))
    encoder.encode(3, 4, np.zeros(7), np.zeros(7), np.zeros(7))
    assert first == _built(NAME_SETS[0], 1, 2, np.ones(7), np.ones(7), np.ones(7))


def test_clock_bytes_are_rclpys():
    rng = np.random.default_rng(3)
    for sec, nanosec in [(0, 0), (2**31 - 1, 999_999_999)] + [
        (int(rng.integers(0, 2**31 - 1)), int(rng.integers(0, 10**9))) for _ in range(50)
    ]:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = sec, nanosec
        assert clock_bytes(sec, nanosec) == serialize_exact(msg)


def test_a_template_that_does_not_reproduce_rclpy_is_not_used(monkeypatch):
    """A middleware that encodes differently (here: a trailing byte on every message) fails
    the self-check (the template's bytes are not the message's exact length): ``exact`` is
    False and the bridge serialises as before."""
    real = cdr_template.serialize_exact

    def other_encoding(message):
        return real(message) + b"\x00"

    monkeypatch.setattr(cdr, "serialize_exact", other_encoding)  # the template's probe
    monkeypatch.setattr(cdr_template, "serialize_exact", other_encoding)  # the fallback
    encoder = JointStateEncoder(NAME_SETS[0])
    assert not encoder.exact
    # ... and its messages are the middleware's own bytes
    p, v, e = np.arange(7.0), -np.arange(7.0), np.ones(7)
    msg = _message(NAME_SETS[0], 5, 6, p, v, e)
    assert (
        _zeroed(encoder.encode(5, 6, p, v, e), msg)
        == _built(NAME_SETS[0], 5, 6, p, v, e) + b"\x00"
    )
    clock = Clock()
    clock.clock.sec, clock.clock.nanosec = 5, 6
    assert encoder.clock(5, 6) == serialize_exact(clock) + b"\x00"
