# SPDX-License-Identifier: Apache-2.0
"""MCAP run logs that are valid rosbag2 bags, written off the control path.

One run = one ``.mcap`` file with what rosbag2's MCAP storage plugin writes:

* header profile ``ros2``; one ``ros2msg`` schema per message type, named ``pkg/msg/Type``,
  holding the full definition text: the type's ``.msg`` file followed, for every (recursive)
  dependency, by a line of 80 ``=``, ``MSG: pkg/Type`` and that type's ``.msg`` file (read from
  ``<prefix>/share/<pkg>/msg/`` of ``$AMENT_PREFIX_PATH`` / ``sys.prefix``);
* one channel per topic, message encoding ``cdr``, channel metadata ``offered_qos_profiles``
  (the publishers' QoS as a YAML list in rosbag2's version-9 form) and ``topic_type_hash``, the
  type's RIHS01 hash (REP-2011) as rosbag2 in Jazzy writes it (:func:`type_hash`; also the
  ``type_description_hash`` of the ``rosbag2`` record);
* messages serialised with :func:`rclpy.serialization.serialize_message` (or taken raw from a
  ``raw=True`` subscription), log time = receive/publish wall time [ns];
* on close a ``rosbag2`` metadata record whose ``serialized_metadata`` is the YAML of the bag's
  ``BagMetadata`` (version 9, counts, start, duration) as ``ros2 bag info`` reads it; at start a
  ``foznn_run`` metadata record (parameters, package version, git revision, start time).

Chunks are compressed (zstd by default, as ``ros2 bag record --storage-preset-profile
zstd_fast``; or lz4, none) and closed at least every ``flush_period`` seconds, and the file is
flushed then: a run killed with SIGKILL keeps everything up to the last closed chunk;
:func:`recover` rewrites such a truncated file into a complete one (summary, index and
``rosbag2`` record).

:class:`RunLogger` only enqueues (a ``queue.SimpleQueue`` put, a few microseconds); a writer
thread serialises, compresses and writes.  The caller never blocks:

* the queue is bounded (``max_queue`` messages, default 50 000, ~20 MB, ~15 s of a 1 kHz run):
  a message written while it is full is dropped and counted (``stats.dropped_queue_full``);
* a write error (``OSError``: disk full ``ENOSPC``, ``EFBIG``, ``EIO``, ...) stops the writer
  cleanly: nothing more is written, every later message is dropped and counted, the file is
  closed as it is (no summary: open it after ``foznn-replay --recover``, see :func:`recover`),
  and ``stats.messages`` is then the number of messages *readable* in the file (everything up
  to the last flushed chunk plus any complete chunk after it, counted on the file itself), the
  messages accepted but not in the file are ``stats.dropped_write_error``;
* :attr:`RunLogger.complete` tells whether the file holds every message written.
"""

from __future__ import annotations

import contextlib
import io
import os
import queue
import re
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import yaml
from mcap.exceptions import McapError
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from foznn_planner.cdr import cdr_length, serialize_exact

__all__ = [
    "RUN_METADATA_NAME",
    "RecoveryReport",
    "RunLogger",
    "cdr_length",
    "git_revision",
    "message_definition",
    "qos_to_dict",
    "recover",
    "serialize_exact",
    "type_hash",
    "type_name_of",
]

RUN_METADATA_NAME = "foznn_run"
#: Chunk compressions (``mcap`` brings both ``lz4`` and ``zstandard``).
COMPRESSIONS = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}
ROSBAG2_METADATA_NAME = "rosbag2"
BAG_VERSION = 9
_DELIMITER = "=" * 80 + "\n"
_PRIMITIVES = {
    "bool",
    "byte",
    "char",
    "float32",
    "float64",
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
    "string",
    "wstring",
}
_FIELD_RE = re.compile(r"^\s*([A-Za-z][A-Za-z0-9_/]*)")


# ---------------------------------------------------------------------------- definitions
def _share_dirs() -> list[Path]:
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    return [Path(p) / "share" for p in prefixes]


