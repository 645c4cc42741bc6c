# SPDX-License-Identifier: Apache-2.0
"""The side-by-side benchmark harness (bench/compare.py) in a tiny configuration.

Runs with what the main venv has: our entries and the DAQP QP-per-tick baseline; the peers
(pink, mink, OInK, quadprog) appear as ``n/a`` rows when they are not importable.
"""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

import compare  # noqa: E402
import compare_entries  # noqa: E402
import compare_scaling  # noqa: E402

from foznn_planner.core.joint_bounds import PAPER_LOWER_LIMITS, PAPER_UPPER_LIMITS  # noqa: E402


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path, Path]:
    out = tmp_path_factory.mktemp("bench") / "benchmarks"
    argv = [
        "--out",
        str(out),
        "--rates",
        "100",
        "--time-scale",
        "0.08",
        "--random-sizes",
        "7",
        "14",
        "--chain-sizes",
        "7",
        "9",
        "--scaling-budget",
        "0.05",
        "--chain-ticks",
        "60",
        "--profile-seconds",
        "0.05",
        "--block",
        "10",
        "--quiet",
    ]
    assert compare.main(argv) == 0
    results = json.loads((out / "results.json").read_text())
    return results, out, out.with_name("benchmarks.md")


def _row(scenario: dict, name: str) -> dict:
    return next(r for r in scenario["rows"] if r["entry"] == name)


def test_every_path_runs_with_ours_and_the_qp_baseline(tiny_run):
    results, _, _ = tiny_run
    labels = [sc["label"] for sc in results["scenarios"]]
    assert labels == [
        "clover@100Hz",
        "circle-fast@100Hz",
        "circle-too-fast@100Hz",
        "clover-too-fast@100Hz",
        "stream-jumps@100Hz",
        "stream-pose@100Hz",
    ]
    for sc in results["scenarios"]:
        ours, qp = _row(sc, compare.OURS), _row(sc, "QP per tick (daqp)")
        assert ours["completed"] and qp["completed"]
        assert ours["ours_over_entry"] == pytest.approx(1.0)
        assert 0 < ours["step_median_us"] <= ours["step_p99_us"]
        # both realise the eq. 21 QP each tick: same flange path to well below a micrometre
        assert ours["tracking_max_m"] < 1e-3
        assert ours["tracking_rms_m"] == pytest.approx(qp["tracking_rms_m"], rel=1e-3, abs=1e-9)
        assert ours["angle_limit_violations"] == 0 and ours["velocity_limit_violations"] == 0
        assert ours["max_velocity_ratio"] <= 1.0 + compare.VEL_TOL
        # the solver tick alone (a stream: on the same filtered reference): the same QP solved
        core = _row(sc, compare.CORE)
        assert core["completed"] and core["family"] == "ours"
        assert core["tracking_rms_m"] == pytest.approx(qp["tracking_rms_m"], rel=1e-3, abs=1e-9)


def test_time_scaled_rows_and_the_distance_to_the_curve(tiny_run):
    results, _, _ = tiny_run
    for sc in results["scenarios"]:
        if sc["scenario"]["path"] == "stream":  # time scaling applies to the built-in paths
            assert not any("time-scaled" in r["entry"] for r in sc["rows"]), sc["label"]
            continue
        qp = _row(sc, "QP per tick (daqp) time-scaled")
        tick = 1.0 / (sc["rate_hz"] * sc["scenario"]["period"])
        for name in ("FOZNN PTC time-scaled", compare.CORE_TS):  # the planner, the solver tick
            ours = _row(sc, name)
            assert ours["completed"] and qp["completed"]
            # the same time-scaled QP: the same flange path and the same phase
            assert ours["tracking_rms_m"] == pytest.approx(
                qp["tracking_rms_m"], rel=1e-3, abs=1e-9
            )
            # (ours integrate the phase after the step, one tick ahead of the QP entry's)
            assert ours["path_covered"] == pytest.approx(qp["path_covered"], abs=1.01 * tick)
        covered = sc["scenario"]["duration"] / sc["scenario"]["period"]
        assert 0.0 < qp["path_covered"] <= covered + 1e-9
        for r in sc["rows"]:  # every entry: the distance to the curve, at most the error
            assert 0.0 <= r["curve_max_m"] <= r["tracking_max_m"] + 1e-6, r["entry"]


def test_noise_rows_only_for_the_network(tiny_run):
    results, _, _ = tiny_run
    sc = results["scenarios"][0]
    noisy = [r for r in sc["rows"] if r["noise"] != "none"]
    assert {r["family"] for r in noisy} == {"ours"} and len(noisy) == 2
    clean = _row(sc, compare.OURS)
    noisy_ptc = _row(sc, "FOZNN PTC + paper-robot noise")
    assert noisy_ptc["tracking_rms_m"] > clean["tracking_rms_m"]  # the noise is really injected


