# SPDX-License-Identifier: Apache-2.0
"""The planner's per-tick loops (core/_planner_kernels.py) against the numpy code they replace:
the same results bit for bit, compiled and as plain Python, and the gate's codes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from foznn_planner.core import _planner_kernels as pk
from foznn_planner.core.kinematics import ROS_INITIAL_POSE, ArmKinematics
from foznn_planner.core.planner import Planner
from foznn_planner.parameters import planner_config

N = 7
# the compiled function and its plain-Python body (the FOZNN_PURE_NUMPY path)
VARIANTS = {"compiled": lambda f: f}
if pk.AVAILABLE:
    VARIANTS["python"] = lambda f: f.py_func


@pytest.fixture(params=sorted(VARIANTS))
def kernel(request):
    return VARIANTS[request.param]


def _reference_position_guard(q, v, lower, upper, rate):
    """The planner's former loop over Python floats."""
    first = -1
    for i, (x, vi, lo, hi) in enumerate(zip(q.tolist(), v.tolist(), lower, upper, strict=True)):
        v_lo = min((lo - x) * rate, 0.0)
        v_hi = max((hi - x) * rate, 0.0)
        if vi < v_lo or vi > v_hi:
            v[i] = min(max(vi, v_lo), v_hi)
            first = i if first < 0 else first
    return first


def test_guard_command_matches_the_numpy_guards_bit_for_bit(kernel):
    rng = np.random.default_rng(7)
    lower, upper = -np.linspace(2.0, 3.0, N), np.linspace(2.2, 3.1, N)
    hw = np.linspace(1.5, 2.5, N)
    clipped = 0
    for trial in range(400):
        y = rng.normal(0.0, 2.0, N + trial % 2)  # with time scaling y has one entry more
        low, high = -rng.uniform(0.5, 3.0, N), rng.uniform(0.5, 3.0, N)
        q = rng.uniform(lower - 0.05, upper + 0.05)
        rate = 1.0 / (10.0 * 1e-3)
        q_ref, h = rng.normal(0.0, 1.0, N), 1e-3 * (1 + trial % 3)
        expected = np.clip(y[:N], low, high)
        np.clip(expected, -hw, hw, out=expected)
        first_expected = _reference_position_guard(q, expected, lower, upper, rate)
        v, command, positions = np.zeros(N), np.zeros(N), np.zeros(N)
        bounds = np.vstack((low, high, -hw, hw, lower, upper))
        first, correction = kernel(pk.guard_command)(
            y, bounds, q, rate, v, command, q_ref, h, positions
        )
        assert first == first_expected
        assert np.array_equal(v, expected) and np.array_equal(command, expected)
        assert correction == float(np.max(np.abs(expected - y[:N])))
        assert np.array_equal(positions, q_ref + h * expected)
        clipped += first >= 0
    assert clipped > 10  # the position guard was exercised


def test_guard_command_writes_nothing_for_a_nonfinite_command(kernel):
    y = np.ones(N + 1)
    y[N] = math.nan  # the path rate entry counts too
    v, command, positions = np.full(N, 5.0), np.full(N, 6.0), np.full(N, 7.0)
    one = np.ones(N)
    bounds = np.vstack((-one, one, -one, one, -one, one))
    first, correction = kernel(pk.guard_command)(
        y, bounds, np.zeros(N), 0.1, v, command, one, 1e-3, positions
    )
    assert (first, correction) == (pk.GUARD_NONFINITE, 0.0)
    assert np.all(v == 5.0) and np.all(command == 6.0) and np.all(positions == 7.0)


def test_position_guard_matches_the_python_loop(kernel):
    rng = np.random.default_rng(3)
    lower, upper = -np.full(N, 2.5), np.full(N, 2.5)
    for _ in range(200):
        q = rng.uniform(-2.6, 2.6, N)
        v = rng.normal(0.0, 3.0, N)
        expected = v.copy()
        first_expected = _reference_position_guard(q, expected, lower, upper, 100.0)
        assert kernel(pk.position_guard)(q, v, lower, upper, 100.0) == first_expected
        assert np.array_equal(v, expected)


