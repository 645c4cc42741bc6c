# SPDX-License-Identifier: Apache-2.0
"""The run video (sim_bridge.render): a synthetic run log of a moving arm rendered offscreen to
MP4 and GIF (frame count, size, frames differ, the paths in view), the report's video entry,
``--no-video``, and the one-line skip where no OpenGL context can be made."""

from __future__ import annotations

import itertools
import math
import os
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped
from sensor_msgs.msg import JointState

from foznn_planner.interfaces import FLANGE_DESIRED_TOPIC, JOINT_STATES_TOPIC, resolve
from sim_bridge.mcap_log import RunLogger
from sim_bridge.render import (
    ACTUAL_RGBA,
    DESIRED_DOT_RGBA,
    frame_times,
    iter_frames,
    render_run,
)
from sim_bridge.replay import RunData, load_run, main, make_report

# a run log records fully-qualified topic names (here: the root namespace)
FLANGE_DESIRED_TOPIC, JOINT_STATES_TOPIC = (
    resolve(FLANGE_DESIRED_TOPIC),
    resolve(JOINT_STATES_TOPIC),
)

RATE = 200.0  # joint states per second
DURATION = 2.0  # [s]
FPS = 15.0
Q0 = np.radians([0.0, -40.0, 0.0, 90.0, 0.0, 40.0, 0.0])
OFFSET = np.array([0.0, 0.0, 0.02])  # desired = actual + 2 cm: the two paths are apart


def trajectory(t: np.ndarray) -> np.ndarray:
    """Joint angles [rad] (N, 7): joints 1, 2 and 4 swing (a visible sweep of the flange)."""
    q = np.tile(Q0, (t.size, 1))
    q[:, 0] += 0.5 * np.sin(math.pi * t / DURATION)
    q[:, 1] += 0.2 * np.sin(2 * math.pi * t / DURATION)
    q[:, 3] -= 0.3 * np.sin(math.pi * t / DURATION)
    return q


@pytest.fixture(scope="module")
def run_log(tmp_path_factory) -> Path:
    from sim_bridge.mujoco_model import RizonMujocoModel

    arm = RizonMujocoModel()
    path = tmp_path_factory.mktemp("render") / "run.mcap"
    t = np.arange(int(DURATION * RATE)) / RATE
    q = trajectory(t)
    logger = RunLogger(path, flush_period=0.2)
    logger.add_topic(JOINT_STATES_TOPIC, "sensor_msgs/msg/JointState")
    logger.add_topic(FLANGE_DESIRED_TOPIC, "geometry_msgs/msg/PointStamped")
    base = 1_700_000_000_000_000_000
    for k in range(t.size):
        stamp_ns = round(t[k] * 1e9)
        state = JointState()
        state.header.stamp.sec, state.header.stamp.nanosec = divmod(stamp_ns, 10**9)
        state.name = [f"joint{i}" for i in range(1, 8)]
        state.position = q[k].tolist()
        state.velocity = [0.0] * 7
        state.effort = [0.0] * 7
        logger.write(JOINT_STATES_TOPIC, state, base + stamp_ns)
        point = PointStamped()
        point.header.stamp = state.header.stamp
        w = arm.flange_position(q[k]) + OFFSET
        point.point.x, point.point.y, point.point.z = (float(v) for v in w)
        logger.write(FLANGE_DESIRED_TOPIC, point, base + stamp_ns)
    logger.close()
    assert logger.stats.errors == 0
    return path


@pytest.fixture(scope="module")
def run(run_log) -> RunData:
    return load_run(run_log)


@pytest.fixture(scope="module")
def frames(run) -> list[np.ndarray]:
    try:
        return list(iter_frames(run, fps=FPS, width=320, height=240))
    except Exception as exc:
        if type(exc).__name__ == "NoOpenGL":
            pytest.skip(f"no OpenGL backend works here: {exc}")
        raise


def _count_near(frame: np.ndarray, rgba, tolerance: int = 40) -> int:
    target = np.array(rgba[:3]) * 255
    return int(np.count_nonzero(np.abs(frame.astype(int) - target).max(axis=2) < tolerance))


