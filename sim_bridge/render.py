# SPDX-License-Identifier: Apache-2.0
"""A video of a run: the arm replayed from its logged joint states, rendered offscreen by MuJoCo.

::

    python -m sim_bridge.render RUN.mcap OUT.mp4 [--fps 30] [--width 640] [--height 480]

(``foznn-replay RUN.mcap --report DIR`` writes ``DIR/run.mp4`` with it; ``--no-video`` skips.)

What is drawn: the package's Rizon 4 (the same URDF as the planner and the sim_bridge) at the
logged joint angles, on a floor, seen from one fixed camera that frames the arm's whole sweep
and the path; the desired flange curve (every logged ``/foznn_planner/flange_desired`` point,
a broad translucent orange band, when the topic was logged) and the current desired point
(orange dot); the actual flange trail up to the frame's time (thin blue line inside the band
where the tracking is good, from the logged joint angles through MuJoCo's
forward kinematics of the rendered arm) and the flange (blue dot).  Frames are taken at ``fps``
on the simulation time of the joint states (1 kHz states are subsampled: each frame shows the
latest state at or before its time).

Output format: **MP4** (H.264, yuv420p) through the ``ffmpeg`` executable that the
``imageio-ffmpeg`` wheel ships (pinned in requirements.txt; a separate process fed raw frames,
so nothing is linked and no network is needed).  A 10 s run at 640x480, 30 fps is a few hundred
kB.  An animated GIF (Pillow, already a matplotlib dependency) is the fallback when
``imageio-ffmpeg`` is not installed or the output name ends in ``.gif``: it works everywhere but
is about ten times larger for the same frames, hence not the default.

OpenGL: offscreen rendering needs a GL context.  ``MUJOCO_GL=egl`` (headless, GPU or Mesa's
software EGL) is set before MuJoCo is imported when the variable is unset; where no context can
be created the video is skipped with one line ``video: skipped (no OpenGL: <reason>)``, never an
exception (:class:`VideoResult` ``note``).  If MuJoCo was already imported with another backend
in this process and that fails (GLFW without a display is not even tried: it can abort the
process), :func:`render_video` retries once in a subprocess with EGL.
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "NoOpenGL",
    "VideoResult",
    "frame_times",
    "iter_frames",
    "main",
    "render_run",
    "render_video",
]

Array = NDArray[np.float64]

DESIRED_RGBA = (1.0, 0.55, 0.0, 0.45)  # translucent: drawn over the trail, which shows through
DESIRED_DOT_RGBA = (1.0, 0.55, 0.0, 1.0)
ACTUAL_RGBA = (0.1, 0.35, 1.0, 1.0)
FLOOR_RGBA = (0.85, 0.87, 0.90, 1.0)
_EYE = np.eye(3).ravel()
_ZERO = np.zeros(3)
MAX_CURVE_SEGMENTS = 600


@dataclass(frozen=True)
class VideoResult:
    """What :func:`render_video` did.

    Attributes:
        path: the written file, or ``None`` if skipped; frames: number of frames; fps: frame
        rate [1/s]; duration: video length [s] (frames / fps); size_bytes: file size;
        width, height: frame size [px]; backend: ``MUJOCO_GL`` used (``egl``, ...);
        note: one line for the report (``video: run.mp4, ...`` or ``video: skipped (...)``).
    """

    path: Path | None
    frames: int = 0
    fps: float = 0.0
    duration: float = 0.0
    size_bytes: int = 0
    width: int = 0
    height: int = 0
    backend: str = ""
    note: str = ""

    def as_dict(self) -> dict[str, Any]:
        """The ``video`` entry of the report's ``summary.json``."""
        if self.path is None:
            return {"skipped": self.note}
        return {
            "file": self.path.name,
            "frames": self.frames,
            "fps": self.fps,
            "duration_s": self.duration,
            "size_bytes": self.size_bytes,
            "width": self.width,
            "height": self.height,
            "backend": self.backend,
        }


