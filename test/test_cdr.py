# SPDX-License-Identifier: Apache-2.0
"""CDR without message objects (:mod:`foznn_planner.cdr`): the planner node reads its joint
states from a raw subscription's bytes and sends its command from a template, so both must
give exactly what rclpy's own conversion gives, for any values and layouts, and hand back
what they cannot take."""

from __future__ import annotations

import numpy as np
import pytest

rclpy_serialization = pytest.importorskip("rclpy.serialization")
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectoryPoint  # noqa: E402

from foznn_planner import cdr  # noqa: E402
from foznn_planner.cdr import (  # noqa: E402
    CdrTemplate,
    JointStateReader,
    cdr_length,
    cdr_padding,
    serialize_exact,
)

deserialize_message = rclpy_serialization.deserialize_message
serialize_message = rclpy_serialization.serialize_message


def _state(
    rng: np.random.Generator, names: list[str], velocities: int, efforts: int
) -> JointState:
    msg = JointState(
        name=names,
        position=rng.normal(size=len(names)).tolist(),
        velocity=rng.normal(size=velocities).tolist(),
        effort=rng.normal(size=efforts).tolist(),
    )
    msg.header.frame_id = "f" * int(rng.integers(0, 6))
    msg.header.stamp.sec = int(rng.integers(0, 2**31))
    msg.header.stamp.nanosec = int(rng.integers(0, 10**9))
    return msg


def _assert_read(values, msg: JointState) -> None:
    assert values is not None
    assert values.names == tuple(msg.name)
    assert values.position.tolist() == list(msg.position)
    assert values.velocity.tolist() == list(msg.velocity)
    assert (values.sec, values.nanosec) == (msg.header.stamp.sec, msg.header.stamp.nanosec)


def test_the_reader_gives_what_rclpy_deserialises_for_any_layout():
    """Random names (every string padding), frame ids, velocity and effort counts, as rclpy
    serialises them (with its trailing estimate bytes) and cut to the exact length."""
    rng = np.random.default_rng(11)
    reader = JointStateReader()
    for _ in range(200):
        n = int(rng.integers(0, 9))
        names = ["j" * int(rng.integers(1, 9)) + str(i) for i in range(n)]
        velocities = n if rng.random() < 0.7 else int(rng.integers(0, 3))
        msg = _state(rng, names, velocities, int(rng.integers(0, n + 1)))
        for data in (serialize_message(msg), serialize_exact(msg)):
            _assert_read(reader.read(data), msg)
            assert _assert_read(reader.read(data), deserialize_message(data, JointState)) is None


def test_the_kept_layout_is_not_taken_for_a_message_with_other_counts():
    """Same frame id, names and length, values moved between the velocities and the efforts:
    the kept layout must not read the old velocity offset."""
    rng = np.random.default_rng(5)
    names = [f"joint{i}" for i in range(1, 8)]
    by_length: dict[int, list[JointState]] = {}
    for velocities in range(9):
        for efforts in range(9):
            msg = _state(rng, names, velocities, efforts)
            msg.header.frame_id = "base"
            by_length.setdefault(len(serialize_exact(msg)), []).append(msg)
    pairs = [group for group in by_length.values() if len(group) > 1]
    assert pairs  # (e.g. 7 + 0 and 0 + 7 ... or 6 + 1 and 7 + 0 at the same length)
    for group in pairs:
        reader = JointStateReader()
        for msg in group + group[::-1]:
            _assert_read(reader.read(serialize_exact(msg)), msg)
    # the layout is kept: the same message again reads the same, and the names are one object
    data = serialize_exact(pairs[0][0])
    first, again = reader.read(data), reader.read(data)
    assert again.names is first.names and again.position.tolist() == first.position.tolist()


def test_the_reader_hands_back_what_it_does_not_take():
    msg = _state(np.random.default_rng(2), ["a", "b"], 2, 2)
    data = serialize_exact(msg)
    reader = JointStateReader()
    assert reader.read(b"\x00\x00\x00\x00" + data[4:]) is None  # big-endian encapsulation
    assert reader.read(data[: len(data) - 9]) is None  # truncated inside the arrays
    assert reader.read(data[:10]) is None
    _assert_read(reader.read(data), msg)  # and it still reads a good one afterwards


def _point(arrays, fields) -> JointTrajectoryPoint:
    point = JointTrajectoryPoint()
    point.positions = [float(x) for x in arrays[0]]
    point.velocities = [float(x) for x in arrays[1]]
    point.time_from_start.sec, point.time_from_start.nanosec = fields[0]
    return point


def test_the_command_template_gives_rclpys_message_at_its_exact_length():
    template = CdrTemplate(_point, (7, 7), ("<iI",))
    assert template.exact
    rng = np.random.default_rng(3)
    for _ in range(50):
        arrays = (rng.normal(size=7), rng.normal(size=7) * 1e3)
        fields = ((int(rng.integers(0, 2**31)), int(rng.integers(0, 10**9))),)
        data = template.encode(arrays, fields)
        expected = _point(arrays, fields)
        assert len(data) == cdr_length(expected) == len(serialize_exact(expected))
        assert deserialize_message(data, JointTrajectoryPoint) == expected
    # each call's bytes are a snapshot, not a view of the template
    first = template.encode((np.zeros(7), np.zeros(7)), ((1, 2),))
    template.encode((np.ones(7), np.ones(7)), ((3, 4),))
    assert deserialize_message(first, JointTrajectoryPoint) == _point(
        (np.zeros(7), np.zeros(7)), ((1, 2),)
    )
    with pytest.raises(ValueError):
        template.encode((np.zeros(6), np.zeros(7)), ((1, 2),))


def test_a_template_that_fails_its_check_serialises_every_message(monkeypatch):
    real = cdr.serialize_exact
    monkeypatch.setattr(cdr, "serialize_exact", lambda message: real(message) + b"\x00")
    template = CdrTemplate(_point, (7, 7), ("<iI",))
    assert not template.exact
    arrays, fields = (np.arange(7.0), -np.arange(7.0)), ((5, 6),)
    assert template.encode(arrays, fields) == real(_point(arrays, fields)) + b"\x00"


def test_the_padding_is_what_no_reader_looks_at_and_the_template_writes_it_zero():
    """cdr_padding: changing a byte there leaves the message as it was, changing any byte just
    before or after a padding run does not (the run is exact); a template's bytes are zero
    there, whatever rmw_fastrtps's buffer held."""
    msg = JointState()
    msg.name = ["j", "joint2", "a_prefix/joint3"]
    msg.position, msg.velocity, msg.effort = [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]
    data = serialize_exact(msg)
    padding = cdr_padding(msg)
    assert padding and max(padding) < len(data) == cdr_length(msg)

    def reads_as_msg(i: int, flip: int) -> bool:
        changed = bytearray(data)
        changed[i] ^= flip
        try:
            return deserialize_message(bytes(changed), JointState) == msg
        except RuntimeError:  # (a reader that refuses it: it looked at the byte)
            return False

    assert all(reads_as_msg(i, 0xFF) for i in padding)
    # just before each run: a string's NUL or a value's last byte, which a reader does look at
    assert not any(reads_as_msg(i, 0x01) for i in {i - 1 for i in padding} - set(padding))
    template = CdrTemplate(_point, (7, 7), ("<iI",))
    data = template.encode((np.ones(7), np.ones(7)), ((1, 2),))
    assert template.padding == cdr_padding(_point((np.ones(7), np.ones(7)), ((1, 2),)))
    assert all(data[i] == 0 for i in template.padding)
