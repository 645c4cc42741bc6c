# SPDX-License-Identifier: Apache-2.0
"""Target streams for tests, the experiment, the benchmark and ``foznn-target`` (pure numpy).

A stream is an array (N, 4) of rows t [s], x, y, z [m] (base frame), or (N, 8) with a unit
quaternion qx, qy, qz, qw (ROS order) -- the CSV format of :func:`.targets.read_stream_csv`.
Every shape starts at p0 (no jump at t = 0 unless the shape is one) and is sampled at ``rate``.

* ``circle`` -- a circle through p0 in the plane tilted by ``tilt`` about x (centre p0 - r e1),
  at the constant speed ``speed`` (angular rate speed / r);
* ``eight`` -- a figure eight (Gerono lemniscate) through p0 in the same plane, at the constant
  parameter rate speed / size (speed about ``speed``);
* ``steps`` -- jumps of ``size`` along -e1, +e2, +e1, -e2 (a square on the base side of p0,
  inside the reach of the ROS initial pose), each corner held ``hold`` seconds;
* ``line`` -- back and forth along +y over ``size`` at ``speed``.

``angular_speed`` > 0 adds an orientation R(t) = exp3(psi(t) u) R0 about the fixed unit axis
``axis`` (world frame) with psi = (angular_speed / w) sin(w t), w = 0.5 rad/s: peak rate
``angular_speed``.  For ``steps`` the orientation jumps by 0.3 rad about the axis at every
other step instead.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .problem import Array

__all__ = ["SHAPES", "rotation_quaternion", "target_stream", "write_stream_csv"]

#: The shapes of :func:`target_stream`.
SHAPES: tuple[str, ...] = ("circle", "eight", "steps", "line")
_OSC = 0.5  # angular frequency of the orientation oscillation [rad/s]
_STEP_ANGLE = 0.3  # orientation jump of the steps shape [rad]


def rotation_quaternion(R: Array) -> Array:
    """Unit quaternion (x, y, z, w) (ROS order) of a rotation matrix (3, 3)."""
    return np.array(pin.Quaternion(R).coeffs())  # x, y, z, w


def target_stream(
    shape: str,
    p0: ArrayLike,
    R0: ArrayLike | None = None,
    *,
    size: float = 0.1,
    speed: float = 0.1,
    angular_speed: float = 0.0,
    axis: ArrayLike = (0.0, 0.0, 1.0),
    duration: float = 10.0,
    rate: float = 50.0,
    hold: float = 2.0,
    tilt: float = 0.0,
    t0: float = 0.0,
) -> Array:
    """The stream of ``shape`` (module docstring) starting at p0 [m] (3,) at time t0 [s].

    R0 (3, 3): the start orientation (rows of 8 columns) or None (rows of 4); size [m];
    speed [m/s]; angular_speed [rad/s]; axis (3,); duration [s]; rate [Hz]; hold [s] (steps);
    tilt [rad].  ValueError for an unknown shape or bad values.
    """
    if shape not in SHAPES:
        raise ValueError(f"shape must be one of {', '.join(SHAPES)}, got {shape!r}")
    for name, value in (("size", size), ("duration", duration), ("rate", rate), ("hold", hold)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be finite and > 0, got {value}")
    if not (math.isfinite(speed) and speed >= 0.0 and math.isfinite(angular_speed)):
        raise ValueError("speed and angular_speed must be finite (speed >= 0)")
    p0 = np.asarray(p0, dtype=float)
    count = int(math.floor(duration * rate + 1e-9)) + 1
    t = np.arange(count) / rate
    e1 = np.array([1.0, 0.0, 0.0])
    e2 = np.array([0.0, math.cos(tilt), math.sin(tilt)])
    if shape == "circle":
        phi = (speed / size) * t
        c1, c2 = size * (np.cos(phi) - 1.0), size * np.sin(phi)
    elif shape == "eight":
        phi = (speed / size) * t
        c1, c2 = 0.5 * size * np.sin(2.0 * phi), size * np.sin(phi)
    elif shape == "line":
        period = 2.0 * size / speed if speed > 0.0 else math.inf
        u = np.mod(t, period) / period if math.isfinite(period) else np.zeros_like(t)
        c1, c2 = np.zeros_like(t), size * (1.0 - np.abs(1.0 - 2.0 * u))
    else:  # steps: a square of side size, corners held for ``hold`` seconds
        corner = np.floor(t / hold).astype(int) % 4
        c1 = -size * np.isin(corner, (1, 2)).astype(float)
        c2 = size * np.isin(corner, (2, 3)).astype(float)
    pos = p0 + np.outer(c1, e1) + np.outer(c2, e2)
    rows = np.column_stack((t + t0, pos))
    if R0 is None:
        return rows
    R0 = np.asarray(R0, dtype=float)
    u = np.asarray(axis, dtype=float)
    u = u / np.linalg.norm(u)
    if shape == "steps":
        psi = _STEP_ANGLE * (np.floor(t / (2.0 * hold)).astype(int) % 2)
    else:
        psi = (angular_speed / _OSC) * np.sin(_OSC * t)
    quats = np.array([rotation_quaternion(pin.exp3(a * u) @ R0) for a in psi])
    return np.column_stack((rows, quats))


def write_stream_csv(path: str, stream: Array) -> None:
    """Write a stream (N, 4) or (N, 8) as CSV with a header line."""
    header = "t,x,y,z" if stream.shape[1] == 4 else "t,x,y,z,qx,qy,qz,qw"
    np.savetxt(path, stream, delimiter=",", header=header, comments="", fmt="%.9g")
