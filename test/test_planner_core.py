# SPDX-License-Identifier: Apache-2.0
"""The pure planner runtime on a kinematic plant: tracking, safety layer, live reconfiguration."""

from __future__ import annotations

import math

import numpy as np
import pytest

from foznn_planner.core.kinematics import ROS_INITIAL_POSE
from foznn_planner.core.planner import Planner
from foznn_planner.core.plant import KinematicPlant
from foznn_planner.interfaces import STATUS_FIELDS, status_index
from foznn_planner.parameters import planner_config, updated

H = 1e-3
Q0 = np.array(ROS_INITIAL_POSE)
ERR = status_index("tracking_error")
RES = status_index("residual_norm")


def _run(planner: Planner, ticks: int, q: np.ndarray, k0: int = 0):
    """The planner on the shared kinematic plant from q at tick k0; returns (q, list of
    (status, v, reason, positions))."""
    rows = []
    plant = KinematicPlant(q, H, k0 * H)
    for _ in range(ticks):
        out = planner.step(plant.t, plant.theta, None, 0.0)
        rows.append((out.status.copy(), out.velocities.copy(), out.reason, out.positions.copy()))
        plant.step(out.velocities)
    return plant.theta, rows


@pytest.fixture(scope="module")
def clover_run(kinematics):
    """One full clover cycle (10 s) plus 0.2 s after the end, from the ROS initial pose."""
    planner = Planner(planner_config(), kinematics)
    q, rows = _run(planner, 10_201, Q0.copy())
    return planner, q, rows


def test_tracks_the_clover_like_the_kinematic_experiment(clover_run):
    planner, q, rows = clover_run
    status = np.array([r[0] for r in rows])
    assert status.shape[1] == len(STATUS_FIELDS)
    assert np.isfinite(status[:, :3]).all()
    active = status[:, status_index("commanded")] == 1.0
    after = active & (status[:, status_index("t")] >= planner.config.znn.t_c)
    assert after.sum() >= 9800
    assert status[after, ERR].max() <= 1e-3  # experiments/rizon.py accuracy after t_c
    assert status[after, RES].max() < 1e-3
    vel = np.array([r[1] for r in rows])
    assert np.isfinite(vel).all()
    assert np.all(np.abs(vel) <= 0.65 + 1e-12)
    # the cycle closes: back at the start pose (psi term) and the reference agrees
    assert np.max(np.abs(q - Q0)) < 5e-3
    assert np.max(np.abs(rows[-1][3] - q)) < 1e-9


def test_clean_stop_at_the_end_of_the_path(clover_run):
    planner, _, rows = clover_run
    assert planner.finished
    assert math.isclose(planner.tau, 10.0, abs_tol=1e-6)
    tail = rows[-150:]
    assert all(r[2] == "finished" for r in tail)
    assert all(not r[1].any() for r in tail)
    assert all(r[0][status_index("commanded")] == 0.0 for r in tail)


def test_first_tick_without_state_waits_and_never_raises(kinematics):
    planner = Planner(planner_config(), kinematics)
    out = planner.step(0.0, None)
    assert out.reason == "waiting" and not out.velocities.any() and not planner.started
    out = planner.step(0.001, [1.0, 2.0])  # wrong shape
    assert out.reason == "nonfinite_state" and not planner.started
    out = planner.step(0.002, Q0, None, state_age=1.0)  # too old to start from
    assert out.reason == "waiting" and not planner.started


def test_stale_state_holds_with_zero_velocity_and_pauses_the_path(kinematics):
    planner = Planner(planner_config(), kinematics)
    q, rows = _run(planner, 500, Q0.copy())
    assert rows[-1][2] == "ok" and np.abs(rows[-1][1]).max() > 1e-4
    tau = planner.tau
    ref = rows[-1][3]
    for k in range(500, 600):
        out = planner.step(k * H, q, None, state_age=0.2)  # > state_timeout 0.05 s
        assert out.reason == "stale_state"
        assert not out.velocities.any()
        assert out.status[status_index("commanded")] == 0.0
        assert out.status[status_index("state_age")] == pytest.approx(0.2)
        np.testing.assert_array_equal(out.positions, ref)  # the reference holds
    assert planner.tau == tau  # the path paused
    q, rows = _run(planner, 100, q, k0=600)  # fresh state again: resumes and tracks
    assert rows[-1][2] == "ok"
    assert planner.tau == pytest.approx(tau + 0.1, abs=1e-9)
    assert rows[-1][0][ERR] < 1e-3


