# SPDX-License-Identifier: Apache-2.0
"""The entries of the side-by-side benchmark (``bench/compare.py``): one velocity command per tick.

Every entry answers the same question each tick k: given the measured joint angles theta_k [rad]
(7,) at t_k = k h, which joint velocity y_k [rad/s] (7,) to apply over [t_k, t_k+1]?  The plant
is the same ideal kinematic integrator for all (theta_k+1 = theta_k + h y_k), and every entry is
given the same velocity-level task (the feed-forward convention of eq. 21)

    J(theta_k) y_k = w_d_dot(t_k) + k (w_d(t_k) - w(theta_k))        (k = task gain [1/s]),

the same drift-free term psi = mu (theta - theta0) (a posture task of gain mu for the tools that
weigh objectives), and the same numbers for the limits: the paper's joint-angle limits and
|theta_dot| <= 0.65 rad/s.  How each tool turns the joint-angle limits into a velocity bound is
its own (our eq. 21 uses the paper's smoothed bounds d^-, d^+; pink, mink and OInK their
configuration-limit constraints with their default gains).

The differential-IK tools (pink, mink, OInK) state the task as a weighted least-squares
objective ||J dq - alpha e||^2 with dq = y h: their target is set each tick to the position
w(theta_k) + h (w_d_dot + k (w_d - w)) with the current flange orientation and gain alpha = 1, so
that the task they solve is exactly the line above; the position cost is :data:`TASK_COST` times
the posture cost, which makes the task all but a hard equality as in eq. 21.

:meth:`Entry.command` is what the harness times: it includes everything the entry needs to go
from theta_k to y_k (kinematics, the QP data, the solve).  Peers that cannot be imported give a
``str`` reason instead of an entry (shown as ``n/a: reason`` in the tables).
"""

from __future__ import annotations

import math
import re
from abc import ABC, abstractmethod
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from foznn_planner.core._kernels import bind_overload, kernel
from foznn_planner.core._problem_kernels import smoothed_box
from foznn_planner.core.cyclic_motion import CyclicMotionTVQP
from foznn_planner.core.follow import shoulder_position
from foznn_planner.core.joint_bounds import PAPER_LOWER_LIMITS, PAPER_UPPER_LIMITS
from foznn_planner.core.kinematics import ArmKinematics
from foznn_planner.core.paths import CompiledForm, DesiredPath, EndlessPath, PathSample
from foznn_planner.core.planner import Planner
from foznn_planner.core.pose_task import PoseMotionTVQP
from foznn_planner.core.problem import QPData
from foznn_planner.core.reference import solve_qp
from foznn_planner.core.robot import RIZON4
from foznn_planner.core.solver import ZNNSolver
from foznn_planner.core.targets import (
    OrientationSample,
    TargetConfig,
    TargetReference,
    TargetSlot,
    read_stream_csv,
)
from foznn_planner.core.time_scaling import TimeScaledTVQP
from foznn_planner.description import urdf_path
from foznn_planner.experiments.rizon import RizonSpec, build_problem
from foznn_planner.experiments.stream import StreamFeeder

Array = NDArray[np.float64]

__all__ = [
    "BENCH_TASK_GAIN",
    "TASK_COST",
    "Entry",
    "MinkEntry",
    "OinkEntry",
    "PinkEntry",
    "QPEntry",
    "Scenario",
    "TimeScaledQPEntry",
    "ZNNCoreEntry",
    "ZNNEntry",
    "limited_urdf_text",
    "make_entry",
    "stream_problem",
]

#: Position-task cost over posture cost for the weighted tools (makes the task nearly hard).
TASK_COST = 1e3
#: The task gain k [1/s] of every entry at every rate: the sampled feedback e_k+1 = (1 - h k) e_k
#: must be stable at the lowest rate (h k < 2 at 100 Hz); k = 100 1/s is dead-beat there.
BENCH_TASK_GAIN = 100.0
_FLANGE = "flange"