def test_frames_follow_the_arm_and_show_both_paths(run, frames):
    expected = int(math.floor((run.t[-1] - run.t[0]) * FPS + 1e-9)) + 1
    assert len(frames) == frame_times(run.t, FPS).size == expected
    assert all(f.shape == (240, 320, 3) and f.dtype == np.uint8 for f in frames)
    moved = [np.abs(b.astype(int) - a).mean() for a, b in itertools.pairwise(frames)]
    assert min(moved) > 0.0  # the arm moves in every frame of this run
    assert np.abs(frames[-1].astype(int) - frames[0]).mean() > 1.0
    # the desired curve (orange) and the growing actual trail (blue) are drawn and in view
    blue = [_count_near(f, ACTUAL_RGBA) for f in frames]
    assert blue[-1] > blue[len(frames) // 2] > blue[1] > blue[0] >= 0, blue
    assert _count_near(frames[0], DESIRED_DOT_RGBA, 60) > 30
    # the whole picture stays inside the frame: the border rows show no path colour
    for f in (frames[0], frames[-1]):
        border = np.concatenate([f[:2].reshape(-1, 3), f[-2:].reshape(-1, 3)])[None]
        assert _count_near(border, ACTUAL_RGBA) == 0


def test_without_a_desired_topic_only_the_trail_is_drawn(run, frames):
    bare = RunData(path=run.path, t=run.t, q=run.q)
    last = list(iter_frames(bare, fps=FPS, width=320, height=240))[-1]
    assert _count_near(frames[-1], DESIRED_DOT_RGBA, 60) > 30
    assert _count_near(last, DESIRED_DOT_RGBA, 60) == 0
    assert _count_near(last, ACTUAL_RGBA) > 0


def _mp4_frames(path: Path) -> tuple[dict, list[bytes]]:
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    return meta, list(reader)


def test_mp4_file(run, frames, tmp_path):
    result = render_run(run, tmp_path / "run.mp4", fps=30.0)
    assert result.path == tmp_path / "run.mp4"
    expected = frame_times(run.t, 30.0).size
    assert result.frames == expected and result.duration == pytest.approx(expected / 30.0)
    meta, decoded = _mp4_frames(result.path)
    assert meta["size"] == (640, 480) and meta["fps"] == pytest.approx(30.0)
    assert len(decoded) == expected
    first, last = (
        np.frombuffer(b, np.uint8).reshape(480, 640, 3) for b in (decoded[0], decoded[-1])
    )
    assert np.abs(last.astype(int) - first).mean() > 1.0
    # 2 s: well under the ~5 MB budget of a 10 s run
    assert 1_000 < result.size_bytes == result.path.stat().st_size < 1_000_000
    assert result.note.startswith("video: run.mp4, ")


def test_gif_file(run, frames, tmp_path):
    from PIL import Image

    result = render_run(run, tmp_path / "run.gif", fps=FPS, width=320, height=240)
    with Image.open(result.path) as gif:
        assert gif.size == (320, 240) and gif.n_frames == len(frames) == result.frames
        gif.seek(0)
        first = np.array(gif.convert("RGB"))
        gif.seek(gif.n_frames - 1)
        last = np.array(gif.convert("RGB"))
    assert np.abs(last.astype(int) - first).mean() > 1.0


def test_report_writes_the_video_and_no_video_skips_it(run_log, frames, tmp_path, capsys):
    summary = make_report(run_log, tmp_path / "report")
    video = summary["video"]
    assert video["file"] == "run.mp4" and (tmp_path / "report" / "run.mp4").is_file()
    assert video["frames"] == frame_times(load_run(run_log).t, 30.0).size
    assert "run.mp4" in (tmp_path / "report" / "summary.md").read_text()
    assert "video: run.mp4" in capsys.readouterr().err
    assert main([str(run_log), "--report", str(tmp_path / "plain"), "--no-video"]) == 0
    assert not list((tmp_path / "plain").glob("run.*"))
    assert (tmp_path / "plain" / "joint_angles.png").is_file()


def test_no_opengl_is_one_line_and_no_video(run_log, tmp_path, monkeypatch, capsys):
    import mujoco

    def no_context(*args, **kwargs):
        raise RuntimeError("Cannot initialize a EGL device display.\n(test)")

    monkeypatch.setattr(mujoco, "Renderer", no_context)
    monkeypatch.setenv("MUJOCO_GL", "egl")  # no subprocess retry
    summary = make_report(run_log, tmp_path / "report")
    note = "video: skipped (no OpenGL: Cannot initialize a EGL device display. (test))"
    assert summary["video"] == {"skipped": note}
    assert note in capsys.readouterr().err
    assert not list((tmp_path / "report").glob("run.*"))
    assert (tmp_path / "report" / "summary.json").is_file()


FALLBACK = """
import sys
import mujoco  # imported first, with the GLFW backend and no display
from sim_bridge.render import render_video

print(render_video(sys.argv[1], sys.argv[2]).note)
"""


def test_retried_in_a_subprocess_with_egl_when_mujoco_came_with_glfw(run_log, frames, tmp_path):
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["MUJOCO_GL"] = "glfw"
    out = subprocess.run(
        [sys.executable, "-c", FALLBACK, str(run_log), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert out.returncode == 0, out.stderr
    assert "video: run.mp4" in out.stdout and "(MUJOCO_GL=egl, subprocess)" in out.stdout
    _, decoded = _mp4_frames(tmp_path / "run.mp4")
    assert len(decoded) == frame_times(load_run(run_log).t, 30.0).size