def test_missing_peers_are_reported_not_faked(tiny_run):
    results, _, md = tiny_run
    rows = {r["entry"] for r in results["scenarios"][0]["rows"]}
    missing = results["scenarios"][0]["missing"]
    for module, family in (("pink", "pink"), ("mink", "mink"), ("roboplan", "oink")):
        if importlib.util.find_spec(module) is None:
            reasons = [m["error"] for m in missing if m["family"] == family]
            assert reasons and all(r.startswith("n/a:") for r in reasons)
            assert not any(r.startswith(family) for r in rows)
    text = md.read_text()
    for m in missing:
        assert m["error"] in text


def test_report_and_figures_are_written(tiny_run):
    results, out, md = tiny_run
    text = md.read_text()
    assert "| entry | median [µs] |" in text and compare.OURS in text
    assert "python bench/compare.py --out" in text and results["machine"]["cpu"] in text
    assert "Dominant part" in text and "fitted exponent" in text
    for name in ("step_times.png", "scaling.png", "tracking_clover.png"):
        assert (out / name).stat().st_size > 1000
        assert f"benchmarks/{name}" in text


def test_scaling_and_profile_figures_are_sane(tiny_run):
    results, _, _ = tiny_run
    for key in ("scaling_random", "scaling_chains"):
        block = results[key]
        assert [r["size"] for r in block["rows"]] == (
            [7, 14] if key == "scaling_random" else [7, 9]
        )
        for r in block["rows"]:
            assert all(r[c] > 0 and math.isfinite(r[c]) for c in block["timed"])
        assert all(math.isfinite(f["exponent_all"]) for f in block["fits"].values())
    prof = results["profile"]
    top = [p for p in prof["parts"] if p["top_level"]]
    assert sum(p["share"] for p in top) == pytest.approx(1.0, abs=0.02)
    assert all(p["us_per_step"] >= 0 for p in prof["parts"])


def test_fit_exponent_recovers_a_power_law():
    sizes = [7, 14, 28, 56, 112]
    fit = compare_scaling.fit_exponent(sizes, [3.0 * n**2.5 for n in sizes])
    assert fit["exponent_all"] == pytest.approx(2.5)
    assert fit["exponent_upper"] == pytest.approx(2.5)


def test_chain_urdf_is_a_serial_chain_with_a_flange():
    model = pin.buildModelFromXML(compare_scaling.chain_urdf(12, length=1.2))
    assert model.nq == 12 and model.existFrame("flange")
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(12))
    tip = data.oMf[model.getFrameId("flange")].translation
    np.testing.assert_allclose(tip, [0.0, 0.0, 1.2], atol=1e-12)  # straight up at q = 0


def test_limited_urdf_carries_the_paper_limits():
    model = pin.buildModelFromXML(compare_entries.limited_urdf_text(0.65))
    np.testing.assert_allclose(model.lowerPositionLimit, PAPER_LOWER_LIMITS)
    np.testing.assert_allclose(model.upperPositionLimit, PAPER_UPPER_LIMITS)
    np.testing.assert_allclose(model.velocityLimit, 0.65)


class _Crashing(compare_entries.Entry):
    name, family = "crashes", "test"

    def start(self, theta0):
        return np.zeros(7)

    def command(self, t, theta):
        if t > 0.05:
            raise RuntimeError("boom")
        return np.full(7, 0.7)  # above the 0.65 rad/s bound


def test_run_scenario_isolates_a_crash_and_counts_violations():
    scenario = compare_entries.Scenario(rate=100.0, duration=0.2)
    qp = compare_entries.make_entry("qp", scenario, backend="daqp")
    assert not isinstance(qp, str)
    runs = compare.run_scenario(scenario, [_Crashing(scenario), qp], log=lambda _: None, block=3)
    crash, good = runs
    assert crash.error is not None and "boom" in crash.error and good.error is None
    kin = compare.ArmKinematics()
    m = compare.metrics(crash, scenario, compare.tracking_errors(crash, scenario, kin))
    assert not m["completed"] and m["velocity_limit_violations"] == m["ticks"] == 5
    assert m["max_velocity_ratio"] == pytest.approx(0.7 / 0.65)
    g = compare.metrics(good, scenario, compare.tracking_errors(good, scenario, kin))
    assert g["ticks"] == 20 and g["velocity_limit_violations"] == 0


def test_target_streams_are_in_the_benchmark(tiny_run):
    results, out, _ = tiny_run
    by_label = {sc["label"]: sc for sc in results["scenarios"]}
    jumps, pose = by_label["stream-jumps@100Hz"], by_label["stream-pose@100Hz"]
    assert (out / "streams" / "stream-jumps.csv").is_file()
    for sc in (jumps, pose):
        ours = _row(sc, "FOZNN PTC")
        qp = _row(sc, "QP per tick (daqp)")
        assert ours["completed"] and qp["completed"]
        assert ours["velocity_limit_violations"] == 0 and ours["angle_limit_violations"] == 0
        assert ours["tracking_max_m"] < 1e-3
    assert pose["scenario"]["task"] == "pose"
    assert _row(pose, "FOZNN PTC")["orientation_max_rad"] < 1e-3
    assert "orientation_max_rad" not in _row(jumps, "FOZNN PTC")


