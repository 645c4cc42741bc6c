# SPDX-License-Identifier: Apache-2.0
"""Reliability of the pure layers (no ROS): fuzz the planner's tick, its parameter validation
and reconfiguration, and the simulator's command input with malformed data.

Invariants checked on every tick (issue 7):

* :meth:`Planner.step` never raises;
* the command is 7 finite velocities within [velocity_lower, velocity_upper] of the config in
  force, the reference positions are finite;
* a zero (hold) command always carries a reason code other than ``ok``/``clamped``, and the
  reason is the one the injected fault calls for (non-finite/mis-shaped -> ``nonfinite_state``,
  old state -> ``stale_state``, a 1 rad jump in one period or a finite absurd angle ->
  ``implausible_state``, a flange error above the limit -> ``tracking_fault``);
* after the faults stop the planner commands again (non-latched faults);
* a rejected configuration leaves the active one in force.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from foznn_planner import parameters as P
from foznn_planner.core.kinematics import ROS_INITIAL_POSE
from foznn_planner.core.planner import REASONS, Planner
from foznn_planner.core.status import Status
from foznn_planner.parameters import planner_config, updated
from sim_bridge.simulator import VELOCITY_LIMITS, Simulator

PERIOD = 1e-3
BASE = planner_config(path_period=4.0, path_size=0.03, path_cycles=0)
HOLD_REASONS = set(REASONS) - {"ok", "clamped", "time_scaled"}  # every reason that commands zero
# status fields that must always be finite: t, step_time, deadline_misses, active, recovered,
# commanded (residual/tracking error are NaN without a valid state; state_age inf without one)
ALWAYS_FINITE = [0, 3, 4, 5, 6, 8]


def check_output(planner: Planner, label: str) -> None:
    """The per-tick invariants of the module docstring (except the reason mapping)."""
    out, cfg = planner.out, planner.config
    v = out.velocities
    assert v.shape == (7,), label
    assert np.isfinite(v).all(), f"{label}: non-finite command {v}"
    assert np.all(v >= np.array(cfg.limits.velocity_lower)) and np.all(
        v <= np.array(cfg.limits.velocity_upper)
    ), f"{label}: {v} outside the velocity limits"
    assert np.isfinite(out.positions).all(), f"{label}: non-finite positions {out.positions}"
    assert np.isfinite(out.status[ALWAYS_FINITE]).all(), f"{label}: status {out.status}"
    assert out.reason in REASONS, label
    if out.commanded:
        assert out.reason in ("ok", "clamped", "time_scaled"), label
    else:
        assert out.reason in HOLD_REASONS, f"{label}: zero command with reason {out.reason}"
        assert not v.any(), f"{label}: hold with a non-zero command {v}"


# ---------------------------------------------------------------------------- tick fuzz
FAULTS = (
    "nan",
    "inf",
    "short",
    "long",
    "matrix",
    "none",
    "huge",
    "text",
    "qd_nan",
    "qd_short",
    "t_nan",
    "t_inf",
    "t_back",
    "age_nan",
    "age_stale",
    "age_inf",
    "age_negative",
    "burst",
)


def malformed(
    rng: np.random.Generator, kind: str, q: np.ndarray, t: float, age: float, timeout: float
) -> tuple[float, Any, Any, float, str | None]:
    """One malformed tick input: (t, q, qd, age, the reason it must give or None)."""
    bad_q: Any = q.copy()
    qd: Any = np.zeros(7)
    expect: str | None = "nonfinite_state"
    i = int(rng.integers(7))
    if kind == "nan":
        bad_q[i] = math.nan
    elif kind == "inf":
        bad_q[i] = rng.choice([math.inf, -math.inf])
    elif kind == "short":
        bad_q = q[: int(rng.integers(0, 7))]
    elif kind == "long":
        bad_q = np.concatenate([q, rng.normal(size=int(rng.integers(1, 5)))])
    elif kind == "matrix":
        bad_q = np.tile(q, (2, 1))
    elif kind == "none":
        bad_q, expect = None, None  # "no state": stale_state once started, else waiting
    elif kind == "huge":  # finite but absurd: no NaN out, commands bounded, any reason
        bad_q[i] = rng.choice([1e300, -1e300, 1e12])
        expect = None
    elif kind == "text":
        bad_q = ["a"] * 7
        expect = None  # caught inside the tick (solver_error) or rejected
    elif kind == "qd_nan":
        qd = np.full(7, math.nan)
    elif kind == "qd_short":
        qd = np.zeros(3)
    elif kind == "t_nan":
        t = math.nan
    elif kind == "t_inf":
        t = math.inf
    elif kind == "t_back":
        t = t - float(rng.uniform(0.001, 5.0))
        expect = None
    elif kind == "age_nan":
        age = math.nan
    elif kind == "age_inf":
        age = math.inf
    elif kind == "age_stale":
        age = timeout * float(rng.uniform(1.01, 1000.0))
        expect = "stale_state"
    elif kind == "age_negative":
        age = -float(rng.uniform(0.0, 1.0))
        expect = None
    elif kind == "burst":  # the same tick instant again (a burst of states, no time passed)
        expect = None
    return t, bad_q, qd, age, expect


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_fuzz_malformed_joint_states_keep_the_invariants(seed):
    """2000 ticks per seed on a kinematic plant, ~25 % of them malformed."""
    rng = np.random.default_rng(seed)
    planner = Planner(BASE)
    q = np.array(ROS_INITIAL_POSE)
    t = 0.0
    counts: dict[str, int] = {}
    since_fault = 0
    commanded_after_faults = restarts = 0
    for k in range(2000):
        t += PERIOD
        label = f"seed {seed} tick {k}"
        if k > 20 and rng.random() < 0.25:
            kind = str(rng.choice(FAULTS))
            tt, qq, qd, age, expect = malformed(rng, kind, q, t, 0.0, BASE.safety.state_timeout)
            label += f" ({kind})"
            if kind == "burst":
                for _ in range(int(rng.integers(2, 6))):
                    planner.step(t - PERIOD, q, None, 0.0)
                    check_output(planner, label)
            out = planner.step(tt, qq, qd, age)
            check_output(planner, label)
            if expect is not None:
                assert out.reason == expect, f"{label}: {out.reason} ({out.detail})"
            counts[out.reason] = counts.get(out.reason, 0) + 1
            since_fault = 0
            if out.reason == "tracking_fault":  # a huge glitch latches the fault (documented)
                assert kind == "huge", label
                planner.start(t, q)  # the operator's restart
                restarts += 1
        else:
            out = planner.step(t, q, None, 0.0)
            check_output(planner, label)
            since_fault += 1
            if since_fault > 5:  # recovered within a few ticks of the last fault
                assert out.commanded, f"{label}: still {out.reason} ({out.detail})"
                commanded_after_faults += 1
        q = q + PERIOD * out.velocities  # the kinematic arm applies the command
    assert counts.get("nonfinite_state", 0) > 100
    assert counts.get("stale_state", 0) > 10
    assert commanded_after_faults > 200
    assert restarts < 0.1 * sum(counts.values())
    assert np.isfinite(q).all()


def _running(cfg=BASE, ticks: int = 300) -> tuple[Planner, np.ndarray, int]:
    """A planner tracking on the ideal plant for ``ticks`` periods: (planner, q, next k)."""
    planner = Planner(cfg)
    q = np.array(ROS_INITIAL_POSE)
    for k in range(1, ticks):
        out = planner.step(k * PERIOD, q, None, 0.0)
        q = q + PERIOD * out.velocities
    assert out.commanded
    return planner, q, ticks


def test_one_radian_jump_is_implausible_and_latches_when_it_persists():
    """A 1 rad jump of joint 2 within one period (2.09 rad/s hardware limit): zero command,
    ``implausible_state`` naming the joint; one glitch tick does not latch (the next true
    reading commands again); implausible_latch_ticks in a row latch until restart."""
    planner, q, k = _running()
    jumped = q.copy()
    jumped[1] += 1.0  # a sudden 1 rad jump of joint 2 (a glitch)
    out = planner.step(k * PERIOD, jumped, None, 0.0)
    check_output(planner, "jump")
    assert out.reason == "implausible_state" and "joint 2 moved 1 rad" in out.detail, out.detail
    assert not planner.latched
    out = planner.step((k + 1) * PERIOD, q, None, 0.0)  # the true pose again: commands
    assert out.commanded, (out.reason, out.detail)
    k += 2
    ticks = BASE.safety.implausible_latch_ticks
    for i in range(ticks):
        out = planner.step((k + i) * PERIOD, jumped, None, 0.0)
        assert out.reason == "implausible_state" and not out.velocities.any()
        assert bool(planner.latched) == (i == ticks - 1), i  # latched at exactly N in a row
    k += ticks
    for i in range(100):  # latched: the true pose does not release it, nor does a stale one
        age = 1.0 if i % 2 else 0.0
        out = planner.step((k + i) * PERIOD, q, None, age)
        check_output(planner, "latched")
        assert out.reason == "implausible_state" and "latched" in out.detail
    planner.restart()  # the operator's ~/restart
    out = planner.step((k + 100) * PERIOD, q, None, 0.0)
    out = planner.step((k + 101) * PERIOD, q, None, 0.0)
    assert out.commanded


@pytest.mark.parametrize(
    ("joint", "value", "words"),
    [
        (6, 20.0, "joint 7 reads 20 rad"),
        (6, 1e308, "joint 7 reads 1e+308 rad"),
        (0, -4.0, "joint 1 reads -4 rad"),
        (0, 2 * math.pi, "joint 1 reads 6.28319 rad"),  # off by 2 pi from 0
    ],
    ids=["plus_20", "1e308", "minus_4", "two_pi"],
)
def test_finite_readings_outside_the_limits_are_implausible(joint, value, words):
    """Measured 2: +20 rad on joint 7 (limit 2.97), 1e308, a joint off by 2 pi were `ok`."""
    planner, q, k = _running()
    bad = q.copy()
    bad[joint] = value
    out = planner.step(k * PERIOD, bad, None, 0.0)
    check_output(planner, "bad")
    assert out.reason == "implausible_state" and words in out.detail, out.detail
    assert math.isnan(out.status[2])  # no tracking error of an implausible reading


def test_readings_just_inside_the_margin_pass_the_gate():
    """0.09 rad beyond the URDF's hard limit is still plausible (margin 0.1 rad) and
    0.11 rad is not; before the start (a measured start pose)."""
    from foznn_planner.core.robot import RIZON4

    q = np.array(ROS_INITIAL_POSE)
    for extra, plausible in ((0.09, True), (0.11, False)):
        planner = Planner(BASE)
        q1 = q.copy()
        q1[6] = RIZON4.hard_upper[6] + extra
        out = planner.step(PERIOD, q1, None, 0.0)
        assert (out.reason != "implausible_state") == plausible, (extra, out.reason)


def test_jump_check_allows_the_hardware_velocity_over_the_stamp_interval():
    """A 0.2 rad move of joint 1 (2.0944 rad/s) needs 0.2 / 2.0944 - 0.02 = 75.5 ms between
    the stamps: 80 ms passes, 70 ms is implausible (the state age moves the stamp)."""
    for gap, plausible in ((0.080, True), (0.070, False)):
        planner, q, k = _running()
        moved = q.copy()
        moved[0] += 0.2
        t = k * PERIOD + gap
        out = planner.step(t, moved, None, 0.0)  # a fresh state stamped `gap` later
        assert (out.reason != "implausible_state") == plausible, (gap, out.reason, out.detail)
        planner, q, k = _running()
        # the same, the state stamped `gap` after the last one but 10 ms old on arrival
        out = planner.step(k * PERIOD + gap + 0.01, moved, None, 0.01)
        assert (out.reason != "implausible_state") == plausible, (gap, out.reason)


def test_a_plausible_push_latches_a_tracking_fault_until_restart():
    """The arm pushed away at 1 rad/s on joint 2 (below its hardware limit: a collision, not a
    glitch): the flange error passes 0.1 m, tracking_fault latches; the pose back does not
    release it; start() (the restart) does."""
    planner, q, k = _running()
    pushed = q.copy()
    reasons = []
    for i in range(400):
        pushed[1] += PERIOD * 1.0
        out = planner.step((k + i) * PERIOD, pushed, None, 0.0)
        check_output(planner, "push")
        reasons.append(out.reason)
    assert "implausible_state" not in reasons
    assert reasons[-1] == "tracking_fault" and "flange error" in out.detail
    k += 400
    for i in range(100):  # latched: back to the old pose does not release it
        out = planner.step((k + i) * PERIOD, q, None, 0.0)
        check_output(planner, "latched")
        assert out.reason == "tracking_fault"
    planner.start((k + 100) * PERIOD, q)  # an explicit restart releases it
    for i in range(101, 120):
        out = planner.step((k + i) * PERIOD, q, None, 0.0)
    assert out.commanded


def test_a_latched_fault_wins_over_stale_and_missing_states():
    """Measured 9: with the tracking fault latched, a stale state was reported
    ``stale_state``; the latched reason wins (stale, missing and non-finite states)."""
    planner, q, k = _running()
    far = q.copy()
    for i in range(400):  # a plausible push into the tracking fault
        far[1] += PERIOD * 1.0
        out = planner.step((k + i) * PERIOD, far, None, 0.0)
    assert planner.latched == "tracking_fault"
    k += 400
    for i, (qq, age) in enumerate(
        [(far, 1.0), (None, 0.0), (far, math.inf), (np.full(7, math.nan), 0.0), (far, 0.0)]
    ):
        out = planner.step((k + i) * PERIOD, qq, None, age)
        assert out.reason == "tracking_fault" and not out.velocities.any(), (i, out.reason)


def test_small_jump_below_the_fault_limit_stays_bounded():
    """A 50 mrad step on every joint within 1 ms (faster than the hardware velocity: held
    as implausible for the few ticks until the stamps explain it), bounded commands, then
    tracking again."""
    planner = Planner(BASE)
    q = np.array(ROS_INITIAL_POSE)
    held = 0
    for k in range(1, 400):
        if k == 200:
            q = q + 0.05  # 50 mrad on every joint: under the 0.1 m flange-error limit
        out = planner.step(k * PERIOD, q, None, 0.0)
        check_output(planner, f"tick {k}")
        held += out.reason == "implausible_state"
        q = q + PERIOD * out.velocities
    assert out.commanded
    # 2.0944 rad/s x (ds + 20 ms) < 50 mrad until ds = 4 ms: ticks 200..202 held
    assert held == 3 and not planner.latched


def test_stale_age_exactly_at_and_beyond_the_timeout():
    planner = Planner(BASE)
    q = np.array(ROS_INITIAL_POSE)
    for k in range(1, 50):
        planner.step(k * PERIOD, q, None, 0.0)
    out = planner.step(50 * PERIOD, q, None, BASE.safety.state_timeout)
    assert out.commanded  # "older than" the timeout: at the timeout it is still fresh
    out = planner.step(51 * PERIOD, q, None, BASE.safety.state_timeout * 1.001)
    assert out.reason == "stale_state" and not out.velocities.any()
    out = planner.step(52 * PERIOD, q, None, 0.0)
    assert out.commanded


def test_never_started_planner_waits_on_bad_input():
    planner = Planner(BASE)
    for k, (q, age) in enumerate(
        [(None, 0.0), (np.array(ROS_INITIAL_POSE), 1.0), (np.full(7, math.nan), 0.0)]
    ):
        out = planner.step((k + 1) * PERIOD, q, None, age)
        check_output(planner, str(k))
        assert not planner.started
        assert out.reason in ("waiting", "nonfinite_state")


# ---------------------------------------------------------------------------- numerics
@pytest.mark.parametrize(
    "case",
    ["too_fast", "singular", "infeasible_bounds", "at_limit", "too_fast_eq21", "bounds_eq21"],
)
def test_hard_numerics_give_bounded_commands_and_a_reason(case):
    """A target out of reach, a singular pose, bounds that cannot hold, a joint on its limit;
    with time scaling (the default) and with eq. 21 (``*_eq21``)."""
    q0 = np.array(ROS_INITIAL_POSE)
    cfg = BASE
    eq21 = case.endswith("_eq21")
    if eq21:
        cfg = updated(BASE, time_scaling=False)
        case = {"too_fast_eq21": "too_fast", "bounds_eq21": "infeasible_bounds"}[case]
    if case == "too_fast":  # 0.5 m clover in 0.5 s: far beyond 0.65 rad/s
        cfg = updated(cfg, path_size=0.5, path_period=0.5)
    elif case == "singular":  # elbow almost straight (2 deg): the arm stretched out
        q0[3] = math.radians(2.0)
    elif case == "infeasible_bounds":  # 1 mrad/s cannot follow the path
        cfg = updated(cfg, velocity_lower=(-0.001,) * 7, velocity_upper=(0.001,) * 7)
    elif case == "at_limit":  # joint 4 a hair inside its upper limit, the path pushing on
        q0[3] = BASE.limits.joint_upper[3] - 1e-4
    planner = Planner(cfg)
    q = q0.copy()
    reasons: dict[str, int] = {}
    saturated = 0
    for k in range(1, 1500):
        out = planner.step(k * PERIOD, q, None, 0.0)
        check_output(planner, f"{case} tick {k}")
        reasons[out.reason] = reasons.get(out.reason, 0) + 1
        saturated += int(np.abs(out.velocities).max() >= 0.99 * cfg.limits.velocity_upper[0])
        q = q + PERIOD * out.velocities
    assert np.isfinite(q).all()
    lower, upper = np.array(cfg.limits.joint_lower), np.array(cfg.limits.joint_upper)
    assert np.all(q >= lower - 1e-3) and np.all(q <= upper + 1e-3), (case, q)
    if case == "too_fast" and eq21:  # reported: the flange-error fault latches
        assert reasons.get("tracking_fault", 0) > 0, reasons
    if case == "infeasible_bounds" and eq21:  # the command rides the (smoothed) bounds and
        assert saturated > 0.5 * sum(reasons.values()), (saturated, reasons)  # the residual
        assert out.status[1] > 0.1, out.status  # ||eps|| reports that the QP cannot hold
    if case in ("too_fast", "infeasible_bounds") and not eq21:  # the path slows down instead
        assert "tracking_fault" not in reasons and reasons.get("time_scaled", 0) > 0, reasons
        assert out.status[Status.TRACKING_ERROR] < 1e-3, out.status  # on the curve
        assert out.status[Status.PATH_RATE] < 1.0, out.status


# ---------------------------------------------------------------------------- parameters
def _bad_value(rng: np.random.Generator, spec: P.ParamSpec) -> Any:
    """A random (mostly invalid) value for a parameter of the table."""
    kind = int(rng.integers(8))
    lo = spec.minimum if spec.minimum is not None else -1e6
    hi = spec.maximum if spec.maximum is not None else 1e6
    if spec.type in ("double", "integer"):
        options: list[Any] = [
            math.nan,
            math.inf,
            -math.inf,
            lo - 1.0 - abs(lo),
            hi + 1.0 + abs(hi),
            "0.5",
            None,
            float(rng.uniform(lo, hi)),
        ]
        if spec.type == "integer":
            options[-1] = int(rng.integers(int(lo), int(min(hi, 1e6)) + 1))
            options[0] = 1.5
        else:
            options[1] = int(rng.integers(0, 3))  # an int for a double
        return options[kind]
    if spec.type == "double_array":
        n = spec.length or 7
        good = [float(v) for v in rng.uniform(lo, hi, n)]
        options = [
            good[: n - 1],
            good + [0.0],
            [math.nan] * n,
            [hi + 1.0] * n,
            ["x"] * n,
            [0] * n,
            [],
            good,
        ]
        return options[kind]
    if spec.type == "string":
        options = [
            "",
            "PTC",
            "nonsense",
            3,
            None,
            "sine:",
            "constant:nan",
            (spec.choices or ("none",))[0],
        ]
        return options[kind]
    if spec.type == "string_array":
        options = [
            ["joint1"] * 7,
            ["a"],
            [],
            [""] * 7,
            [1] * 7,
            None,
            [f"j{i}" for i in range(7)],
            list(spec.default),
        ]
        return options[kind]
    options = ["yes", 1, 0, None, True, False, 2.0, "true"]  # bool
    return options[kind]


def test_fuzz_parameter_sets_are_validated_with_a_reason():
    """2000 random parameter sets: validate() gives None or a reason naming a parameter;
    accepted sets build a config that the running planner accepts and obeys; rejected
    PlannerConfigs leave the active one in force and the planner running."""
    rng = np.random.default_rng(7)
    planner = Planner(BASE)
    q = np.array(ROS_INITIAL_POSE)
    t = 0.0
    base_values = P.defaults()
    base_values.update(path_period=4.0, path_size=0.03, path_cycles=0)
    names = [s.name for s in P.PARAMETERS]
    accepted = rejected = core_rejected = 0
    for trial in range(2000):
        values = dict(base_values)
        changed = list(rng.choice(names, size=int(rng.integers(1, 4)), replace=False))
        for name in changed:
            values[name] = _bad_value(rng, P.by_name(name))
        reason = P.validate(values)
        if reason is None:
            config = P.build_config(values)  # must not raise
            if config.rate == BASE.rate and config.joint_names == BASE.joint_names:
                planner.reconfigure(config)
                accepted += 1
        else:
            assert isinstance(reason, str) and reason
            mentioned = any(n in reason for n in changed) or "velocity" in reason
            assert mentioned, (changed, reason)
            rejected += 1
            # the same values straight into the core: rejected, active config kept
            kwargs = {
                n: tuple(v) if isinstance(v, list) else v
                for n, v in values.items()
                if P.by_name(n).field is not None
            }
            before = planner.config
            try:
                planner.reconfigure(planner_config(**kwargs))
            except ValueError:
                core_rejected += 1
                assert planner.config is before
        for _ in range(3):
            t += PERIOD
            out = planner.step(t, q, None, 0.0)
            check_output(planner, f"trial {trial} {changed}")
            q = q + PERIOD * out.velocities
        if planner.out.reason == "tracking_fault":  # a new path/limit may latch it: restart
            planner.start(t, q)
    assert accepted > 100 and rejected > 1000 and core_rejected > 0.5 * rejected


def test_rejected_reconfigure_keeps_the_old_config_and_the_planner_runs():
    planner = Planner(BASE)
    q = np.array(ROS_INITIAL_POSE)
    for k in range(1, 100):
        planner.step(k * PERIOD, q, None, 0.0)
    active = planner.config
    for bad in (
        dict(alpha=0.0),
        dict(task_gain=5000.0),
        dict(rate=500.0),
        dict(velocity_upper=(-1.0,) * 7),
        dict(joint_names=("a",) * 7),
        dict(start_pose=(9.0,) * 7),
        dict(noise="gauss"),
        dict(path_cycles=-1),
        dict(state_timeout=math.nan),
        dict(scheme="pid"),
    ):
        with pytest.raises(ValueError):
            planner.reconfigure(updated(active, **bad))
        out = planner.step(planner._t_last + PERIOD, q, None, 0.0)
        assert planner.config == active, bad
        assert out.commanded, (bad, out.reason)


@pytest.mark.parametrize(
    "bad",
    [
        dict(alpha="0.5"),
        dict(path_cycles=math.inf),
        dict(noise=3),
        dict(latency_compensation="yes"),
    ],
    ids=["alpha_str", "cycles_inf", "noise_int", "latency_str"],
)
def test_core_config_rejects_wrong_types_with_a_named_value_error(bad):
    """Wrong-typed values straight into the core: a ValueError naming the field (these were
    TypeError / OverflowError / AttributeError, and the string flag was accepted)."""
    with pytest.raises(ValueError, match=next(iter(bad))):
        updated(BASE, **bad)


# ---------------------------------------------------------------------------- simulator
@pytest.fixture(scope="module")
def sim(simulator) -> Simulator:
    return simulator(command_timeout=0.05)


def test_fuzz_simulator_commands(sim):
    """NaN/inf, wrong length, non-numeric and absurd commands: invalid ones raise ValueError
    and never reach the physics; absurd finite ones are clipped to the velocity limits."""
    rng = np.random.default_rng(11)
    vmax = np.array(VELOCITY_LIMITS)
    h = sim.config.control_period
    rejected = applied = 0
    for trial in range(600):
        kind = int(rng.integers(9))
        good = rng.uniform(-0.2, 0.2, 7)
        cmd: Any
        if kind == 0:
            cmd = good.copy()
            cmd[int(rng.integers(7))] = math.nan
        elif kind == 1:
            cmd = np.full(7, rng.choice([math.inf, -math.inf]))
        elif kind == 2:
            cmd = good[: int(rng.integers(0, 7))]
        elif kind == 3:
            cmd = np.concatenate([good, good])
        elif kind == 4:
            cmd = ["fast"] * 7
        elif kind == 5:
            cmd = None
        elif kind == 6:
            cmd = [[1.0, 2.0], [3.0]]  # ragged
        elif kind == 7:  # absurd but finite
            cmd = rng.choice([1e300, -1e300, 1e6, -1e6], 7)
        else:
            cmd = good
        ref_before = sim.position_reference
        pending = len(sim._pending)
        valid = kind >= 7
        if valid:
            sim.apply_command(cmd)
            applied += 1
        else:
            with pytest.raises(ValueError):
                sim.apply_command(cmd)
            assert len(sim._pending) == pending, f"trial {trial}: queued an invalid command"
            rejected += 1
        state = sim.step_control_period()
        for arr in (state.positions, state.velocities, state.efforts):
            assert np.isfinite(arr).all(), f"trial {trial} kind {kind}"
        ref_step = np.abs(sim.position_reference - ref_before)
        assert np.all(ref_step <= vmax * h + 1e-12), f"trial {trial}: reference jumped"
        q = sim.true_positions()
        assert np.all(q >= sim.lower_limits - 0.05) and np.all(q <= sim.upper_limits + 0.05)
        if kind == 7 and trial % 50 == 0:  # pull back towards the middle now and then
            sim.reset()
    assert rejected > 300 and applied > 100


def test_simulator_holds_after_invalid_commands_only(sim):
    """Only invalid commands after a good one: the arm holds after command_timeout."""
    sim.reset()
    sim.apply_command([0.3] * 7)
    for _ in range(10):
        sim.step_control_period()
    steps = int(round(sim.config.command_timeout / sim.config.control_period)) + 5
    for _ in range(steps):
        with pytest.raises(ValueError):
            sim.apply_command([math.nan] * 7)
        state = sim.step_control_period()
    assert state.holding
    ref = sim.position_reference
    for _ in range(20):
        sim.step_control_period()
    np.testing.assert_array_equal(sim.position_reference, ref)


@pytest.mark.parametrize("stale_first", [False, True])
def test_after_a_stale_state_the_gate_starts_again_from_the_next_reading(stale_first):
    """Seen in a loaded fresh-clone run: the simulator killed and restarted (its clock back
    at 0, the arm in the initial pose), the planner's first reading of the new one 4.5 ms of
    stamp time from its reference and 0.062 rad away: implausible_state, latched.  After a
    stale state (contact lost) the next fresh reading starts the gate's reference, as at
    start-up; without one the same jump is still implausible."""
    planner = Planner(BASE)
    q = np.array(ROS_INITIAL_POSE)
    for k in range(1, 300):
        out = planner.step(k * PERIOD, q, None, 0.0)
        q = q + PERIOD * out.velocities
    t = 300 * PERIOD
    age = 2.05 * BASE.safety.state_timeout
    if stale_first:  # the watchdog's hold: the last reading, older than the timeout
        out = planner.step(t, q, None, age)
        assert out.reason == "stale_state"
    jumped = q.copy()
    jumped[1] += 0.062  # more than 2.0944 rad/s x (4.5 ms + 20 ms tolerance) = 51 mrad
    reference = t - age if stale_first else t - PERIOD  # the gate's last reading time
    out = planner.step(reference + 4.5e-3, jumped, None, 0.0)
    if stale_first:
        assert out.commanded, (out.reason, out.detail)
        for k in range(1, 20):  # and it tracks on from there
            out = planner.step(reference + 4.5e-3 + k * PERIOD, jumped, None, 0.0)
            assert out.commanded, (k, out.reason, out.detail)
    else:
        assert out.reason == "implausible_state" and "joint 2 moved" in out.detail, out.detail
