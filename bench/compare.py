# SPDX-License-Identifier: Apache-2.0
"""Side-by-side benchmark of the FOZNN step against the differential-IK tools users would pick.

One command runs everything in one process, prints the tables and writes ``OUT/results.json``,
the figures ``OUT/*.png`` and the report ``OUT.md`` (``docs/benchmarks.md`` for the default
``--out docs/benchmarks``):

    python bench/compare.py --out docs/benchmarks

* Closed loop (:mod:`compare_entries`): the Rizon 4 URDF, the clover from the ROS initial pose,
  a fast circle whose joint velocities saturate the 0.65 rad/s bounds and a faster one that asks
  for more than the bounds allow, at 100, 500 and 1000 Hz, ideal kinematic plant, same task,
  same limits.  The entries are stepped *interleaved* in blocks of ticks (order rotated block by
  block), so a noisy machine slows all of them alike; a second pass interleaves tick by tick to
  show the cache sensitivity.  Garbage collection is off while timing (all entries alike).
* Target streams (``BenchConfig.streams``, at the highest rate): every entry follows the same
  recorded target stream through the planner's reference filter (the peers' frame targets are
  set each tick from the filtered desired pose, :class:`compare_entries.StreamReference`): a
  stream with 0.2 m jumps (position task) and a moving, rotating pose target (pose task, m = 6;
  the QP-per-tick baseline then solves the same pose QP).  ``--stream FILE`` adds a recorded
  stream of one's own (``--stream-task pose`` for its orientation).
* Scaling (:mod:`compare_scaling`): step cost against problem size, random TVQPs and serial
  chains, with log-log fits.
* Profile (:mod:`compare_scaling`): where the time of our step goes.

Entries whose tool is not importable (e.g. in the main venv) are reported as ``n/a: reason``.
"""

from __future__ import annotations

import argparse
import gc
import importlib.metadata
import json
import math
import os
import platform
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

sys.path.insert(0, str(Path(__file__).resolve().parent))  # compare_* modules next to this file

from compare_entries import (
    Entry,
    Scenario,
    StreamReference,
    ZNNCoreEntry,
    desired_for,
    make_entry,
)
from compare_scaling import (
    chain_scaling,
    fit_exponent,
    profile_step,
    random_tvqp_scaling,
)

from foznn_planner.core.joint_bounds import (
    PAPER_LOWER_LIMITS,
    PAPER_UPPER_LIMITS,
)
from foznn_planner.core.kinematics import ArmKinematics
from foznn_planner.core.plant import KinematicPlant
from foznn_planner.experiments.curve import curve_distance, sample_curve

Array = NDArray[np.float64]

__all__ = [
    "BenchConfig",
    "EntryRun",
    "default_entries",
    "main",
    "metrics",
    "run_benchmark",
    "run_scenario",
    "write_report",
]

#: The reference row every ratio is taken against.
OURS = "FOZNN PTC"
#: The solver tick alone (:class:`compare_entries.ZNNCoreEntry`).
CORE = ZNNCoreEntry.name
#: ... and its time-scaled form.
CORE_TS = ZNNCoreEntry.scaled_name
#: Median ratios within 1 +- TIE count as "on par" in the generated verdict.
TIE = 0.05
#: A command counts as violating the velocity bound when |y| > bound (1 + VEL_TOL).
VEL_TOL = 1e-6
_PAPER_NOISE = "paper-robot"
_NOISE_NA = (
    "n/a: the paper's noise delta(t) perturbs the network dynamics (eq. 8); a "
    "per-tick QP/IK solve has no such state"
)


# ---------------------------------------------------------------------------- configuration
@dataclass
class BenchConfig:
    """What one run measures.

    rates [Hz]; paths: (name, kind, size [m], period [s], duration [s]); entries: (kind,
    options) for :func:`compare_entries.make_entry` (``pink-best`` picks pink's fastest
    non-DAQP solver by a calibration run); scaling sizes; budgets [s] of wall time per size;
    block: ticks per interleaving block (:func:`run_scenario`); cold_check: also run the first
    path at the highest rate interleaved tick by tick (block = 1, caches shared).
    """

    rates: tuple[float, ...] = (100.0, 500.0, 1000.0)
    paths: tuple[tuple[str, str, float, float, float], ...] = (
        ("clover", "clover", 0.10, 10.0, 10.0),
        ("circle-fast", "circle", 0.10, 3.0, 3.0),
        ("circle-too-fast", "circle", 0.10, 2.0, 2.0),
        ("clover-too-fast", "clover", 0.10, 4.0, 4.5),
    )
    entries: tuple[tuple[str, dict], ...] = ()
    random_sizes: tuple[int, ...] = (7, 14, 28, 50, 100, 200)
    chain_sizes: tuple[int, ...] = (7, 10, 14, 20, 30, 50)
    scaling_budget: float = 1.5
    chain_ticks: int = 1000
    profile_seconds: float = 0.7
    calibration_seconds: float = 0.5
    block: int = 100
    cold_check: bool = True
    plots: bool = True
    out: str = "."  # where the generated stream CSVs go (OUT/streams)
    #: (name, shape of core/target_shapes.py or a CSV path, task, duration [s]); the shapes
    #: are written to OUT/streams/NAME.csv from the ROS initial pose
    streams: tuple[tuple[str, str, str, float], ...] = (
        ("stream-jumps", "steps", "position", 8.0),
        ("stream-pose", "circle", "pose", 6.0),
    )


def write_stream(name: str, source: str, out: Path, start_pose: Sequence[float]) -> Path:
    """The CSV of a stream entry of :attr:`BenchConfig.streams` (a shape is generated: steps
    of 0.2 m held 2 s, or 0.1 m/s with 0.2 rad/s of rotation; a path is used as it is)."""
    from foznn_planner.core.target_shapes import SHAPES, target_stream, write_stream_csv

    if source not in SHAPES:
        return Path(source)
    kin = ArmKinematics()
    q0 = np.asarray(start_pose, dtype=float)
    p0, R0 = kin.flange_position(q0), kin.flange_rotation(q0)
    if source == "steps":
        rows = target_stream("steps", p0, size=0.2, hold=2.0, duration=60.0)
    else:
        rows = target_stream(
            source, p0, R0, speed=0.1, angular_speed=0.2, axis=(0.3, 0.3, 0.9), duration=60.0
        )
    path = out / "streams" / f"{name}.csv"
    path.parent.mkdir(parents=True, exist_ok=True)
    write_stream_csv(str(path), rows)
    return path