@dataclass(frozen=True)
class Scenario:
    """One closed-loop benchmark run shared by all entries.

    path: ``clover`` | ``circle``; rate [Hz]; duration [s]; size: clover iota / circle radius
    [m]; period [s]; tilt [rad] of the path plane; task_gain k [1/s]; mu [1/s];
    velocity_bound [rad/s]; start_pose theta0 [rad] (7,); path ``stream``: ``stream`` the
    recorded target stream (CSV) every entry follows through the planner's reference filter
    (:class:`StreamReference`), ``task`` ``position`` | ``pose``.
    """

    path: str = "clover"
    rate: float = 1000.0
    duration: float = 10.0
    size: float = 0.10
    period: float = 10.0
    tilt: float = math.pi / 6
    task_gain: float = BENCH_TASK_GAIN
    mu: float = RizonSpec().mu
    velocity_bound: float = 0.65
    start_pose: tuple[float, ...] = RizonSpec().start_pose
    stream: str | None = None
    task: str = "position"

    @property
    def h(self) -> float:
        """Tick period [s]."""
        return 1.0 / self.rate

    @property
    def steps(self) -> int:
        """Number of ticks after t = 0."""
        return max(1, round(self.duration * self.rate))

    @property
    def label(self) -> str:
        """e.g. ``clover@1000Hz`` (a stream: its file name)."""
        name = Path(self.stream).stem if self.stream is not None else self.path
        return f"{name}@{self.rate:g}Hz"

    def spec(self, scheme: str = "ptc", noise: str = "none") -> RizonSpec:
        """The :class:`RizonSpec` of this scenario (for build_problem and the solver config)."""
        base = RizonSpec()
        return replace(
            base,
            znn=replace(base.znn, scheme=scheme),
            noise=noise,
            rate=self.rate,
            path=self.path,
            size=self.size,
            period=self.period,
            tilt=self.tilt,
            task_gain=self.task_gain,
            mu=self.mu,
            velocity_bound=self.velocity_bound,
            start_pose=self.start_pose,
            duration=self.duration,
            stream=self.stream,
            task=self.task,
        ).validated()


class StreamReference(EndlessPath):
    """The filtered desired pose of a stream scenario, as every entry gets it: the planner's
    own :class:`~foznn_planner.core.targets.TargetReference` (default TargetConfig) fed with
    the stream's rows at the tick times (:meth:`tick`, once per tick; no leash).  Peers set
    their frame targets each tick from it; the QP-per-tick baseline solves on it."""

    def __init__(self, scenario: Scenario, kin: ArmKinematics) -> None:
        if scenario.stream is None:
            raise ValueError("not a stream scenario")
        theta0 = np.asarray(scenario.start_pose, dtype=float)
        self.p0 = kin.flange_position(theta0)
        self.feeder = StreamFeeder(read_stream_csv(scenario.stream))
        self.slot = TargetSlot()
        self.reference = TargetReference(
            self.p0, kin.flange_rotation(theta0), TargetConfig(), shoulder_position(kin)
        )
        self.h = scenario.h
        self._t = math.nan

    def tick(self, t: float) -> None:
        """Feed the rows due at t [s] and define the reference's piece [t, t + h]."""
        if t != self._t:
            self.feeder.feed(self.slot, t)
            self.reference.advance(t, self.h, t, self.slot.latest())
            self._t = t

    def sample(self, t: float) -> PathSample:
        return self.reference.sample(t)

    def orientation(self, t: float) -> OrientationSample:
        """R_d, omega_d, omega_d_dot at t [s]."""
        return self.reference.orientation(t)

    def compiled_form(self) -> CompiledForm | None:
        """The reference's (the compiled solver step samples the piece in its call, as the
        planner's does)."""
        return self.reference.compiled_form()

    def compiled_orientation(self) -> CompiledForm | None:
        """The reference's."""
        return self.reference.compiled_orientation()


def stream_problem(
    scenario: Scenario, kin: ArmKinematics, desired: StreamReference
) -> CyclicMotionTVQP:
    """The TVQP a stream scenario solves on its filtered reference ``desired``: eq. 21's
    position task, or the pose task (m = 6) for ``task="pose"``, with the planner's bounds,
    mu and task gain, from the start pose (the QP per tick's problem and the core entry's)."""
    theta0 = np.asarray(scenario.start_pose, dtype=float)
    spec = scenario.spec()
    bounds = spec.planner_config().limits.velocity_bounds()
    if scenario.task == "pose":
        return PoseMotionTVQP.from_reference(
            kin, desired, desired, theta0, bounds=bounds, mu=spec.mu, task_gain=spec.task_gain
        )
    return CyclicMotionTVQP.from_path(
        kin, desired, theta0, bounds=bounds, mu=spec.mu, task_gain=spec.task_gain
    )


def desired_for(scenario: Scenario, kin: ArmKinematics) -> DesiredPath:
    """The desired path of a scenario: its closed-form path or a :class:`StreamReference`."""
    if scenario.stream is not None:
        return StreamReference(scenario, kin)
    return build_problem(scenario.spec(), kin)[1]