def test_read_and_gate_codes(kernel):
    """The gate's codes; a plausible reading becomes the reference, any other leaves it."""
    gate = kernel(pk.read_and_gate)
    lower, upper, vmax = -np.full(N, 3.0), np.full(N, 3.0), np.full(N, 2.0)
    start = np.array(ROS_INITIAL_POSE)
    ref = start.copy()
    q_out = np.zeros(N)
    none = np.zeros(0)  # no velocity reading
    q = start + 1e-3
    assert gate(q, none, q_out, ref, lower, upper, vmax, True, 1e-3) == pk.GATE_OK
    assert np.array_equal(q_out, q) and np.array_equal(ref, q)
    bad = q.copy()
    bad[4] = math.inf
    q_out[:] = -1.0
    assert gate(bad, none, q_out, ref, lower, upper, vmax, True, 1e-3) == pk.GATE_NONFINITE
    assert np.all(q_out == -1.0) and np.array_equal(ref, q)  # nothing copied
    qd = np.full(N, 0.1)
    assert gate(q, qd, q_out, ref, lower, upper, vmax, True, 1e-3) == pk.GATE_OK
    for velocities in (np.r_[qd[:6], math.nan], qd[:6], np.r_[qd, 0.0]):  # NaN, mis-shaped
        q_out[:] = -1.0
        code = gate(q, velocities, q_out, ref, lower, upper, vmax, True, 1e-3)
        assert code == pk.GATE_NONFINITE and np.all(q_out == -1.0)
    outside = q.copy()
    outside[5] = 3.5
    outside[6] = ref[6] + 1.0  # a jump on a later joint: the lowest failing joint is named
    assert gate(outside, qd, q_out, ref, lower, upper, vmax, True, 1e-3) == 2 * 5
    assert np.array_equal(q_out, outside) and np.array_equal(ref, q)  # (read, not accepted)
    jump = q.copy()
    jump[2] = ref[2] + 0.01  # 10 mrad in a 1 ms window at 2 rad/s: implausible
    assert gate(jump, none, q_out, ref, lower, upper, vmax, True, 1e-3) == 2 * 2 + 1
    assert np.array_equal(ref, q)
    assert gate(jump, none, q_out, ref, lower, upper, vmax, False, 1e-3) == pk.GATE_OK
    assert np.array_equal(ref, jump)
    ref[:] = q
    assert gate(jump, none, q_out, ref, lower, upper, vmax, True, 0.01) == pk.GATE_OK


def test_the_planner_gates_readings_of_any_layout_and_bad_velocities():
    """The tick's bound gate takes plain float64 vectors; lists, strided views and other
    dtypes go through numba's dispatch with the same answer; a non-finite or mis-shaped
    velocity reading holds with ``nonfinite_state``."""
    config = planner_config(rate=1000.0)
    q0 = np.array(ROS_INITIAL_POSE)
    outputs = []
    for make in (
        lambda q: q.copy(),
        lambda q: list(q),
        lambda q: np.repeat(q, 2)[::2],  # a strided view
    ):
        planner = Planner(config, ArmKinematics())
        q = q0.copy()
        for k in range(20):
            out = planner.step(k * 1e-3, make(q), np.zeros(N) if k % 2 else None)
            q = q + 1e-3 * out.velocities
        outputs.append(q)
        assert out.reason in ("ok", "clamped", "time_scaled"), out.detail
        for velocities in ([0.0] * 6, [0.0] * 6 + [math.nan], np.zeros((N, 1)), []):
            assert planner.step(0.021, make(q), velocities).reason == "nonfinite_state"
    for q in outputs[1:]:
        np.testing.assert_array_equal(q, outputs[0])


def test_advance_reference_and_count_below(kernel):
    rng = np.random.default_rng(11)
    q_ref, command = rng.normal(size=N), rng.normal(size=N)
    expected = q_ref + 1e-3 * command
    kernel(pk.advance_reference)(q_ref, 1e-3, command)
    assert np.array_equal(q_ref, expected)
    values = rng.uniform(0.0, 1.0, 16)
    assert kernel(pk.count_below)(values, 0.5) == np.count_nonzero(values < 0.5)


def test_the_gate_names_the_joint_and_keeps_its_reference():
    """A jump is reported against the last plausible reading, which an implausible reading
    does not replace (the double buffer of the tick)."""
    cfg = planner_config()
    planner = Planner(cfg)
    q = np.array(ROS_INITIAL_POSE)
    period = cfg.period
    planner.step(period, q)
    out = planner.step(2 * period, q)
    assert out.reason in ("ok", "clamped", "time_scaled")
    jumped = q.copy()
    jumped[3] += 0.2
    out = planner.step(3 * period, jumped)
    assert out.reason == "implausible_state"
    assert out.detail.startswith("joint 4 moved 0.2 rad in 1 ms")
    out = planner.step(4 * period, q)  # back at the reference: plausible again
    assert out.reason in ("ok", "clamped", "time_scaled")
    assert np.array_equal(planner._ref_q, q)