def _msg_file(package: str, name: str) -> Path:
    for share in _share_dirs():
        candidate = share / package / "msg" / f"{name}.msg"
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"no .msg file for {package}/msg/{name} under {_share_dirs()}")


def type_hash(type_name: str) -> str:
    """RIHS01 type hash (REP-2011) of ``pkg/msg/Type``, or ``""`` when it cannot be found.

    Read from ``<prefix>/share/<pkg>/msg/<Type>.json`` (written by
    rosidl_generator_type_description at build time; its ``type_hashes`` list starts with the
    type itself) of the first ament prefix (``$AMENT_PREFIX_PATH``, then ``sys.prefix``) that has
    one.  Pure: reads files only.

    Args:
        type_name: e.g. ``sensor_msgs/msg/JointState``.

    Returns:
        e.g. ``RIHS01_a13e...``: ``RIHS01_`` and 64 hex digits; ``""`` if no JSON file has it.
    """
    import json

    parts = type_name.split("/")
    if len(parts) != 3 or not all(parts):
        return ""
    package, kind, name = parts
    for share in _share_dirs():
        candidate = share / package / kind / f"{name}.json"
        try:
            data = json.loads(candidate.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        for entry in data.get("type_hashes", []) if isinstance(data, dict) else []:
            if isinstance(entry, dict) and entry.get("type_name") == type_name:
                value = str(entry.get("hash_string", ""))
                if re.fullmatch(r"RIHS01_[0-9a-f]{64}", value):
                    return value
    return ""


def _dependencies(text: str, package: str) -> list[str]:
    deps: set[str] = set()
    for line in text.splitlines():
        line = line.split("#", 1)[0]
        match = _FIELD_RE.match(line)
        if not match or len(line.split()) < 2:
            continue
        base = match.group(1)
        if base in _PRIMITIVES or "=" in line.split()[0]:
            continue
        deps.add(base if "/" in base else f"{package}/{base}")
    return sorted(deps)


def message_definition(type_name: str) -> str:
    """Full ``ros2msg`` definition text of ``pkg/msg/Type`` (with all dependencies).

    Args:
        type_name: e.g. ``sensor_msgs/msg/JointState``.

    Returns:
        The text rosbag2 stores as the MCAP schema data.
    """
    package, _, name = type_name.split("/")
    seen: set[str] = set()

    def expand(pkg: str, msg: str) -> str:
        text = _msg_file(pkg, msg).read_text(encoding="utf-8")
        out = text
        for dep in _dependencies(text, pkg):
            if dep in seen:
                continue
            seen.add(dep)
            dep_pkg, dep_name = dep.split("/")[0], dep.split("/")[-1]
            out += "\n" + _DELIMITER + f"MSG: {dep}\n" + expand(dep_pkg, dep_name)
        return out

    return expand(package, name)


def type_name_of(message_or_class: Any) -> str:
    """``pkg/msg/Type`` of an rclpy message instance or class."""
    cls = message_or_class if isinstance(message_or_class, type) else type(message_or_class)
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"


def qos_to_dict(qos: Any) -> dict[str, Any]:
    """rosbag2 (version 9) dictionary of an ``rclpy.qos.QoSProfile``."""

    def duration(d: Any) -> dict[str, int]:
        ns = int(d.nanoseconds)
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}

    return {
        "history": qos.history.name.lower(),
        "depth": int(qos.depth),
        "reliability": qos.reliability.name.lower(),
        "durability": qos.durability.name.lower(),
        "deadline": duration(qos.deadline),
        "lifespan": duration(qos.lifespan),
        "liveliness": qos.liveliness.name.lower(),
        "liveliness_lease_duration": duration(qos.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions),
    }


def git_revision(path: str | Path | None = None) -> str:
    """``git describe --always --dirty`` of the source tree, or ``""`` when unavailable."""
    where = Path(path) if path is not None else Path(__file__).resolve().parents[1]
    try:
        out = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--abbrev=12"],
            cwd=where,
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return ""
    return out.stdout.strip() if out.returncode == 0 else ""


# ---------------------------------------------------------------------------- bag metadata
@dataclass
class _Topic:
    name: str
    type: str
    qos: list[dict[str, Any]]
    channel_id: int = 0
    count: int = 0