def test_nonfinite_state_gives_a_zero_command(kinematics):
    planner = Planner(planner_config(), kinematics)
    q, _ = _run(planner, 200, Q0.copy())
    bad = q.copy()
    bad[3] = math.nan
    out = planner.step(0.2, bad, None, 0.0)
    assert out.reason == "nonfinite_state" and not out.velocities.any()
    out = planner.step(0.201, q, np.full(7, math.inf), 0.0)
    assert out.reason == "nonfinite_state" and not out.velocities.any()
    out = planner.step(0.202, q, None, math.nan)
    assert out.reason == "nonfinite_state"
    assert np.isfinite(out.velocities).all() and np.isfinite(out.positions).all()
    _, rows = _run(planner, 20, q, k0=203)
    assert rows[-1][2] == "ok"


def _after_every_step(solver, effect) -> None:
    """Run ``effect()`` after each of the solver's steps, whichever path took it: the compiled
    tick's step ends in ``finish_measured_step``, the step-by-step tick's (without numba,
    ``FOZNN_PURE_NUMPY=1``) in ``step``.  ``del solver.step, solver.finish_measured_step``
    undoes it."""
    for name in ("finish_measured_step", "step"):
        real = getattr(solver, name)

        def wrapped(*args, _real=real):
            report = _real(*args)
            effect()
            return report

        setattr(solver, name, wrapped)


def test_commands_are_clamped_to_the_velocity_limits(kinematics):
    planner = Planner(planner_config(), kinematics)
    q, _ = _run(planner, 100, Q0.copy())
    solver = planner.solver

    def wild():  # a solver that violates its own bounds
        solver.z[:7] = np.array([5.0, -5.0, 0.1, 5.0, -5.0, 0.0, 3.0])

    _after_every_step(solver, wild)
    out = planner.step(0.1, q, None, 0.0)  # steps into the wild y
    assert out.reason == "ok"
    out = planner.step(0.101, q, None, 0.0)  # and publishes it, clamped
    assert out.reason == "clamped" and out.commanded
    np.testing.assert_allclose(out.velocities, [0.65, -0.65, 0.1, 0.65, -0.65, 0.0, 0.65])


def test_solver_failure_gives_zero_then_recovers(kinematics):
    planner = Planner(planner_config(), kinematics)
    q, _ = _run(planner, 100, Q0.copy())
    solver = planner.solver

    def broken():
        raise np.linalg.LinAlgError("boom")

    _after_every_step(solver, broken)
    out = planner.step(0.1, q, None, 0.0)
    assert out.reason == "solver_error" and "boom" in out.detail
    assert not out.velocities.any()
    del solver.step, solver.finish_measured_step

    def nan_step():
        solver.z[2] = math.nan

    _after_every_step(solver, nan_step)
    out = planner.step(0.101, q, None, 0.0)  # re-initialised after the error, steps into NaN
    assert out.reason == "ok"
    out = planner.step(0.102, q, None, 0.0)
    assert out.reason == "nonfinite_command" and not out.velocities.any()
    del solver.step, solver.finish_measured_step  # the next active tick re-initialises
    q, rows = _run(planner, 50, q, k0=103)
    assert all(r[2] == "ok" for r in rows)
    assert np.isfinite(solver.z).all()
    assert rows[-1][0][ERR] < 1e-3


def _keep_the_network_state(data):
    """A recovery that fails: the solver keeps the network's own state (no QP answer)."""
    raise RuntimeError("no recovery in this test")