def limited_urdf_text(
    velocity_bound: float = 0.65,
    lower: Array = PAPER_LOWER_LIMITS,
    upper: Array = PAPER_UPPER_LIMITS,
    urdf: Path | None = None,
) -> str:
    """Our URDF with the paper's limits written into the ``<limit>`` tags of joint1..joint7.

    The kinematics are untouched; only lower/upper [rad] and velocity [rad/s] change, so the
    peers' own limit handling sees the same numbers as our eq. 21.
    """
    text = (urdf or urdf_path()).read_text(encoding="utf-8")
    for i in range(7):
        pattern = re.compile(rf'(<joint name="joint{i + 1}".*?<limit )([^/]*)(/>)', re.S)
        match = pattern.search(text)
        if match is None:
            raise ValueError(f"joint{i + 1} limit tag not found in the URDF")
        effort = re.search(r'effort="([^"]+)"', match.group(2))
        attrs = (
            f'lower="{float(lower[i])!r}" upper="{float(upper[i])!r}" '
            f'velocity="{float(velocity_bound)!r}" '
            f'effort="{effort.group(1) if effort else "100"}"'
        )
        text = text[: match.start(2)] + attrs + text[match.end(2) :]
    return text


class Entry(ABC):
    """One planner under test.

    Attributes:
        name: row label; family: ``ours`` | ``qp`` | ``pink`` | ``mink`` | ``oink``;
        noise: the paper noise spec it runs under (``none`` for all but ZNN rows);
        failures: ticks where the entry's solve failed and it fell back (see subclasses).
    """

    name: str
    family: str
    noise: str = "none"

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.h = scenario.h
        self.failures = 0
        self._y = np.zeros(7)

    def start(self, theta0: Array) -> Array:
        """Initialise at t = 0, theta0 [rad] (7,) at rest; return y_0 [rad/s] (7,) (untimed):
        by default the command at t = 0."""
        self._y = self.command(0.0, theta0)
        return self._y

    @abstractmethod
    def command(self, t: float, theta: Array) -> Array:
        """The command y_k [rad/s] (7,) for measured theta_k [rad] (7,) at t_k [s] (timed)."""

    def _task_velocity(self, t: float, w: Array) -> Array:
        """w_d_dot + k (w_d - w) [m/s] (3,), the common task (a stream: ticks it first)."""
        if isinstance(self._desired, StreamReference):
            self._desired.tick(t)
        ref = self._desired.sample(t)
        return ref.velocity + self.scenario.task_gain * (ref.position - w)

    def _task_rotation(self, t: float, R: Array) -> Array:
        """The orientation target one tick ahead (pose task): exp3(h (omega_d + k log3(R_d
        R^T))) R (3, 3), the orientation rows' task; after :meth:`_task_velocity` at t."""
        import pinocchio as pin

        rot = self._desired.orientation(t)  # type: ignore[attr-defined]
        omega = rot.angular_velocity + self.scenario.task_gain * pin.log3(rot.rotation @ R.T)
        return pin.exp3(self.h * omega) @ R

    @property
    def _orientation_cost(self) -> float:
        return TASK_COST if self.scenario.task == "pose" else 0.0

    def _fallback(self) -> Array:
        """Command when a solve fails: the previous one clipped to +-velocity_bound."""
        self.failures += 1
        vb = self.scenario.velocity_bound
        return np.clip(self._y, -vb, vb)