def _bag_metadata_yaml(
    path: Path, topics: Sequence[_Topic], start: int, end: int, compression: str
) -> str:
    count = sum(t.count for t in topics)
    start = start if count else 0
    duration = max(0, end - start) if count else 0
    info = {
        "version": BAG_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": t.qos,
                    "type_description_hash": type_hash(t.type),
                },
                "message_count": t.count,
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [path.name],
        "files": [
            {
                "path": path.name,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": count,
            }
        ],
        "custom_data": {"chunk_compression": compression},
        "ros_distro": os.environ.get("ROS_DISTRO", "jazzy"),
    }
    return yaml.safe_dump(info, sort_keys=False)


# ---------------------------------------------------------------------------- the logger
_STOP = object()


@dataclass
class LoggerStats:
    """Counters of a :class:`RunLogger` (read them after :meth:`RunLogger.close`).

    Attributes:
        messages: messages in the file (after a write error: readable in the file).
        chunks_flushed: chunks closed and flushed.
        errors: messages that could not be encoded (bad message, unknown topic); dropped.
        write_time: CPU time [s] of the writer thread serialising and writing.
        last_error: the last encoding error.
        per_topic: messages handed to the file writer per topic.
        dropped_queue_full: messages dropped because the queue held ``max_queue`` messages.
        dropped_write_error: messages lost to the write error (accepted, not in the file).
        write_error: the write error that stopped the writer (``""``: none).
        max_queued: the largest queue length seen by the writer thread.
    """

    messages: int = 0
    chunks_flushed: int = 0
    errors: int = 0
    write_time: float = 0.0
    last_error: str = ""
    per_topic: dict[str, int] = field(default_factory=dict)
    dropped_queue_full: int = 0
    dropped_write_error: int = 0
    write_error: str = ""
    max_queued: int = 0

    @property
    def dropped(self) -> int:
        """Messages written to the logger that are not in the file (queue full, write error,
        encoding errors)."""
        return self.dropped_queue_full + self.dropped_write_error + self.errors