def _kicked_residuals(kinematics, change: dict, at: int = 2000, ticks: int = 2500):
    """Run alpha = 1; at tick ``at`` reconfigure with ``change`` and kick the arm by 0.02 rad.
    The kick makes the QP infeasible for some ticks, whose recovery (least squares within the
    bounds) would be the same for both alphas: the network keeps its own state here, so that
    its decay shows the scheme."""
    base = planner_config(alpha=1.0, feedback="measured")
    planner = Planner(base, kinematics)
    q = Q0.copy()
    res, configs = [], []
    for k in range(ticks):
        if planner.solver is not None:
            planner.solver._recover = _keep_the_network_state
        if k == at:
            planner.reconfigure(updated(base, **change))
            q = q + 0.02
        out = planner.step(k * H, q, None, 0.0)
        res.append(out.status[RES])
        configs.append(planner.solver.config)
        q = q + H * out.velocities
    return np.array(res), configs


def test_reconfigure_alpha_mid_run_takes_effect_at_the_next_tick(kinematics):
    same, cfg_same = _kicked_residuals(kinematics, {})
    slow, cfg_slow = _kicked_residuals(kinematics, {"alpha": 0.5})
    assert cfg_slow[1999].params.alpha == 1.0 and cfg_slow[2000].params.alpha == 0.5
    assert cfg_same[2000].params.alpha == 1.0
    np.testing.assert_array_equal(same[:2001], slow[:2001])
    # at t = 2 s the PTC gain t^(alpha - 1) halves: the kick decays visibly slower
    assert slow[2001] > same[2001]
    assert same[2050] < 0.1 * slow[2050]
    assert slow[-1] < 1e-6  # and it still converges


def test_reconfigure_validates_now_and_rejects_structural_changes(kinematics):
    planner = Planner(planner_config(), kinematics)
    with pytest.raises(ValueError, match="alpha"):
        planner.reconfigure(updated(planner.config, alpha=1.5))
    with pytest.raises(ValueError, match="rate"):
        planner.reconfigure(updated(planner.config, rate=500.0))
    with pytest.raises(ValueError, match="joint_lower_limits must be < joint_upper"):
        planner.reconfigure(updated(planner.config, joint_lower_limits=(3.0,) * 7))
    with pytest.raises(ValueError, match="task_gain / rate"):
        planner.reconfigure(updated(planner.config, task_gain=2500.0))
    assert planner.config == planner_config()


def test_period_change_keeps_the_path_phase_and_moves_the_end(kinematics):
    planner = Planner(planner_config(path_period=10.0), kinematics)
    q, rows = _run(planner, 3000, Q0.copy())
    before = planner.desired().position.copy()
    p_before = planner.path_time
    planner.reconfigure(updated(planner.config, path_period=7.0))
    q, rows = _run(planner, 1, q, k0=3000)
    assert planner.config.path.period == 7.0
    # the path time was rescaled (3 s of 10 -> 2.1 s of 7): desired position continuous
    assert p_before == pytest.approx(3.0, abs=2e-3)
    assert planner.path_time == pytest.approx(0.7 * p_before + H, abs=1e-9)
    assert np.linalg.norm(planner.desired().position - before) < 1e-3
    q, rows = _run(planner, 5000, q, k0=3001)  # the rest of the faster cycle: 4.9 s
    errs = np.array([r[0][ERR] for r in rows if r[2] in ("ok", "clamped")])
    assert errs.max() < 1e-3
    assert planner.finished
    assert planner.tau == pytest.approx(3.0 + 4.9, abs=2e-3)


def test_a_path_too_fast_for_the_limits_latches_a_tracking_fault(kinematics):
    # 10 cm clover in 3 s needs more than 0.65 rad/s: eq. 21 (no time scaling) falls behind
    planner = Planner(
        planner_config(path_period=3.0, max_tracking_error=0.02, time_scaling=False), kinematics
    )
    _q, rows = _run(planner, 3000, Q0.copy())
    reasons = [r[2] for r in rows]
    assert "tracking_fault" in reasons
    first = reasons.index("tracking_fault")
    assert all(r == "tracking_fault" for r in reasons[first:])
    assert all(not r[1].any() for r in rows[first:])
    assert max(r[0][ERR] for r in rows[:first]) < 0.03