def config_out(config: BenchConfig) -> Path:
    """The output directory of a run (the generated streams go to its ``streams/``)."""
    return Path(config.out)


def default_entries() -> tuple[tuple[str, dict], ...]:
    """Ours (PTC and ref39, without and with the paper's noise), the QP baselines, the peers."""
    return (
        ("znn", {"scheme": "ptc", "noise": "none"}),
        ("znn-core", {}),
        ("znn", {"scheme": "ptc", "noise": "none", "time_scaling": True}),
        ("znn-core", {"time_scaling": True}),
        ("znn", {"scheme": "ref39", "noise": "none"}),
        ("znn", {"scheme": "ptc", "noise": _PAPER_NOISE}),
        ("znn", {"scheme": "ref39", "noise": _PAPER_NOISE}),
        ("qp", {"backend": "daqp"}),
        ("qp", {"backend": "quadprog"}),
        ("qp-ts", {"backend": "daqp"}),
        ("pink", {"solver": "daqp"}),
        ("pink-best", {}),
        ("mink", {"solver": "daqp"}),
        ("oink", {}),
    )


# ---------------------------------------------------------------------------- closed loop
@dataclass
class EntryRun:
    """Samples of one entry in one scenario: t (K+1,) [s]; q (K+1, 7) [rad] measured angles;
    qd (K+1, 7) [rad/s] command applied over [t_k, t_k+1]; step_us (K,) timed commands;
    error: set when the entry crashed (its samples then stop early)."""

    name: str
    family: str
    noise: str
    t: Array
    q: Array
    qd: Array
    step_us: Array
    failures: int = 0
    recoveries: int = 0
    guard_clips: int = 0
    error: str | None = None
    path_time: float | None = None


def run_scenario(
    scenario: Scenario,
    entries: Sequence[Entry],
    log: Callable[[str], None] = print,
    block: int = 1,
) -> list[EntryRun]:
    """Run all entries through the scenario, interleaved in blocks of ``block`` ticks.

    Each entry has its own plant, so the order does not change any trajectory: block b runs
    ticks [1 + b block, 1 + (b + 1) block) of every entry in turn, the order rotated by one
    entry per block.  ``block = 1`` interleaves tick by tick (every entry then starts each tick
    with caches its neighbours have used); larger blocks time each entry with warm caches
    while machine load still averages out over all entries.
    """
    if block < 1:
        raise ValueError(f"block must be >= 1, got {block}")
    count = scenario.steps + 1
    h = scenario.h
    if not entries:
        return []
    theta0 = np.asarray(scenario.start_pose, dtype=float)
    t = np.arange(count) * h  # the report's time axis (each plant's clock agrees to 1e-12)
    state = []
    for e in entries:
        q, qd = np.full((count, 7), np.nan), np.full((count, 7), np.nan)
        q[0] = theta0
        qd[0] = e.start(theta0.copy())
        state.append(
            {
                "q": q,
                "qd": qd,
                "us": np.full(count - 1, np.nan),
                "plant": KinematicPlant(theta0, h),
                "y": qd[0].copy(),
                "error": None,
            }
        )
    clock = time.perf_counter_ns
    order = list(range(len(entries)))
    gc_was = gc.isenabled()
    gc.disable()
    try:
        for b, k0 in enumerate(range(1, count, block)):
            shift = b % len(order)
            for i in order[shift:] + order[:shift]:
                s = state[i]
                for k in range(k0, min(k0 + block, count)):
                    if s["error"] is not None:
                        break
                    theta = s["plant"].step(s["y"])  # the shared ideal kinematic plant
                    tk = s["plant"].t
                    try:
                        tic = clock()
                        y = entries[i].command(tk, theta)
                        s["us"][k - 1] = (clock() - tic) * 1e-3
                        y = np.array(y, dtype=float)
                        if y.shape != (7,) or not np.isfinite(y).all():
                            raise FloatingPointError(f"non-finite or mis-shaped command {y}")
                    except Exception as err:
                        s["error"] = f"crashed at t = {tk:.3f} s: {type(err).__name__}: {err}"
                        log(f"  {entries[i].name}: {s['error']}")
                        break
                    s["y"] = y
                    s["q"][k], s["qd"][k] = theta, y
    finally:
        if gc_was:
            gc.enable()
    runs = []
    for e, s in zip(entries, state, strict=True):
        runs.append(
            EntryRun(
                e.name,
                e.family,
                e.noise,
                t,
                s["q"],
                s["qd"],
                s["us"],
                int(e.failures),
                int(getattr(e, "recoveries", 0)),
                int(getattr(e, "guard_clips", 0)),
                s["error"],
                getattr(e, "path_time", None),
            )
        )
    return runs


def tracking_errors(run: EntryRun, scenario: Scenario, kin: ArmKinematics) -> Array:
    """||w(q_k) - w_d(t_k)|| [m] (K+1,), NaN where the entry had stopped (a stream: w_d of
    the filter replayed on its own, the desired every entry got)."""
    desired = scenario_path(scenario, kin)
    err = np.full(len(run.t), np.nan)
    for k, (tk, qk) in enumerate(zip(run.t, run.q, strict=True)):
        if isinstance(desired, StreamReference):
            desired.tick(tk)
        if np.isfinite(qk).all():
            err[k] = np.linalg.norm(kin.evaluate(qk).position - desired.sample(tk).position)
    return err


#: Polyline vertices of the curve for the distance to it (chord 0.2 mm on the 10 cm paths;
#: the point-to-segment projection keeps the polyline within 3e-7 m of the curve).
CURVE_SAMPLES = 5000


def curve_distances(run: EntryRun, scenario: Scenario, kin: ArmKinematics) -> Array:
    """Distance [m] (K+1,) from the flange to the nearest point of the densely sampled curve
    (not the time-indexed target: a time-scaled or lagging entry is judged by leaving the curve),
    NaN where the entry had stopped."""
    verts = sample_curve(scenario_path(scenario, kin), CURVE_SAMPLES)
    ee = np.full((len(run.t), 3), np.nan)
    for k, qk in enumerate(run.q):
        if np.isfinite(qk).all():
            ee[k] = kin.flange_position(qk)
    return curve_distance(ee, verts)