def test_advance_and_measure_matches_the_separate_calls(kernel):
    """The tick's one compiled measurement: the reference integration, the flange position
    (the model's position-only pass) and the error equal advance_reference, Pinocchio's
    forward kinematics and the norm of the difference."""
    kinematics = ArmKinematics()
    operands = kinematics.compiled_pass_operands()
    if operands is None:
        pytest.skip("the kinematics pass is not compiled (no numba)")
    chain = operands[0]
    rng = np.random.default_rng(5)
    rotation, no_jacobian = np.zeros((3, 3)), np.zeros((0, 0))
    for _ in range(50):
        q = np.array(ROS_INITIAL_POSE) + rng.normal(0.0, 0.5, N)
        q_ref, command = rng.normal(size=N), rng.normal(size=N)
        desired = rng.normal(0.0, 0.5, 3)
        expected_ref = q_ref + 1e-3 * command
        expected_w = kinematics.flange_position(q)  # Pinocchio
        actual, difference, copied = np.zeros(3), np.zeros(3), np.zeros(3)
        error = kernel(pk.advance_and_measure)(
            q_ref, 1e-3, command, q, chain, actual, rotation, no_jacobian, desired, copied,
            difference,
        )  # fmt: skip
        assert np.array_equal(copied, desired)  # the output's desired point
        assert np.array_equal(q_ref, expected_ref)
        np.testing.assert_allclose(actual, expected_w, rtol=0, atol=1e-13)
        np.testing.assert_array_equal(difference, actual - desired)
        assert error == pytest.approx(float(np.linalg.norm(actual - desired)), rel=1e-15)


def test_bound_and_guard_matches_the_bounds_then_the_guard(kernel):
    """The tick's compiled guard: the smoothed bounds at q (as the bounds object's numpy
    evaluation gives them) and then guard_command; a non-finite y writes nothing, bounds included;
    with ``smoothed`` off the given bounds are used as they are."""
    bounds_model = planner_config().limits.velocity_bounds()
    operands = bounds_model.compiled_operands()
    lower, upper = -np.full(N, 2.8), np.full(N, 2.8)
    hw = np.full(N, 2.0)
    rng = np.random.default_rng(9)
    guard = kernel(pk.bound_and_guard)
    for trial in range(200):
        q = rng.uniform(-2.9, 2.9, N)  # in and out of the smoothing buffers
        y = rng.normal(0.0, 1.0, N + trial % 2)
        q_ref, h, rate = rng.normal(size=N), 1e-3, 100.0
        smoothed = bounds_model.evaluate(q)  # numpy
        d_lo, d_hi = smoothed.lower, smoothed.upper
        expected_bounds = np.vstack((d_lo, d_hi, -hw, hw, lower, upper))
        v0, c0, p0 = np.zeros(N), np.zeros(N), np.zeros(N)
        expected = pk.guard_command(y, expected_bounds, q, rate, v0, c0, q_ref, h, p0)
        bounds = np.vstack((np.zeros(N), np.zeros(N), -hw, hw, lower, upper))
        v, command, positions = np.zeros(N), np.zeros(N), np.zeros(N)
        result = guard(y, True, *operands, bounds, q, rate, v, command, q_ref, h, positions)
        assert result == expected
        np.testing.assert_allclose(bounds[:2], expected_bounds[:2], rtol=0, atol=1e-15)
        assert np.array_equal(v, v0) and np.array_equal(positions, p0)
    bounds = np.vstack((-np.ones(N), np.ones(N), -hw, hw, lower, upper))
    kept = bounds.copy()
    v, positions = np.zeros(N), np.zeros(N)

    def at_rest(y, smoothed):  # q = 0, far from every joint limit
        q, command, q_ref = np.zeros(N), np.zeros(N), np.zeros(N)
        return guard(y, smoothed, *operands, bounds, q, 100.0, v, command, q_ref, 1e-3, positions)

    y = np.full(N, 5.0)
    assert at_rest(y, False) == (-1, 4.0)  # the given bounds as they are: v = 1
    assert np.array_equal(bounds, kept) and np.all(v == 1.0)
    y[2] = math.nan
    v[:] = 7.0
    assert at_rest(y, True) == (pk.GUARD_NONFINITE, 0.0)
    assert np.array_equal(bounds, kept) and np.all(v == 7.0)


