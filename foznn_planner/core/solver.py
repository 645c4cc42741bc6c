# SPDX-License-Identifier: Apache-2.0
"""ZNN solvers for a TVQP: a fixed-step real-time update and an accurate offline integrator.

The noise-polluted ZNN (eqs. 8, 11) is  P z_dot = -Q z - rho - g(t) Pi(epsilon) + delta,  which
is the same as saying that the KKT residual obeys the design formula

    d epsilon / dt = -g(t) Pi(epsilon, t) + delta(t),    epsilon(t) = epsilon(z(t), t).

Discretisation (``discretisation="exact"``, the default).  One step from t_k to t_k+1 = t_k + h:

1. target: epsilon_T = flow(epsilon_k, t_k, t_k+1), the *exact* solution of the noise-free design
   formula over the step (:meth:`Scheme.flow`).  No step size makes it overshoot zero, blow up at
   t = 0 where t^(alpha-1) is infinite, or divide by t_c - t or ||epsilon||.
2. goal: epsilon_G = epsilon_T + h delta(t_k) - h delta_hat: the noise pollutes what the network
   realises (delta_hat is the optional noise observer's estimate, 0 in the paper's model).
3. predictor (the paper's ZNN, eq. 7): P_k dz = epsilon_G - epsilon_k - h (Q_k z_k + rho_k).
4. corrector: where the realised residual epsilon(z, t_k+1) misses epsilon_G by more than
   ``corrector_tol`` (near the kinks of the FB function, where the solution passes a vertex of
   the feasible set), damped Newton steps on epsilon(z, t_k+1) = epsilon_G, at most
   ``corrector_iterations``.  Linear solves fall back to least squares when P is singular.
5. recovery: if the miss is still above ``recovery_threshold`` or z is not finite or exceeds
   ``max_state``, z is re-initialised from the accurate QP reference at t_k+1 and the design
   formula continues from there.

Because steps 1-4 realise the exact flow of the design formula, the fixed-step solver follows the
continuous-time ZNN trajectory up to the corrector tolerance, not up to O(h) as explicit Euler.
``discretisation="euler"`` is the literal explicit-Euler integration of eq. 8 with a plain linear
solve (gain evaluated at the step midpoint), kept for comparison.

:func:`integrate_offline` is the accurate mode for reproducing the continuous-time results: it
integrates the design formula in epsilon-space with fine inner steps (noise applied before the
exact flow, which reproduces sliding on epsilon = 0 exactly when zeta exceeds the noise) and maps
epsilon(t) back to z(t) by solving epsilon(z, t) = epsilon(t) with Newton's method to 1e-12.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike

from . import _kernels, _planner_kernels, _problem_kernels
from ._kernels import plain_vector
from .kkt import KKTWorkspace
from .noise import NoiseModel, NoNoise
from .problem import TVQP, Array, QPData, check_structure
from .reference import misses_equality, recovery_state
from .schemes import Scheme, SchemeParameters, make_scheme

__all__ = [
    "DISCRETISATIONS",
    "OfflineResult",
    "SolverConfig",
    "StepReport",
    "ZNNSolver",
    "integrate_offline",
]

DISCRETISATIONS = ("exact", "euler")


@dataclass(frozen=True)
class SolverConfig:
    """Frozen configuration of a ZNN solver (the "Model" of the Model/Data split).

    scheme: name from :func:`scheme_names`; params: the design parameters (zeta included);
    eps_fb: FB perturbation epsilon of eq. 4; discretisation: "exact" or "euler";
    corrector_iterations / corrector_tol: Newton corrector budget and tolerance (inf-norm of the
    residual miss); recovery: re-initialise from the QP reference on failure;
    recovery_threshold: miss (inf-norm) above which recovery triggers; max_state: bound on
    |z|_inf; noise_observer_gain: 0 (off, the paper's model) or beta in (0, 1], the gain of a
    first-order observer that estimates slowly varying noise from the residual and cancels it;
    noise_observer_limit: bound on |delta_hat|_inf.
    """

    scheme: str = "ptc"
    params: SchemeParameters = field(default_factory=SchemeParameters)
    eps_fb: float = 1e-6
    discretisation: str = "exact"
    corrector_iterations: int = 4
    corrector_tol: float = 1e-9
    recovery: bool = True
    recovery_threshold: float = 1e-4
    max_state: float = 1e8
    noise_observer_gain: float = 0.0
    noise_observer_limit: float = 1e3

    def validated(self) -> SolverConfig:
        """Return self after checking ranges; raises ValueError naming the field."""
        make_scheme(self.scheme, self.params)
        if self.discretisation not in DISCRETISATIONS:
            raise ValueError(
                f"discretisation must be one of {DISCRETISATIONS}, got {self.discretisation!r}"
            )
        positive = {
            "eps_fb": self.eps_fb,
            "corrector_tol": self.corrector_tol,
            "recovery_threshold": self.recovery_threshold,
            "max_state": self.max_state,
            "noise_observer_limit": self.noise_observer_limit,
        }
        for name, value in positive.items():
            if not (value > 0.0 and math.isfinite(value)):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        if not 0 <= self.corrector_iterations <= 100:
            raise ValueError("corrector_iterations must be in [0, 100]")
        if not 0.0 <= self.noise_observer_gain <= 1.0:
            raise ValueError("noise_observer_gain must be in [0, 1]")
        return self

    def with_params(self, **changes: float) -> SolverConfig:
        """A copy with some scheme parameters changed."""
        return replace(self, params=replace(self.params, **changes))


@dataclass
class StepReport:
    """What the last step did (refilled in place every step).

    residual: ||epsilon(z_k+1, t_k+1)||_2; miss: |epsilon - goal|_inf after the corrector;
    corrector_iterations: Newton iterations used; recovered: QP re-initialisation happened;
    fallback_solves: linear solves that needed least squares (cumulative);
    dense_fallbacks: structured solves (``TVQP.structure``) that gave up and were redone with
    the dense P (cumulative).
    """

    residual: float = 0.0
    miss: float = 0.0
    corrector_iterations: int = 0
    recovered: bool = False
    fallback_solves: int = 0
    dense_fallbacks: int = 0


RecoverFn = Callable[[QPData], Array]


def _as_float64(a: Array) -> Array:
    return a if a.dtype == np.float64 else a.astype(np.float64)


def _kernel_buffers(ws: KKTWorkspace) -> dict[str, Array]:
    """Scratch arrays of the compiled dense step, allocated once per solver."""
    dim, l = ws.dim, ws.l
    return {
        "z_out": np.zeros(dim),
        "z_lin": np.zeros(dim),
        "work": np.zeros(dim),
        "trial": np.zeros(dim),
        "eps_trial": np.zeros(dim),
        "P_trial": np.zeros((dim, dim)),
        "lam1_t": np.zeros(l),
        "lam2_t": np.zeros(l),
        "LU": np.zeros((dim, dim)),
        "piv": np.zeros(dim, dtype=np.int64),
        "stats": np.zeros(4),
    }


class _BoxBuffers:
    """Scratch of the compiled structured step (:func:`._kernels.box_step`), allocated once.

    om0 (n,), A0 (m, n): the Omega diagonal and A at the current (z, t); prm: the step's scalar
    parameters [h, eps_fb, iterations, tol, recovery_threshold, max_state].
    """

    __slots__ = ("A0", "mats", "om0", "piv", "prm", "smat", "spiv", "stats", "vec")

    def __init__(self, n: int, m: int, dim: int) -> None:
        self.om0 = np.zeros(n)
        self.A0 = np.zeros((m, n))
        self.prm = np.zeros(6)
        self.vec = np.zeros((11, dim))
        self.mats = np.zeros((2, dim, dim))
        self.piv = np.zeros(dim, dtype=np.int64)
        self.smat = np.zeros((2, m, m))
        self.spiv = np.zeros(m, dtype=np.int64)
        self.stats = np.zeros(7)


#: the compiled step's flow argument when the goal is given: (0, t0, t1, zeta, kappa, alpha,
#: t_c) unused (see ``MeasuredArmTVQP.fused_box_step``)
_NO_FLOW = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


class ZNNSolver:
    """Fixed-step ZNN solver with a preallocated workspace (the "Data" of the split).

    problem: the TVQP; config: frozen :class:`SolverConfig`; noise: delta(t) injected into the
    dynamics (experiments only); recover: z* at an instant (default: the DAQP reference);
    use_jit: use the compiled kernel of :mod:`._kernels` when numba is installed (same maths).

    A problem that declares ``structure = "box"`` (:class:`~.problem.TVQP`) is stepped by the
    compiled structured kernel (:func:`._kernels.box_step`, with use_jit and numba only): the
    2n inequality multipliers are eliminated from every linear solve, and ``ws.P`` is formed
    only where the structured solve gives up (it is otherwise stale); ``ws.eps``,
    ``ws.lambda1``, ``ws.lambda2`` and ``ws.qz_rho`` are current after every step on both paths.
    ``z`` is updated in place (the array object stays the same between resets).
    """

    def __init__(
        self,
        problem: TVQP,
        config: SolverConfig | None = None,
        noise: NoiseModel | None = None,
        recover: RecoverFn | None = None,
        use_jit: bool = True,
    ) -> None:
        self._problem = problem
        self._fused_step: Callable[..., bool] | None = None
        self._flow_in_call: tuple[float, float, float, float] | None = None
        self.noise = noise or NoNoise()
        self._recover = recover or recovery_state
        self.ws = KKTWorkspace(problem.n, problem.m, problem.l)
        self.report = StepReport()
        self._jit = _kernel_buffers(self.ws) if (use_jit and _kernels.AVAILABLE) else None
        # the structured path (TVQP.structure == "box") runs in the compiled kernel only
        self.structure: str | None = getattr(problem, "structure", None)
        self._box: _BoxBuffers | None = None
        if self.structure == "box" and self._jit is not None:
            self._box = _BoxBuffers(problem.n, problem.m, self.ws.dim)
            self.ws.P = self._box.mats[0]  # P (when formed) lives in the kernel's buffer
            box, ws = self._box, self.ws
            # box_step's arguments after the data (the workspace's arrays are its own for good)
            self._box_scratch = (box.prm, ws.eps, ws.lambda1, ws.lambda2, box.vec, box.mats)
            self._box_scratch += (box.piv, box.smat, box.spiv, box.stats)
        self._goal_buf = np.zeros(self.ws.dim)
        self._target_buf = np.zeros(self.ws.dim)  # the flow's target (a compiled flow)
        self._measured_operands: tuple = (None, None, None)  # (bound step, flow, its record)
        # measure_and_step's compiled call (the record, the call bound to it) and its result
        self._measured_call: tuple | None = None
        self._measured_result = np.zeros(1)
        self._count_below = (  # active_constraints' count, bound to lambda1's type
            _kernels.bind_overload(_planner_kernels.count_below, self.ws.lambda1, 0.5)
            if _planner_kernels.AVAILABLE
            else None
        )
        # data, step and rates in one compiled call, where the problem offers it
        self._bind_compiled_step()
        self.configure(config or SolverConfig())
        self.reset()

    @property
    def problem(self) -> TVQP:
        """The TVQP being solved; assigning another one (of the same sizes and structure, as
        the planner does when it swaps the path) takes effect at the next step."""
        return self._problem

    @problem.setter
    def problem(self, problem: TVQP) -> None:
        self._problem = problem
        self._bind_compiled_step()

    @property
    def noise(self) -> NoiseModel:
        """delta(t), the noise injected into the realised residual (takes effect at the next
        step)."""
        return self._noise

    @noise.setter
    def noise(self, noise: NoiseModel) -> None:
        self._noise = noise
        self._noiseless = type(noise) is NoNoise
        self._choose_flow()

    def _choose_flow(self) -> None:
        """Step 1 (the flow) inside the compiled step's call where nothing follows it: a
        compiled flow (PTC), no noise and no noise observer."""
        config, scheme = getattr(self, "config", None), getattr(self, "scheme", None)
        plain = self._noiseless and config is not None and config.noise_observer_gain == 0.0
        self._flow_in_call = scheme.compiled_flow() if plain and scheme is not None else None

    def _bind_compiled_step(self) -> None:
        """Use the problem's one-call step (``fused_box_step``) where it offers one."""
        problem = self._problem
        offered = self._box is not None and getattr(problem, "compiled_step", False)
        self._fused_step = problem.fused_box_step if offered else None  # type: ignore[attr-defined]
        # the same step with this solver's state and scratch bound (rebound by reset, which
        # makes a new z): the call passes them as one record
        self._bound_step: Callable[..., bool] | None = None
        bind = getattr(problem, "bound_box_step", None)
        z = getattr(self, "z", None)
        if offered and callable(bind) and z is not None and self._box is not None:
            box, ws = self._box, self.ws
            state = (z, self._correction, ws.qz_rho, box.om0, box.A0)
            self._bound_step = bind(state, self._box_scratch)

    # ------------------------------------------------------------------ configuration
    def configure(self, config: SolverConfig) -> None:
        """Swap the configuration (takes effect at the next step; state is kept)."""
        self.config = config.validated()
        self.scheme: Scheme = make_scheme(config.scheme, config.params)
        # the step of this discretisation (and structure), chosen here, not per step
        self._step_kind: Callable[[float], StepReport] = (
            self._step_euler
            if self.config.discretisation == "euler"
            else self._step_box
            if self._box is not None
            else self._step_exact
        )
        self._choose_flow()
        if self._box is not None:
            c = self.config
            self._box.prm[1:] = (
                c.eps_fb,
                c.corrector_iterations,
                c.corrector_tol,
                c.recovery_threshold,
                c.max_state,
            )

    def reset(self, t0: float = 0.0, z0: Array | None = None) -> None:
        """Start at time t0 [s] from z0 (n+m+l,) (default zeros)."""
        dim = self.ws.dim
        z = np.zeros(dim) if z0 is None else np.array(z0, dtype=float)
        if z.shape != (dim,) or not np.isfinite(z).all():
            raise ValueError(f"z0 must be a finite array of shape ({dim},)")
        self.z = z
        self._y = z[: self.problem.n]  # (one view of the state, handed out by y)
        self.t = float(t0)
        self.delta_hat = np.zeros(dim)
        self._correction = np.zeros(dim)  # z_final - z_predictor of the last step
        #: the last recovery's state misses A y = b: that QP had no solution (relaxed state)
        self.infeasible = False
        self._bind_compiled_step()  # (the bound step holds z and the fix)
        self._refresh()
        self._load_rates_kernel()

    def _refresh(self) -> None:
        """Evaluate epsilon, P and Q z + rho at the current (z, t).

        Raises ValueError when finite data break the problem's declared structure.
        """
        data = self.problem.data(self.t)
        if self.structure is not None and data.is_finite():
            check_structure(data, self.structure)
        rates = self.problem.rates(self.t, self.z[: self.problem.n])
        self.ws.evaluate(self.z, data, self.config.eps_fb, rates)
        self._keep_box_data(data)
        self.report.residual = float(np.sqrt(self.ws.eps @ self.ws.eps))

    def _keep_box_data(self, data: QPData) -> None:
        """Remember the Omega diagonal and A of the data epsilon was last evaluated with."""
        box = self._box
        if box is not None:
            np.copyto(box.om0, np.diagonal(data.Omega))
            np.copyto(box.A0, data.A)

    # ------------------------------------------------------------------ accessors
    @property
    def fused(self) -> bool:
        """True when each structured step runs as one compiled call of the problem's
        (``fused_box_step``: data, step and rates together)."""
        return self._fused_step is not None

    @property
    def y(self) -> Array:
        """The primal part of the state, (n,): a view of z (the same one until a reset)."""
        return self._y

    @property
    def residual(self) -> Array:
        """epsilon(z, t) at the current state, (n+m+l,)."""
        return self.ws.eps

    def active_constraints(self) -> int:
        """Inequality rows active at the current state: the FB derivative lambda1 < 1/2
        (slack s small against the multiplier)."""
        count = self._count_below
        if count is not None:  # one compiled loop, no temporary mask
            return int(count(self.ws.lambda1, 0.5))
        return int(np.count_nonzero(self.ws.lambda1 < 0.5))

    # ------------------------------------------------------------------ stepping
    def step(self, h: float) -> StepReport:
        """Advance the state from t to t + h [s]; never raises for numerical trouble."""
        if not (h > 0.0 and math.isfinite(h)):
            raise ValueError(f"step must be finite and > 0, got {h}")
        return self._step_kind(h)

    def _solve(self, P: Array, rhs: Array) -> Array:
        try:
            dz = np.linalg.solve(P, rhs)
            if np.isfinite(dz).all():
                return dz
        except np.linalg.LinAlgError:
            pass
        self.report.fallback_solves += 1
        with np.errstate(all="ignore"):
            dz = np.linalg.lstsq(P, rhs, rcond=1e-12)[0]
        return dz if np.isfinite(dz).all() else np.zeros_like(rhs)

    def _goal(self, h: float) -> tuple[Array, Array]:
        """Steps 1-2: (target, goal) of the step from t to t + h."""
        t0 = self.t
        # 1. exact design-formula flow
        target = self.scheme.flow_into(self.ws.eps, t0, t0 + h, self._target_buf)
        if target is self.ws.eps:  # the step overwrites eps: the goal must not alias it
            target = target.copy()
        if self._noiseless and self.config.noise_observer_gain == 0.0:
            return target, target
        goal = self._goal_buf
        # 2. noise pollutes the realisation
        np.add(target, h * self.noise.sample(t0, self.ws.dim), out=goal)
        if self.config.noise_observer_gain > 0.0:
            goal -= h * self.delta_hat
        return target, goal

    def _step_exact(self, h: float) -> StepReport:
        ws = self.ws
        t1 = self.t + h
        target, goal = self._goal(h)
        # 3. predictor: the paper's ZNN linearisation (eq. 7) at (z_k, t_k); 4. corrector
        data1 = self.problem.data(t1)
        rhs = goal - ws.eps - h * ws.qz_rho
        z_lin, z, miss = self._predict_correct(rhs, data1, goal)
        return self._finish(h, z_lin, z, miss, data1, target, goal)

    def _step_box(self, h: float) -> StepReport:
        """The exact step with the structured kernel (``structure == "box"``)."""
        box = self._box
        assert box is not None
        t0 = self.t
        t1 = t0 + h
        box.prm[0] = h
        bound, flow = self._bound_step, self._flow_in_call
        if bound is not None and flow is not None:  # the real-time tick: one compiled call
            ran = bound(t1, self._target_buf, (1.0, t0, t1, *flow))
            return self.finish_measured_step(h, t0, t1, ran)
        return self._step_box_general(h, t0, t1, tried=False)

    def measured_step_operands(self) -> object | None:
        """The record with which a caller's compiled call runs this solver's next step itself
        (:func:`._problem_kernels.measured_step`, the problem's measurement and the bound
        step with the compiled flow), then :meth:`finish_measured_step`; None where the
        step is not one compiled call (no bound step, noise or a noise observer, a pose
        task, no numba).  Made again when the solver rebinds (a reset)."""
        bound, flow = self._bound_step, self._flow_in_call
        if bound is None or flow is None:
            return None
        cached = self._measured_operands
        if cached[0] is bound and cached[1] is flow:
            return cached[2]
        make = getattr(bound, "measured_operands", None)
        record = make(self._target_buf, flow) if callable(make) else None
        self._measured_operands = (bound, flow, record)
        return record

    def measure_and_step(
        self,
        h: float,
        theta: ArrayLike,
        command: ArrayLike,
        phase: float = 0.0,
        s_dot: float = 1.0,
    ) -> StepReport:
        """The problem's ``set_measurement(t, theta, command)`` (a time-scaled problem's
        ``set_phase(phase, s_dot)`` too: phase [s], s_dot in [0, 1]) and :meth:`step` (h
        [s]), as one compiled call where :meth:`measured_step_operands` gives a record and
        theta [rad], command [rad/s] are float64 vectors (n_joints,); the same results as
        the calls in turn, which run otherwise (and name a bad input: ValueError)."""
        if not (h > 0.0 and math.isfinite(h)):
            raise ValueError(f"step must be finite and > 0, got {h}")
        problem = self.problem
        step = self.measured_step_operands()
        if (
            step is not None
            and theta.__class__ is np.ndarray
            and command.__class__ is np.ndarray
            and plain_vector(theta)
            and plain_vector(command)
        ):
            call = self._measured_call
            if call is None or call[0] is not step:
                bound = _kernels.bind_overload(
                    _problem_kernels.measured_step, step, theta, command, 0.0, h, h, 0.0, 1.0,
                    1.0, self._measured_result,
                )  # fmt: skip
                call = self._measured_call = (step, bound)
            t0 = self.t
            t1 = t0 + h
            result = self._measured_result
            code = call[1](
                step, theta, command, t0, h, t1, phase, s_dot, problem.task_gain, result
            )
            if code != _problem_kernels.MEASURED_STEP_NOT_RUN:
                ran = code == _problem_kernels.MEASURED_STEP_RAN
                return self.finish_compiled_step(h, t0, float(result[0]), phase, s_dot, ran)
        problem.set_measurement(self.t, theta, command)
        set_phase = getattr(problem, "set_phase", None)
        if set_phase is not None:
            set_phase(phase, s_dot)
        return self.step(h)

    def finish_compiled_step(
        self, h: float, t0: float, t_path: float, phase: float, s_dot: float, ran: bool
    ) -> StepReport:
        """The bookkeeping after a compiled call of :func:`._problem_kernels.measured_step`
        (from :meth:`measure_and_step` or the planner's one-call tick) that stepped from t0
        by h [s] at path time t_path [s] (phase [s], s_dot: a time-scaled problem's): the
        problem's ``finish_measured_step``, then :meth:`finish_measured_step`; its report."""
        t1 = t0 + h
        self.problem.finish_measured_step(t0, t1, t_path, phase, s_dot, ran)  # type: ignore[attr-defined]
        return self.finish_measured_step(h, t0, t1, ran)

    def finish_measured_step(self, h: float, t0: float, t1: float, ran: bool) -> StepReport:
        """The step from t0 to t1 = t0 + h [s] after its compiled call (``ran``: the kernel
        answered True): the report of a healthy step, else the recovery or the numpy data's
        step, as :meth:`step` gives them."""
        if ran:
            box = self._box
            assert box is not None
            stats = box.stats.tolist()  # as in _box_outcome
            if stats[5] == 1.0 and not stats[4]:  # healthy, no dense fallback: done
                rep = self.report
                self.t = t1
                rep.recovered = False
                rep.corrector_iterations = int(stats[1])
                rep.residual = math.sqrt(stats[6])
                rep.miss = stats[0]
                return rep
            return self._box_outcome(h, t1, None, self._target_buf, self._target_buf)
        return self._step_box_general(h, t0, t1, tried=True)

    def _step_box_general(self, h: float, t0: float, t1: float, tried: bool) -> StepReport:
        """:meth:`_step_box` where its one-call branch did not apply (``tried``: it ran and
        did nothing, so the numpy data answer)."""
        ws, box = self.ws, self._box
        assert box is not None
        fused = self._fused_step
        data1: QPData | None = None
        flow = self._flow_in_call if fused is not None else None
        if flow is not None:  # 1-2. the compiled flow of eps into the goal, in the call below
            target = goal = self._target_buf
            flow_arg = (1.0, t0, t1, *flow)
        else:
            target, goal = self._goal(h)
            flow_arg = _NO_FLOW
        # box_step's arguments before the data (z, the fix and the goal change) and after them
        scratch = self._box_scratch
        bound = self._bound_step
        if tried:
            ran = False
        elif bound is not None:
            ran = bound(t1, goal, flow_arg)
        else:
            state = (self.z, self._correction, goal, ws.qz_rho, box.om0, box.A0)
            ran = fused is not None and fused(t1, state, scratch, flow_arg)
        if not ran:
            if flow is not None:  # (the call's flow did not apply: the numpy flow answers)
                target, goal = self._goal(h)
            state = (self.z, self._correction, goal, ws.qz_rho, box.om0, box.A0)
            data1 = self.problem.data(t1)
            # the data go in as they are (QPData holds float64 arrays; numba would specialise
            # on another dtype and compute the same in float64)
            _kernels.box_step(*state, data1.Omega, data1.p, data1.A, data1.b, data1.d, *scratch)
        return self._box_outcome(h, t1, data1, target, goal)

    def _box_outcome(
        self, h: float, t1: float, data1: QPData | None, target: Array, goal: Array
    ) -> StepReport:
        """After the structured kernel ran (``data1``: its data, or None where the compiled
        call formed them): the new state or the recovery, and the report."""
        ws, rep, box = self.ws, self.report, self._box
        assert box is not None
        stats = box.stats
        # [miss, iterations, solve failed, predictor failed, dense fallbacks, healthy,
        # ||epsilon||^2] as Python floats (one conversion, not one numpy scalar per read)
        miss_k, iterations, failed, predictor_failed, fallbacks, healthy, eps_sq = stats.tolist()
        if fallbacks:
            rep.dense_fallbacks += int(fallbacks)
        rep.corrector_iterations = int(iterations)
        if healthy == 1.0:  # healthy: z, the fix, epsilon, Lambda and om0/A0 are updated
            self.t = t1
            rep.recovered = False
            self.infeasible = False
            if data1 is not None:  # (the compiled call formed Q z + rho itself)
                z = self.z
                rates = self.problem.rates(t1, z[: ws.n])
                _kernels.rates_box(
                    z,
                    rates.Omega,
                    rates.p,
                    rates.A,
                    rates.b,
                    rates.d,
                    ws.n,
                    ws.m,
                    ws.lambda1,
                    ws.qz_rho,
                )
            rep.residual = math.sqrt(eps_sq)
            rep.miss = miss_k
            if self.config.noise_observer_gain > 0.0:
                self._observe(h, target)
            return rep
        cfg = self.config
        if data1 is None:  # the compiled call's data, for the recovery (its pass is reused)
            data1 = self.problem.data(t1)
        if failed == 0.0:  # solved, but not healthy: recovery below
            z_lin, z, miss = box.vec[1].copy(), box.vec[0].copy(), miss_k
        elif self.infeasible:  # the last tick's QP had no solution: nor has the Newton
            # corrector's system likely (about 0.45 ms of numpy here): straight to recovery,
            # whose QP reference tells whether this tick's QP has one again
            rep.fallback_solves += 1
            z_lin, z, miss = self.z.copy(), self.z.copy(), math.inf
        else:  # the dense fallback was singular too: least squares as on the dense path
            rep.fallback_solves += 1
            if predictor_failed == 1.0:  # predictor (epsilon, Lambda at z_k untouched; P_k formed)
                z_lin = self.z + self._solve(ws.P, goal - ws.eps - h * ws.qz_rho)
            else:
                z_lin = box.vec[1].copy()
            z, miss = self.correct(
                z_lin + self._correction, data1, goal, cfg.corrector_iterations, cfg.corrector_tol
            )
        return self._finish(h, z_lin, z, miss, data1, target, goal)

    def _finish(
        self,
        h: float,
        z_lin: Array,
        z: Array,
        miss: float,
        data1: QPData,
        target: Array,
        goal: Array,
    ) -> StepReport:
        """Step 5 and the bookkeeping: recovery, the new state, Q z + rho, the report."""
        cfg, ws, rep = self.config, self.ws, self.report
        t1 = self.t + h
        rep.recovered = False
        if not self._healthy(z, miss):
            if cfg.recovery:  # 5. re-initialise from the QP reference
                z = self.recover_state(data1, z)
                rep.recovered = True
            elif not self._bounded(z):  # never keep a non-finite or huge state
                z = self.z.copy()
            ws.evaluate(z, data1, cfg.eps_fb)
        if rep.recovered:
            self._correction[:] = 0.0
        else:
            np.subtract(z, z_lin, out=self._correction)
        np.copyto(self.z, z)
        self.t = t1
        self._keep_box_data(data1)
        z = self.z
        self._evaluate_rates(z, self.problem.rates(t1, z[: self.problem.n]))
        eps1 = ws.eps
        rep.residual = math.sqrt(float(eps1 @ eps1))
        rep.miss = miss if not rep.recovered else float(np.max(np.abs(eps1 - goal)))
        if cfg.noise_observer_gain > 0.0 and not rep.recovered:
            self._observe(h, target)
        return rep

    def _observe(self, h: float, target: Array) -> None:
        """The noise observer's update from the realised residual."""
        cfg = self.config
        raw = (self.ws.eps - target) / h + self.delta_hat
        self.delta_hat += cfg.noise_observer_gain * (raw - self.delta_hat)
        np.clip(
            self.delta_hat,
            -cfg.noise_observer_limit,
            cfg.noise_observer_limit,
            out=self.delta_hat,
        )

    def _predict_correct(
        self, rhs: Array, data: QPData, goal: Array
    ) -> tuple[Array, Array, float]:
        """Steps 3-4: z_lin = z + P^-1 rhs; z = z_lin + last fix, then the Newton corrector.

        Uses the compiled kernel when available (falling back to numpy for a singular P).
        Returns (z_lin, z, |miss|_inf) (possibly views of the kernel's buffers, valid until the
        next step); leaves epsilon and P at z in the workspace.
        """
        cfg, ws = self.config, self.ws
        if self._jit is not None:
            k = self._jit
            f64 = _as_float64
            _kernels.exact_step(
                self.z,
                ws.P,
                rhs,
                self._correction,
                f64(data.Omega),
                f64(data.p),
                f64(data.A),
                f64(data.b),
                f64(data.C),
                f64(data.d),
                cfg.eps_fb,
                ws.n,
                ws.m,
                ws.l,
                goal,
                cfg.corrector_iterations,
                cfg.corrector_tol,
                k["z_out"],
                k["z_lin"],
                ws.eps,
                ws.P,
                ws.lambda1,
                ws.lambda2,
                k["LU"],
                k["piv"],
                k["work"],
                k["trial"],
                k["eps_trial"],
                k["P_trial"],
                k["lam1_t"],
                k["lam2_t"],
                k["stats"],
            )
            stats = k["stats"]
            if stats[2] == 0.0:
                self.report.corrector_iterations = int(stats[1])
                return k["z_lin"], k["z_out"], float(stats[0])
            self.report.fallback_solves += 1
            if stats[3] == 2.0:  # the predictor went through: P there is the old one
                z_lin = k["z_lin"].copy()
                z, miss = self.correct(
                    z_lin + self._correction,
                    data,
                    goal,
                    cfg.corrector_iterations,
                    cfg.corrector_tol,
                )
                return z_lin, z, miss
        z_lin = self.z + self._solve(ws.P, rhs)
        # the corrector's last fix repeats along a smooth solution: adding it leaves O(h^3)
        z, miss = self.correct(
            z_lin + self._correction, data, goal, cfg.corrector_iterations, cfg.corrector_tol
        )
        return z_lin, z, miss

    def _load_rates_kernel(self) -> None:
        """Load (or compile) now, at a reset, the compiled Q z + rho that
        :meth:`_evaluate_rates` calls, for the types of this problem's rates.  A fused step
        forms Q z + rho in its own call, so the first call of this kernel used to come with
        the first recovery: that tick then loaded it from numba's cache inside the 1 kHz loop
        (9-10 ms measured, against 0.3-0.6 ms for a later recovery tick), or compiled it on
        the first start after an install."""
        call = self._rates_call(self.z, self.problem.rates(self.t, self.z[: self.problem.n]))
        if call is not None:
            _kernels.bind_overload(call[0], *call[1])

    def _rates_call(self, z: Array, rates: QPData) -> tuple[Callable[..., None], tuple] | None:
        """The compiled Q z + rho (eq. 7) into ws.qz_rho at z (n+m+l,) with these data rates:
        (kernel, its arguments), or None without a compiled kernel (the numpy path)."""
        ws, f64 = self.ws, _as_float64
        if self._box is not None:
            args: tuple = (z, f64(rates.Omega), f64(rates.p), f64(rates.A), f64(rates.b))
            return _kernels.rates_box, (*args, f64(rates.d), ws.n, ws.m, ws.lambda1, ws.qz_rho)
        if self._jit is not None:
            args = (z, f64(rates.Omega), f64(rates.p), f64(rates.A), f64(rates.b), f64(rates.C))
            return _kernels.rates, (*args, f64(rates.d), ws.n, ws.m, ws.l, ws.lambda1, ws.qz_rho)
        return None

    def _evaluate_rates(self, z: Array, rates: QPData) -> None:
        call = self._rates_call(z, rates)
        if call is not None:
            call[0](*call[1])
        else:
            self.ws.evaluate_rates(z, rates)

    def _healthy(self, z: Array, miss: float) -> bool:
        """Finite, within max_state, and a miss within the recovery threshold (NaN fails)."""
        cfg = self.config
        return miss <= cfg.recovery_threshold and self._bounded(z)

    def _bounded(self, z: Array) -> bool:
        """Finite and |z|_inf <= max_state (a NaN anywhere fails the comparison)."""
        return float(np.abs(z).max()) <= self.config.max_state

    def correct(
        self, z: Array, data: QPData, goal: Array, iterations: int, tol: float
    ) -> tuple[Array, float]:
        """Damped Newton on epsilon(z, t) = goal (eq. 5 residual against a goal residual, both
        (n+m+l,)) from z (n+m+l,) on the data at t: at most ``iterations`` steps with
        backtracking, until |miss|_inf <= ``tol``.  Returns (z, |miss|_inf); leaves epsilon and P
        at the returned z in :attr:`ws`.  The corrector of :meth:`step` and of
        :func:`integrate_offline`."""
        ws, eps_fb = self.ws, self.config.eps_fb
        rep = self.report
        rep.corrector_iterations = 0
        miss_vec = ws.evaluate(z, data, eps_fb) - goal
        miss = float(np.max(np.abs(miss_vec))) if np.isfinite(miss_vec).all() else math.inf
        for _ in range(iterations):
            if miss <= tol:
                break
            if not math.isfinite(miss):
                break
            dz = self._solve(ws.P, -miss_vec)
            rep.corrector_iterations += 1
            step, improved = 1.0, False
            for _ in range(6):  # backtracking on |miss|_inf
                trial = z + step * dz
                trial_vec = ws.evaluate(trial, data, eps_fb) - goal
                trial_miss = float(np.max(np.abs(trial_vec)))
                if trial_miss < miss:
                    z, miss_vec, miss, improved = trial, trial_vec, trial_miss, True
                    break
                step *= 0.5
            if not improved:
                ws.evaluate(z, data, eps_fb)  # leave P consistent with z
                break
        return z, miss

    def recover_state(self, data: QPData, fallback: Array) -> Array:
        """z* (n+m+l,) of the data by the recovery callback (default: the DAQP reference, or
        the relaxed state where the QP has no solution); when that fails, the current z if
        finite, else zeros.  Never raises.  Notes whether the state misses A y = b (the QP
        had no solution: :attr:`infeasible`)."""
        self.infeasible = False
        try:
            z = np.asarray(self._recover(data), dtype=float)
            if z.shape == (self.ws.dim,) and np.isfinite(z).all():
                self.infeasible = misses_equality(data, z)
                return z
        except Exception:
            pass
        return self.z.copy() if np.isfinite(self.z).all() else np.zeros(self.ws.dim)

    def _step_euler(self, h: float) -> StepReport:
        """Literal explicit Euler of eq. 8 with a plain solve (for comparison)."""
        cfg, ws, rep = self.config, self.ws, self.report
        t0 = self.t
        rate = self.scheme.rate(ws.eps, t0 + 0.5 * h)
        rhs = -ws.qz_rho - rate + self.noise.sample(t0, ws.dim)
        with np.errstate(all="ignore"):
            try:
                z = self.z + h * np.linalg.solve(ws.P, rhs)
            except np.linalg.LinAlgError:
                z = np.full_like(self.z, np.nan)
        rep.corrector_iterations = 0
        rep.recovered = False
        if not self._bounded(z):
            if cfg.recovery:
                z = self.recover_state(self.problem.data(t0 + h), z)
                rep.recovered = True
            else:
                z = self.z.copy()
        np.copyto(self.z, z)
        self.t = t0 + h
        self._refresh()
        rep.miss = 0.0
        return rep


@dataclass
class OfflineResult:
    """Samples of an offline run: t (K,), z (K, n+m+l), residual (K,) = ||epsilon||_2,
    recovered (K,) bool: samples where no z realised epsilon(t) and the state was
    re-initialised from the QP reference."""

    t: Array
    z: Array
    residual: Array
    recovered: Array

    @property
    def newton_failures(self) -> int:
        """Number of samples where the state was re-initialised."""
        return int(self.recovered.sum())


def integrate_offline(
    problem: TVQP,
    config: SolverConfig,
    noise: NoiseModel | None,
    t_end: float,
    sample_step: float = 1e-3,
    inner_step: float = 1e-5,
    z0: Array | None = None,
    tol: float = 1e-12,
    progress: Callable[[float], None] | None = None,
) -> OfflineResult:
    """Accurate continuous-time solution of the noise-polluted ZNN on [0, t_end] [s].

    epsilon(t) is integrated with the exact scheme flow in steps of ``inner_step`` (noise added
    before each flow step), and z(t) at every ``sample_step`` solves epsilon(z, t) = epsilon(t)
    by damped Newton from the previous sample (up to 60 iterations, tolerance ``tol``).  Where
    Newton cannot reach 1e-9 (the QP solution itself jumps), z restarts from the QP reference
    and the design formula continues from that residual.
    """
    noise = noise or NoNoise()
    solver = ZNNSolver(problem, replace(config, recovery=False), NoNoise())
    solver.reset(0.0, z0)
    scheme, dim = solver.scheme, solver.ws.dim
    count = int(math.floor(t_end / sample_step + 1e-9)) + 1
    inner_per_sample = max(1, int(round(sample_step / inner_step)))
    h_in = sample_step / inner_per_sample
    ts = np.arange(count) * sample_step
    zs = np.empty((count, dim))
    res = np.empty(count)
    eps = solver.ws.eps.copy()
    z = solver.z.copy()
    z_prev = z.copy()
    zs[0], res[0] = z, float(np.linalg.norm(eps))
    recovered = np.zeros(count, dtype=bool)
    for k in range(1, count):
        t = ts[k - 1]
        for j in range(inner_per_sample):
            tj = t + j * h_in
            eps = scheme.flow(eps + h_in * noise.sample(tj, dim), tj, tj + h_in)
        guess = 2.0 * z - z_prev if k > 1 else z
        data = problem.data(ts[k])
        z_new, miss = solver.correct(guess, data, eps, 60, tol)
        if not miss <= 1e-9:
            z_new, miss = solver.correct(z, data, eps, 60, tol)
        if not miss <= 1e-9:
            # no continuous z(t) realises epsilon(t) here (the QP solution jumps, e.g. where
            # the feasible set changes shape): restart the network from the QP reference
            recovered[k] = True
            z_new = solver.recover_state(data, z)
            eps = solver.ws.evaluate(z_new, data, config.eps_fb).copy()
        z_prev, z = z, z_new
        zs[k] = z
        res[k] = float(np.linalg.norm(solver.ws.evaluate(z, data, config.eps_fb)))
        if progress is not None and k % 1000 == 0:
            progress(ts[k])
    return OfflineResult(ts, zs, res, recovered)