class _RecordingIK:
    """A stand-in for the pink/mink module: solve_ik records its call and returns a fixed
    command, or raises when told to (the tools are not installed in the main venv)."""

    def __init__(self, fail: bool = False) -> None:
        self.calls: list[tuple] = []
        self.fail = fail

    def solve_ik(
        self, configuration: _Recorder, tasks: list, dt: float, **options: object
    ) -> np.ndarray:
        self.calls.append((configuration.theta.copy(), tuple(tasks), dt, options))
        if self.fail:
            raise RuntimeError("infeasible")
        return np.full(7, 0.1)


class _Recorder:
    """Configuration, frame task and posture task stand-ins: they keep what they are given."""

    def __init__(self) -> None:
        self.theta = np.zeros(7)
        self.target = None

    def update(self, theta: np.ndarray) -> None:
        self.theta = np.array(theta, dtype=float)

    def set_target(self, target: object) -> None:
        self.target = target


@pytest.mark.parametrize("fail", [False, True])
def test_solve_ik_entries_share_start_and_tick(fail: bool) -> None:
    class Entry(compare_entries._SolveIKEntry):
        family = "pink"
        _solve_options = {"safety_break": False}  # noqa: RUF012

        def __init__(self, scenario: compare_entries.Scenario) -> None:
            super().__init__(scenario)
            self._ik, self.qp_solver, self.limits = _RecordingIK(fail), "daqp", ["limits"]
            self.configuration, self.frame_task, self.posture = None, _Recorder(), _Recorder()

        def _load_configuration(self, theta0: np.ndarray) -> None:
            self.configuration = _Recorder()

        def _frame_target(self, t: float) -> tuple[float, np.ndarray]:
            return (t, self.configuration.theta.copy())

    scenario = compare_entries.Scenario(rate=100.0)
    entry = Entry(scenario)
    theta0 = np.asarray(scenario.start_pose, dtype=float)
    y0 = entry.start(theta0)
    np.testing.assert_array_equal(entry.posture.target, theta0)  # posture at the start pose
    y1 = entry.command(0.01, theta0 + 0.01)
    assert [c[0].tolist() for c in entry._ik.calls] == [theta0.tolist(), (theta0 + 0.01).tolist()]
    assert entry._ik.calls[0][1:] == (
        (entry.frame_task, entry.posture),
        0.01,
        {"solver": "daqp", "limits": ["limits"], "safety_break": False},
    )
    t, theta = entry.frame_task.target  # re-targeted from the updated configuration
    assert t == 0.01 and np.array_equal(theta, theta0 + 0.01)
    expected = np.zeros(7) if fail else np.full(7, 0.1)  # a failed solve: previous y clipped
    np.testing.assert_array_equal(y0, expected)
    np.testing.assert_array_equal(y1, expected)
    assert entry.failures == (2 if fail else 0)


def test_the_core_entry_clips_its_command_to_the_smoothed_bounds():
    """The solver-tick-only row keeps the scope of the FOZNN row when issue 11 measured it:
    set_measurement, the step and the command clipped to the smoothed bounds d^-(theta_k),
    d^+(theta_k) (the planner's own problem's), bit for bit what np.clip gives, on the
    clover and for a solver state far outside the bounds (the last tick), where it binds."""
    scenario = compare_entries.Scenario(path="clover", rate=1000.0, duration=1.0)
    entry = compare_entries.make_entry("znn-core", scenario)
    assert not isinstance(entry, str), entry
    theta = np.array(scenario.start_pose, dtype=float)
    y = entry.start(theta)
    for k in range(1, 800):
        theta = theta + scenario.h * y
        if k == 799:  # a wild state, every joint beyond its bound, near two joint limits
            entry._solver.z[:7] = [5.0, 5.0, 3.0, -5.0, -5.0, 4.0, 3.0]
            theta[1] = PAPER_UPPER_LIMITS[1] - 0.01  # (inside the limits' buffers: the
            theta[3] = PAPER_LOWER_LIMITS[3] + 0.01  # smoothed bounds shrink there)
        z = entry._solver.z[:7].copy()  # the command the previous step computed
        y = entry.command(k * scenario.h, theta)
        lower, upper = entry._problem.velocity_bounds(theta)
        assert np.array_equal(y, np.clip(z, lower, upper)), k
    assert np.all((y == lower) | (y == upper)) and np.all(np.abs(y) <= 0.65)
    assert abs(y[1]) < 1e-3 and abs(y[3]) < 1e-3  # not the hardware clip: the smoothed bounds