def orientation_errors(run: EntryRun, scenario: Scenario, kin: ArmKinematics) -> Array:
    """||log3(R_d(t_k) R(q_k)^T)|| [rad] (K+1,) of a pose-task stream scenario (NaN where the
    entry had stopped)."""
    import pinocchio as pin

    desired = StreamReference(scenario, kin)
    err = np.full(len(run.t), np.nan)
    for k, (tk, qk) in enumerate(zip(run.t, run.q, strict=True)):
        desired.tick(tk)
        if np.isfinite(qk).all():
            R_d = desired.orientation(tk).rotation
            err[k] = np.linalg.norm(pin.log3(R_d @ kin.flange_rotation(qk).T))
    return err


def scenario_path(scenario: Scenario, kin: ArmKinematics):  # -> DesiredPath
    """The desired path of a scenario (as built by experiments/rizon.py build_problem, or the
    stream's :class:`StreamReference`)."""
    return desired_for(scenario, kin)


def metrics(run: EntryRun, scenario: Scenario, err: Array, dist: Array | None = None) -> dict:
    """The figures of one entry: timing, tracking, the distance to the curve (``dist``, from
    :func:`curve_distances`), the path covered (entries that report their phase), limits,
    smoothness, health."""
    ok = np.isfinite(run.q).all(axis=1)
    q, qd = run.q[ok], run.qd[ok]
    vb = scenario.velocity_bound
    us = run.step_us[np.isfinite(run.step_us)]
    angle_viol = int(np.sum(np.any((q < PAPER_LOWER_LIMITS) | (q > PAPER_UPPER_LIMITS), axis=1)))
    margin = np.minimum(q - PAPER_LOWER_LIMITS, PAPER_UPPER_LIMITS - q)
    vel_viol = int(np.sum(np.any(np.abs(qd) > vb * (1.0 + VEL_TOL), axis=1)))
    e = err[ok]
    dc = dist[ok] if dist is not None else np.full(1, math.nan)
    return {
        "entry": run.name,
        "family": run.family,
        "noise": run.noise,
        "ticks": len(us),
        "completed": run.error is None,
        "error": run.error,
        "step_median_us": float(np.median(us)) if len(us) else math.nan,
        "step_p99_us": float(np.percentile(us, 99)) if len(us) else math.nan,
        "tracking_rms_m": float(np.sqrt(np.mean(e**2))),
        "tracking_max_m": float(np.max(e)),
        "curve_rms_m": float(np.sqrt(np.mean(dc**2))),
        "curve_max_m": float(np.max(dc)),
        "path_covered": (run.path_time / scenario.period if run.path_time is not None else None),
        "angle_limit_violations": angle_viol,
        "min_angle_margin_rad": float(np.min(margin)),
        "velocity_limit_violations": vel_viol,
        "max_velocity_ratio": float(np.max(np.abs(qd)) / vb),
        "max_velocity_step_rad_s": float(np.max(np.abs(np.diff(qd, axis=0))))
        if len(qd) > 1
        else 0.0,
        "solve_failures": run.failures,
        "recoveries": run.recoveries,
        "guard_clips": run.guard_clips,
    }


# ---------------------------------------------------------------------------- entry building
def _calibrate_pink(
    scenario: Scenario, seconds: float, log: Callable[[str], None]
) -> tuple[str | None, dict]:
    """pink's fastest non-DAQP qpsolvers backend on a short clover run (median step [us])."""
    try:
        import qpsolvers
    except ImportError as err:
        return None, {"n/a": f"{err.name} not importable"}
    cal = Scenario(rate=scenario.rate, duration=seconds)
    timings: dict[str, float | str] = {}
    candidates = [s for s in qpsolvers.available_solvers if s != "daqp"]
    entries = [make_entry("pink", cal, solver=s) for s in candidates]
    live = [(s, e) for s, e in zip(candidates, entries, strict=True) if not isinstance(e, str)]
    for s, e in zip(candidates, entries, strict=True):
        if isinstance(e, str):
            timings[s] = e
    if not live:
        return None, timings
    runs = run_scenario(cal, [e for _, e in live], log, block=50)
    kin = ArmKinematics()
    best, best_us = None, math.inf
    for (s, _), run in zip(live, runs, strict=True):
        m = metrics(run, cal, tracking_errors(run, cal, kin))
        ok = m["completed"] and m["tracking_max_m"] < 1e-3 and m["solve_failures"] == 0
        timings[s] = m["step_median_us"] if ok else f"rejected: {m['error'] or 'inaccurate'}"
        if ok and m["step_median_us"] < best_us:
            best, best_us = s, m["step_median_us"]
    log(f"pink solver calibration (median us): {timings} -> {best}")
    return best, timings


def build_entries(
    config: BenchConfig, scenario: Scenario, pink_best: str | None
) -> tuple[list[Entry], list[dict]]:
    """The live entries and the ``n/a`` rows for one scenario."""
    live, missing = [], []
    for kind, options in config.entries:
        if kind == "pink-best":
            if pink_best is None:
                missing.append(
                    {
                        "entry": "pink (best other solver)",
                        "family": "pink",
                        "error": "n/a: no other qpsolvers backend available",
                    }
                )
                continue
            kind, options = "pink", {"solver": pink_best}
        if scenario.path == "stream" and (kind == "qp-ts" or options.get("time_scaling")):
            continue  # time scaling is for the built-in paths
        e = make_entry(kind, scenario, **options)
        if isinstance(e, str):
            label = {
                "znn": "FOZNN",
                "znn-core": "FOZNN core",
                "qp": "QP per tick",
                "qp-ts": "QP per tick time-scaled",
                "pink": "pink",
                "mink": "mink",
                "oink": "OInK (roboplan)",
            }[kind]
            detail = ", ".join(str(v) for v in options.values())
            missing.append(
                {"entry": f"{label} ({detail})" if detail else label, "family": kind, "error": e}
            )
        else:
            live.append(e)
    return live, missing