# ---------------------------------------------------------------------------- ours
class ZNNEntry(Entry):
    """The planner's own tick (:class:`~foznn_planner.core.planner.Planner`, the package's one
    robot tick) with the configuration of experiments/rizon.py for this scenario.

    Tick k: ``planner.step(t_k, theta_k)`` returns the command for [t_k, t_k+1] (computed at
    the previous tick for the predicted theta_k) and steps the network one period ahead; the
    command guard clips to the smoothed bounds d^-(theta_k) <= y <= d^+(theta_k)
    (``guard=False``: y as is, the paper's model).  Starts from the QP reference z*(0).
    ``time_scaling``: the planner's time-scaled problem (:mod:`foznn_planner.core.time_scaling`)
    instead of eq. 21; :attr:`path_time` is the phase reached.
    """

    family = "ours"

    def __init__(
        self,
        scenario: Scenario,
        scheme: str = "ptc",
        noise: str = "none",
        guard: bool = True,
        time_scaling: bool = False,
    ) -> None:
        super().__init__(scenario)
        self.scheme, self.noise, self.guard = scheme, noise, guard
        self.guard_clips = 0
        self.name = (
            "FOZNN "
            + ("PTC" if scheme == "ptc" else scheme)
            + ("" if noise == "none" else f" + {noise} noise")
            + (" time-scaled" if time_scaling else "")
        )
        spec = replace(scenario.spec(scheme, noise), guard=guard, time_scaling=time_scaling)
        self.planner = Planner(spec.planner_config(), ArmKinematics())
        self.recoveries = 0
        self._feeder = (
            StreamFeeder(read_stream_csv(scenario.stream)) if scenario.stream is not None else None
        )

    def start(self, theta0: Array) -> Array:
        self.planner.start(0.0, theta0)
        solver = self.planner.solver
        assert solver is not None
        self._report = solver.report  # (refilled in place every step)
        if self._feeder is not None:
            self._feeder.feed(self.planner.targets, 0.0)
        self._y = self.planner.step(0.0, theta0).velocities.copy()
        return self._y

    def command(self, t: float, theta: Array) -> Array:
        if self._feeder is not None:  # the stream's rows due now, as the node's callback
            self._feeder.feed(self.planner.targets, t)
        out = self.planner.step(t, theta)
        # the entry's own counts, in plain Python (an IntEnum index into the status array and
        # numpy's scalar arithmetic cost the benchmark's loop about 0.5 us a tick)
        if out.commanded and self._report.recovered:  # (the status's RECOVERED flag)
            self.recoveries += 1
        if out.guard_correction > 0.0:
            self.guard_clips += 1
        self._y = out.velocities
        return self._y

    @property
    def path_time(self) -> float:
        """The path phase reached [s] (the time along the path)."""
        return self.planner.path_time


@kernel
def _guard_into(values, theta, operands, out):  # pragma: no cover - numba
    """The core entry's command guard: the smoothed bounds d^-(theta), d^+(theta) [rad/s]
    (n,) at the measured joint angles theta [rad] (n,) into operands[6], operands[7]
    (``_problem_kernels.smoothed_box`` on the bounds' compiled operands start, width,
    velocity: rows 0-1, 2-3, 4-5 of ``operands`` (8, n)), then out[i] = values[i] clipped to
    them for the n joints (the values np.clip gives).  The clip the FOZNN entry applied
    when issue 11 measured it.  (One (8, n) array: each array argument costs the call about
    0.1 us to unbox.)"""
    lower, upper = operands[6], operands[7]
    smoothed_box(theta, operands[0:2], operands[2:4], operands[4:6], lower, upper)
    for i in range(out.shape[0]):
        out[i] = min(max(values[i], lower[i]), upper[i])