def frame_times(t: Array, fps: float) -> Array:
    """Frame times [s] from ``t[0]`` to ``t[-1]`` every ``1/fps`` (shape (F,), F >= 1)."""
    if t.size == 0:
        return np.zeros(0)
    count = int(math.floor((t[-1] - t[0]) * fps + 1e-9)) + 1
    return t[0] + np.arange(count) / fps


def _latest_at(t: Array, times: Array) -> NDArray[np.intp]:
    """Index of the last sample of ``t`` (sorted) at or before each of ``times``."""
    return np.clip(np.searchsorted(t, times + 1e-12, side="right") - 1, 0, t.size - 1)


def _subsample_polyline(points: Array, limit: int) -> Array:
    if points.shape[0] <= limit + 1:
        return points
    index = np.unique(np.linspace(0, points.shape[0] - 1, limit + 1).round().astype(int))
    return points[index]


def _loaded_backend() -> str | None:
    """The GL backend MuJoCo picked when it was imported (``egl``, ``osmesa``, ``glfw``, ...;
    ``disabled`` without one), or ``None`` if MuJoCo is not imported yet."""
    module = sys.modules.get("mujoco.rendering.classic.gl_context") or sys.modules.get(
        "mujoco.gl_context"
    )
    if module is None:
        return None if "mujoco" not in sys.modules else os.environ.get("MUJOCO_GL") or "glfw"
    context = getattr(module, "GLContext", None)
    if context is None:
        return "disabled"
    return str(getattr(context, "__module__", "")).rsplit(".", 1)[-1] or "glfw"


def _gl_backend() -> str:
    """Make sure a headless backend is chosen before MuJoCo's GL module is imported; the
    backend in use (see :func:`_loaded_backend`)."""
    if "mujoco" not in sys.modules:
        os.environ.setdefault("MUJOCO_GL", "egl")
        return os.environ["MUJOCO_GL"] or "glfw"
    return _loaded_backend() or "glfw"


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _build_model() -> tuple[Any, Any, Any, int]:
    """The arm with a floor and a light (model, data, flange site id, qpos indices)."""
    import mujoco

    from .mujoco_model import FLANGE_SITE, JOINT_NAMES, load_spec

    spec = load_spec()
    spec.worldbody.add_geom(
        type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1.5, 1.5, 0.02], rgba=list(FLOOR_RGBA), group=2
    )
    spec.worldbody.add_light(pos=[0.5, -1.0, 2.5], dir=[-0.2, 0.4, -1.0], castshadow=False)
    spec.worldbody.add_light(pos=[-1.0, 1.0, 2.0], dir=[0.4, -0.4, -1.0], castshadow=False)
    model = spec.compile()
    model.vis.headlight.ambient[:] = 0.35
    model.vis.headlight.diffuse[:] = 0.55
    data = mujoco.MjData(model)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, FLANGE_SITE)
    qpos = np.array(
        [
            model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]
            for name in JOINT_NAMES
        ]
    )
    return model, data, site, qpos


AZIMUTH_DEG, ELEVATION_DEG = 100.0, -50.0


def _camera(mujoco: Any, model: Any, points: Array, aspect: float) -> Any:
    """A fixed free camera looking from the -y side, a little in front, and above (azimuth
    100 deg, elevation -50 deg: close to the normal (0, -sin 30°, cos 30°) of the default
    clover plane, so the path is seen nearly face-on, beside the tool rather than behind it) at
    ``points`` (N, 3) [m], centred in the image and as close as keeps every point in view."""
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    az, el = math.radians(AZIMUTH_DEG), math.radians(ELEVATION_DEG)
    forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    tan_v = math.tan(math.radians(float(model.vis.global_.fovy)) / 2)
    tan_h = tan_v * aspect
    center = (points.min(axis=0) + points.max(axis=0)) / 2
    for _ in range(3):  # centre the projected extent (converges in a couple of passes)
        rel = points - center
        x, y, z = rel @ right, rel @ up, rel @ forward
        distance = max(float(np.max(np.abs(x) / tan_h - z)), float(np.max(np.abs(y) / tan_v - z)))
        depth = distance + z
        sx, sy = x / depth, y / depth  # image-plane coordinates (tangents)
        shift = (sx.max() + sx.min()) / 2 * distance, (sy.max() + sy.min()) / 2 * distance
        center = center + shift[0] * right + shift[1] * up
    rel = points - center
    x, y, z = rel @ right, rel @ up, rel @ forward
    distance = max(float(np.max(np.abs(x) / tan_h - z)), float(np.max(np.abs(y) / tan_v - z)))
    camera.lookat[:] = center
    camera.distance = 1.05 * max(distance, 0.1)
    camera.azimuth = AZIMUTH_DEG
    camera.elevation = ELEVATION_DEG
    return camera


