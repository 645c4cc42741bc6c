# SPDX-License-Identifier: Apache-2.0
"""Figures for the section 4.1 experiment: equivalents of the paper's Figs. 1 and 2 (PNG)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from .tvqp import RunResult

_FLOOR = 1e-17  # log-scale floor for exact zeros


def _legend(result: RunResult) -> str:
    spec = result.spec
    name = (
        f"PTC-NT-FOZNN α={spec.znn.alpha:g}"
        if spec.znn.scheme == "ptc"
        else f"[{spec.znn.scheme[3:]}]"
    )
    return name + (" + noise observer" if spec.znn.noise_observer_gain > 0 else "")


def _style(result: RunResult) -> dict:
    if result.spec.znn.noise_observer_gain > 0:
        return {"lw": 1.2, "ls": ":", "color": "k"}
    return {
        "lw": 1.6 if result.spec.znn.scheme == "ptc" else 1.0,
        "ls": "-" if result.spec.znn.scheme == "ptc" else "--",
    }


def plot_states(results: Sequence[RunResult], path: Path, title: str) -> Path:
    """Fig. 1: y_1, y_2 with the reference, and |y_i* - y_i| on a log scale."""
    fig, axes = plt.subplots(2, 2, figsize=(12, 8), sharex=True)
    ref = results[0]
    for i in range(2):
        axes[0, i].plot(ref.t, ref.y_ref[:, i], "k", lw=2.5, alpha=0.35, label="QP reference y*")
        for res in results:
            axes[0, i].plot(res.t, res.y[:, i], label=_legend(res), **_style(res))
            err = np.maximum(np.abs(res.y[:, i] - res.y_ref[:, i]), _FLOOR)
            axes[1, i].semilogy(res.t, err, label=_legend(res), **_style(res))
        axes[0, i].set_ylabel(f"y_{i + 1}")
        axes[1, i].set_ylabel(f"|y*_{i + 1} − y_{i + 1}|")
        axes[1, i].set_xlabel("t [s]")
        axes[1, i].set_ylim(1e-10, 10)
        for ax in axes[:, i]:
            ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize=7, ncol=2)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_residuals(
    groups: Sequence[tuple[str, Sequence[RunResult]]], path: Path, title: str
) -> Path:
    """Fig. 2: ||epsilon(t)||_2 on a log scale, one panel per noise condition."""
    cols = 2
    rows = (len(groups) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(12, 4 * rows), sharex=True, squeeze=False)
    for ax, (name, results) in zip(axes.flat, groups, strict=False):
        for res in results:
            ax.semilogy(res.t, np.maximum(res.residual, _FLOOR), label=_legend(res), **_style(res))
        ax.axvline(results[0].spec.znn.t_c, color="grey", lw=0.8, ls=":")
        ax.set_title(f"noise: {name}")
        ax.set_ylabel("‖ε(t)‖₂")
        ax.set_xlabel("t [s]")
        ax.set_ylim(1e-17, 1e2)
        ax.grid(True, which="both", alpha=0.3)
    for ax in list(axes.flat)[len(groups) :]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=7, ncol=2)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_single(result: RunResult, path: Path) -> Path:
    """One run: states with the reference, |y - y*|_inf and ||epsilon|| on log scales."""
    fig, axes = plt.subplots(3, 1, figsize=(10, 9), sharex=True)
    for i in range(result.y.shape[1]):
        axes[0].plot(result.t, result.y_ref[:, i], "k", lw=2.5, alpha=0.3)
        axes[0].plot(result.t, result.y[:, i], lw=1.2, label=f"y_{i + 1}")
    axes[0].set_ylabel("y (grey: y*)")
    axes[0].legend()
    err = np.maximum(np.abs(result.y - result.y_ref).max(axis=1), _FLOOR)
    axes[1].semilogy(result.t, err)
    axes[1].set_ylabel("|y − y*|∞")
    axes[2].semilogy(result.t, np.maximum(result.residual, _FLOOR))
    axes[2].set_ylabel("‖ε‖₂")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.axvline(result.spec.znn.t_c, color="grey", lw=0.8, ls=":")
        ax.grid(True, which="both", alpha=0.3)
    fig.suptitle(f"{result.spec.label} ({result.summary.get('mode', '')})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