def test_time_scaling_slows_a_too_fast_path_and_stays_on_the_curve(kinematics):
    # the same 3 s clover with time scaling (the default): no fault, the path slows down
    planner = Planner(planner_config(path_period=3.0, max_tracking_error=0.02), kinematics)
    assert planner.config.task.time_scaling
    rate = status_index("path_rate")
    q, rows = _run(planner, 6000, Q0.copy())
    reasons = [r[2] for r in rows]
    assert "tracking_fault" not in reasons and "time_scaled" in reasons
    assert planner.finished  # the whole curve, in more than 3 s
    first = reasons.index("finished")
    assert 3000 < first < 6000
    assert min(r[0][rate] for r in rows[:first]) < 0.9  # slowed
    assert all(r[0][rate] == 0.0 for r in rows[first:])  # finished: a hold
    assert all(
        r[0][rate] < 1.0 for r, why in zip(rows, reasons, strict=True) if why == "time_scaled"
    )
    assert max(r[0][ERR] for r in rows[100:first]) < 1e-3  # on w_d(s), on the curve
    assert max(np.abs(r[1]).max() for r in rows) <= 0.65 + 1e-12
    assert np.linalg.norm(kinematics.flange_position(q) - kinematics.flange_position(Q0)) < 1e-4


def test_time_scaling_keeps_a_feasible_path_at_full_rate(kinematics):
    planner = Planner(planner_config(path_period=10.0), kinematics)
    _q, rows = _run(planner, 2000, Q0.copy())
    rate = status_index("path_rate")
    assert all(r[0][rate] == 1.0 for r in rows[1:])
    assert all(r[2] == "ok" for r in rows[1:])
    assert math.isclose(planner.path_time, planner.tau, abs_tol=1e-12)


def test_time_scaling_can_be_switched_while_running(kinematics):
    planner = Planner(planner_config(time_scaling=False), kinematics)
    q, rows = _run(planner, 500, Q0.copy())
    assert planner.solver is not None and planner.solver.problem.n == 7
    planner.reconfigure(updated(planner.config, time_scaling=True))
    q, rows = _run(planner, 500, q, k0=500)
    assert planner.solver.problem.n == 8  # y = [theta_dot; s_dot]
    assert all(r[2] == "ok" for r in rows)
    assert max(r[0][ERR] for r in rows) < 1e-3  # no jump at the switch
    planner.reconfigure(updated(planner.config, time_scaling=False))
    q, rows = _run(planner, 500, q, k0=1000)
    assert planner.solver.problem.n == 7
    assert all(r[2] == "ok" for r in rows) and max(r[0][ERR] for r in rows) < 1e-3
    assert math.isclose(planner.path_time, 1.5, abs_tol=2e-3)


def test_switching_time_scaling_off_after_a_slowed_stretch_keeps_the_path_time(kinematics):
    planner = Planner(planner_config(path_period=3.0), kinematics)  # too fast: slowed
    q, rows = _run(planner, 2500, Q0.copy())
    assert any(r[2] == "time_scaled" for r in rows)
    lag = planner.tau - planner.path_time
    assert lag > 0.01  # the phase lags the planner time
    p = planner.path_time
    planner.reconfigure(updated(planner.config, time_scaling=False))
    out = planner.step(2500 * H, q, None, 0.0)
    assert planner.solver.problem.n == 7
    assert abs(planner.path_time - p) <= 1.01 * H  # continued from the phase, no jump to tau
    assert out.status[ERR] < 1e-3


def test_shape_change_waits_for_the_next_cycle(kinematics):
    planner = Planner(planner_config(path_period=2.0, path_size=0.02, path_cycles=2), kinematics)
    q, _ = _run(planner, 500, Q0.copy())
    planner.reconfigure(updated(planner.config, path_kind="circle"))
    q, _ = _run(planner, 1000, q, k0=500)
    assert planner.config.path.kind == "clover"  # still in cycle 1
    q, rows = _run(planner, 1000, q, k0=1500)
    assert planner.config.path.kind == "circle"
    errs = np.array([r[0][ERR] for r in rows if r[2] == "ok"])
    assert errs.max() < 1e-3  # no jump at the switch