def _piecewise_integral(times, velocities, t0, t1):
    """The integral of a held command signal over [t0, t1], by its definition: command k holds
    on [t_k, t_k+1) (the newest until t1)."""
    out = np.zeros(velocities.shape[1])
    order = np.argsort(times)
    ts, vs = times[order], velocities[order]
    for k, (start, v) in enumerate(zip(ts, vs, strict=True)):
        end = ts[k + 1] if k + 1 < ts.size else math.inf
        lo, hi = max(start, t0), min(end, t1)
        if hi > lo:
            out += (hi - lo) * v
    return out


def _reference_integral(times, velocities, newest, t0, t1):
    """The planner's former numpy loop of CommandHistory.integral."""
    out = np.zeros(velocities.shape[1])
    end, i, size = t1, newest, times.size
    for _ in range(size):
        ti = times[i]
        if not math.isfinite(ti):
            break
        start = max(ti, t0)
        if end > start:
            out += (end - start) * velocities[i]
        if ti <= t0:
            break
        end = min(end, ti)
        i = (i - 1) % size
    return out


def test_the_command_history_integral_equals_numpy_and_the_definition(kernel):
    """Latency compensation's integral of the published commands: the loop (compiled and as
    plain Python) gives the numpy loop's values bit for bit and the held signal's integral,
    also after the ring buffer wrapped and over intervals before, across and beyond the
    recorded commands."""
    from foznn_planner.core.command_history import CommandHistory

    rng = np.random.default_rng(4)
    for size, count in ((8, 5), (8, 21), (512, 300)):
        history = CommandHistory(N, size=size)
        times = np.cumsum(rng.uniform(1e-4, 2e-3, count))
        velocities = rng.normal(size=(count, N))
        for t, v in zip(times, velocities, strict=True):
            history.record(float(t), v)
        kept = slice(max(0, count - size), count)  # what the ring still holds
        for _ in range(40):
            t1 = float(times[-1] + rng.uniform(0.0, 3e-3))
            t0 = t1 - float(rng.uniform(0.0, (times[-1] - times[0]) * 1.2))
            compiled = history.integral(t0, t1).copy()
            loop = np.empty(N)
            ring_t, ring_v, _, _ = history.compiled_operands()
            kernel(pk.history_integral)(ring_t, ring_v, history.newest, t0, t1, loop)
            numpy = _reference_integral(ring_t, ring_v, history.newest, t0, t1)
            assert np.array_equal(compiled, numpy) and np.array_equal(loop, numpy)
            expected = _piecewise_integral(times[kept], velocities[kept], t0, t1)
            np.testing.assert_allclose(compiled, expected, rtol=1e-12, atol=1e-15)
    empty = CommandHistory(N)
    assert not empty.integral(0.0, 1.0).any()


def test_the_compiled_record_writes_what_record_writes(kernel):
    """The one-call tick records its command with pk.record_command on the history's compiled
    operands: the same ring (times, commands, newest index) as CommandHistory.record, also
    after the ring wrapped, and a history that mixes both stays one ring."""
    from foznn_planner.core.command_history import CommandHistory

    rng = np.random.default_rng(5)
    by_method, by_kernel, mixed = (CommandHistory(N, size=8) for _ in range(3))
    ring_k = by_kernel.compiled_operands()
    ring_m = mixed.compiled_operands()
    for k, t in enumerate(np.cumsum(rng.uniform(1e-4, 2e-3, 21))):
        v = rng.normal(size=N)
        by_method.record(float(t), v)
        kernel(pk.record_command)(ring_k[0], ring_k[1], ring_k[3], float(t), v)
        if k % 3 == 0:
            mixed.record(float(t), v)
        else:
            kernel(pk.record_command)(ring_m[0], ring_m[1], ring_m[3], float(t), v)
    expected = by_method.compiled_operands()
    for ring, history in ((ring_k, by_kernel), (ring_m, mixed)):
        assert history.newest == by_method.newest == 21 % 8
        assert np.array_equal(ring[0], expected[0]) and np.array_equal(ring[1], expected[1])
        assert np.array_equal(history.integral(0.0, 1.0), by_method.integral(0.0, 1.0))