# ---------------------------------------------------------------------------- the whole run
def machine_info() -> dict:
    """CPU, cores, load, Python and package versions."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = {}
    for pkg in (
        "numpy",
        "pin",
        "mujoco",
        "daqp",
        "numba",
        "quadprog",
        "qpsolvers",
        "pin-pink",
        "mink",
        "roboplan",
        "proxsuite",
        "osqp",
        "clarabel",
        "piqp",
    ):
        try:
            versions[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            versions[pkg] = "not installed"
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "load_average": list(os.getloadavg()),
        "packages": versions,
    }


def _scenario_row(run: EntryRun, scenario: Scenario, kin: ArmKinematics) -> tuple[dict, Array]:
    """The metrics row of one entry's run and its tracking-error series (N,) [m]: paths add the
    distance to the curve, target streams of a pose task the orientation errors [rad]."""
    err = tracking_errors(run, scenario, kin)
    if scenario.stream is None:
        return metrics(run, scenario, err, curve_distances(run, scenario, kin)), err
    row = metrics(run, scenario, err)
    if scenario.task == "pose":
        orient = orientation_errors(run, scenario, kin)
        row["orientation_max_rad"] = float(np.nanmax(orient))
        row["orientation_rms_rad"] = float(np.sqrt(np.nanmean(orient**2)))
    return row, err


def run_one_scenario(
    config: BenchConfig,
    scenario: Scenario,
    name: str,
    kin: ArmKinematics,
    pink_best: str | None,
    results: dict,
    traces: dict,
    log: Callable[[str], None] = print,
) -> None:
    """Every entry on ``scenario`` (path or target stream ``name``, labelled NAME@RATEHz): its
    rows appended to ``results["scenarios"]``, its (t, err, qd) series to ``traces[label]``."""
    label = f"{name}@{scenario.rate:g}Hz"
    live, missing = build_entries(config, scenario, pink_best)
    tic = time.perf_counter()
    runs = run_scenario(scenario, live, log, config.block)
    rows, traces[label] = [], {}
    for run in runs:
        row, err = _scenario_row(run, scenario, kin)
        rows.append(row)
        traces[label][run.name] = (run.t, err, run.qd)
    ours = next((r["step_median_us"] for r in rows if r["entry"] == OURS), math.nan)
    for r in rows:
        r["ours_over_entry"] = ours / r["step_median_us"]
    results["scenarios"].append(
        {
            "label": label,
            "path": name,
            "rate_hz": scenario.rate,
            "scenario": asdict(scenario),
            "rows": rows,
            "missing": missing,
        }
    )
    log(
        f"{label}: {len(live)} entries, {scenario.steps} ticks ({time.perf_counter() - tic:.1f} s)"
    )
    log(format_table(rows, missing))


def stream_scenarios(config: BenchConfig) -> list[tuple[str, Scenario]]:
    """(name, scenario) of the target streams of ``config.streams`` at the highest rate (the
    generated shapes are written to OUT/streams)."""
    rate, scenarios = max(config.rates), []
    for name, source, task, duration in config.streams:
        path = str(write_stream(name, source, config_out(config), Scenario().start_pose))
        scenario = Scenario(path="stream", rate=rate, duration=duration, stream=path, task=task)
        scenarios.append((name, scenario))
    return scenarios


def run_benchmark(config: BenchConfig, log: Callable[[str], None] = print) -> tuple[dict, dict]:
    """Run the closed-loop comparison, the scaling runs and the profile.

    Returns (results, traces): results is JSON-ready; traces holds tracking-error series
    (per scenario label: {entry: (t, err)}) for the figures.
    """
    start = time.perf_counter()
    results: dict = {
        "machine": machine_info(),
        "config": asdict(config),
        "scenarios": [],
        "generated_utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
    }
    kin = ArmKinematics()
    traces: dict = {}
    pink_best, calibration = None, {}
    if any(kind == "pink-best" for kind, _ in config.entries):
        pink_best, calibration = _calibrate_pink(
            Scenario(rate=max(config.rates)), config.calibration_seconds, log
        )
    results["pink_solver_calibration"] = calibration
    results["pink_best_solver"] = pink_best
    paths = [
        (name, Scenario(path=kind, rate=rate, duration=duration, size=size, period=period))
        for name, kind, size, period, duration in config.paths
        for rate in config.rates
    ]
    for name, scenario in paths + stream_scenarios(config):
        run_one_scenario(config, scenario, name, kin, pink_best, results, traces, log)
    if config.cold_check and config.paths:
        name, kind, size, period, duration = config.paths[0]
        rate = max(config.rates)
        scenario = Scenario(path=kind, rate=rate, duration=duration, size=size, period=period)
        live, _ = build_entries(config, scenario, pink_best)
        runs = run_scenario(scenario, live, log, 1)
        cold = {r.name: float(np.nanmedian(r.step_us)) for r in runs}
        warm = next(sc for sc in results["scenarios"] if sc["label"] == f"{name}@{rate:g}Hz")
        results["cold_cache"] = {
            "label": f"{name}@{rate:g}Hz",
            "rows": [
                {
                    "entry": r["entry"],
                    "warm_median_us": r["step_median_us"],
                    "cold_median_us": cold.get(r["entry"], math.nan),
                }
                for r in warm["rows"]
            ],
        }
        log(
            "cold-cache check (block = 1): "
            + ", ".join(f"{k} {v:.1f} us" for k, v in cold.items())
        )
    log("scaling: random TVQPs ...")
    results["scaling_random"] = random_tvqp_scaling(
        config.random_sizes, config.scaling_budget, log
    )
    log("scaling: serial chains ...")
    results["scaling_chains"] = chain_scaling(
        config.chain_sizes, config.chain_ticks, config.scaling_budget, log
    )
    for key in ("scaling_random", "scaling_chains"):
        rows = results[key]["rows"]
        results[key]["fits"] = {
            col: fit_exponent([r["size"] for r in rows], [r[col] for r in rows])
            for col in results[key]["timed"]
        }
        log(f"{key}:\n{_scaling_table(results[key])}")
    if config.profile_seconds > 0:
        log("profile of our step ...")
        results["profile"] = profile_step(config.profile_seconds)
    else:  # --profile-seconds 0: no profile
        results["profile"] = None
    log(_profile_text(results["profile"]))
    results["machine"]["load_average_end"] = list(os.getloadavg())
    results["wall_time_s"] = time.perf_counter() - start
    return results, traces


# ---------------------------------------------------------------------------- tables
_COLUMNS = (
    ("entry", "entry", "{}"),
    ("step_median_us", "median [µs]", "{:.1f}"),
    ("step_p99_us", "p99 [µs]", "{:.1f}"),
    ("ours_over_entry", "ours ÷ entry", "{:.2f}"),
    ("tracking_rms_m", "RMS err [m]", "{:.2e}"),
    ("tracking_max_m", "max err [m]", "{:.2e}"),
    ("curve_max_m", "max dist. to curve [m]", "{:.2e}"),
    ("path_covered", "path covered [cycles]", "{:.3f}"),
    ("angle_limit_violations", "angle viol.", "{}"),
    ("velocity_limit_violations", "vel. viol.", "{}"),
    ("max_velocity_ratio", "max |θ̇|/θ̇max", "{:.6f}"),
    ("max_velocity_step_rad_s", "max Δθ̇/step [rad/s]", "{:.2e}"),
    ("solve_failures", "failed solves", "{}"),
    ("recoveries", "ZNN re-inits", "{}"),
    ("guard_clips", "ZNN guard clips", "{}"),
    ("orientation_max_rad", "max orient. err [rad]", "{:.2e}"),
)


def _cell(value: object, fmt: str) -> str:
    if value is None:
        return "-"
    if isinstance(value, float) and not math.isfinite(value):
        return "n/a"
    return fmt.format(value)


def format_table(rows: Sequence[dict], missing: Sequence[dict] = ()) -> str:
    """Markdown table of one scenario (rows of :func:`metrics`, then the n/a rows)."""
    lines = [
        "| " + " | ".join(c[1] for c in _COLUMNS) + " |",
        "|" + "|".join("---" for _ in _COLUMNS) + "|",
    ]
    for r in rows:
        cells = [_cell(r.get(key), fmt) for key, _, fmt in _COLUMNS]
        if not r.get("completed", True):
            cells[0] += f" ({r['error']})"
        lines.append("| " + " | ".join(cells) + " |")
    for m in missing:
        lines.append(f"| {m['entry']} | {m['error']} |" + " |" * (len(_COLUMNS) - 2))
    return "\n".join(lines)


def _rounded(values: dict) -> dict:
    return {k: round(v, 1) if isinstance(v, float) else v for k, v in values.items()}


def _load_note(machine: dict) -> str:
    """A warning when the machine was oversubscribed during the run."""
    load = max(machine["load_average"][0], machine.get("load_average_end", [0.0])[0])
    if load <= 0.75 * (machine["cores"] or 1):
        return ""
    return (
        f"- **The machine was shared** (load average up to {load:.1f} on {machine['cores']} "
        "cores): the medians are robust and all entries were slowed alike (interleaved), "
        "but the p99 figures include preemptions by other jobs (scheduler time slices of "
        "a few ms) and say little about the methods' own tails."
    )


def _verdict(results: dict) -> list[str]:
    """Generated statements: where our step is (not yet) faster / as accurate / within limits."""
    out = []
    for sc in results["scenarios"]:
        rows = {r["entry"]: r for r in sc["rows"]}
        ours = rows.get(OURS)
        if ours is None:
            continue
        slower, faster, par = [], [], []
        for r in sc["rows"]:
            if r["family"] == "ours":
                continue
            ratio = r["ours_over_entry"]
            text = f"{r['entry']} ({r['step_median_us']:.1f} µs, ours ÷ it {ratio:.2f})"
            if abs(ratio - 1.0) <= TIE:
                par.append(text)
            else:
                (faster if ratio < 1.0 else slower).append(text)
        worse_err = [
            r["entry"]
            for r in sc["rows"]
            if r["family"] != "ours" and r["tracking_rms_m"] < 0.9 * ours["tracking_rms_m"]
        ]
        viol = ours["angle_limit_violations"] + ours["velocity_limit_violations"]
        qp = rows.get("QP per tick (daqp)")
        soft = [r for r in sc["rows"] if r["family"] in ("pink", "mink", "oink")]
        best_soft = min((r["tracking_max_m"] for r in soft), default=math.inf)
        infeasible = ""
        if qp is not None and qp["solve_failures"] > 0 and ours["tracking_max_m"] > 10 * best_soft:
            infeasible = (
                f" The eq. 21 QP was infeasible in {qp['solve_failures']} of {qp['ticks']} ticks "
                "(the path asks for more than the bounds allow): with its hard task equality "
                f"both the FOZNN and the QP baseline lose the path (max error "
                f"{ours['tracking_max_m']:.2f} m, and k (w_d − w) keeps it infeasible), while the "
                f"soft-task tools lag by at most {best_soft:.1e} m and catch up."
            )
            ts, ts_qp = (
                rows.get("FOZNN PTC time-scaled"),
                rows.get("QP per tick (daqp) time-scaled"),
            )
            if ts is not None:
                soft_curve = min((r["curve_max_m"] for r in soft), default=math.nan)
                infeasible += (
                    f" With time scaling (the path rate a variable of the same TVQP) the FOZNN "
                    f"stays on the curve: max distance {ts['curve_max_m']:.1e} m (the soft-task "
                    f"tools {soft_curve:.1e} m), having covered {ts['path_covered']:.3f} of the "
                    f"{sc['scenario']['duration'] / sc['scenario']['period']:.3f} cycles the "
                    f"clock allowed; its tick {ts['step_median_us']:.1f} µs"
                    + (
                        f" against {ts_qp['step_median_us']:.1f} µs for the same time-scaled QP "
                        f"by DAQP (ours ÷ it {ts['step_median_us'] / ts_qp['step_median_us']:.2f})"
                        if ts_qp is not None
                        else ""
                    )
                    + _core_ts_clause(rows.get(CORE_TS), ts_qp)
                    + "."
                )
        out.append(
            f"- **{sc['label']}**: FOZNN PTC median {ours['step_median_us']:.1f} µs. "
            f"Faster than: {', '.join(faster) or 'none'}. "
            f"On par (within ±{100 * TIE:.0f} %): {', '.join(par) or 'none'}. "
            f"**Not yet faster than**: {', '.join(slower) or 'none'}. "
            f"Tracking RMS {ours['tracking_rms_m']:.2e} m"
            + (
                f"; entries with a lower RMS (by >10 %): {', '.join(worse_err)}"
                if worse_err
                else "; no entry tracks better by more than 10 %"
            )
            + f"; limit violations: {viol}."
            + _core_sentence(rows)
            + infeasible
        )
    return out


def _core_ts_clause(core: dict | None, qp: dict | None) -> str:
    """The time-scaled solver tick alone against the same time-scaled QP by DAQP."""
    if core is None:
        return ""
    return f"; the time-scaled solver tick alone ({CORE_TS}) {core['step_median_us']:.1f} µs" + (
        f", ÷ the time-scaled QP {core['step_median_us'] / qp['step_median_us']:.2f}"
        if qp is not None
        else ""
    )


def _core_sentence(rows: dict[str, dict]) -> str:
    """The solver tick alone against the QP per tick (DAQP) and OInK, where it ran."""
    core = rows.get(CORE)
    if core is None:
        return ""
    parts = [
        f"{name} {rows[name]['step_median_us']:.1f} µs: core ÷ it "
        f"{core['step_median_us'] / rows[name]['step_median_us']:.2f}"
        for name in ("QP per tick (daqp)", "OInK (roboplan, ProxQP)")
        if name in rows
    ]
    return (
        f" The solver tick alone ({CORE}, the QP per tick's scope): median "
        f"{core['step_median_us']:.1f} µs, p99 {core['step_p99_us']:.1f} µs"
        + (f" against {'; '.join(parts)}" if parts else "")
        + f"; tracking RMS {core['tracking_rms_m']:.2e} m."
    )


def _ratio_table(results: dict) -> str:
    """ours ÷ entry (median step time) for every entry and scenario: > 1 = ours is slower."""
    labels = [sc["label"] for sc in results["scenarios"]]
    names: list[str] = []
    for sc in results["scenarios"]:
        names += [r["entry"] for r in sc["rows"] if r["entry"] not in names]
    lines = ["| entry | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    for name in names:
        cells = []
        for sc in results["scenarios"]:
            r = next((r for r in sc["rows"] if r["entry"] == name), None)
            cells.append("-" if r is None else f"{r['ours_over_entry']:.2f}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _noise_table(results: dict) -> str:
    lines = [
        "| scenario | entry | noise | RMS err [m] | max err [m] | vel. viol. | median [µs] |",
        "|---|---|---|---|---|---|---|",
    ]
    for sc in results["scenarios"]:
        for r in sc["rows"]:
            if r["family"] == "ours":
                lines.append(
                    f"| {sc['label']} | {r['entry']} | {r['noise']} | "
                    f"{r['tracking_rms_m']:.2e} | {r['tracking_max_m']:.2e} | "
                    f"{r['velocity_limit_violations']} | {r['step_median_us']:.1f} |"
                )
    lines.append(f"| all | QP per tick, pink, mink, OInK | paper-robot | {_NOISE_NA} | | | |")
    return "\n".join(lines)


def _scaling_table(block: dict) -> str:
    cols = block["timed"]
    lines = [
        "| size | dim | " + " | ".join(f"{c} median [µs]" for c in cols) + " | notes |",
        "|---|---|" + "---|" * len(cols) + "---|",
    ]
    for r in block["rows"]:
        lines.append(
            f"| {r['size']} | {r['dim']} | "
            + " | ".join(_cell(r[c], "{:.1f}") for c in cols)
            + f" | {r.get('notes', '')} |"
        )
    fits = block["fits"]
    lines.append("")
    if block.get("missing"):
        lines.append(f"- OInK: {block['missing']}.")
    for c in cols:
        f = fits[c]
        lines.append(
            f"- {c}: fitted exponent {f['exponent_all']:.2f} over all sizes, "
            f"{f['exponent_upper']:.2f} over the upper half (t ∝ size^p)."
        )
    return "\n".join(lines)


def _profile_text(profile: dict | None) -> str:
    if profile is None:
        return "No profile of our step in this run (`--profile-seconds 0`)."
    lines = ["| part | µs per step | share of the step |", "|---|---|---|"]
    for p in profile["parts"]:
        lines.append(f"| {p['part']} | {p['us_per_step']:.1f} | {100 * p['share']:.0f} % |")
    top = max((p for p in profile["parts"] if p["top_level"]), key=lambda p: p["share"])
    groups = {
        "problem callbacks (set_measurement, data, rates, guard bounds)": (
            "CyclicMotionTVQP",
            "command guard",
        ),
        "the compiled call (the tick or the solver's step)": ("one compiled call",),
        "solver numerics (flow, other compiled kernels)": ("scheme.flow", "compiled"),
        "Python glue and noise": ("rest of", "noise"),
    }
    lines.append("")
    summary = []
    for label, prefixes in groups.items():
        share = sum(
            p["share"]
            for p in profile["parts"]
            if p["top_level"] and p["part"].startswith(prefixes)
        )
        summary.append(f"{label} {100 * share:.0f} %")
    lines.append("By group: " + ", ".join(summary) + ".")
    lines.append("")
    lines.append(
        f"Instrumented tick: {profile['step_us_instrumented']:.1f} µs mean "
        f"(uninstrumented {profile['step_us_plain']:.1f} µs; best of "
        f"{profile['repeats']} repeats of {profile['steps']} ticks of "
        f"{profile['scenario']}). **Dominant part: "
        f"{top['part']} ({100 * top['share']:.0f} % of the step).**"
    )
    return "\n".join(lines)


def write_report(
    results: dict, out: Path, md_path: Path, command: str, figures: Sequence[Path]
) -> Path:
    """Write docs/benchmarks.md (generated; never edited by hand)."""
    m = results["machine"]
    pk = ", ".join(f"{k} {v}" for k, v in m["packages"].items())
    rel = os.path.relpath(out, md_path.parent)
    lines = [
        "# Benchmarks: the FOZNN step side by side with peer tools",
        "",
        f"_Generated by `{command}` on {results['generated_utc']} UTC in "
        f"{results['wall_time_s']:.0f} s. Do not edit: rerun the command._",
        "",
        "## How to reproduce",
        "",
        "```bash",
        "python3 -m venv /tmp/benchvenv && /tmp/benchvenv/bin/pip install -r requirements.txt "
        "-r bench/requirements.txt -e .",
        f"/tmp/benchvenv/bin/{command}",
        "```",
        "",
        "## Machine",
        "",
        f"- CPU: {m['cpu']}, {m['cores']} cores (shared with other jobs: load average "
        f"{m['load_average'][0]:.2f} at the start, {m['load_average_end'][0]:.2f} at the end).",
        f"- {m['platform']}, Python {m['python']}.",
        f"- Packages: {pk}.",
        "",
        "## Conventions (the same for every entry)",
        "",
        "- Robot: `foznn_planner/description/rizon4.urdf` (Pinocchio for ours, pink and OInK; "
        "MuJoCo via `sim_bridge/mujoco_model.load_spec` for mink).",
        "- Limits: the paper's joint-angle limits and |θ̇| ≤ 0.65 rad/s (written into the "
        "URDF limit tags for the peers; our eq. 21 folds the angle limits into the smoothed "
        "bounds d±; each peer uses its own configuration-limit constraint, default gain).",
        "- Task: J(θ_k) θ̇_k = ẇ_d(t_k) + k (w_d(t_k) − w(θ_k)), k = "
        f"{results['scenarios'][0]['scenario']['task_gain']:g} 1/s, for every entry (peers: "
        "a position target w + h (ẇ_d + k (w_d − w)) with gain 1 and the current orientation, "
        "position cost 1000 × the posture cost, posture task of gain μ h towards θ0 = the "
        "ψ = μ (θ − θ0) term of eq. 21, μ = 1).",
        "- Plant: θ_k+1 = θ_k + h θ̇_k (ideal, kinematic). Start: ROS initial pose "
        "[0, −40, 0, 90, 0, 40, 0] deg, at rest; ours starts from the QP reference z*(0).",
        "- Ours (the FOZNN rows) is the planner's robot tick, `Planner.step`, as in "
        "`experiments/rizon.py` and the planner node: the plausibility gate, the safety checks, "
        "the reference and the tracking error, the command guard (clip to the smoothed bounds "
        "d±(θ_k); counted as 'guard clips') and the position guard, set_measurement + one "
        "ZNNSolver step, the status. `FOZNN PTC core (solver tick only)` times the solver tick "
        "alone, the QP per tick's scope and the FOZNN row's scope when issue 11 measured it: "
        "set_measurement + one ZNNSolver step on the planner's own problem and solver, the "
        "command clipped to the smoothed bounds d±(θ_k) (a target stream: the stream's "
        "reference filter fed per tick and the problem the QP per tick solves on it, with the "
        "planner's solver configuration); none of the planner's layer around it (the "
        "plausibility gate, the safety checks, the tracking error, the hardware clip, the "
        "position guard, the command history and the status, which no other entry has).",
        "- Timed: everything an entry does to go from θ_k to θ̇_k (kinematics, QP data, solve). "
        f"All entries run in one process, interleaved in blocks of {results['config']['block']} "
        "ticks (order rotated each block; each entry has its own plant), GC off while timing.",
        "- Failed solves: the previous command clipped to the bounds is applied (counted).",
        f"- Violations: ticks with θ outside the paper's limits (angle) or |θ̇| > 0.65 "
        f"(1 + {VEL_TOL:g}) rad/s (velocity).",
        _load_note(m),
        "",
        "## Verdict (generated from the numbers below)",
        "",
        "Our median step time divided by each entry's, measured in the same run "
        "(FOZNN PTC ÷ entry; above 1 our step is slower, below 1 faster):",
        "",
        _ratio_table(results),
        "",
        *_verdict(results),
        "",
        "## Closed-loop results",
        "",
        "Clover: ι = 0.10 m, T = 10 s, one cycle. circle-fast: radius 0.10 m, T = 3 s (the "
        "joint velocities reach the bounds). circle-too-fast: T = 2 s, and clover-too-fast (a 4 s "
        "clover, run for 4.5 s), ask for more than the "
        "bounds allow (eq. 21 with its hard task equality becomes infeasible).",
        "",
        f"pink's best other solver: **{results['pink_best_solver']}**, the fastest accurate "
        f"one in a {results['config']['calibration_seconds']:g} s clover run at "
        f"{max(results['config']['rates']):g} Hz (median µs per step: "
        f"`{json.dumps(_rounded(results['pink_solver_calibration']))}`).",
        "",
    ]
    for sc in results["scenarios"]:
        lines += [f"### {sc['label']}", "", format_table(sc["rows"], sc["missing"]), ""]
    if "cold_cache" in results:
        cc = results["cold_cache"]
        ours_w = next((r["warm_median_us"] for r in cc["rows"] if r["entry"] == OURS), math.nan)
        ours_c = next((r["cold_median_us"] for r in cc["rows"] if r["entry"] == OURS), math.nan)
        lines += [
            f"### Cache sensitivity ({cc['label']})",
            "",
            f"The tables above interleave the entries in blocks of "
            f"{results['config']['block']} ticks (each entry runs with warm caches). "
            "Interleaved tick by tick instead (every entry finds the caches used by the "
            "others, closer to a planner sharing its core), the medians become:",
            "",
            "| entry | median, blocks [µs] | median, tick by tick [µs] | tick by tick / ours |",
            "|---|---|---|---|",
        ]
        for r in cc["rows"]:
            lines.append(
                f"| {r['entry']} | {r['warm_median_us']:.1f} | "
                f"{r['cold_median_us']:.1f} | {r['cold_median_us'] / ours_c:.2f} |"
            )
        lines += ["", f"(ours: {ours_w:.1f} µs in blocks, {ours_c:.1f} µs tick by tick)", ""]
    lines += [
        "## Under the paper's noise",
        "",
        "ZNN rows with the paper's robot noise (sin t + cos t + white |n| ≤ 2 in every "
        "component of the network dynamics, ζ = 5 × its bound):",
        "",
        _noise_table(results),
        "",
        "## Scaling",
        "",
        "Random TVQPs (`RandomTVQP(n, m = round(3n/7), l = 2n)`, the solver's own cost: the "
        "data are computed outside the timed region, 1 kHz steps):",
        "",
        _scaling_table(results["scaling_random"]),
        "",
        "Serial chains of N revolute joints (generated URDFs, alternating z/y axes, "
        "total length 1 m, flange circle r = 5 cm): full closed-loop tick incl. "
        "kinematics:",
        "",
        _scaling_table(results["scaling_chains"]),
        "",
        "## Profile of our step",
        "",
        _profile_text(results["profile"]),
        "",
        "## Figures",
        "",
    ]
    for fig in figures:
        lines.append(f"![{fig.stem}]({rel}/{fig.name})")
        lines.append("")
    md_path.write_text("\n".join(lines))
    return md_path


# ---------------------------------------------------------------------------- figures
def write_figures(results: dict, traces: dict, out: Path) -> list[Path]:
    """step_times.png, tracking_<path>.png, scaling.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    paths = sorted(
        {sc["path"] for sc in results["scenarios"]},
        key=[sc["path"] for sc in results["scenarios"]].index,
    )
    # step times: grouped bars per entry, one bar per rate (first path)
    first = [sc for sc in results["scenarios"] if sc["path"] == paths[0]]
    names = [r["entry"] for r in first[0]["rows"]]
    fig, ax = plt.subplots(figsize=(11, 4.5))
    width = 0.8 / max(1, len(first))
    for j, sc in enumerate(first):
        med = [
            next((r["step_median_us"] for r in sc["rows"] if r["entry"] == n), np.nan)
            for n in names
        ]
        p99 = [
            next((r["step_p99_us"] for r in sc["rows"] if r["entry"] == n), np.nan) for n in names
        ]
        x = np.arange(len(names)) + j * width
        ax.bar(x, med, width, label=f"{sc['rate_hz']:g} Hz median")
        ax.scatter(x, p99, marker="_", color="k", s=80, zorder=3, label="p99" if j == 0 else None)
    ax.set_xticks(np.arange(len(names)) + 0.4 - width / 2, names, rotation=30, ha="right")
    ax.set_yscale("log")
    ax.set_ylabel("step compute time [µs]")
    ax.set_title(f"{paths[0]}: step time per entry (interleaved, one process)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    written.append(out / "step_times.png")
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)
    # tracking error over time at the highest rate, one figure per path
    top = max(results["config"]["rates"])
    for path in paths:
        label = f"{path}@{top:g}Hz"
        if label not in traces:
            continue
        fig, ax = plt.subplots(figsize=(10, 4))
        for name, (t, err, _) in traces[label].items():
            ax.semilogy(t, np.maximum(err, 1e-12), lw=0.9, label=name)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("‖w − w_d‖ [m]")
        ax.set_title(f"tracking error, {label}")
        ax.legend(fontsize=7, ncol=2)
        fig.tight_layout()
        written.append(out / f"tracking_{path}.png")
        fig.savefig(written[-1], dpi=110)
        plt.close(fig)
    # scaling
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, key, xlabel in (
        (axes[0], "scaling_random", "n (variables)"),
        (axes[1], "scaling_chains", "N (joints)"),
    ):
        block = results[key]
        sizes = np.array([r["size"] for r in block["rows"]], dtype=float)
        for col in block["timed"]:
            vals = np.array([r[col] for r in block["rows"]], dtype=float)
            f = block["fits"][col]
            ax.loglog(sizes, vals, "o-", label=f"{col} (p = {f['exponent_all']:.2f})")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("median step [µs]")
        ax.set_title(key.replace("_", " "))
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    written.append(out / "scaling.png")
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)
    return written