class ZNNCoreEntry(Entry):
    """The FOZNN's solver tick alone, in the scope of :class:`QPEntry`: the planner's own eq. 21
    problem and PTC solver (built by ``Planner.start``, from the QP reference z*(0)), then per
    tick ``problem.set_measurement`` with the command and one ``ZNNSolver.step``
    (``ZNNSolver.measure_and_step``: one compiled call where the problem offers it), as the
    planner's tick calls them.  The command y_k is the one the previous step computed for the
    predicted theta_k, clipped to the smoothed bounds d^-(theta_k) <= y <= d^+(theta_k) (the
    command guard; the scope of the FOZNN entry when issue 11 measured it: set_measurement,
    the step and that clip).

    ``time_scaling``: the planner's time-scaled problem instead, in the scope of
    :class:`TimeScaledQPEntry`: s_dot = y[7] clipped to [0, 1], ``set_phase(s, s_dot)``
    before the step and s <- s + h s_dot after it, as the planner does.

    A target stream (``scenario.stream``), in the scope of :class:`QPEntry` on the same
    stream: the stream's :class:`StreamReference` (the planner's reference filter, fed per
    tick) and the problem :func:`stream_problem` builds on it (position or pose task), solved
    by a ZNN solver with the planner's solver configuration, from the QP reference z*(0).

    Not included (the planner's layer around the solver, which no other entry has): the
    plausibility gate, the safety checks, the tracking error, the hardware clip and the
    position guard, the command history and the status.
    """

    family = "ours"
    name = "FOZNN PTC core (solver tick only)"
    #: the name with ``time_scaling``
    scaled_name = "FOZNN PTC core time-scaled (solver tick only)"

    def __init__(self, scenario: Scenario, time_scaling: bool = False) -> None:
        super().__init__(scenario)
        if scenario.stream is not None and time_scaling:
            raise ValueError("a stream has no time-scaled problem (time scaling is for paths)")
        spec = replace(scenario.spec("ptc", "none"), guard=False, time_scaling=time_scaling)
        config = spec.planner_config()
        kin = ArmKinematics()
        self._stream: StreamReference | None = None
        if scenario.stream is not None:
            self._stream = StreamReference(scenario, kin)
            self._solver_config, self._noise = config.solver_config(), config.noise_model()
            self._stream_problem = stream_problem(scenario, kin, self._stream)
        else:
            self._planner = Planner(config, kin)
        self._command = np.zeros(7)
        self._scaled = bool(time_scaling)
        if self._scaled:
            self.name = self.scaled_name
        self._s = 0.0

    def start(self, theta0: Array) -> Array:
        if self._stream is not None:  # as Planner.start: the QP reference z*(0) at rest
            self._stream.tick(0.0)
            problem = self._stream_problem
            problem.set_measurement(0.0, theta0, np.zeros(7))
            solver = ZNNSolver(problem, self._solver_config, self._noise)
            solver.reset(0.0, solve_qp(problem.data(0.0)).state())
        else:
            self._planner.start(0.0, theta0)
            problem, solver = self._planner.problem, self._planner.solver
            assert problem is not None and solver is not None
        if self._scaled and not isinstance(problem, TimeScaledTVQP):
            raise ValueError("the planner built no time-scaled problem for this scenario")
        self._problem, self._solver = problem, solver
        # the smoothed command guard's operands (the problem's joint box, as the planner's),
        # with rows for d^- and d^+
        start, width, velocity = problem.joint_limit.bounds.compiled_operands()
        self._guard_operands = np.vstack((start, width, velocity, np.zeros((2, 7))))
        self._guard = bind_overload(
            _guard_into, solver.z, theta0, self._guard_operands, self._command
        )
        return super().start(theta0)

    def command(self, t: float, theta: Array) -> Array:
        solver, y = self._solver, self._command
        if self._stream is not None:  # the stream's rows due now, the reference's piece
            self._stream.tick(t)
        # the command for [t_k, t_k+1], computed at the previous tick, clipped to the smoothed
        # bounds at theta_k in one compiled call (numpy's minimum and maximum with the slice
        # cost 3 us a tick in the loop, more than the arithmetic)
        self._guard(solver.z, theta, self._guard_operands, y)
        # set_measurement (and set_phase), then the step: one compiled call where the
        # problem offers it (ZNNSolver.measure_and_step; the planner's tick makes the same
        # call inside its own)
        if self._scaled:  # the path rate applied over [t_k, t_k+1], and the phase after it
            s_dot = min(max(float(solver.z[7]), 0.0), 1.0)
            solver.measure_and_step(self.h, theta, y, self._s, s_dot)
            self._s += self.h * s_dot
            return y
        solver.measure_and_step(self.h, theta, y)
        return y

    @property
    def path_time(self) -> float:
        """The path phase reached [s] (the clock without time scaling)."""
        return self._s if self._scaled else self._solver.t


# ---------------------------------------------------------------------------- QP per tick
class _DaqpBoxQP:
    """DAQP on a QP in the box form of our problems' data: min y^T Omega y / 2 + p^T y subject
    to A y = b (m rows) and -d[n:] <= y <= d[:n] (simple bounds), with its buffers kept (DAQP
    wants writable ones).

    Args:
        daqp: the daqp module; n: variables; m: equality rows.
    """

    def __init__(self, daqp: Any, n: int, m: int) -> None:
        self._daqp, self.n = daqp, n
        self._H = np.empty((n, n))
        self._sense = np.zeros(n + m, dtype=np.intc)
        self._sense[n:] = 5  # equality rows
        self._upper, self._lower = np.empty(n + m), np.empty(n + m)
        self._A = np.empty((m, n))

    def solve(self, d: QPData) -> tuple[Array, int]:
        """The solution (n,) and DAQP's exit flag (< 1: failed) for the data d."""
        n, up, lo = self.n, self._upper, self._lower
        np.copyto(self._H, d.Omega)
        up[:n], lo[:n] = d.d[:n], -d.d[n:]
        up[n:], lo[n:] = d.b, d.b
        np.copyto(self._A, d.A)
        x, _, flag, _ = self._daqp.solve(self._H, d.p, self._A, up, lo, self._sense)
        return x, flag