def _add_segment(mujoco: Any, scene: Any, kind: Any, width: float, a: Array, b: Array, rgba):
    if scene.ngeom >= scene.maxgeom:
        return
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(geom, kind, _ZERO, _ZERO, _EYE, rgba)
    mujoco.mjv_connector(geom, kind, width, a, b)
    scene.ngeom += 1


def _add_sphere(mujoco: Any, scene: Any, center: Array, radius: float, rgba) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    mujoco.mjv_initGeom(
        scene.geoms[scene.ngeom],
        mujoco.mjtGeom.mjGEOM_SPHERE,
        np.array([radius, 0.0, 0.0]),
        np.asarray(center, np.float64),
        _EYE,
        rgba,
    )
    scene.ngeom += 1


class _Writer:
    """MP4 through imageio-ffmpeg, or an animated GIF through Pillow."""

    def __init__(self, path: Path, width: int, height: int, fps: float) -> None:
        self.path, self.fps = path, fps
        self.gif = path.suffix.lower() == ".gif"
        self._frames: list[Any] = []
        self._ffmpeg = None
        if not self.gif:
            import imageio_ffmpeg

            self._ffmpeg = imageio_ffmpeg.write_frames(
                str(path),
                (width, height),
                fps=fps,
                codec="libx264",
                pix_fmt_out="yuv420p",
                quality=6,
                macro_block_size=8,
                ffmpeg_log_level="error",
            )
            self._ffmpeg.send(None)

    def add(self, frame: NDArray[np.uint8]) -> None:
        if self._ffmpeg is not None:
            self._ffmpeg.send(np.ascontiguousarray(frame))
        else:
            from PIL import Image

            self._frames.append(Image.fromarray(frame).quantize(colors=128, dither=0))

    def close(self) -> None:
        if self._ffmpeg is not None:
            self._ffmpeg.close()
        elif self._frames:
            self._frames[0].save(
                self.path,
                save_all=True,
                append_images=self._frames[1:],
                duration=round(1000 / self.fps),
                loop=0,
                optimize=True,
            )


def _default_suffix() -> str:
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        return ".gif"
    return ".mp4"


class NoOpenGL(RuntimeError):
    """No OpenGL context could be created for offscreen rendering (the message says why)."""


def iter_frames(
    run: Any, fps: float = 30.0, width: int = 640, height: int = 480
) -> Iterator[NDArray[np.uint8]]:
    """The video's frames, RGB (height, width, 3) uint8, one per :func:`frame_times` step.

    Args:
        run: a decoded run (:class:`sim_bridge.replay.RunData`): ``t`` [s] (N,), ``q`` [rad]
            (N, 7); optional ``desired`` [m] (K, 3) with stamps ``desired_t`` [s] (K,).
        fps: frame rate [1/s]; width, height: frame size [px].

    Raises:
        ValueError: no joint states or not 7 joints (at the call).
        NoOpenGL: at the first frame, when no GL context can be created.
    """
    t = np.asarray(run.t, dtype=float)
    q = np.asarray(run.q, dtype=float)
    if t.size == 0 or q.ndim != 2 or q.shape[1] != 7:
        raise ValueError(f"no 7-joint states to render (t {t.shape}, q {q.shape})")
    return _frames(run, t, q, fps, width, height)