class RunLogger:
    """Write one rosbag2-compatible MCAP file from any thread; the writing is on its own thread.

    Args:
        path: output file (``.mcap``); parent directories are created.
        flush_period: close the open chunk and flush the file at least this often [s, wall].
        run_metadata: string map stored as the ``foznn_run`` metadata record.
        compression: chunk compression, ``"zstd"``, ``"lz4"`` or ``"none"``.

        max_queue: at most this many messages wait for the writer thread; more are dropped
            and counted (the caller never blocks).
        on_failure: called once, from the writer thread, with a one-line description when a
            write error stops the log.
        stream: write to this binary file object (positioned at 0, opened on ``path``)
            instead of opening ``path`` (tests inject failing files with it).

    Call :meth:`add_topic` before the first :meth:`write` of a topic (both only enqueue).
    Raises ``OSError`` from the constructor when the file cannot be created.
    """

    def __init__(
        self,
        path: str | Path,
        flush_period: float = 0.5,
        run_metadata: Mapping[str, str] | None = None,
        compression: str = "zstd",
        max_queue: int = 50_000,
        on_failure: Callable[[str], None] | None = None,
        stream: BinaryIO | None = None,
    ) -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression: one of {sorted(COMPRESSIONS)}, got {compression!r}")
        if int(max_queue) < 1:
            raise ValueError(f"max_queue: must be >= 1, got {max_queue}")
        self.path = Path(path)
        self.flush_period = float(flush_period)
        self.batch_period = min(0.02, self.flush_period / 4)
        self.compression = compression
        self.max_queue = int(max_queue)
        self.stats = LoggerStats()
        self._on_failure = on_failure
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._topics: dict[str, _Topic] = {}
        self._known: set[str] = set()
        self._lock = threading.Lock()
        self._drop_lock = threading.Lock()
        self._closed = False
        self._failed = False
        self._finished = False
        self._added = 0  # messages handed to the MCAP writer
        if stream is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            stream = open(self.path, "wb")  # noqa: SIM115 (closed by the writer thread)
        self._file = stream
        ctype = COMPRESSIONS[compression]
        try:
            self._writer = Writer(self._file, chunk_size=8 * 1024 * 1024, compression=ctype)
            self._writer.start(profile="ros2", library="foznn_planner sim_bridge.mcap_log")
            if run_metadata:
                self._writer.add_metadata(
                    RUN_METADATA_NAME, {k: str(v) for k, v in run_metadata.items()}
                )
            self._file.flush()
        except BaseException:
            self._file.close()
            raise
        self._schemas: dict[str, int] = {}
        self._start = 0
        self._end = 0
        # what is on disk for sure: the offset and message count after the last good flush
        self._durable_offset = self._file.tell()
        self._durable_count = 0
        self._thread = threading.Thread(target=self._run, name="mcap-writer", daemon=True)
        self._thread.start()

    @property
    def failed(self) -> bool:
        """True once a write error stopped the writer."""
        return self._failed

    @property
    def complete(self) -> bool:
        """After :meth:`close`: the file is finished (summary written) and holds every message
        given to :meth:`write`."""
        return self._finished and not self._failed and self.stats.dropped == 0

    # -- producer side (any thread) ---------------------------------------------------------
    def add_topic(self, topic: str, type_name: str, offered_qos: Sequence[Any] = ()) -> None:
        """Declare a topic: ``type_name`` ``pkg/msg/Type``; QoS profiles (rclpy or dicts)."""
        with self._lock:
            if topic in self._known:
                return
            self._known.add(topic)
        profiles = [q if isinstance(q, dict) else qos_to_dict(q) for q in offered_qos]
        self._queue.put(("topic", topic, type_name, profiles))

    def has_topic(self, topic: str) -> bool:
        """True once :meth:`add_topic` was called for ``topic``."""
        return topic in self._known

    def write(
        self,
        topic: str,
        message: Any,
        log_time_ns: int | None = None,
        publish_time_ns: int | None = None,
    ) -> None:
        """Enqueue one message: an rclpy message (serialised on the writer thread) or CDR bytes.

        Args:
            topic: a declared topic.
            message: message object or serialised bytes.
            log_time_ns: receive time [ns since the epoch]; default now.
            publish_time_ns: publish time [ns]; default the log time.
        """
        if self._closed:
            return
        if self._failed:
            self._count_drop("dropped_write_error")
            return
        if self._queue.qsize() >= self.max_queue:
            self._count_drop("dropped_queue_full")
            return
        now = time.time_ns() if log_time_ns is None else int(log_time_ns)
        self._queue.put(
            ("msg", topic, message, now, now if publish_time_ns is None else int(publish_time_ns))
        )

    def _count_drop(self, counter: str) -> None:
        with self._drop_lock:  # several producer threads
            setattr(self.stats, counter, getattr(self.stats, counter) + 1)

    def close(self, timeout: float = 10.0) -> None:
        """Drain the queue, write the ``rosbag2`` record, the summary and the footer (after a
        write error: close the file as it is); wait at most ``timeout`` [s] for the writer."""
        if self._closed:
            return
        self._closed = True
        self._queue.put((_STOP,))
        self._thread.join(timeout)
        if self._thread.is_alive() and not self.stats.write_error:
            self.stats.write_error = f"the writer did not finish within {timeout} s"

    # -- writer thread -------------------------------------------------------------------------
    def _handle(self, item: tuple) -> None:
        kind = item[0]
        if kind == "topic":
            _, topic, type_name, profiles = item
            if type_name not in self._schemas:
                text = message_definition(type_name)
                self._schemas[type_name] = self._writer.register_schema(
                    type_name, "ros2msg", text.encode()
                )
            channel_id = self._writer.register_channel(
                topic,
                "cdr",
                self._schemas[type_name],
                {
                    "offered_qos_profiles": yaml.safe_dump(profiles, sort_keys=False)
                    if profiles
                    else "",
                    "topic_type_hash": type_hash(type_name),
                },
            )
            self._topics[topic] = _Topic(topic, type_name, profiles, channel_id)
            self.stats.per_topic[topic] = 0
            return
        _, topic, message, log_time, publish_time = item
        entry = self._topics.get(topic)
        if entry is None:
            raise KeyError(f"topic {topic!r} written before add_topic")
        if isinstance(message, bytes | bytearray | memoryview):
            data = bytes(message)
        else:
            data = serialize_exact(message)
        self._writer.add_message(
            entry.channel_id, log_time, data, publish_time, sequence=entry.count
        )
        if self._added == 0 or log_time < self._start:
            self._start = log_time
        self._end = max(self._end, log_time)
        entry.count += 1
        self._added += 1
        self.stats.messages = self._added
        self.stats.per_topic[topic] = entry.count

    def _flush(self) -> None:
        begin = time.thread_time()
        self._writer.flush()
        self.stats.write_time += time.thread_time() - begin
        self.stats.chunks_flushed += 1
        self._durable_offset = self._file.tell()
        self._durable_count = self._added

    def _fail(self, exc: BaseException) -> None:
        """A write error: stop writing (the file is closed as it is in :meth:`_finish`)."""
        if self._failed:
            return
        self._failed = True
        self.stats.write_error = repr(exc)
        if self._on_failure is not None:
            with contextlib.suppress(Exception):  # a callback must not kill the writer
                self._on_failure(
                    f"run log {self.path}: write failed ({exc!r}); logging stopped, the "
                    "rest of the run is not logged"
                )

    def _process(self, item: tuple) -> bool:
        """Handle one queued item; False if it was a message dropped after a write error."""
        if self._failed:
            if item[0] == "msg":
                self._count_drop("dropped_write_error")
            return False
        try:
            self._handle(item)
            return True
        except OSError as exc:  # disk full, EFBIG, EIO: stop the log, keep the caller running
            self._fail(exc)
            if item[0] == "msg":
                self._count_drop("dropped_write_error")
        except Exception as exc:  # a bad message must not kill the log
            self.stats.errors += 1
            self.stats.last_error = repr(exc)
        return False

    def _readable_after(self, offset: int) -> int:
        """Messages in complete records of the file from ``offset`` (a record boundary) on."""
        count = 0
        try:
            with open(self.path, "rb") as stream:
                stream.seek(offset)
                reader = StreamReader(
                    io.BufferedReader(stream), skip_magic=True, validate_crcs=True
                )
                for record in reader.records:
                    if isinstance(record, Message):
                        count += 1
        except Exception:  # the cut-off record: what came before it counts
            pass
        return count

    def _finish(self) -> None:
        """Write the rosbag2 record and the summary, or, after a write error, close the file
        as it is and count what it holds."""
        if not self._failed:
            try:
                bag = _bag_metadata_yaml(
                    self.path,
                    list(self._topics.values()),
                    self._start,
                    self._end,
                    self.compression,
                )
                self._writer.add_metadata(ROSBAG2_METADATA_NAME, {"serialized_metadata": bag})
                self._writer.finish()
                self._file.close()
                self._finished = True
                self.stats.messages = self._added
                return
            except OSError as exc:
                self._fail(exc)
        with contextlib.suppress(OSError):  # the buffered rest cannot be written either
            self._file.close()
        kept = self._durable_count + self._readable_after(self._durable_offset)
        kept = min(kept, self._added)
        self.stats.messages = kept
        self._count_drop_n("dropped_write_error", self._added - kept)

    def _count_drop_n(self, counter: str, n: int) -> None:
        with self._drop_lock:
            setattr(self.stats, counter, getattr(self.stats, counter) + n)

    def _run(self) -> None:
        """Wake every ``batch_period``, write what was queued, close a chunk every
        ``flush_period``.  Batching keeps the wake-ups (and the GIL hand-offs with the control
        thread) at ~1/batch_period per second instead of one per message."""
        last_flush = time.monotonic()
        pending = 0
        stop = False
        while not stop:
            time.sleep(self.batch_period)
            begin = time.thread_time()
            self.stats.max_queued = max(self.stats.max_queued, self._queue.qsize())
            for _ in range(100_000):  # bounded: a flood cannot starve the flush
                try:
                    item = self._queue.get_nowait()
                except queue.Empty:
                    break
                if item[0] is _STOP:
                    stop = True
                    break
                if self._process(item):
                    pending += 1
                    if pending % 64 == 0:
                        time.sleep(0)  # let a thread waiting for the GIL run
            self.stats.write_time += time.thread_time() - begin
            if time.monotonic() - last_flush >= self.flush_period:
                if pending and not self._failed:
                    try:
                        self._flush()
                    except OSError as exc:
                        self._fail(exc)
                    pending = 0
                last_flush = time.monotonic()
        # drain what is left, then finish the file
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                break
            if item[0] is not _STOP:
                self._process(item)
        self._finish()