class QPEntry(Entry):
    """Solve our eq. 21 QP (CyclicMotionTVQP.data(t_k)) from scratch every tick.

    backend ``daqp``: DAQP directly (J y = b as equality rows, d^- <= y <= d^+ as simple bounds);
    ``quadprog``: Goldfarb-Idnani dual active set.  A failed solve (infeasible QP when the path
    asks for more than the bounds allow) applies the previous command clipped to the bounds.
    """

    family = "qp"

    def __init__(self, scenario: Scenario, backend: str = "daqp") -> None:
        super().__init__(scenario)
        self.backend = backend
        self.name = f"QP per tick ({backend})"
        kin = ArmKinematics()
        if scenario.stream is not None:
            self._desired = StreamReference(scenario, kin)
            self.problem = stream_problem(scenario, kin, self._desired)
        else:
            self.problem, self._desired = build_problem(scenario.spec(), kin)
        n, m = 7, self.problem.m
        if backend == "daqp":
            import daqp

            self._daqp = _DaqpBoxQP(daqp, n, m)
        elif backend == "quadprog":
            import quadprog

            self._quadprog = quadprog
            self._H = np.empty((n, n))  # quadprog wants a writable buffer
            self._Cqp = np.empty((n, m + 2 * n))
            self._Cqp[:, m : m + n] = np.eye(n)
            self._Cqp[:, m + n :] = -np.eye(n)
            self._bqp = np.empty(m + 2 * n)
        else:
            raise ValueError(f"unknown QP backend {backend!r}")

    def command(self, t: float, theta: Array) -> Array:
        if isinstance(self._desired, StreamReference):
            self._desired.tick(t)
        self.problem.set_measurement(t, theta, self._y)
        d = self.problem.data(t)
        n, m = 7, self.problem.m
        if self.backend == "daqp":
            x, flag = self._daqp.solve(d)
            if flag < 1:
                self._y = self._fallback()
                return self._y
            self._y = np.asarray(x, dtype=float)
            return self._y
        np.copyto(self._H, d.Omega)
        C, b = self._Cqp, self._bqp
        C[:, :m] = d.A.T
        b[:m] = d.b
        b[m : m + n] = -d.d[n:]  # y >= d^-
        b[m + n :] = -d.d[:n]  # -y >= -d^+
        try:
            self._y = self._quadprog.solve_qp(self._H, -d.p, C, b, m)[0]
        except ValueError:
            self._y = self._fallback()
        return self._y


class TimeScaledQPEntry(Entry):
    """The time-scaled QP (:class:`~foznn_planner.core.time_scaling.TimeScaledTVQP`, y =
    [theta_dot; s_dot]) solved from scratch every tick by DAQP: the baseline of our time-scaled
    tick.  The phase s is integrated from the applied s_dot (s_k+1 = s_k + h s_dot_k), as the
    planner does; a failed solve applies the previous command clipped to the bounds and holds
    the path (s_dot = 0)."""

    family = "qp"

    def __init__(self, scenario: Scenario, backend: str = "daqp") -> None:
        super().__init__(scenario)
        if backend != "daqp":
            raise ValueError(f"the time-scaled QP entry uses daqp, got {backend!r}")
        import daqp

        self.name = "QP per tick (daqp) time-scaled"
        kin = ArmKinematics()
        spec = scenario.spec()
        _, self._desired = build_problem(spec, kin)
        config = replace(spec, time_scaling=True).planner_config()
        self.problem = TimeScaledTVQP.from_path(
            kin,
            self._desired,
            np.asarray(spec.start_pose, dtype=float),
            bounds=config.limits.velocity_bounds(),
            mu=spec.mu,
            task_gain=spec.task_gain,
        )
        self._daqp = _DaqpBoxQP(daqp, 8, 3)
        self._s, self._s_dot = 0.0, 0.0
        self._t_last = 0.0

    def command(self, t: float, theta: Array) -> Array:
        self._s += (t - self._t_last) * self._s_dot
        self._t_last = t
        problem = self.problem
        problem.set_measurement(t, theta, self._y)
        problem.set_phase(self._s, self._s_dot)
        x, flag = self._daqp.solve(problem.data(t))
        if flag < 1:
            self._y, self._s_dot = self._fallback(), 0.0
            return self._y
        self._y = np.array(x[:7], dtype=float)
        self._s_dot = min(max(float(x[7]), 0.0), 1.0)
        return self._y

    @property
    def path_time(self) -> float:
        """The path phase reached [s]."""
        return self._s


