# SPDX-License-Identifier: Apache-2.0
"""Closed-loop cyclic motion planning of the Flexiv Rizon 4 (paper section 4.2, Fig. 3).

The paper's simulation without CoppeliaSim: a pure kinematic plant

    theta_{k+1} = theta_k + h theta_dot_cmd,k                          (h = 1 / rate [s])

driven by the planner's own tick (:meth:`foznn_planner.core.planner.Planner.step`, the one robot
tick of the package: the FOZNN on the cyclic-motion TVQP of eq. 21) on the shared plant
:class:`foznn_planner.core.plant.KinematicPlant`.  Tick k: the command y_k computed at the
previous tick is applied over [t_k, t_k+1]; the problem receives the measurement theta_k and the
command, and the solver steps to t_k+1 with the data at the predicted theta_k + h y_k (exact for
this plant), producing the command for the next interval.

Paper settings (defaults): t_c = 0.1 s, gamma = 2, r = kappa = 0.5 (section 4.1 values), zeta =
5 x the bound on ||delta||_2 (5 sqrt(24) c, our reading of the paper's rule, see
``ZNNSettings.solver_config``), noise ``paper-robot`` (sin t + cos t + white |n| <= 2, per
component c = 3.41), bounds +-0.65 rad/s, mu = 1, the paper's joint-angle limits, clover
iota = 0.10 m, T = 10 s, from the ROS initial pose
q = [0, -40, 0, 90, 0, 40, 0] deg.  Not in the paper (documented choices): the task gain k of
b = w_d_dot + k (w_d - w) (default :data:`DEFAULT_TASK_GAIN`), the smoothing kappa1 = kappa2 = 0.9.

Initial state: ``init="reference"`` (default) starts from the QP reference z*(0) (DAQP).  The
paths start at rest at the initial pose, so z*(0) = 0 (y = 0, zero multipliers) up to the FB
perturbation: both documented choices coincide here; ``init="zero"`` starts from exactly 0.

Time scaling (``--time-scaling``, :attr:`RizonSpec.time_scaling`): the planner solves the
time-scaled problem (:mod:`~..core.time_scaling`) instead of eq. 21: the path advances by a phase
s whose rate s_dot in [0, 1] is a variable of the TVQP, so a path faster than the joint limits
allow slows down and the flange stays on the curve.  One cycle is then the whole curve, however
long it takes (up to ``max_stretch`` x the path duration, a safety cap).  Without the flag the
run is eq. 21 as in the paper (Fig. 3), unchanged.

A run that diverges (flange error above :data:`DIVERGENCE_THRESHOLD`, non-finite values) or, with
time scaling, does not cover the curve within the cap prints a warning and the command exits
with :data:`EXIT_DIVERGED` (3).

Outputs of one run (``DIR``): ``trajectory.csv``, ``summary.json`` and the figures of Fig. 3(d)-(f)
plus the 3-D path (:mod:`.rizon_plots`).  ``--all`` runs PTC (alpha 0.5 and 1.0) and the six
comparison schemes under the same noise on all cores: ``runs/<label>.csv``, ``residuals.png``
(Fig. 3g), ``tracking_errors.png``, ``summary.json`` and ``summary.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..core.config import (
    LimitsConfig,
    PathConfig,
    PlannerConfig,
    SafetyConfig,
    TaskConfig,
    ZNNSettings,
)
from ..core.cyclic_motion import DEFAULT_MU, DEFAULT_TASK_GAIN, CyclicMotionTVQP
from ..core.joint_bounds import DEFAULT_KAPPA, PAPER_LOWER_LIMITS, PAPER_UPPER_LIMITS
from ..core.kinematics import ROS_INITIAL_POSE, ROS_INITIAL_POSE_DEG, ArmKinematics
from ..core.noise import NOISE_SPECS
from ..core.paths import PATH_KINDS, DesiredPath
from ..core.planner import Planner
from ..core.plant import KinematicPlant
from ..core.problem import Array
from ..core.robot import RIZON4
from ..core.solver import SolverConfig
from ..core.status import Status
from ..core.targets import read_stream_csv
from .curve import curve_distance
from .options import add_znn_arguments, znn_from_args
from .output import run_logged, write_columns, write_summaries
from .stream import StreamFeeder, StreamLog, stream_summary

__all__ = [
    "ALL_RUNS",
    "DIVERGENCE_THRESHOLD",
    "EXIT_DIVERGED",
    "PATH_KINDS",
    "ROS_INITIAL_POSE_DEG",
    "RizonResult",
    "RizonSpec",
    "add_arguments",
    "all_specs",
    "build_problem",
    "main",
    "run_all",
    "run_from_args",
    "run_rizon",
    "spec_from_args",
    "summarise",
    "write_summary_table",
    "write_trajectory_csv",
]

INIT_KINDS = ("reference", "zero")
#: The seven runs of Fig. 3(g): (scheme, alpha); alpha only matters for PTC.
ALL_RUNS: tuple[tuple[str, float], ...] = (
    ("ptc", 0.5),
    ("ptc", 1.0),
    ("ref11", 1.0),
    ("ref18", 1.0),
    ("ref19", 1.0),
    ("ref20", 1.0),
    ("ref38", 1.0),
    ("ref39", 1.0),
)
#: A run whose flange error exceeds this [m] (or is not finite) counts as diverged.
DIVERGENCE_THRESHOLD = 0.05
#: Exit code of ``foznn-experiment rizon`` when a run diverged or did not cover its path.
EXIT_DIVERGED = 3
#: The summary's ``time_scaled_s`` counts the ticks with s_dot below this (slowed by more than
#: 1 %; the paper's noise alone moves s_dot by up to h |delta_i| ~ 3e-3 below 1 at 1 kHz).
SLOWED_RATE = 0.99


@dataclass(frozen=True)
class RizonSpec:
    """One closed-loop run.

    znn: the design formula and its parameters (:class:`~..core.config.ZNNSettings`; zeta
    ``None`` = 5 x the bound on ||delta||_2, our reading of the paper's rule); noise: spec of
    :func:`parse_noise`;
    rate: solver and plant rate [Hz]; cycles: path periods to run; path: ``clover`` |
    ``circle`` | ``p2p``; size: clover iota, circle radius or (p2p without ``p2p_goal``) the
    distance along +x [m]; period: path period / p2p move time [s]; tilt: path plane tilt about
    x [rad]; p2p_goal: absolute p2p goal [m] (3,); task_gain: k [1/s]; mu [1/s]; start_pose:
    theta0 [rad] (7,); velocity_bound: symmetric joint-velocity bound [rad/s]; bound_kappa:
    kappa1 = kappa2 of the smoothing; init: ``reference`` | ``zero``; duration: overrides
    cycles x period [s]; guard: the planner's command guard ``smoothed`` (clip the applied
    command to d-(theta) <= y <= d+(theta)) when True, ``none`` (the network's y unchanged, the
    paper's model) when False; stream: with path ``stream``, the recorded target stream (CSV,
    :mod:`.stream`) replayed through the planner's target slot (``path_kind: target``);
    task: ``position`` (eq. 21) | ``pose``; stream_settle: samples before it [s] are not
    'steady' in the stream's figures of merit; time_scaling: the time-scaled problem instead
    of eq. 21 (the run lasts until the path is covered, at most ``max_stretch`` x the path
    duration);
    plant_pose: the arm's initial joint angles [rad] (7,) when they differ from start_pose
    (the planner then starts from the configured start pose: the flange is first pulled onto
    the path, so z(0) is away from the QP solution and the schemes' transients show).
    :meth:`planner_config` is the one configuration the run's :class:`~..core.planner.Planner`
    gets.
    """

    znn: ZNNSettings = field(default_factory=lambda: ZNNSettings(zeta=None))
    noise: str = "paper-robot"
    rate: float = 1000.0
    cycles: int = 1
    path: str = "clover"
    size: float = 0.10
    period: float = 10.0
    tilt: float = math.pi / 6
    p2p_goal: tuple[float, float, float] | None = None
    task_gain: float = DEFAULT_TASK_GAIN
    mu: float = DEFAULT_MU
    start_pose: tuple[float, ...] = ROS_INITIAL_POSE
    velocity_bound: float = RIZON4.paper_velocity_bound
    bound_kappa: float = DEFAULT_KAPPA
    init: str = "reference"
    duration: float | None = None
    guard: bool = True
    stream: str | None = None
    task: str = "position"
    stream_settle: float = 1.0
    time_scaling: bool = False
    max_stretch: float = 10.0
    plant_pose: tuple[float, ...] | None = None

    @property
    def label(self) -> str:
        """Short name for files and legends, e.g. ``ptc-a0.5_paper-robot``."""
        z = self.znn
        name = f"ptc-a{z.alpha:g}" if z.scheme == "ptc" else z.scheme
        extra = f"-obs{z.noise_observer_gain:g}" if z.noise_observer_gain > 0 else ""
        extra += "-ts" if self.time_scaling else ""
        return f"{name}_{self.noise.replace(':', '')}{extra}"

    @property
    def total_duration(self) -> float:
        """Simulated time [s]: ``duration`` or cycles x period."""
        return self.duration if self.duration is not None else self.cycles * self.period

    @property
    def steps(self) -> int:
        """Number of solver steps (the nominal ones: with time scaling the run may take up to
        ``max_stretch`` times as many, until the path is covered)."""
        return max(1, round(self.total_duration * self.rate))

    @property
    def open_ended(self) -> bool:
        """True when the run lasts until the planner finishes the path (time scaling, no
        ``duration``), at most :attr:`max_steps`."""
        return self.time_scaling and self.duration is None

    @property
    def max_steps(self) -> int:
        """The cap on the solver steps: ``steps`` or, open-ended, max_stretch x steps."""
        return round(self.max_stretch * self.steps) if self.open_ended else self.steps

    def planner_config(self) -> PlannerConfig:
        """The planner's configuration of this run (ValueError naming a bad setting): the
        measured kinematic state as feedback (no latency on this plant), no tracking fault
        (a diverging run is reported, not stopped), the path repeated when ``duration`` asks
        for more than ``cycles``."""
        vb = float(self.velocity_bound)
        return PlannerConfig(
            znn=self.znn,
            task=TaskConfig(
                mu=self.mu,
                task_gain=self.task_gain,
                feedback="measured",
                latency_compensation=False,
                kind=self.task,
                time_scaling=self.time_scaling,
            ),
            path=PathConfig(
                kind="target" if self.path == "stream" else self.path,
                size=self.size,
                period=self.period,
                tilt_deg=math.degrees(self.tilt),
                cycles=self.cycles if self.duration is None else 0,
                goal=self.p2p_goal,
                start_from="measured" if self.plant_pose is None else "configured",
                start_pose=self.start_pose,
            ),
            limits=LimitsConfig(
                velocity_lower=(-vb,) * 7,
                velocity_upper=(vb,) * 7,
                bound_kappa=self.bound_kappa,
                command_guard="smoothed" if self.guard else "none",
            ),
            safety=SafetyConfig(state_timeout=1.0, max_tracking_error=0.0),
            rate=self.rate,
            noise=self.noise,
            init=self.init,
        )

    def validated(self) -> RizonSpec:
        """Return self after checking every field; raises ValueError naming the problem."""
        if isinstance(self.cycles, bool) or int(self.cycles) != self.cycles or self.cycles < 1:
            raise ValueError(f"cycles must be an integer >= 1, got {self.cycles}")
        if self.duration is not None and not (
            math.isfinite(self.duration) and self.duration > 0.0
        ):
            raise ValueError(f"duration [s] must be finite and > 0, got {self.duration}")
        if not (math.isfinite(self.max_stretch) and self.max_stretch >= 1.0):
            raise ValueError(f"max_stretch must be finite and >= 1, got {self.max_stretch}")
        if not (math.isfinite(self.velocity_bound) and self.velocity_bound > 0.0):
            raise ValueError(
                f"velocity bound [rad/s] must be finite and > 0, got {self.velocity_bound}"
            )
        if (self.path == "stream") != (self.stream is not None):
            raise ValueError("--path stream and --stream FILE go together")
        self.planner_config()  # every other setting, checked once by the config itself
        return self

    def solver_config(self) -> SolverConfig:
        """The solver configuration (zeta = 5 x the bound on ||delta||_2 unless given)."""
        return self.planner_config().solver_config()


@dataclass
class RizonResult:
    """Samples of one run at t_k = k h, k = 0..K-1.

    t (K,) [s]; q (K, 7) [rad] measured angles; qd (K, 7) [rad/s] command applied over
    [t_k, t_k+1]; ee, ee_des (K, 3) [m] flange and desired position; d_lower, d_upper (K, 7)
    [rad/s] smoothed bounds at q; residual (K,) ||epsilon(z_k, t_k)||_2; recovered (K,) bool;
    step_time (K-1,) [s] wall time of set_measurement + solver step; fallback_solves: least-
    squares solves; init_used: how z(0) was set; wall_time [s] of the whole loop;
    guard_activations: ticks where the command guard clipped y; guard_max_correction [rad/s];
    path_time (K,) [s]: the phase s_k of ee_des (= t_k without time scaling); path_rate (K,):
    s_dot applied over [t_k, t_k+1]; finished: the planner reached the end of the path;
    curve: the desired curve (one cycle) for the distance to it.
    """

    spec: RizonSpec
    t: Array
    q: Array
    qd: Array
    ee: Array
    ee_des: Array
    d_lower: Array
    d_upper: Array
    residual: Array
    recovered: Array
    step_time: Array
    fallback_solves: int
    init_used: str
    wall_time: float
    guard_activations: int = 0
    guard_max_correction: float = 0.0
    path_time: Array = field(default_factory=lambda: np.zeros(0))
    path_rate: Array = field(default_factory=lambda: np.zeros(0))
    finished: bool = False
    curve: DesiredPath | None = None
    summary: dict = field(default_factory=dict)

    @property
    def tracking_error(self) -> Array:
        """||w(q_k) - w_d(s_k)||_2 [m], (K,) (s_k = t_k without time scaling)."""
        return np.linalg.norm(self.ee - self.ee_des, axis=1)

    def curve_distance(self) -> Array:
        """Distance [m] (K,) from the flange to the nearest point of the densely sampled
        curve (:func:`.curve.curve_distance`), NaN without a curve."""
        if self.curve is None:
            return np.full(len(self.t), math.nan)
        return curve_distance(self.ee, self.curve)


def build_problem(
    spec: RizonSpec, kinematics: ArmKinematics | None = None
) -> tuple[CyclicMotionTVQP, DesiredPath]:
    """The cyclic-motion TVQP and the desired path of a spec (start pose, limits, path), as
    the run's planner builds them (for tests and the QP-per-tick benchmark entry)."""
    kin = kinematics or ArmKinematics()
    config = spec.planner_config()
    theta0 = np.asarray(spec.start_pose, dtype=float)
    path = config.path.make(kin.evaluate(theta0).position)
    problem = CyclicMotionTVQP.from_path(
        kin,
        path,
        theta0,
        bounds=config.limits.velocity_bounds(),
        mu=spec.mu,
        task_gain=spec.task_gain,
    )
    return problem, path


def run_rizon(spec: RizonSpec, progress: Callable[[float], None] | None = None) -> RizonResult:
    """Run the closed loop once (see the module docstring) and summarise it.

    The loop is the planner's own tick (:meth:`~..core.planner.Planner.step`) on the shared
    ideal kinematic plant (:class:`~..core.plant.KinematicPlant`): tick k at t_k gets theta_k
    and returns the command applied over [t_k, t_k+1].
    """
    spec = spec.validated()
    config = spec.planner_config()
    kin = ArmKinematics()
    planner = Planner(config, kin)
    plant = KinematicPlant(
        spec.start_pose if spec.plant_pose is None else spec.plant_pose, config.period
    )
    planner.start(plant.t, plant.theta)
    count = spec.max_steps + 1
    feeder = StreamFeeder(read_stream_csv(spec.stream)) if spec.stream is not None else None
    stream_log = StreamLog(count) if feeder is not None else None
    t = np.empty(count)
    q, qd = np.empty((count, 7)), np.empty((count, 7))
    ee, ee_des = np.empty((count, 3)), np.empty((count, 3))
    residual = np.empty(count)
    recovered = np.zeros(count, dtype=bool)
    step_time = np.empty(count - 1)
    path_time, path_rate = np.empty(count), np.empty(count)
    residual[0] = planner.residual
    guard_count, guard_max = 0, 0.0
    clock = time.perf_counter
    start = clock()
    every = max(1, round(spec.rate))
    used = count
    for k in range(count):
        t[k], q[k] = plant.t, plant.theta
        if feeder is not None:
            feeder.feed(planner.targets, plant.t)
        path_time[k] = planner.path_time
        out = planner.step(plant.t, plant.theta)
        path_rate[k] = out.status[Status.PATH_RATE]
        if stream_log is not None:
            rot = kin.flange_rotation(q[k]) if feeder.has_orientation else None
            v_d = planner.desired().velocity
            stream_log.record(k, feeder, t[k], out.flange_actual, rot, v_d, out.status)
        qd[k] = out.velocities
        ee[k], ee_des[k] = out.flange_actual, out.flange_desired
        if out.guard_correction > 0.0:
            guard_count += 1
            guard_max = max(guard_max, out.guard_correction)
        if k + 1 < count:
            step_time[k] = out.status[Status.STEP_TIME]
            residual[k + 1] = out.status[Status.RESIDUAL_NORM]
            recovered[k + 1] = out.status[Status.RECOVERED] > 0.0
            plant.step(out.velocities)
        if progress is not None and k > 0 and k % every == 0:
            progress(t[k])
        if spec.open_ended and out.reason == "finished":  # the whole curve: stop here
            used = k + 1
            break
    wall = clock() - start
    if used < count:
        t, q, qd, ee, ee_des = t[:used], q[:used], qd[:used], ee[:used], ee_des[:used]
        residual, recovered = residual[:used], recovered[:used]
        step_time, path_time, path_rate = step_time[: used - 1], path_time[:used], path_rate[:used]
        count = used
    bounds = config.limits.velocity_bounds()
    d_lower, d_upper = np.empty((count, 7)), np.empty((count, 7))
    for k in range(count):
        if np.isfinite(q[k]).all():
            b = bounds.evaluate(q[k])
            d_lower[k], d_upper[k] = b.lower, b.upper
        else:
            d_lower[k] = d_upper[k] = np.nan
    report = planner.solver_report
    result = RizonResult(
        spec,
        t,
        q,
        qd,
        ee,
        ee_des,
        d_lower,
        d_upper,
        residual,
        recovered,
        step_time,
        int(report.fallback_solves) if report is not None else 0,
        planner.init_used,
        wall,
        guard_count,
        guard_max,
        path_time,
        path_rate,
        planner.finished,
        None  # a live target stream has no built-in curve
        if config.path.kind == "target"
        else config.path.make(kin.evaluate(np.asarray(spec.start_pose)).position),
    )
    result.summary = summarise(result)
    if spec.task != "position":
        result.summary["task"] = spec.task
    if stream_log is not None:
        result.summary["stream"] = spec.stream
        result.summary.update(
            stream_summary(stream_log, feeder, t, ee, config.period, spec.stream_settle)
        )
    return result


def _finite_min(values: Array) -> float:
    return float(np.min(values)) if np.isfinite(values).all() else math.nan


def summarise(result: RizonResult) -> dict:
    """Figures of merit: flange error after t_c, limit margins, closure, timing, health."""
    spec = result.spec
    err = result.tracking_error
    after = result.t >= spec.znn.t_c - 1e-12
    finite = bool(
        np.isfinite(result.q).all()
        and np.isfinite(result.qd).all()
        and np.isfinite(result.residual).all()
    )
    low, high = PAPER_LOWER_LIMITS, PAPER_UPPER_LIMITS
    angle_margin = np.minimum(result.q - low, high - result.q)  # (K, 7) [rad]
    vb = spec.velocity_bound
    vel_margin = np.minimum(result.qd + vb, vb - result.qd)  # vs +-theta_dot bounds [rad/s]
    smooth_margin = np.minimum(result.qd - result.d_lower, result.d_upper - result.qd)
    k_ang = np.unravel_index(np.nanargmin(angle_margin), angle_margin.shape) if finite else (0, 0)
    k_vel = np.unravel_index(np.nanargmin(vel_margin), vel_margin.shape) if finite else (0, 0)
    cyclic = spec.path not in ("p2p", "stream") and spec.duration is None
    closure = float(np.max(np.abs(result.q[-1] - np.asarray(spec.start_pose)))) if cyclic else None
    max_err = float(np.max(err[after])) if finite else math.nan
    steps_us = 1e6 * result.step_time
    dist = result.curve_distance()
    # a stream has no curve (all NaN): no distance to it, and no nan-reduction warning
    has_curve = finite and bool(np.isfinite(dist[after]).any())
    nominal = spec.total_duration
    covered = bool(result.finished) if spec.open_ended else True
    moving = np.any(result.qd != 0.0, axis=1)
    frozen = _longest_frozen(result.qd, moving) / spec.rate
    # the ticks on the path (not the hold after its end)
    on_path = result.path_time < spec.planner_config().path.duration - 1e-9
    rate = result.path_rate[on_path]
    return {
        "label": spec.label,
        "scheme": spec.znn.scheme,
        "alpha": spec.znn.alpha if spec.znn.scheme == "ptc" else None,
        "noise": spec.noise,
        "rate_hz": spec.rate,
        "path": spec.path,
        "duration_s": spec.total_duration,
        "task_gain": spec.task_gain,
        "mu": spec.mu,
        "noise_observer_gain": spec.znn.noise_observer_gain,
        "zeta": spec.solver_config().params.zeta,
        "init": result.init_used,
        "max_tracking_error_after_tc_m": max_err,
        "rms_tracking_error_after_tc_m": (
            float(np.sqrt(np.mean(err[after] ** 2))) if finite else math.nan
        ),
        "max_tracking_error_m": float(np.max(err)) if finite else math.nan,
        "median_residual_after_tc": float(np.median(result.residual[after])),
        "max_residual_after_tc": float(np.max(result.residual[after])),
        "min_angle_margin_rad": _finite_min(angle_margin),
        "min_angle_margin_joint": int(k_ang[1]) + 1,
        "min_angle_margin_t_s": float(result.t[k_ang[0]]),
        "min_velocity_margin_rad_s": _finite_min(vel_margin),
        "min_velocity_margin_joint": int(k_vel[1]) + 1,
        "min_smoothed_bound_margin_rad_s": _finite_min(smooth_margin),
        "max_abs_joint_velocity_rad_s": float(np.max(np.abs(result.qd))) if finite else math.nan,
        "cycle_closure_inf_rad": closure,
        "nan": not finite,
        "diverged": (not finite) or max_err > DIVERGENCE_THRESHOLD or not covered,
        "recoveries": int(result.recovered.sum()),
        "guard": spec.guard,
        "guard_activations": result.guard_activations,
        "guard_max_correction_rad_s": result.guard_max_correction,
        "fallback_solves": result.fallback_solves,
        "wall_time_s": result.wall_time,
        "step_time_median_us": float(np.median(steps_us)),
        "step_time_p99_us": float(np.percentile(steps_us, 99)),
        # issue 12: time scaling, the distance to the curve, a frozen command
        "time_scaling": spec.time_scaling,
        "path_covered": covered,
        "run_time_s": float(result.t[-1]),
        "duration_stretch": (
            float(result.t[-1] / nominal) if spec.open_ended and covered else None
        ),
        "min_path_rate": float(np.min(rate)) if len(rate) else None,
        "time_scaled_s": float(np.count_nonzero(rate < SLOWED_RATE) / spec.rate),
        "max_curve_distance_after_tc_m": (
            float(np.nanmax(dist[after])) if has_curve else math.nan
        ),
        "rms_curve_distance_after_tc_m": (
            float(np.sqrt(np.nanmean(dist[after] ** 2))) if has_curve else math.nan
        ),
        "end_distance_to_start_m": float(np.linalg.norm(result.ee[-1] - result.ee[0])),
        "longest_frozen_command_s": frozen,
    }


def _longest_frozen(qd: Array, moving: Array) -> int:
    """Longest run of consecutive ticks with the same non-zero command (ticks): the network
    stuck (failed re-initialisations keep z) rather than following a changing problem."""
    same = np.all(qd[1:] == qd[:-1], axis=1) & moving[1:]
    best = run = 0
    for flag in same:
        run = run + 1 if flag else 0
        best = max(best, run)
    return best + 1 if best else 0


def write_trajectory_csv(result: RizonResult, path: Path) -> None:
    """CSV: t, q_1..q_7, qd_1..qd_7, ee_x.._z, ee_des_x.._z, tracking_error, residual_norm,
    recovered, path_time, path_rate (SI units: s, rad, rad/s, m; path_rate is s_dot, 1)."""
    axes = ("x", "y", "z")
    write_columns(
        path,
        [
            (["t"], result.t, ".6f"),
            ([f"q_{i}" for i in range(1, 8)], result.q, ".12e"),
            ([f"qd_{i}" for i in range(1, 8)], result.qd, ".12e"),
            ([f"ee_{a}" for a in axes], result.ee, ".12e"),
            ([f"ee_des_{a}" for a in axes], result.ee_des, ".12e"),
            (["tracking_error"], result.tracking_error, ".6e"),
            (["residual_norm"], result.residual, ".6e"),
            (["recovered"], result.recovered, "d"),
            (["path_time"], result.path_time, ".9f"),
            (["path_rate"], result.path_rate, ".9e"),
        ],
    )


def _json_default(value: object) -> object:
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def write_single(result: RizonResult, out: Path, plots: bool = True) -> list[Path]:
    """trajectory.csv, summary.json (summary + spec) and, with ``plots``, the four figures."""
    out.mkdir(parents=True, exist_ok=True)
    csv_path, json_path = out / "trajectory.csv", out / "summary.json"
    write_trajectory_csv(result, csv_path)
    payload = {"summary": result.summary, "spec": asdict(result.spec)}
    json_path.write_text(json.dumps(payload, indent=2, default=_json_default) + "\n")
    written = [csv_path, json_path]
    if plots:
        from .rizon_plots import plot_run

        written += plot_run(result, out)
    return written


# ---------------------------------------------------------------------------- comparison
def all_specs(base: RizonSpec) -> list[RizonSpec]:
    """The Fig. 3(g) runs: PTC at alpha 0.5 and 1.0 and the six comparison schemes."""
    return [replace(base, znn=replace(base.znn, scheme=s, alpha=a)) for s, a in ALL_RUNS]


def run_all(
    specs: Sequence[RizonSpec],
    out: Path,
    jobs: int | None = None,
    plots: bool = True,
    log: Callable[[str], None] = print,
) -> list[RizonResult]:
    """Run specs on ``jobs`` processes (default: all cores); one CSV per run, the residual
    comparison figure and the summary table (markdown + JSON)."""
    out.mkdir(parents=True, exist_ok=True)

    def describe(res: RizonResult) -> str:
        s = res.summary
        return (
            f"max err {s[_ERR]:.2e} m, median residual {s['median_residual_after_tc']:.2e},"
            f" recoveries {s['recoveries']}"
        )

    results = run_logged(run_rizon, specs, out, jobs, write_trajectory_csv, describe, log)
    write_summary_table(results, out)
    if plots:
        from .rizon_plots import plot_residual_comparison, plot_tracking_comparison

        plot_residual_comparison(results, out / "residuals.png")
        plot_tracking_comparison(results, out / "tracking_errors.png")
    return results


_ERR = "max_tracking_error_after_tc_m"
_TABLE = (
    ("label", "run"),
    (_ERR, "max err > t_c [m]"),
    ("rms_tracking_error_after_tc_m", "RMS err > t_c [m]"),
    ("median_residual_after_tc", "median ‖ε‖ > t_c"),
    ("max_residual_after_tc", "max ‖ε‖ > t_c"),
    ("min_angle_margin_rad", "angle margin [rad]"),
    ("min_velocity_margin_rad_s", "vel. margin [rad/s]"),
    ("cycle_closure_inf_rad", "closure [rad]"),
    ("recoveries", "QP re-inits"),
    ("guard_activations", "guard clips"),
    ("nan", "NaN"),
    ("diverged", "diverged"),
    ("step_time_median_us", "step median [µs]"),
)


def write_summary_table(results: Sequence[RizonResult], out: Path) -> tuple[Path, Path]:
    """summary.json (list of summaries) and summary.md (one row per run)."""
    return write_summaries([r.summary for r in results], out, _TABLE, _cell)


def _cell(key: str, v: Any) -> str:
    if isinstance(v, bool) or v is None or isinstance(v, (int, str)):
        return str(v)
    return f"{v:.0f}" if key.startswith("step_time") else f"{v:.2e}"


# ---------------------------------------------------------------------------- CLI
def _floats(text: str, count: int, what: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.replace(",", " ").split())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{what}: expected {count} numbers, got {text!r}"
        ) from None
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{what}: expected {count} finite numbers, got {text!r}")
    return values


