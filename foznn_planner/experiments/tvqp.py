# SPDX-License-Identifier: Apache-2.0
"""The paper's illustrative TVQP experiment (section 4.1, Figs. 1-2) and its comparison grid."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ..core.config import ZNNSettings
from ..core.examples import PaperExample
from ..core.noise import parse_noise
from ..core.problem import Array
from ..core.reference import solve_qp
from ..core.schemes import scheme_names
from ..core.solver import SolverConfig, ZNNSolver, integrate_offline
from .output import run_logged, write_columns, write_summaries

__all__ = [
    "ERROR_THRESHOLD",
    "RunResult",
    "RunSpec",
    "comparison_grid",
    "run_comparison",
    "run_tvqp",
    "summarise",
    "write_trajectory_csv",
]

ERROR_THRESHOLD = 1e-3  # |y - y*|_inf above this counts as "off" in the summaries
PAPER_ALPHAS = (1.0, 0.75, 0.5, 0.25)
PAPER_NOISES = ("none", "sine:0.1", "constant:0.5", "sine:1")
_DIM = PaperExample.n + PaperExample.m + PaperExample.l  # N = 7: the noise vector's dimension


@dataclass(frozen=True)
class RunSpec:
    """One run: the design formula and its parameters (``znn``; section 4.1 defaults t_c = 1 s,
    zeta ``None`` = 5 x the bound on ||delta||_2 (5 sqrt(7) c); noise_observer_gain > 0 enables the
    non-paper noise observer), noise spec, fixed-step rate [Hz] or offline, duration [s];
    offline_inner_step [s] is the epsilon-space step offline."""

    znn: ZNNSettings = field(default_factory=lambda: ZNNSettings(t_c=1.0, zeta=None))
    noise: str = "none"
    rate: float = 1000.0
    offline: bool = False
    duration: float = 10.0
    offline_inner_step: float = 1e-5

    @property
    def label(self) -> str:
        """Short name for files and legends."""
        z = self.znn
        name = f"ptc-a{z.alpha:g}" if z.scheme == "ptc" else z.scheme
        noise = self.noise.replace(":", "")
        extra = "-obs" if z.noise_observer_gain > 0 else ""
        extra += "-euler" if z.discretisation == "euler" else ""
        return f"{name}_{noise}{extra}"

    def solver_config(self) -> SolverConfig:
        """The solver configuration this spec describes (zeta resolved)."""
        return self.znn.solver_config(parse_noise(self.noise).norm_bound(_DIM))


@dataclass
class RunResult:
    """Samples of one run: t (K,), y (K, n), y_ref (K, n), residual (K,), recovered (K,) bool."""

    spec: RunSpec
    t: Array
    y: Array
    y_ref: Array
    residual: Array
    recovered: Array
    wall_time: float
    summary: dict = field(default_factory=dict)


@lru_cache(maxsize=8)
def _reference(duration: float, sample_step: float) -> Array:
    problem = PaperExample()
    count = int(math.floor(duration / sample_step + 1e-9)) + 1
    return np.array([solve_qp(problem.data(k * sample_step)).y for k in range(count)])


def run_tvqp(spec: RunSpec, progress: Callable[[float], None] | None = None) -> RunResult:
    """Run the section 4.1 example once and compare with the QP reference at every sample."""
    if not (spec.duration > 0 and spec.rate > 0):
        raise ValueError("duration and rate must be > 0")
    problem = PaperExample()
    config = spec.solver_config()
    noise = parse_noise(spec.noise)
    h = 1.0 / spec.rate
    start = time.perf_counter()
    if spec.offline:
        off = integrate_offline(
            problem, config, noise, spec.duration, h, spec.offline_inner_step, progress=progress
        )
        t, y, residual, recovered = off.t, off.z[:, : problem.n], off.residual, off.recovered
    else:
        solver = ZNNSolver(problem, config, noise)
        count = int(math.floor(spec.duration / h + 1e-9)) + 1
        t = np.arange(count) * h
        y = np.empty((count, problem.n))
        residual = np.empty(count)
        recovered = np.zeros(count, dtype=bool)
        y[0], residual[0] = solver.y, solver.report.residual
        for k in range(1, count):
            report = solver.step(h)
            y[k], residual[k], recovered[k] = solver.y, report.residual, report.recovered
            if progress is not None and k % 2000 == 0:
                progress(t[k])
    wall = time.perf_counter() - start
    result = RunResult(
        spec, t, y, _reference(spec.duration, h)[: len(t)], residual, recovered, wall
    )
    result.summary = summarise(result)
    return result


def _longest_run(mask: Array) -> int:
    longest = current = 0
    for flag in mask:
        current = current + 1 if flag else 0
        longest = max(longest, current)
    return longest


def summarise(result: RunResult) -> dict:
    """Figures of merit after t_c: residual and |y - y*|_inf statistics, time off, NaN."""
    spec = result.spec
    t_c = spec.znn.t_c
    err = np.abs(result.y - result.y_ref).max(axis=1)
    after = result.t >= t_c - 1e-12
    i_tc = int(np.argmax(after))
    finite = bool(np.isfinite(result.y).all() and np.isfinite(result.residual).all())
    h = 1.0 / spec.rate
    off = err[after] > ERROR_THRESHOLD
    return {
        "label": spec.label,
        "scheme": spec.znn.scheme,
        "alpha": spec.znn.alpha if spec.znn.scheme == "ptc" else None,
        "noise": spec.noise,
        "mode": "offline" if spec.offline else f"fixed-step {spec.rate:g} Hz",
        "discretisation": "offline" if spec.offline else spec.znn.discretisation,
        "noise_observer_gain": spec.znn.noise_observer_gain,
        "residual_at_tc": float(result.residual[i_tc]),
        "median_residual_after_tc": float(np.median(result.residual[after])),
        "max_residual_after_tc": float(np.max(result.residual[after])),
        "median_abs_error_after_tc": float(np.median(err[after])),
        "max_abs_error_after_tc": float(np.max(err[after])),
        "fraction_error_above_1e-3": float(np.mean(off)),
        "longest_error_above_1e-3_s": _longest_run(off) * h,
        "recoveries": int(result.recovered.sum()),
        "all_finite": finite,
        "wall_time_s": result.wall_time,
    }


def write_trajectory_csv(result: RunResult, path: Path) -> None:
    """CSV with header t, y_1..y_n, ystar_1..ystar_n, abs_error, residual_norm, recovered."""
    n = result.y.shape[1]
    err = np.abs(result.y - result.y_ref).max(axis=1)
    write_columns(
        path,
        [
            (["t"], result.t, ".6f"),
            ([f"y_{i + 1}" for i in range(n)], result.y, ".12e"),
            ([f"ystar_{i + 1}" for i in range(n)], result.y_ref, ".12e"),
            (["abs_error"], err, ".6e"),
            (["residual_norm"], result.residual, ".6e"),
            (["recovered"], result.recovered, "d"),
        ],
    )


def comparison_grid(base: RunSpec, noises: Sequence[str] = PAPER_NOISES) -> list[RunSpec]:
    """The Figs. 1-2 grid: six comparison schemes and PTC at four alphas, per noise."""
    specs = []
    for noise in noises:
        for name in scheme_names():
            alphas = PAPER_ALPHAS if name == "ptc" else (1.0,)
            for alpha in alphas:
                specs.append(
                    replace(base, znn=replace(base.znn, scheme=name, alpha=alpha), noise=noise)
                )
    return specs


def _run_one(spec: RunSpec) -> RunResult:
    return run_tvqp(spec)


def run_comparison(
    specs: Sequence[RunSpec],
    out: Path,
    jobs: int | None = None,
    log: Callable[[str], None] = print,
) -> list[RunResult]:
    """Run specs on ``jobs`` processes (default: all cores), writing one CSV per run."""
    out.mkdir(parents=True, exist_ok=True)
    return run_logged(
        _run_one,
        specs,
        out,
        jobs,
        write_trajectory_csv,
        lambda r: f"max|y-y*| after t_c {r.summary['max_abs_error_after_tc']:.2e}",
        log,
    )


def write_summary(results: Sequence[RunResult], out: Path) -> tuple[Path, Path]:
    """summary.json (list of dicts) and summary.md (one table row per run)."""
    rows = [r.summary for r in results]
    cols = [
        ("label", "run"),
        ("residual_at_tc", "‖ε‖ at t_c"),
        ("median_residual_after_tc", "median ‖ε‖ > t_c"),
        ("max_residual_after_tc", "max ‖ε‖ > t_c"),
        ("median_abs_error_after_tc", "median |y−y*|"),
        ("max_abs_error_after_tc", "max |y−y*|"),
        ("fraction_error_above_1e-3", "time |y−y*|>1e-3"),
        ("recoveries", "QP re-inits"),
        ("all_finite", "finite"),
        ("wall_time_s", "wall [s]"),
    ]
    return write_summaries(rows, out, cols, _cell)


def _cell(key: str, v: Any) -> str:
    if isinstance(v, float) and not isinstance(v, bool):
        if key == "wall_time_s":
            return f"{v:.2f}"
        return f"{100 * v:.2f} %" if key.startswith("fraction") else f"{v:.2e}"
    return str(v)


def stderr_progress(label: str) -> Callable[[float], None]:
    """A progress callback printing the simulated time to stderr."""

    def report(t: float) -> None:
        print(f"  {label}: t = {t:.1f} s", file=sys.stderr, flush=True)

    return report