# ---------------------------------------------------------------------------- peers
class _SolveIKEntry(Entry):
    """A qpsolvers-based peer (pink, mink): a FrameTask on the flange and a PostureTask at the
    start pose under configuration and velocity limits; each tick moves the frame task's target
    one step of the common task ahead and calls the tool's ``solve_ik``.

    Subclasses set ``_ik`` (the tool's module), ``configuration``, ``frame_task``, ``posture``,
    ``limits``, ``qp_solver`` and implement the two tool-specific hooks.
    """

    #: extra keyword arguments of the tool's solve_ik
    _solve_options: ClassVar[dict[str, Any]] = {}

    def _load_configuration(self, theta0: Array) -> None:
        """Put the tool's configuration at theta0 [rad] (7,)."""
        raise NotImplementedError

    def _frame_target(self, t: float) -> Any:
        """The frame task's target at t [s] (the tool's SE3), from the current configuration."""
        raise NotImplementedError

    def start(self, theta0: Array) -> Array:
        self._load_configuration(theta0)
        self.posture.set_target(np.asarray(self.scenario.start_pose, dtype=float))
        return super().start(theta0)

    def command(self, t: float, theta: Array) -> Array:
        self.configuration.update(theta)
        self.frame_task.set_target(self._frame_target(t))
        try:
            self._y = self._ik.solve_ik(
                self.configuration,
                [self.frame_task, self.posture],
                self.h,
                solver=self.qp_solver,
                limits=self.limits,
                **self._solve_options,
            )
        except Exception:
            self._y = self._fallback()
        return self._y


class PinkEntry(_SolveIKEntry):
    """pink (Pinocchio + qpsolvers): FrameTask (position) + PostureTask, configuration and
    velocity limits from the paper-limits URDF."""

    family = "pink"
    _solve_options: ClassVar[dict[str, Any]] = {"safety_break": False}

    def __init__(self, scenario: Scenario, solver: str = "daqp") -> None:
        super().__init__(scenario)
        import pink
        import pinocchio as pin
        from pink.limits import ConfigurationLimit, VelocityLimit
        from pink.tasks import FrameTask, PostureTask

        self._pin, self._ik = pin, pink
        self.qp_solver = solver
        self.name = f"pink ({solver})"
        self._desired = desired_for(scenario, ArmKinematics())
        self.model = pin.buildModelFromXML(limited_urdf_text(scenario.velocity_bound))
        self.data = self.model.createData()
        self.frame_task = FrameTask(
            _FLANGE, position_cost=TASK_COST, orientation_cost=self._orientation_cost, gain=1.0
        )
        self.posture = PostureTask(cost=1.0, gain=scenario.mu * self.h)
        self.limits = [ConfigurationLimit(self.model), VelocityLimit(self.model)]
        self.configuration = None

    def _load_configuration(self, theta0: Array) -> None:
        self.configuration = self._ik.Configuration(self.model, self.data, theta0.copy())

    def _frame_target(self, t: float) -> Any:
        pose = self.configuration.get_transform_frame_to_world(_FLANGE)
        p = pose.translation + self.h * self._task_velocity(t, pose.translation)
        R = self._task_rotation(t, pose.rotation) if self._orientation_cost else pose.rotation
        return self._pin.SE3(R, p)


class MinkEntry(_SolveIKEntry):
    """mink (MuJoCo + qpsolvers) on our URDF compiled by sim_bridge.mujoco_model.load_spec,
    joint ranges set to the paper's limits; FrameTask on ``flange_site`` + PostureTask."""

    family = "mink"

    def __init__(self, scenario: Scenario, solver: str = "daqp") -> None:
        super().__init__(scenario)
        import mink

        from sim_bridge.mujoco_model import JOINT_NAMES, load_spec

        self._ik = mink
        self.qp_solver = solver
        self.name = f"mink ({solver})"
        self._desired = desired_for(scenario, ArmKinematics())
        spec = load_spec()
        for i, name in enumerate(JOINT_NAMES):
            joint = next(j for j in spec.joints if j.name == name)
            joint.range = [float(PAPER_LOWER_LIMITS[i]), float(PAPER_UPPER_LIMITS[i])]
            joint.limited = 1  # mjLIMITED_TRUE
        self.model = spec.compile()
        self.frame_task = mink.FrameTask(
            "flange_site",
            "site",
            position_cost=TASK_COST,
            orientation_cost=self._orientation_cost,
            gain=1.0,
        )
        self.posture = mink.PostureTask(self.model, cost=1.0, gain=scenario.mu * self.h)
        self.limits = [
            mink.ConfigurationLimit(self.model),
            mink.VelocityLimit(self.model, {n: scenario.velocity_bound for n in JOINT_NAMES}),
        ]
        self.configuration = mink.Configuration(self.model)
        qadr = [self.model.jnt_qposadr[self.model.joint(n).id] for n in JOINT_NAMES]
        if qadr != list(range(7)) or self.model.nq != 7:
            raise ValueError("MuJoCo model joint order differs from joint1..joint7")

    def _load_configuration(self, theta0: Array) -> None:
        self.configuration.update(theta0.copy())

    def _frame_target(self, t: float) -> Any:
        pose = self.configuration.get_transform_frame_to_world("flange_site", "site")
        p = pose.translation()
        p_next = p + self.h * self._task_velocity(t, p)
        R = pose.rotation()
        if self._orientation_cost:
            R = self._ik.SO3.from_matrix(self._task_rotation(t, R.as_matrix()))
        return self._ik.SE3.from_rotation_and_translation(R, p_next)