def _delayed_loop(
    kinematics, compensate: bool, state_delay: int = 8, cmd_delay: int = 2, ticks: int = 3000
) -> float:
    """Max flange error after t_c when the state arrives state_delay ticks late (age given)
    and the arm applies each command cmd_delay ticks late."""
    cfg = planner_config(
        path_period=4.0,
        path_size=0.03,
        latency_compensation=compensate,
        feedback="measured",
        task_gain=200.0,
    )
    planner = Planner(cfg, kinematics)
    q = Q0.copy()
    states = [q.copy()] * (state_delay + 1)
    cmds = [np.zeros(7)] * (cmd_delay + 1)
    errs = []
    for k in range(ticks):
        out = planner.step(k * H, states[0], None, state_delay * H)
        if out.status[0] > cfg.znn.t_c:  # the true error: the arm now against the desired now
            errs.append(np.linalg.norm(kinematics.flange_position(q) - out.flange_desired))
        cmds = cmds[1:] + [out.velocities.copy()]
        q = q + H * cmds[0]
        states = states[1:] + [q.copy()]
    return max(errs)


def test_latency_compensation_keeps_a_delayed_loop_stable(kinematics):
    # 8 ms state latency + 2 ms command latency with k = 200 1/s
    assert _delayed_loop(kinematics, True) < 1e-4
    assert _delayed_loop(kinematics, False) > 1e-3


def test_reference_feedback_plans_on_the_integrated_command(kinematics):
    """feedback="reference": the TVQP sees q_ref, the measured state only the report."""
    runs = []
    for offset in (0.0, 0.002):
        planner = Planner(
            planner_config(path_period=4.0, path_size=0.05, feedback="reference"), kinematics
        )
        q_ref, vel, err = Q0.copy(), [], []
        for k in range(1500):
            measured = q_ref + (offset if k > 0 else 0.0)  # an arm that lags by a constant
            out = planner.step(k * H, measured, None, 0.0)
            vel.append(out.velocities.copy())
            err.append(out.status[ERR])
            q_ref = q_ref + H * out.velocities
            np.testing.assert_allclose(out.positions, q_ref, atol=1e-12)
        runs.append((np.array(vel), np.array(err)))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])  # same commands
    assert runs[0][1][200:].max() < 1e-4 < runs[1][1][200:].min()  # the lag is reported


_RECOVERY_LOADS = """
import json, sys, time
import numpy as np
import numba.core.dispatcher as dispatcher
from foznn_planner.core.planner import Planner
from foznn_planner.core.status import Status
from foznn_planner.core.targets import BASE_FRAME
from foznn_planner.core.kinematics import ArmKinematics
from foznn_planner.parameters import defaults, build_config

values = defaults()
values.update(path_kind=sys.argv[1])
config = build_config(values)
q = np.asarray(config.path.start_pose, dtype=float)
p0 = ArmKinematics().flange_position(q)
planner = Planner(config)
t, k = 0.0, 0
def tick():
    global q, t, k
    out = planner.step(t, q)
    q = q + config.period * out.velocities
    t, k = t + config.period, k + 1
    return out
if sys.argv[1] == "target":
    planner.targets.offer(0.0, 0.0, BASE_FRAME, p0 + np.array([0.0, 0.0, -0.05]), None)
while k < 300:  # start-up, as the node's: the kernels this run needs are loaded by now
    tick()
loads = []
original = dispatcher.Dispatcher._compile_for_args
def counted(self, *args, **kws):
    loads.append(self.py_func.__name__)
    return original(self, *args, **kws)
dispatcher.Dispatcher._compile_for_args = counted
recoveries, slowest = 0, 0.0
for jump in range(3):  # the arm jumps (a late state): the QP asks more than the bounds allow
    q = q + 0.02
    for _ in range(100):
        begin = time.perf_counter()
        out = tick()
        if out.status[Status.RECOVERED] > 0.0:
            recoveries += 1
            slowest = max(slowest, time.perf_counter() - begin)
print(json.dumps({"recoveries": recoveries, "loads": loads, "slowest_ms": 1e3 * slowest}))
"""


@pytest.mark.parametrize("path_kind", ["clover", "target"])
def test_a_recovery_tick_loads_no_compiled_kernel_inside_the_loop(path_kind):
    """The compiled step forms Q z + rho in its own call, so the kernel the recovery uses for
    it first ran at the first recovery, and the limits' d and d_dot were read-only away from
    their buffers and writable within: that tick loaded a kernel from numba's cache inside the
    1 kHz loop (8.6-10 ms, against 0.3-0.6 ms for later recovery ticks; on the first start
    after an install it compiled one).  A fresh process: earlier tests cannot have loaded it."""

    from foznn_planner.core import _kernels
    from foznn_planner.harness import python_json

    if not _kernels.AVAILABLE:
        pytest.skip("numba is not installed: nothing is compiled")
    result = python_json(_RECOVERY_LOADS, path_kind, timeout=300)
    assert result["recoveries"] > 0, result  # the jumps did make the solver recover
    assert result["loads"] == [], result