# ---------------------------------------------------------------------------- recovery
@dataclass(frozen=True)
class RecoveryReport:
    """Result of :func:`recover`.

    Attributes:
        messages: messages copied; complete: the source was read to its end without error;
        last_log_time_ns: log time of the last message copied [ns since the epoch];
        error: why reading stopped early (``""`` if complete); topics: messages per topic.
    """

    messages: int
    complete: bool
    last_log_time_ns: int
    error: str
    topics: dict[str, int] = field(default_factory=dict)


def recover(source: str | Path, destination: str | Path) -> RecoveryReport:
    """Rewrite a (possibly truncated, e.g. SIGKILLed) run log into a complete MCAP bag.

    Every schema, channel, metadata record and message up to the first unreadable record is
    copied; a ``rosbag2`` record is rebuilt from what was kept (the source's is dropped).
    """
    source, destination = Path(source), Path(destination)
    if destination.resolve() == source.resolve():
        raise ValueError(f"recover: the destination is the source ({source})")
    schemas: dict[int, int] = {}
    channels: dict[int, int] = {}
    topics: dict[int, _Topic] = {}
    schema_names: dict[int, str] = {}
    count, start, end, complete, error = 0, 0, 0, False, ""
    with open(source, "rb") as src, open(destination, "wb") as dst:
        writer = Writer(dst, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="foznn_planner sim_bridge.mcap_log recover")
        reader = StreamReader(io.BufferedReader(src), validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    if record.id not in schemas:
                        schemas[record.id] = writer.register_schema(
                            record.name, record.encoding, record.data
                        )
                        schema_names[record.id] = record.name
                elif isinstance(record, Channel):
                    if record.id not in channels:
                        channels[record.id] = writer.register_channel(
                            record.topic,
                            record.message_encoding,
                            schemas[record.schema_id],
                            dict(record.metadata),
                        )
                        qos_text = record.metadata.get("offered_qos_profiles", "")
                        topics[record.id] = _Topic(
                            record.topic,
                            schema_names[record.schema_id],
                            yaml.safe_load(qos_text) or [] if qos_text else [],
                        )
                elif isinstance(record, Message):
                    writer.add_message(
                        channels[record.channel_id],
                        record.log_time,
                        record.data,
                        record.publish_time,
                        record.sequence,
                    )
                    topics[record.channel_id].count += 1
                    start = record.log_time if count == 0 else min(start, record.log_time)
                    end = max(end, record.log_time)
                    count += 1
                elif isinstance(record, Metadata) and record.name != ROSBAG2_METADATA_NAME:
                    writer.add_metadata(record.name, dict(record.metadata))
            complete = True
        except (McapError, EOFError, OSError, ValueError, KeyError, struct_error()) as exc:
            error = repr(exc)
        writer.add_metadata(
            ROSBAG2_METADATA_NAME,
            {
                "serialized_metadata": _bag_metadata_yaml(
                    destination, list(topics.values()), start, end, "zstd"
                )
            },
        )
        writer.finish()
    per_topic: dict[str, int] = {}
    for topic in topics.values():
        per_topic[topic.name] = per_topic.get(topic.name, 0) + topic.count
    return RecoveryReport(count, complete, end, error, per_topic)


def struct_error() -> type[Exception]:
    """``struct.error`` (raised by the MCAP reader on a record cut short)."""
    import struct

    return struct.error