class OinkEntry(Entry):
    """RoboPlan's OInK (C++, ProxQP, nanobind): FrameTask + ConfigurationTask, PositionLimit and
    VelocityLimit, scene from the paper-limits URDF."""

    family = "oink"

    def __init__(self, scenario: Scenario) -> None:
        super().__init__(scenario)
        import roboplan.core as rc
        import roboplan.optimal_ik as oi

        self.name = "OInK (roboplan, ProxQP)"
        self._desired = desired_for(scenario, ArmKinematics())
        desc = rc.loadUrdfSceneDescriptionFromXml(limited_urdf_text(scenario.velocity_bound), [])
        self.scene = rc.Scene("rizon4", desc)
        if list(self.scene.getJointNames()) != list(RIZON4.joint_names):
            raise ValueError("OInK scene joint order differs from joint1..joint7")
        self.oink = oi.Oink(self.scene)
        theta0 = np.asarray(scenario.start_pose, dtype=float)
        pose0 = self.scene.forwardKinematics(theta0, _FLANGE)
        self.frame_task = oi.FrameTask(
            self.oink,
            self.scene,
            rc.CartesianConfiguration("", _FLANGE, pose0),
            oi.FrameTaskOptions(
                position_cost=TASK_COST,
                orientation_cost=self._orientation_cost,
                task_gain=1.0,
                lm_damping=0.0,
            ),
        )
        self.posture = oi.ConfigurationTask(
            self.oink,
            theta0,
            np.ones(7),
            oi.ConfigurationTaskOptions(task_gain=scenario.mu * self.h, lm_damping=0.0),
        )
        self.constraints = [
            oi.PositionLimit(self.oink),
            oi.VelocityLimit(self.oink, self.h, np.full(7, scenario.velocity_bound)),
        ]
        self.tasks = [self.frame_task, self.posture]
        self._dq = np.zeros(7)

    def command(self, t: float, theta: Array) -> Array:
        pose = self.scene.forwardKinematics(theta, _FLANGE)
        p = pose[:3, 3].copy()
        pose[:3, 3] = p + self.h * self._task_velocity(t, p)
        if self._orientation_cost:
            pose[:3, :3] = self._task_rotation(t, pose[:3, :3].copy())
        self.frame_task.setTargetFrameTransform(pose)
        try:
            self.oink.solveIk(theta, self.tasks, self.constraints, [], self._dq)
        except RuntimeError:
            self._y = self._fallback()
            return self._y
        self._y = self._dq / self.h
        return self._y


def make_entry(kind: str, scenario: Scenario, **options: str) -> Entry | str:
    """Build an entry, or return ``"n/a: reason"`` when its tool is missing or cannot load the
    robot.  kind: ``znn`` (scheme=, noise=, time_scaling=), ``znn-core`` (the solver tick
    alone), ``qp`` (backend=), ``qp-ts`` (the
    time-scaled QP by DAQP), ``pink`` / ``mink`` (solver=), ``oink``."""
    classes = {
        "znn": ZNNEntry,
        "znn-core": ZNNCoreEntry,
        "qp": QPEntry,
        "qp-ts": TimeScaledQPEntry,
        "pink": PinkEntry,
        "mink": MinkEntry,
        "oink": OinkEntry,
    }
    try:
        return classes[kind](scenario, **options)
    except ImportError as err:
        return f"n/a: {err.name or err} not importable"
    except Exception as err:
        return f"n/a: {type(err).__name__}: {err}"