# ---------------------------------------------------------------------------- CLI
def _json_default(value: object) -> object:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def main(argv: Sequence[str] | None = None) -> int:
    """``python bench/compare.py --out docs/benchmarks [--quick]``; 0 on success."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out",
        type=Path,
        required=True,
        help="directory for results.json and the figures; the report goes to "
        "OUT.md (e.g. docs/benchmarks -> docs/benchmarks.md)",
    )
    parser.add_argument("--rates", type=float, nargs="+", default=None, help="loop rates [Hz]")
    parser.add_argument(
        "--time-scale",
        type=float,
        default=1.0,
        help="scale every path duration (e.g. 0.1 for a quick run)",
    )
    parser.add_argument(
        "--entries",
        nargs="+",
        default=None,
        help="only entries of these kinds: znn znn-core qp qp-ts pink pink-best mink oink",
    )
    parser.add_argument(
        "--paths",
        nargs="+",
        default=None,
        help="only these scenarios: clover circle-fast circle-too-fast clover-too-fast",
    )
    parser.add_argument("--random-sizes", type=int, nargs="+", default=None)
    parser.add_argument("--chain-sizes", type=int, nargs="+", default=None)
    parser.add_argument(
        "--scaling-budget",
        type=float,
        default=None,
        help="wall time per size and method in the scaling runs [s]",
    )
    parser.add_argument("--chain-ticks", type=int, default=None)
    parser.add_argument(
        "--profile-seconds",
        type=float,
        default=None,
        help="simulated time per profile repeat [s] (0: no profile)",
    )
    parser.add_argument(
        "--block", type=int, default=None, help="ticks per interleaving block (default 100)"
    )
    parser.add_argument(
        "--no-cold-check", action="store_true", help="skip the tick-by-tick interleaved rerun"
    )
    parser.add_argument("--no-plots", action="store_true")
    parser.add_argument("--quiet", action="store_true")
    parser.add_argument(
        "--stream", default=None, help="also follow this recorded target stream (CSV)"
    )
    parser.add_argument("--stream-task", choices=("position", "pose"), default="position")
    parser.add_argument(
        "--no-streams", action="store_true", help="skip the target-stream scenarios"
    )
    args = parser.parse_args(argv)

    config = BenchConfig(entries=default_entries())
    if args.rates:
        config.rates = tuple(args.rates)
    if args.time_scale != 1.0:
        if not args.time_scale > 0:
            parser.error("--time-scale must be > 0")
        config.paths = tuple((n, k, s, p, d * args.time_scale) for n, k, s, p, d in config.paths)
        config.calibration_seconds *= min(1.0, args.time_scale * 3)
    if args.entries:
        config.entries = tuple(e for e in config.entries if e[0] in args.entries)
    if args.paths:
        config.paths = tuple(p for p in config.paths if p[0] in args.paths)
    config.cold_check = not args.no_cold_check
    for name in (
        "random_sizes",
        "chain_sizes",
        "scaling_budget",
        "chain_ticks",
        "profile_seconds",
        "block",
    ):
        value = getattr(args, name)
        if value is not None:
            setattr(config, name, tuple(value) if isinstance(value, list) else value)
    config.plots = not args.no_plots
    config.out = str(args.out)
    streams = () if args.no_streams else config.streams
    if args.time_scale != 1.0:
        streams = tuple((n, s, k, d * args.time_scale) for n, s, k, d in streams)
    if args.stream is not None:
        from foznn_planner.core.targets import read_stream_csv

        rows = read_stream_csv(args.stream)
        streams = (*streams, (Path(args.stream).stem, args.stream, args.stream_task, rows[-1, 0]))
    config.streams = streams

    def log(msg: str) -> None:
        if not args.quiet:
            print(msg, flush=True)

    # qpsolvers warns on every dense -> sparse conversion (part of those backends' cost)
    warnings.filterwarnings("ignore", message="Converted matrix")
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    results, traces = run_benchmark(config, log)
    json_path = out / "results.json"
    json_path.write_text(json.dumps(results, indent=1, default=_json_default) + "\n")
    figures = write_figures(results, traces, out) if config.plots else []
    md_path = out.with_name(out.name + ".md")
    shown = [a for a in (argv if argv is not None else sys.argv[1:])]
    command = "python bench/compare.py " + " ".join(shown)
    write_report(results, out, md_path, command.strip(), figures)
    log(
        f"wrote {json_path}, {md_path} and {len(figures)} figures ({results['wall_time_s']:.0f} s)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