def _slow_tick_only(planner: Planner) -> Planner:
    planner._tick_in_one_call = lambda *args: False  # every tick through Planner._tick's Python
    return planner


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"command_guard": "smoothed", "feedback": "reference"},
        {"path_period": 3.0, "max_tracking_error": 0.02, "time_scaling": False},
    ],
    ids=["default", "smoothed guard, reference feedback", "tracking fault"],
)
def test_the_one_call_tick_gives_the_python_ticks_results_to_the_last_bit(
    overrides, faulty_reading
):
    """The one-call tick (Planner._tick_in_one_call: the planner's part and the solver's
    step in one compiled call) against the same tick in Python, every output bit-identical:
    delayed states (latency compensation), velocity readings, a NaN reading, an implausible
    jump, a non-finite solver state, a clock that goes back, a late tick (12 ms: the arm ran
    on with the last command), a stale state and a tracking fault."""
    from foznn_planner.core import _planner_kernels as pk
    from foznn_planner.core.kinematics import ArmKinematics

    config = planner_config(**overrides)
    clock = lambda: 0.0  # noqa: E731 - no compute-time deadline misses: only late ticks count
    fast = Planner(config, ArmKinematics(), clock=clock)
    slow = _slow_tick_only(Planner(config, ArmKinematics(), clock=clock))
    plants = [KinematicPlant(Q0.copy(), H), KinematicPlant(Q0.copy(), H)]
    step_time = status_index("step_time")
    for k in range(2500):
        outs = []
        for planner, plant in zip((fast, slow), plants, strict=True):
            qd = np.full(7, 0.01) if k % 5 == 0 else None
            age = 0.002 if k % 3 else 0.0
            q, t, age = faulty_reading(planner, plant, k, 300, plant.theta.copy(), plant.t, age)
            out = planner.step(t, q, qd, age)
            outs.append(out)
            plant.step(out.velocities)
        a, b = outs
        assert (a.reason, a.detail, a.commanded) == (b.reason, b.detail, b.commanded), k
        for name in ("velocities", "positions", "flange_desired", "flange_actual"):
            assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), (k, name)
        sa, sb = a.status.copy(), b.status.copy()
        sa[step_time] = sb[step_time] = 0.0
        assert np.array_equal(sa, sb, equal_nan=True), k
        assert a.guard_correction == b.guard_correction
    assert np.array_equal(plants[0].theta, plants[1].theta)
    assert fast.deadline_misses == slow.deadline_misses
    # the command history (the one call records in its kernel): the same ring, entry by entry
    ring_a, ring_b = fast._history.compiled_operands(), slow._history.compiled_operands()
    for i in (0, 1, 3):  # times, commands, the newest index
        assert np.array_equal(ring_a[i], ring_b[i]), i
    if pk.TickOperands is not None:  # with numba the common tick took the one call
        assert fast._tick_call is not None
        assert fast._step_tick is not None  # with the solver's step in it


def _stalled_run(planner: Planner, stall: int, at: float = 5.94) -> tuple[float, list]:
    """The clover on an ideal plant; at ``at`` [s] the tick comes ``stall`` periods late
    while the arm runs on with the last command.  Returns (the planner time advanced by the
    late tick [s], [(t [s], tracking error [m])] from the late tick for 50 ms)."""
    plant = KinematicPlant(Q0.copy(), H)
    errors: list[tuple[float, float]] = []
    advanced = math.nan
    error = status_index("tracking_error")
    while plant.t < at + 0.05:
        late = abs(plant.t - at) < H / 2
        out = planner.step(plant.t, plant.theta.copy())
        assert out.commanded, (plant.t, out.reason)
        if errors or late:
            errors.append((plant.t, float(out.status[error])))
        for _ in range(stall if late else 1):
            plant.step(out.velocities)
        if late:
            tau = planner.tau
            out = planner.step(plant.t, plant.theta.copy())  # the late tick
            advanced = planner.tau - tau
            errors.append((plant.t, float(out.status[error])))
            plant.step(out.velocities)
    return advanced, errors


