# SPDX-License-Identifier: Apache-2.0
"""The run log under a full disk and a stalled disk: bounded queue, clean stop, counted loss.

Pure level (no ROS graph): :class:`sim_bridge.mcap_log.RunLogger` writing into an injected
file object that fails with ENOSPC after N bytes or blocks until released.  The bridge as a
subprocess under ``RLIMIT_FSIZE`` is in ``test_mcap_disk_full_bridge.py``.
"""

from __future__ import annotations

import errno
import io
import os
import threading
import time
from pathlib import Path

from mcap.reader import make_reader

from sim_bridge.mcap_log import RunLogger, recover

TOPIC = "/joint_states"
TYPE = "sensor_msgs/msg/JointState"


class FullDisk(io.FileIO):
    """A file that takes ``limit`` bytes, then fails every write with ENOSPC (as a full disk:
    the last write may be partial)."""

    def __init__(self, path: Path, limit: int) -> None:
        super().__init__(path, "wb")
        self.limit = limit
        self.written = 0

    def write(self, data) -> int:
        room = self.limit - self.written
        if room <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        n = super().write(bytes(memoryview(data)[:room]))
        self.written += n
        return n


class StalledDisk(io.FileIO):
    """A file whose writes block, once :attr:`stall` is set, until :attr:`release` is set."""

    def __init__(self, path: Path) -> None:
        super().__init__(path, "wb")
        self.stall = threading.Event()
        self.release = threading.Event()
        self.blocked = threading.Event()

    def write(self, data) -> int:
        if self.stall.is_set() and not self.release.is_set():
            self.blocked.set()
            self.release.wait(30.0)
        return super().write(data)


def _count(path: Path) -> int:
    with open(path, "rb") as stream:
        return sum(1 for _ in make_reader(stream).iter_messages())


def _logger(path: Path, raw: io.FileIO, **kwargs) -> RunLogger:
    logger = RunLogger(
        path, flush_period=0.05, compression="none", stream=io.BufferedWriter(raw), **kwargs
    )
    logger.add_topic(TOPIC, TYPE)
    return logger


def test_full_disk_stops_the_writer_cleanly_and_counts_every_lost_message(tmp_path):
    path = tmp_path / "full.mcap"
    failures: list[str] = []
    logger = _logger(path, FullDisk(path, 60_000), on_failure=failures.append)
    sent, worst = 0, 0.0
    for i in range(300):  # 300 x 500 B over ~0.6 s: the disk fills after ~1/3 of it
        begin = time.perf_counter()
        logger.write(TOPIC, os.urandom(500), log_time_ns=1_000_000 * (i + 1))
        worst = max(worst, time.perf_counter() - begin)
        sent += 1
        time.sleep(0.002)
    logger.close()
    st = logger.stats
    assert not logger._thread.is_alive()  # the writer finished, it did not die mid-way
    assert logger.failed and not logger.complete
    assert "ENOSPC" in st.write_error or "No space left" in st.write_error, st.write_error
    assert len(failures) == 1 and str(path) in failures[0]
    assert 0 < st.messages < sent and st.dropped_write_error > 0
    assert st.messages + st.dropped == sent  # every message is either in the file or counted
    assert worst < 0.05  # write() never blocked on the failed writer
    # what was written is readable after recovery, and exactly what the stats say
    report = recover(path, tmp_path / "fixed.mcap")
    assert report.messages == st.messages
    assert _count(tmp_path / "fixed.mcap") == st.messages


def test_full_disk_while_finishing_the_file(tmp_path):
    """Space for the messages but not for the summary: the messages are kept and counted."""
    path = tmp_path / "end.mcap"
    raw = FullDisk(path, 10**9)
    logger = _logger(path, raw)
    for i in range(50):
        logger.write(TOPIC, os.urandom(200), log_time_ns=i + 1)
    time.sleep(0.3)  # flushed
    raw.limit = raw.written + 10  # the summary does not fit
    logger.close()
    assert logger.failed and not logger.complete
    assert logger.stats.messages == 50 and logger.stats.dropped == 0
    assert recover(path, tmp_path / "fixed.mcap").messages == 50


def test_stalled_disk_bounds_the_queue_and_never_blocks_the_caller(tmp_path):
    path = tmp_path / "stall.mcap"
    raw = StalledDisk(path)
    logger = _logger(path, raw, max_queue=500)
    raw.stall.set()
    logger.write(TOPIC, b"\x00" * 100, log_time_ns=1)
    assert raw.blocked.wait(5.0)  # the writer thread is stuck in a write
    worst = 0.0
    for i in range(5000):
        begin = time.perf_counter()
        logger.write(TOPIC, b"\x00" * 100, log_time_ns=i + 2)
        worst = max(worst, time.perf_counter() - begin)
    queued = logger._queue.qsize()
    raw.release.set()
    logger.close()
    st = logger.stats
    # the writer took nothing while stuck: exactly max_queue messages waited, the rest dropped
    assert queued == 500 and st.dropped_queue_full == 4500
    assert worst < 0.05
    assert not logger.failed and not logger.complete  # finished, but messages were dropped
    assert st.messages + st.dropped_queue_full == 5001
    assert _count(path) == st.messages  # the file is complete and readable as is


def test_clean_run_is_complete(tmp_path):
    path = tmp_path / "ok.mcap"
    logger = RunLogger(path, flush_period=0.05)
    logger.add_topic(TOPIC, TYPE)
    for i in range(100):
        logger.write(TOPIC, os.urandom(100), log_time_ns=i + 1)
    logger.close()
    assert logger.complete and logger.stats.dropped == 0 and logger.stats.messages == 100
    assert _count(path) == 100
