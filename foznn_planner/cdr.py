# SPDX-License-Identifier: Apache-2.0
"""CDR bytes without message objects: the exact length of a message, templates for the
messages a node sends every period, and a ``sensor_msgs/JointState`` reader.

rclpy converts every message between Python and C on each publication and each reception:
measured here, serialising a ``trajectory_msgs/JointTrajectoryPoint`` (7 + 7 doubles) takes
about 11 us, publishing it about 20 us more than publishing its bytes, and deserialising a
``sensor_msgs/JointState`` of 7 joints about 37 us.  A node that sends the same message with
new numbers every period, or reads one whose layout never changes, can work on the bytes:

* :func:`cdr_length` and :func:`serialize_exact`: rclpy's serialisation cut to its exact XCDR1
  length (rmw_fastrtps sizes its buffer by an estimate, with trailing bytes that strict readers
  reject);
* :class:`CdrTemplate`: the bytes of one probe message, with its float64 arrays and fixed-size
  fields (a stamp, a duration) found by their distinct probe values and overwritten per
  message; it checks itself at construction and, where the check fails (another middleware's
  encoding), builds and serialises every message instead;
* :class:`JointStateReader`: positions, velocities, names and stamp from a raw subscription's
  bytes, with the layout of the last message kept (one byte comparison and two unpacks
  per message while the names stay the same).

No rclpy import at module level (the planner core never imports this module; the nodes do).
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = [
    "CDR_LE",
    "CdrTemplate",
    "JointStateReader",
    "JointStateValues",
    "cdr_length",
    "cdr_padding",
    "serialize_exact",
]

# ---------------------------------------------------------------------------- CDR length
_BASIC_SIZES = {
    "boolean": 1,
    "octet": 1,
    "char": 1,
    "int8": 1,
    "uint8": 1,
    "int16": 2,
    "uint16": 2,
    "int32": 4,
    "uint32": 4,
    "float": 4,
    "int64": 8,
    "uint64": 8,
    "double": 8,
    "long double": 16,
    "wchar": 2,
}


#: ``f(value, pos, pads) -> end``; ``pads``: None, or a list that gets the (start, end) of each
#: alignment padding on the way
_Sizer = Callable[[Any, int, "list[tuple[int, int]] | None"], int]
_CLASS_SIZERS: dict[type, _Sizer] = {}


def _align(pos: int, align: int, pads: list[tuple[int, int]] | None) -> int:
    """``pos`` moved up to a multiple of ``align`` (noting the skipped bytes in ``pads``)."""
    skip = (-pos) % align
    if skip and pads is not None:
        pads.append((pos, pos + skip))
    return pos + skip


def _make_sizer(slot: Any) -> _Sizer:
    """``f(value, pos, pads) -> end``: where a value of rosidl type ``slot`` ends when
    serialised at ``pos`` (offset after the 4-byte encapsulation header) in XCDR1 (classic CDR:
    alignment = size, 8 for 64-bit types); the alignment padding skipped on the way goes into
    ``pads`` (a list, or None)."""
    from rosidl_parser import definition as d

    if isinstance(slot, d.BasicType):
        size = _BASIC_SIZES[slot.typename]
        align = min(size, 8)
        return lambda value, pos, pads: _align(pos, align, pads) + size
    if isinstance(slot, d.AbstractWString):
        return lambda value, pos, pads: _align(pos, 4, pads) + 4 + 4 * len(value)
    if isinstance(slot, d.AbstractString):
        return lambda value, pos, pads: _align(pos, 4, pads) + 5 + len(value.encode("utf-8"))
    if isinstance(slot, d.NamespacedType):
        return lambda value, pos, pads: _class_sizer(type(value))(value, pos, pads)
    if isinstance(slot, d.AbstractNestedType):
        sequence = isinstance(slot, d.AbstractSequence)
        inner = slot.value_type
        if isinstance(inner, d.BasicType):
            size = _BASIC_SIZES[inner.typename]
            align = min(size, 8)

            def basic_items(value: Any, pos: int, pads: list[tuple[int, int]] | None) -> int:
                if sequence:
                    pos = _align(pos, 4, pads) + 4
                count = len(value)
                if count == 0:
                    return pos
                return _align(pos, align, pads) + size * count

            return basic_items
        item_sizer = _make_sizer(inner)

        def items(value: Any, pos: int, pads: list[tuple[int, int]] | None) -> int:
            if sequence:
                pos = _align(pos, 4, pads) + 4
            for item in value:
                pos = item_sizer(item, pos, pads)
            return pos

        return items
    raise TypeError(f"unsupported rosidl type {slot!r}")


def _class_sizer(cls: type) -> _Sizer:
    sizer = _CLASS_SIZERS.get(cls)
    if sizer is None:
        fields = [
            (name, _make_sizer(slot))
            for name, slot in zip(cls.__slots__, cls.SLOT_TYPES, strict=False)
        ]

        def sizer(value: Any, pos: int, pads: list[tuple[int, int]] | None) -> int:
            for name, field_sizer in fields:
                pos = field_sizer(getattr(value, name), pos, pads)
            return pos

        _CLASS_SIZERS[cls] = sizer
    return sizer


def cdr_length(message: Any) -> int:
    """Exact XCDR1 length [bytes] of an rclpy message, with the 4-byte encapsulation header."""
    return 4 + _class_sizer(type(message))(message, 0, None)


def cdr_padding(message: Any) -> tuple[int, ...]:
    """The positions [bytes, from the start of the encapsulation header] of the alignment
    padding in an rclpy message's XCDR1 bytes: rmw_fastrtps skips them without writing, so
    its bytes there are whatever its buffer held."""
    pads: list[tuple[int, int]] = []
    _class_sizer(type(message))(message, 0, pads)
    return tuple(4 + i for start, end in pads for i in range(start, end))


def serialize_exact(message: Any) -> bytes:
    """``rclpy.serialization.serialize_message`` cut to the exact CDR length.

    rmw_fastrtps sizes the serialised buffer by its *estimate* (a few bytes too long for
    messages with strings); strict readers (``rosbags``) reject the trailing bytes.
    """
    from rclpy.serialization import serialize_message

    data = serialize_message(message)
    end = cdr_length(message)
    if end > len(data):  # never pad: trust the middleware if our walk disagrees
        return data
    return data[:end]


# ---------------------------------------------------------------------------- templates
_FLOAT64 = np.dtype(np.float64)


def _float64_bytes(values: Any) -> bytes:
    """The float64 bytes of ``values`` (an array or a sequence of numbers), in order."""
    if type(values) is np.ndarray and values.dtype is _FLOAT64:
        return values.tobytes()
    return np.asarray(values, dtype=_FLOAT64).tobytes()


def _count(s: struct.Struct) -> int:
    """How many values a ``struct`` format packs."""
    return len(s.unpack(bytes(s.size)))


#: XCDR1 little-endian encapsulation header (what rmw_fastrtps writes)
CDR_LE = b"\x00\x01\x00\x00"


class CdrTemplate:
    """Exact CDR bytes of messages of one type that differ only in some float64 arrays of
    fixed lengths and some fixed-size fields, written into a copy of a probe message's bytes.

    Args:
        build: ``build(arrays, fields) -> message``: the rclpy message with these arrays
            (float64, ``sizes[i]`` entries each) and these fixed-size fields (one tuple of
            values per format in ``formats``, as ``struct.pack`` takes them).
        sizes: the arrays' lengths (each at least 1).
        formats: the fields' little-endian ``struct`` formats of integers, e.g. ``"<iI"`` for a
            ``builtin_interfaces/Time`` or ``Duration`` (sec, nanosec).

    Attributes:
        exact: the self-check passed: two other messages written into the template read back
            (``deserialize_message``) as ``build`` makes them, at ``serialize_exact``'s length;
            :meth:`encode` then writes the bytes itself, otherwise it builds and serialises
            each message.
        padding: the positions of the alignment padding (bytes no reader looks at), zero in
            the template.  rmw_fastrtps skips them without writing, so a serialised message
            carries whatever its buffer held there; the template's bytes are the same for the
            same values.
    """

    def __init__(
        self,
        build: Callable[[Sequence[np.ndarray], Sequence[tuple[int, ...]]], Any],
        sizes: Sequence[int],
        formats: Sequence[str] = (),
    ) -> None:
        self._build, self.sizes = build, [int(n) for n in sizes]
        self._structs = [struct.Struct(f) for f in formats]
        # distinct probe values: each array's bytes and each field's occur exactly once
        arrays = [np.arange(n) * 1.25 + 1.0e3 * (k + 1) + 0.125 for k, n in enumerate(self.sizes)]
        fields = [
            tuple(0x1234567 + 0x10203 * (8 * k + j) for j in range(_count(s)))
            for k, s in enumerate(self._structs)
        ]
        probe = build(arrays, fields)
        self._buffer = bytearray(serialize_exact(probe))
        array_at = [self._find(a.astype("<f8").tobytes()) for a in arrays]
        field_at = [self._find(s.pack(*v)) for s, v in zip(self._structs, fields, strict=True)]
        found = None not in array_at + field_at and min(self.sizes, default=1) > 0
        self._field_at = [at or 0 for at in field_at]
        # each array's byte range [start, end) in the buffer
        self._spans = [
            (at or 0, (at or 0) + 8 * n) for n, at in zip(self.sizes, array_at, strict=True)
        ]
        self.padding = cdr_padding(probe)  # (zero here; the same every call)
        for i in self.padding:
            if i < len(self._buffer):
                self._buffer[i] = 0
        self.exact = found and self._check(np.random.default_rng(7))

    def _find(self, needle: bytes) -> int | None:
        at = self._buffer.find(needle)
        if at < 0 or self._buffer.find(needle, at + 1) >= 0:
            return None  # absent or ambiguous: no template
        return at

    def _check(self, rng: np.random.Generator) -> bool:
        """Two random messages written into the template read back as built."""
        from rclpy.serialization import deserialize_message

        for _ in range(2):
            arrays = [rng.normal(size=n) for n in self.sizes]
            fields = [
                tuple(int(x) for x in rng.integers(0, 2**31, _count(s))) for s in self._structs
            ]
            expected = self._build(arrays, fields)
            data = self._write(arrays, fields)
            if len(data) != cdr_length(expected):
                return False
            if deserialize_message(data, type(expected)) != expected:
                return False
        return True

    def _write(self, arrays: Sequence[Any], fields: Sequence[tuple[int, ...]]) -> bytes:
        buffer = self._buffer
        for s, at, values in zip(self._structs, self._field_at, fields, strict=True):
            s.pack_into(buffer, at, *values)
        for (start, end), values in zip(self._spans, arrays, strict=True):
            data = _float64_bytes(values)
            if len(data) != end - start:
                raise ValueError(f"an array of {len(data) // 8} values for {(end - start) // 8}")
            buffer[start:end] = data
        return bytes(buffer)

    def encode(self, arrays: Sequence[Any], fields: Sequence[tuple[int, ...]] = ()) -> bytes:
        """The message's CDR bytes: ``arrays`` (float64 values, ``sizes[i]`` each) and
        ``fields`` (one tuple per format)."""
        if not self.exact:
            return serialize_exact(self._build(arrays, fields))
        return self._write(arrays, fields)


# ---------------------------------------------------------------------------- JointState reader
_U32 = struct.Struct("<I")
#: (names, position offset, position unpacker, velocity count offset, velocity offset,
#: velocity unpacker), offsets into the message's bytes
_Layout = tuple[tuple[str, ...], int, struct.Struct, int, int, struct.Struct]
_STAMP = struct.Struct("<iI")


class JointStateValues:
    """What :class:`JointStateReader` reads from one ``sensor_msgs/JointState``: ``names``
    (a tuple, the same object while the names stay the same), ``position`` [rad] and
    ``velocity`` [rad/s] (new float64 arrays; the velocity may be empty or of another length,
    as on the wire) and the stamp (sec, nanosec)."""

    __slots__ = ("names", "nanosec", "position", "sec", "velocity")

    def __init__(
        self, names: tuple[str, ...], sec: int, nanosec: int, position: Any, velocity: Any
    ) -> None:
        self.names, self.sec, self.nanosec = names, sec, nanosec
        self.position, self.velocity = position, velocity


class JointStateReader:
    """``sensor_msgs/JointState`` from its XCDR1 little-endian bytes (a ``raw=True``
    subscription's), without a message object.

    The first message of a layout is walked field by field (header, names, the sequences'
    counts); the bytes from the frame id to the first position and the velocity count are
    kept, and a later message with the same length and the same bytes there (the same frame
    id, names and counts) is read by two unpacks at the kept offsets.  :meth:`read` returns
    None for bytes it does not take (another encapsulation, a truncated message): the caller
    deserialises those with rclpy.
    """

    def __init__(self) -> None:
        self._length = -1
        self._prefix = b""
        self._velocity_count = b""
        self._layout: _Layout | None = None

    def read(self, data: bytes) -> JointStateValues | None:
        """The names, stamp, positions and velocities of ``data``, or None (see the class)."""
        layout = self._layout
        if (
            layout is None
            or len(data) != self._length
            or data[12 : layout[1]] != self._prefix
            or data[layout[3] : layout[3] + 4] != self._velocity_count
        ):
            layout = self._walk(data)
            if layout is None:
                return None
        names, position_at, positions, _, velocity_at, velocities = layout
        sec, nanosec = _STAMP.unpack_from(data, 4)
        position = np.array(positions.unpack_from(data, position_at))
        velocity = np.array(velocities.unpack_from(data, velocity_at))
        return JointStateValues(names, sec, nanosec, position, velocity)

    def _walk(self, data: bytes) -> _Layout | None:
        """The layout of ``data`` (kept for the next message), or None."""
        if data[:2] != CDR_LE[:2] or len(data) < 16:
            return None
        try:
            pos = 8  # after the stamp (offsets relative to the CDR body, 4 bytes in)
            (size,) = _U32.unpack_from(data, 4 + pos)
            pos += 4 + size  # the frame id
            pos += -pos % 4
            (count,) = _U32.unpack_from(data, 4 + pos)
            pos += 4
            names = []
            for _ in range(count):
                pos += -pos % 4
                (size,) = _U32.unpack_from(data, 4 + pos)
                if size == 0 or 4 + pos + 4 + size > len(data):
                    return None
                names.append(data[4 + pos + 4 : 4 + pos + 3 + size].decode("utf-8"))
                pos += 4 + size
            arrays = []
            for _ in range(3):  # position, velocity, effort
                pos += -pos % 4
                count_at = pos
                (count,) = _U32.unpack_from(data, 4 + pos)
                pos += 4
                if count:
                    pos += -pos % 8
                arrays.append((count_at, pos, count))
                pos += 8 * count
            if 4 + pos > len(data):
                return None
        except (struct.error, UnicodeDecodeError):
            return None
        (_, position_at, positions), (velocity_count_at, velocity_at, velocities) = arrays[:2]
        layout = (
            tuple(names),
            4 + position_at,
            struct.Struct(f"<{positions}d"),
            4 + velocity_count_at,
            4 + velocity_at,
            struct.Struct(f"<{velocities}d"),
        )
        self._layout, self._length = layout, len(data)
        self._prefix = data[12 : layout[1]]
        self._velocity_count = data[layout[3] : layout[3] + 4]
        return layout