@pytest.mark.parametrize("one_call", [True, False], ids=["one call", "python tick"])
def test_a_stall_the_arm_runs_through_is_not_a_tracking_error(one_call):
    """The tick comes 12 ms late while the arm runs on with the last command (as a driver or
    the sim_bridge does through a stall of the planner).  The late tick measures the arm
    against the path at the tick's own time, not at the previous planner time (that counted
    the 11 ms of path as a 2 mm tracking error), and the planner time catches up with the
    clock (at most 10 periods did not: the arm ended ahead of the path, 0.4 mm).  A stall
    longer than 50 ms still advances the path by 50 ms only."""

    def planner() -> Planner:
        made = Planner(planner_config(), clock=lambda: 0.0)
        return made if one_call else _slow_tick_only(made)

    advanced, errors = _stalled_run(planner(), 12)
    before, late = errors[0][1], errors[1][1]
    assert before < 1e-5, errors[:3]  # on the path before the stall
    assert late < 1e-4, errors[:3]  # the late tick: the arm is where the path is now
    assert advanced == pytest.approx(12 * H, abs=1e-9)  # the planner time caught up
    worst = max(e for _, e in errors)
    assert worst < 1.5e-4, errors[:10]
    advanced, _ = _stalled_run(planner(), 100)
    assert advanced == pytest.approx(0.05, abs=1e-9)  # a longer pause: 50 ms at most


_FIRST_TICK_LOADS = """
import json, sys
import numpy as np
import numba.core.dispatcher as dispatcher
from foznn_planner.core.planner import Planner, warm_up
from foznn_planner.core.targets import BASE_FRAME
from foznn_planner.core.kinematics import ArmKinematics
from foznn_planner.parameters import defaults, build_config

values = defaults()
values.update(path_kind=sys.argv[1])
config = build_config(values)
kinematics = ArmKinematics()
warm_up(config, kinematics)  # as the planner node's start-up
loads = []
for name in ("_compile_for_args", "compile"):
    original = getattr(dispatcher.Dispatcher, name)
    def counted(self, *args, _original=original, **kws):
        before = len(self.overloads)
        result = _original(self, *args, **kws)
        if len(self.overloads) > before:  # (a new signature: loaded or compiled now)
            loads.append(self.py_func.__name__)
        return result
    setattr(dispatcher.Dispatcher, name, counted)
planner = Planner(config, kinematics)
q = np.asarray(config.path.start_pose, dtype=float)
p0 = kinematics.flange_position(q)
if sys.argv[1] == "target":
    planner.targets.offer(0.0, 0.0, BASE_FRAME, p0 + np.array([0.0, 0.0, -0.05]), None)
reasons = set()
for k in range(300):
    out = planner.step(k * config.period, q)
    q = q + config.period * out.velocities
    reasons.add(out.reason)
one_call = (
    planner._step_tick is not None
    or planner._target_tick is not None
    or planner.solver._measured_call is not None
)
print(json.dumps({"loads": loads, "reasons": sorted(reasons), "one_call": one_call}))
"""


@pytest.mark.parametrize("path_kind", ["clover", "target"])
def test_after_the_warm_up_the_first_ticks_load_no_compiled_kernel(path_kind):
    """The node's warm-up (core.planner.warm_up) ticks a second planner on float64 readings,
    so the one-call tick's kernels load then: warmed up on a list, the first commanding tick
    of the real planner loaded them from numba's cache (60 ms here; on the first start after
    an install it compiled them).  A fresh process: earlier tests cannot have loaded them."""
    from foznn_planner.core import _kernels
    from foznn_planner.harness import python_json

    if not _kernels.AVAILABLE:
        pytest.skip("numba is not installed: nothing is compiled")
    result = python_json(_FIRST_TICK_LOADS, path_kind, timeout=300)
    assert result["one_call"] and "ok" in result["reasons"], result
    assert result["loads"] == [], result