def _frames(
    run: Any, t: Array, q: Array, fps: float, width: int, height: int
) -> Iterator[NDArray[np.uint8]]:
    backend = _gl_backend()
    import mujoco

    if backend in ("glfw", "disabled") and not _has_display():
        # GLFW without a display can abort the process inside MuJoCo: do not try
        raise NoOpenGL(
            f"MuJoCo was imported with MUJOCO_GL={backend} and there is no display "
            "(set MUJOCO_GL=egl before importing mujoco)"
        )
    model, data, site, qpos = _build_model()
    times = frame_times(t, fps)
    fine = frame_times(t, fps * 4)  # trail points between frames
    flange = np.empty((fine.size, 3))
    sweep: list[Array] = []
    visible = model.geom_type != mujoco.mjtGeom.mjGEOM_PLANE
    for i, k in enumerate(_latest_at(t, fine)):
        data.qpos[qpos] = q[k]
        mujoco.mj_kinematics(model, data)
        flange[i] = data.site_xpos[site]
        if i % 8 == 0:  # the arm's extent: every geom's bounding sphere, along each axis
            centers, radii = np.array(data.geom_xpos), model.geom_rbound[:, None]
            for axis in np.vstack([np.eye(3), -np.eye(3)]):
                sweep.append((centers + radii * axis)[visible])
    desired = np.asarray(getattr(run, "desired", np.zeros((0, 3))), dtype=float).reshape(-1, 3)
    desired_t = np.asarray(getattr(run, "desired_t", np.zeros(0)), dtype=float)
    if desired_t.size != desired.shape[0]:
        desired_t = np.zeros(desired.shape[0])
    finite = np.isfinite(desired).all(axis=1) & np.isfinite(desired_t)
    desired, desired_t = desired[finite], desired_t[finite]
    stamped = bool(desired.size and np.any(desired_t != 0) and np.all(np.diff(desired_t) >= 0))
    curve = _subsample_polyline(desired, MAX_CURVE_SEGMENTS)
    points = np.vstack([flange, *sweep, curve])
    try:
        renderer = mujoco.Renderer(
            model, height=height, width=width, max_geom=model.ngeom + 4 * MAX_CURVE_SEGMENTS
        )
    except Exception as exc:  # no display, no EGL/OSMesa library, no device
        raise NoOpenGL(" ".join(str(exc).split()) or type(exc).__name__) from exc
    camera = _camera(mujoco, model, points, width / height)
    option = mujoco.MjvOption()
    option.geomgroup[0] = 0  # the URDF's collision shapes overlap its visuals
    desired_rgba, dot_rgba, actual_rgba = (
        np.array(c, np.float32) for c in (DESIRED_RGBA, DESIRED_DOT_RGBA, ACTUAL_RGBA)
    )
    line = mujoco.mjtGeom.mjGEOM_LINE  # lines: a capsule per segment costs ~0.2 s a frame
    try:
        for frame_t, k in zip(times, _latest_at(t, times), strict=True):
            data.qpos[qpos] = q[k]
            mujoco.mj_kinematics(model, data)
            renderer.update_scene(data, camera, scene_option=option)
            scene = renderer.scene
            for a, b in itertools.pairwise(curve):
                _add_segment(mujoco, scene, line, 9.0, a, b, desired_rgba)
            shown = flange[: int(np.searchsorted(fine, frame_t + 1e-12, side="right"))]
            trail = _subsample_polyline(shown, 2 * MAX_CURVE_SEGMENTS)
            for a, b in itertools.pairwise(trail):
                _add_segment(mujoco, scene, line, 3.5, a, b, actual_rgba)
            if stamped:
                current = desired[_latest_at(desired_t, np.array([frame_t]))[0]]
                _add_sphere(mujoco, scene, current, 0.008, dot_rgba)
            _add_sphere(mujoco, scene, data.site_xpos[site], 0.006, actual_rgba)
            yield renderer.render()
    finally:
        renderer.close()


