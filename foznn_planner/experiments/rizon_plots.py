# SPDX-License-Identifier: Apache-2.0
"""Figures of the Rizon cyclic-motion experiment (paper Fig. 3(d)-(g)), matplotlib Agg backend.

* :func:`plot_joint_angles` -- Fig. 3(d): theta_i(t) with the paper's limits theta^+-.
* :func:`plot_joint_velocities` -- Fig. 3(e): theta_dot_i(t), the bounds +-theta_dot and the
  smoothed bounds d^+-(theta).
* :func:`plot_tracking_error` -- Fig. 3(f): |w - w_d| per axis and ||w - w_d||, log scale.
* :func:`plot_path_3d` -- desired and executed flange paths.
* :func:`plot_residual_comparison` -- Fig. 3(g): ||epsilon(t)||_2 of several runs, log scale.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ..core.joint_bounds import PAPER_LOWER_LIMITS, PAPER_UPPER_LIMITS

if TYPE_CHECKING:
    from .rizon import RizonResult

__all__ = [
    "plot_joint_angles",
    "plot_joint_velocities",
    "plot_path_3d",
    "plot_residual_comparison",
    "plot_run",
    "plot_tracking_comparison",
    "plot_tracking_error",
]

_FLOOR = 1e-12  # values plotted on log axes are clipped to this


def _finish_joint_grid(fig, axes, note: str, path: Path) -> Path:
    """The legend note in the spare eighth panel, x labels on the bottom row, save, close."""
    axes[7].axis("off")
    axes[7].text(0.05, 0.5, note, transform=axes[7].transAxes)
    for ax in axes[5:7]:
        ax.set_xlabel("t [s]")
        ax.xaxis.set_tick_params(labelbottom=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _joint_grid(title: str):  # -> (figure, axes (8,))
    fig, axes = plt.subplots(4, 2, figsize=(10, 9), sharex=True)
    fig.suptitle(title)
    return fig, axes.ravel()


def plot_joint_angles(result: RizonResult, path: Path) -> Path:
    """Joint angles [deg] against time with the joint-angle limits (dashed)."""
    fig, axes = _joint_grid(f"Joint angles, {result.spec.label} (Fig. 3d)")
    t = result.t
    for i in range(7):
        ax = axes[i]
        ax.plot(t, np.degrees(result.q[:, i]), lw=1.2, label=f"θ{i + 1}")
        ax.axhline(math.degrees(PAPER_UPPER_LIMITS[i]), color="r", ls="--", lw=0.8)
        ax.axhline(math.degrees(PAPER_LOWER_LIMITS[i]), color="r", ls="--", lw=0.8)
        ax.set_ylabel(f"θ{i + 1} [deg]")
        ax.grid(alpha=0.3)
    return _finish_joint_grid(fig, axes, "dashed: θ± (paper limits)", path)


def plot_joint_velocities(result: RizonResult, path: Path) -> Path:
    """Joint velocities [rad/s] with +-theta_dot (dashed) and d+-(theta) (dotted)."""
    fig, axes = _joint_grid(f"Joint velocities, {result.spec.label} (Fig. 3e)")
    t, vb = result.t, result.spec.velocity_bound
    for i in range(7):
        ax = axes[i]
        ax.plot(t, result.qd[:, i], lw=1.0)
        ax.axhline(vb, color="r", ls="--", lw=0.8)
        ax.axhline(-vb, color="r", ls="--", lw=0.8)
        ax.plot(t, result.d_upper[:, i], color="k", ls=":", lw=0.8)
        ax.plot(t, result.d_lower[:, i], color="k", ls=":", lw=0.8)
        ax.set_ylabel(f"θ̇{i + 1} [rad/s]")
        ax.grid(alpha=0.3)
    return _finish_joint_grid(fig, axes, "dashed: ±θ̇ bounds\ndotted: smoothed d±(θ)", path)


def plot_tracking_error(result: RizonResult, path: Path) -> Path:
    """Absolute flange tracking error per axis and its norm [m], log scale."""
    fig, ax = plt.subplots(figsize=(8, 4.5))
    diff = np.abs(result.ee - result.ee_des)
    for j, name in enumerate("xyz"):
        ax.semilogy(result.t, np.maximum(diff[:, j], _FLOOR), lw=0.8, label=f"|e_{name}|")
    ax.semilogy(result.t, np.maximum(result.tracking_error, _FLOOR), "k", lw=1.0, label="‖e‖")
    ax.axvline(result.spec.znn.t_c, color="gray", ls=":", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tracking error [m]")
    ax.set_title(f"Flange tracking error, {result.spec.label} (Fig. 3f)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="upper right", ncols=4, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_path_3d(result: RizonResult, path: Path) -> Path:
    """Desired (dashed) and executed (solid) flange paths in the base frame [m]."""
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*result.ee_des.T, "r--", lw=1.5, label="desired w_d")
    ax.plot(*result.ee.T, "b", lw=0.8, label="executed w")
    ax.scatter(*result.ee_des[0], color="k", s=12, label="start")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(f"Flange path, {result.spec.label}")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_run(result: RizonResult, out: Path) -> list[Path]:
    """The four single-run figures in ``out``; returns their paths."""
    return [
        plot_joint_angles(result, out / "joint_angles.png"),
        plot_joint_velocities(result, out / "joint_velocities.png"),
        plot_tracking_error(result, out / "tracking_error.png"),
        plot_path_3d(result, out / "path_3d.png"),
    ]


def _comparison(
    results: Sequence[RizonResult], values, ylabel: str, title: str, path: Path
) -> Path:
    fig, ax = plt.subplots(figsize=(9, 5))
    for res in results:
        ax.semilogy(res.t, np.maximum(values(res), _FLOOR), lw=0.8, label=res.spec.label)
    if results:
        ax.axvline(results[0].spec.znn.t_c, color="gray", ls=":", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncols=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_residual_comparison(results: Sequence[RizonResult], path: Path) -> Path:
    """Fig. 3(g): ||epsilon(t)||_2 of every run, log scale."""
    title = "Residual errors of the neural models (Fig. 3g)"
    return _comparison(results, lambda r: r.residual, "‖ε(t)‖₂", title, path)


def plot_tracking_comparison(results: Sequence[RizonResult], path: Path) -> Path:
    """||w - w_d|| [m] of every run, log scale."""
    title = "Flange tracking error of the neural models"
    return _comparison(results, lambda r: r.tracking_error, "tracking error [m]", title, path)