def _pose_deg(text: str) -> tuple[float, ...]:
    return _floats(text, 7, "start pose [deg]")


def _point_m(text: str) -> tuple[float, ...]:
    return _floats(text, 3, "p2p goal [m]")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``foznn-experiment rizon`` options to ``parser``."""
    d = RizonSpec()
    z = d.znn
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument(
        "--all",
        action="store_true",
        help="run PTC (alpha 0.5, 1.0) and the six comparison schemes",
    )
    add_znn_arguments(parser, z)
    parser.add_argument(
        "--noise",
        default=d.noise,
        help=f"noise spec: {', '.join(NOISE_SPECS)} (default %(default)s)",
    )
    numbers = (  # flag, default, meaning (all floats)
        ("--rate", d.rate, "loop rate [Hz]"),
        ("--path-size", d.size, "clover iota / circle radius / p2p distance along +x [m]"),
        ("--period", d.period, "path period or p2p move time [s]"),
        ("--tilt-deg", math.degrees(d.tilt), "path plane tilt about x [deg]"),
        ("--mu", d.mu, "psi weight mu (paper 1)"),
        ("--velocity-bound", d.velocity_bound, "joint-velocity bound [rad/s]"),
    )
    for flag, default, meaning in numbers:
        parser.add_argument(flag, type=float, default=default, help=meaning)
    parser.add_argument("--cycles", type=int, default=d.cycles, help="path cycles to run")
    parser.add_argument(
        "--duration", type=float, default=None, help="simulated time [s] (default cycles x period)"
    )
    parser.add_argument("--path", default=d.path, choices=(*PATH_KINDS, "stream"))
    parser.add_argument(
        "--stream",
        default=None,
        help="with --path stream: the recorded target stream, CSV t,x,y,z[,qx,qy,qz,qw] "
        "(t = 0 at the start; base frame); the run lasts until its last row unless --duration",
    )
    parser.add_argument(
        "--task", default=d.task, choices=("position", "pose"), help="flange position or pose"
    )
    parser.add_argument(
        "--p2p-goal", type=_point_m, default=None, help="absolute p2p goal 'x,y,z' [m]"
    )
    parser.add_argument(
        "--k", "--task-gain", dest="task_gain", type=float, default=d.task_gain,
        help="task feedback gain k of w_dot = w_d_dot + k (w_d - w) [1/s]",
    )  # fmt: skip
    parser.add_argument(
        "--start-pose", type=_pose_deg, default=ROS_INITIAL_POSE_DEG,
        help="theta0, 7 joint angles 'q1,...,q7' [deg]",
    )  # fmt: skip
    parser.add_argument(
        "--init", default=d.init, choices=INIT_KINDS, help="initial z: QP reference or zeros"
    )
    parser.add_argument(
        "--plant-pose", type=_pose_deg, default=None,
        help="the arm's initial joint angles 'q1,...,q7' [deg] when not at the start pose "
        "(the flange is first pulled onto the path: a transient the schemes differ in)",
    )  # fmt: skip
    parser.add_argument(
        "--no-guard",
        action="store_true",
        help="apply the network's y unclipped (default: clip to d-(q) <= y <= "
        "d+(q), as the planner node does)",
    )
    parser.add_argument(
        "--time-scaling",
        action="store_true",
        help="slow the path down to the joint limits (the time-scaled TVQP: the path rate "
        "s_dot in [0, 1] is a variable; one cycle = the whole curve); default: eq. 21",
    )
    parser.add_argument(
        "--max-stretch",
        type=float,
        default=d.max_stretch,
        help="with --time-scaling: stop after this many times the path duration (safety cap)",
    )
    parser.add_argument("--jobs", type=int, default=None, help="processes for --all")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    parser.add_argument("--quiet", action="store_true", help="no progress output")


def spec_from_args(args: argparse.Namespace) -> RizonSpec:
    """The validated spec an argument namespace describes (ValueError on bad values)."""
    spec = RizonSpec(
        znn=znn_from_args(args),
        noise=args.noise,
        rate=args.rate,
        cycles=args.cycles,
        path=args.path,
        size=args.path_size,
        period=args.period,
        tilt=math.radians(args.tilt_deg),
        p2p_goal=tuple(args.p2p_goal) if args.p2p_goal is not None else None,
        task_gain=args.task_gain,
        mu=args.mu,
        start_pose=tuple(math.radians(v) for v in args.start_pose),
        velocity_bound=args.velocity_bound,
        init=args.init,
        duration=args.duration,
        guard=not args.no_guard,
        stream=args.stream,
        task=args.task,
        time_scaling=args.time_scaling,
        max_stretch=args.max_stretch,
        plant_pose=(
            tuple(math.radians(v) for v in args.plant_pose)
            if args.plant_pose is not None
            else None
        ),
    )
    if spec.stream is not None and spec.duration is None:
        spec = replace(spec, duration=StreamFeeder(read_stream_csv(spec.stream)).end_time)
    return spec.validated()


def _warn_diverged(summaries: Sequence[dict]) -> int:
    """Print a warning for every diverged run (stderr); EXIT_DIVERGED if any, else 0."""
    bad = [s for s in summaries if s["diverged"]]
    for s in bad:
        why = (
            "did not cover the path within the cap"
            if not s["path_covered"]
            else f"max flange error {s[_ERR]:.3g} m > {DIVERGENCE_THRESHOLD:g} m"
        )
        hint = "" if s["time_scaling"] else "; a path too fast for the limits needs --time-scaling"
        print(
            f"foznn-experiment rizon: warning: {s['label']} diverged: {why}{hint}", file=sys.stderr
        )
    return EXIT_DIVERGED if bad else 0


def run_from_args(args: argparse.Namespace) -> int:
    """Run what ``args`` ask for; 0 on success, 2 on invalid arguments, EXIT_DIVERGED (3) when
    a run diverged (a warning on stderr; the outputs are still written)."""
    try:
        spec = spec_from_args(args)
        if args.jobs is not None and args.jobs < 1:
            raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
        args.out.mkdir(parents=True, exist_ok=True)
    except (ValueError, OSError) as err:
        print(f"foznn-experiment rizon: error: {err}", file=sys.stderr)
        return 2

    def log(msg: str) -> None:
        if not args.quiet:
            print(msg, flush=True)

    plots = not args.no_plots
    if args.all:
        specs = all_specs(spec)
        log(
            f"rizon --all: {len(specs)} runs of {spec.total_duration:g} s at {spec.rate:g} Hz, "
            f"noise {spec.noise}, on {args.jobs or os.cpu_count()} processes"
        )
        results = run_all(specs, args.out, args.jobs, plots, log)
        log(f"wrote {args.out / 'summary.md'}")
        log((args.out / "summary.md").read_text())
        return _warn_diverged([r.summary for r in results])

    def progress(t: float) -> None:
        if not args.quiet:
            print(
                f"  {spec.label}: t = {t:.1f} / {spec.total_duration:g} s",
                file=sys.stderr,
                flush=True,
            )

    result = run_rizon(spec, progress)
    write_single(result, args.out, plots)
    s = result.summary
    closure = s["cycle_closure_inf_rad"]
    log(
        f"{spec.label}: max err after t_c {s[_ERR]:.3e} m, RMS "
        f"{s['rms_tracking_error_after_tc_m']:.3e} m; margins angle "
        f"{s['min_angle_margin_rad']:.3e} rad, velocity {s['min_velocity_margin_rad_s']:.3e} "
        f"rad/s; closure {'n/a' if closure is None else f'{closure:.3e} rad'}; recoveries "
        f"{s['recoveries']}; guard clips {s['guard_activations']} (max "
        f"{s['guard_max_correction_rad_s']:.1e} rad/s); step median "
        f"{s['step_time_median_us']:.0f} us, p99 "
        f"{s['step_time_p99_us']:.0f} us; wrote {args.out}"
    )
    if spec.time_scaling:
        stretch = s["duration_stretch"]
        log(
            f"{spec.label}: time scaling: run {s['run_time_s']:.3f} s for a "
            f"{spec.total_duration:g} s path (stretch "
            f"{'n/a' if stretch is None else f'{stretch:.4f}'}), min s_dot "
            f"{s['min_path_rate']:.3f}, slowed for {s['time_scaled_s']:.3f} s; max distance "
            f"to the curve after t_c {s['max_curve_distance_after_tc_m']:.3e} m"
        )
    return _warn_diverged([s])


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m foznn_planner.experiments.rizon ...``."""
    parser = argparse.ArgumentParser(
        prog="foznn-experiment rizon", description=__doc__.split("\n")[0]
    )
    add_arguments(parser)
    return run_from_args(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