def render_run(
    run: Any,
    out_path: str | Path,
    fps: float = 30.0,
    width: int = 640,
    height: int = 480,
) -> VideoResult:
    """Render a decoded run (see :func:`iter_frames`) to ``out_path`` (``.mp4`` or ``.gif``).

    Raises:
        ValueError: no joint states or not 7 joints.  OpenGL problems are *not* raised: they
        give a skipped :class:`VideoResult` (``path`` None, ``note`` the one line).
    """
    out = Path(out_path)
    frames = iter_frames(run, fps, width, height)
    backend = _gl_backend()
    try:
        first = next(frames)
    except NoOpenGL as exc:
        return VideoResult(None, backend=backend, note=f"video: skipped (no OpenGL: {exc})")
    out.parent.mkdir(parents=True, exist_ok=True)
    writer = _Writer(out, width, height, fps)
    count = 0
    try:
        for frame in itertools.chain([first], frames):
            writer.add(frame)
            count += 1
    finally:
        writer.close()
        frames.close()
    size = out.stat().st_size
    duration = count / fps
    return VideoResult(
        out,
        frames=count,
        fps=fps,
        duration=duration,
        size_bytes=size,
        width=width,
        height=height,
        backend=backend,
        note=f"video: {out.name}, {count} frames, {duration:.1f} s, {size / 1e6:.2f} MB "
        f"(MUJOCO_GL={backend})",
    )


def render_video(
    log: str | Path,
    out_dir: str | Path,
    fps: float = 30.0,
    width: int = 640,
    height: int = 480,
    run: Any = None,
) -> VideoResult:
    """Render a run log to ``out_dir/run.mp4`` (``run.gif`` without imageio-ffmpeg).

    Args:
        log: the ``.mcap`` run log; run: its already decoded :class:`RunData` (saves a load).
        out_dir: directory of the video; fps [1/s], width, height [px]: the video.

    Returns:
        The :class:`VideoResult`; its ``note`` is the one line to print.
    """
    from .replay import load_run

    out = Path(out_dir) / ("run" + _default_suffix())
    run = run if run is not None else load_run(log)
    inherited = _loaded_backend() not in (None, "egl")
    result = render_run(run, out, fps=fps, width=width, height=height)
    if result.path is None and inherited:
        # MuJoCo came in with another GL backend in this process: try EGL in a fresh one
        cmd = [sys.executable, "-m", "sim_bridge.render", str(log), str(out), "--fps", str(fps)]
        cmd += ["--width", str(width), "--height", str(height)]
        env = dict(os.environ, MUJOCO_GL="egl")
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1800, env=env)
        if proc.returncode == 0 and out.is_file():
            frames = len(frame_times(np.asarray(run.t, dtype=float), fps))
            size = out.stat().st_size
            return VideoResult(
                out,
                frames=frames,
                fps=fps,
                duration=frames / fps,
                size_bytes=size,
                width=width,
                height=height,
                backend="egl",
                note=f"video: {out.name}, {frames} frames, {frames / fps:.1f} s, "
                f"{size / 1e6:.2f} MB (MUJOCO_GL=egl, subprocess)",
            )
    return result


def main(argv: list[str] | None = None) -> int:
    """``python -m sim_bridge.render RUN.mcap OUT.(mp4|gif)``: exit 0 when written, 3 when
    skipped (the note on stderr), 2 on bad arguments."""
    parser = argparse.ArgumentParser(prog="python -m sim_bridge.render", description=__doc__)
    parser.add_argument("log", type=Path)
    parser.add_argument("out", type=Path, help="output video (.mp4 or .gif)")
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    args = parser.parse_args(argv)
    if not args.log.is_file():
        parser.error(f"{args.log}: no such file")
    from .replay import load_run

    result = render_run(
        load_run(args.log), args.out, fps=args.fps, width=args.width, height=args.height
    )
    print(result.note, file=sys.stderr if result.path is None else sys.stdout)
    return 0 if result.path is not None else 3


if __name__ == "__main__":
    sys.exit(main())
