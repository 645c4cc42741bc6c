# SPDX-License-Identifier: Apache-2.0
"""Velocity-commanded MuJoCo simulation of the Rizon 4 (no rclpy).

The arm is the package URDF compiled by :mod:`sim_bridge.mujoco_model`, with what a real
velocity-commanded joint controller has:

* every control period (default 1 ms) the latest commanded joint velocity ``v_cmd`` [rad/s]
  (clipped to the fact-sheet velocity limits) is integrated into a position reference ``q_ref``
  [rad], which is clamped to the joint limits (the reference velocity is zeroed on a clamped
  joint);
* a joint-space servo runs at every physics step (default 0.5 ms, two per control period):
  ``tau = kp (q_ref - q) + kv (v_ref - q_dot)`` with Menagerie's gains, plus gravity compensation
  (MuJoCo ``gravcomp`` on links 1-7, routed through the actuators with ``actuatorgravcomp``);
* the **total** actuator torque (servo + gravity compensation) of each joint is clamped by MuJoCo
  to the fact-sheet effort limit (joint ``actuatorfrcrange``), so tracking is not perfect and the
  torques are those a real drive could produce;
* joint limits (the URDF's hard limits, MuJoCo soft-constraint limits), rotor armature, the
  ``implicitfast`` integrator; contacts are disabled (the primitive collision geoms of adjacent
  links overlap; self-collision is not modelled).

No command within ``command_timeout`` [s of simulation time] (also before the first command),
or :meth:`Simulator.expire_command` (the bridge's wall-clock timeout): hold -- zero velocity,
``q_ref`` frozen where it is.  A command becomes active
``command_latency_steps`` control periods after :meth:`Simulator.apply_command` (0: at the next
:meth:`Simulator.step_control_period`).  Optional Gaussian measurement noise is added to the
reported positions and velocities only (the servo uses the true encoder values).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, fields
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from foznn_planner.core._kernels import bind_overload, njit
from foznn_planner.core.robot import RIZON4
from foznn_planner.description import urdf_path

from .mujoco_model import FLANGE_SITE, JOINT_NAMES, load_spec

Array = NDArray[np.float64]

__all__ = [
    "ARMATURE",
    "EFFORT_LIMITS",
    "INITIAL_POSE",
    "MENAGERIE_KP",
    "MENAGERIE_KV",
    "VELOCITY_LIMITS",
    "SimConfig",
    "SimState",
    "Simulator",
]

NUM_JOINTS = RIZON4.n  # 7
#: Aliases of the one robot-facts table (foznn_planner.core.robot).
INITIAL_POSE: tuple[float, ...] = RIZON4.initial_pose
MENAGERIE_KP: tuple[float, ...] = RIZON4.servo_kp
MENAGERIE_KV: tuple[float, ...] = RIZON4.servo_kv
ARMATURE: tuple[float, ...] = RIZON4.armature
EFFORT_LIMITS: tuple[float, ...] = RIZON4.effort
VELOCITY_LIMITS: tuple[float, ...] = RIZON4.hardware_velocity


def _tuple7(
    name: str, value: ArrayLike, positive: bool = False, nonnegative: bool = False
) -> tuple[float, ...]:
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    if arr.shape != (NUM_JOINTS,):
        raise ValueError(f"{name}: expected {NUM_JOINTS} values, got {arr.size}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name}: values must be finite, got {arr.tolist()}")
    if positive and not (arr > 0).all():
        raise ValueError(f"{name}: values must be > 0, got {arr.tolist()}")
    if nonnegative and not (arr >= 0).all():
        raise ValueError(f"{name}: values must be >= 0, got {arr.tolist()}")
    return tuple(float(x) for x in arr)


@dataclass(frozen=True)
class SimConfig:
    """Simulation settings (validated on construction: ValueError naming the field).

    Attributes:
        timestep: physics step [s] (the servo rate); ``control_period`` must be a whole
            multiple of it.
        control_period: command / state period [s] (1 ms: a Flexiv arm is commanded at 1 kHz).
        initial_pose: joint angles at reset [rad], 7 values, inside the joint limits.
        kp: servo position gains [N m / rad], 7 values > 0.
        kv: servo velocity gains [N m s / rad], 7 values >= 0.
        armature: rotor inertia added to each joint [kg m^2], 7 values >= 0.
        effort_limits: total actuator torque limit per joint [N m], 7 values > 0.
        velocity_limits: commanded velocities are clipped to +-these [rad/s], 7 values > 0.
        sensor_noise_std: std of the Gaussian noise on reported positions [rad] and
            velocities [rad/s]; 0 disables it.
        seed: seed of the measurement-noise generator (reset re-seeds it).
        command_latency_steps: a command becomes active this many control periods later.
        command_timeout: hold after this long without a new command [s, simulation time].
        gravity_compensation: add gravity compensation to the servo torque.
    """

    timestep: float = 0.0005
    control_period: float = 0.001
    initial_pose: tuple[float, ...] = INITIAL_POSE
    kp: tuple[float, ...] = MENAGERIE_KP
    kv: tuple[float, ...] = MENAGERIE_KV
    armature: tuple[float, ...] = ARMATURE
    effort_limits: tuple[float, ...] = EFFORT_LIMITS
    velocity_limits: tuple[float, ...] = VELOCITY_LIMITS
    sensor_noise_std: float = 0.0
    seed: int = 0
    command_latency_steps: int = 0
    command_timeout: float = 0.1
    gravity_compensation: bool = True
    substeps: int = field(init=False, default=1)

    def __post_init__(self) -> None:
        for name in ("timestep", "control_period", "command_timeout"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be a finite number > 0, got {value}")
            object.__setattr__(self, name, value)
        if self.timestep > 0.01:
            raise ValueError(f"timestep: {self.timestep} s is too coarse (max 0.01 s)")
        ratio = self.control_period / self.timestep
        substeps = round(ratio)
        if substeps < 1 or abs(ratio - substeps) > 1e-9 * max(1.0, ratio):
            raise ValueError(
                f"control_period: {self.control_period} s must be a whole multiple"
                f" of timestep {self.timestep} s"
            )
        object.__setattr__(self, "substeps", int(substeps))
        object.__setattr__(self, "initial_pose", _tuple7("initial_pose", self.initial_pose))
        object.__setattr__(self, "kp", _tuple7("kp", self.kp, positive=True))
        object.__setattr__(self, "kv", _tuple7("kv", self.kv, nonnegative=True))
        object.__setattr__(self, "armature", _tuple7("armature", self.armature, nonnegative=True))
        object.__setattr__(
            self, "effort_limits", _tuple7("effort_limits", self.effort_limits, positive=True)
        )
        object.__setattr__(
            self,
            "velocity_limits",
            _tuple7("velocity_limits", self.velocity_limits, positive=True),
        )
        noise = float(self.sensor_noise_std)
        if not (math.isfinite(noise) and noise >= 0):
            raise ValueError(f"sensor_noise_std: must be finite and >= 0, got {noise}")
        object.__setattr__(self, "sensor_noise_std", noise)
        if (
            int(self.command_latency_steps) != self.command_latency_steps
            or self.command_latency_steps < 0
        ):
            raise ValueError(
                f"command_latency_steps: must be an integer >= 0, got {self.command_latency_steps}"
            )
        object.__setattr__(self, "command_latency_steps", int(self.command_latency_steps))
        object.__setattr__(self, "seed", int(self.seed))


@dataclass(frozen=True)
class SimState:
    """Measured state after a control period.

    Attributes:
        time: simulation time [s]; positions [rad], velocities [rad/s]: shape (7,), with sensor
        noise if configured; efforts: total actuator torque applied in the last physics step
        [N m], shape (7,); holding: True if the arm was holding (no valid command within the
        timeout) during the last period; step: number of control periods since reset.
    """

    time: float
    positions: Array
    velocities: Array
    efforts: Array
    holding: bool
    step: int


@njit(cache=True, fastmath=False)
def _servo_substep(
    q_ref, v_ref, h, lower, upper, qpos, qvel, q_index, v_index, kp, kv, ctrl
):  # pragma: no cover - numba
    """One physics substep's servo input, in place (numba; without it the same loops in
    Python): q_ref += h v_ref, clipped to [lower, upper] with v_ref zeroed where it clipped,
    then the PD torque ctrl = kp (q_ref - q) + kv (v_ref - qd) at q = qpos[q_index], qd =
    qvel[v_index] (the numpy expressions' operations, element by element)."""
    for j in range(q_ref.shape[0]):
        q_ref[j] += h * v_ref[j]
        if q_ref[j] < lower[j] or q_ref[j] > upper[j]:  # (np.clip leaves the others as they are)
            q_ref[j] = min(max(q_ref[j], lower[j]), upper[j])
            v_ref[j] = 0.0
        ctrl[j] = kp[j] * (q_ref[j] - qpos[q_index[j]]) + kv[j] * (v_ref[j] - qvel[v_index[j]])


class Simulator:
    """The velocity-commanded arm (see the module docstring).

    Args:
        config: simulation settings.
        urdf: URDF path; ``None`` uses the package's Rizon 4.

    Attributes:
        joint_names: joint1..joint7, the order of every vector.
        lower_limits, upper_limits: joint limits of the model [rad], shape (7,).
    """

    def __init__(self, config: SimConfig | None = None, urdf: str | Path | None = None) -> None:
        self.config = config if config is not None else SimConfig()
        cfg = self.config
        spec = load_spec(urdf)
        spec.option.timestep = cfg.timestep
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        joints = {joint.name: joint for joint in spec.joints}
        missing = [name for name in JOINT_NAMES if name not in joints]
        if missing:  # a ValueError naming the file (was a bare KeyError: 'joint7')
            source = Path(urdf) if urdf is not None else urdf_path()
            raise ValueError(f"URDF {source} has no joint {', '.join(missing)}")
        for index, name in enumerate(JOINT_NAMES):
            joint = joints[name]
            joint.armature = cfg.armature[index]
            joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
            joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
            joint.actfrcrange = [-cfg.effort_limits[index], cfg.effort_limits[index]]
            joint.actgravcomp = bool(cfg.gravity_compensation)
            joint.frictionloss = 0.0
            actuator = spec.add_actuator(
                name=f"{name}_motor", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT
            )
            actuator.gainprm[0] = 1.0
            actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        if cfg.gravity_compensation:
            for body in spec.bodies:
                if body.name.startswith("link"):
                    body.gravcomp = 1.0
        self.model: mujoco.MjModel = spec.compile()
        self.data: mujoco.MjData = mujoco.MjData(self.model)
        self.joint_names = JOINT_NAMES
        ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
        self._qpos = np.array([self.model.jnt_qposadr[i] for i in ids], dtype=np.intp)
        self._dof = np.array([self.model.jnt_dofadr[i] for i in ids], dtype=np.intp)
        self._site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, FLANGE_SITE)
        self.lower_limits = np.array([self.model.jnt_range[i][0] for i in ids])
        self.upper_limits = np.array([self.model.jnt_range[i][1] for i in ids])
        self._kp = np.array(cfg.kp)
        self._kv = np.array(cfg.kv)
        self._vmax = np.array(cfg.velocity_limits)
        pose = np.array(cfg.initial_pose)
        if ((pose < self.lower_limits) | (pose > self.upper_limits)).any():
            raise ValueError(f"initial_pose: {pose.tolist()} outside the joint limits")
        self._q_ref = np.zeros(NUM_JOINTS)
        self._v_ref = np.zeros(NUM_JOINTS)
        self._active = np.zeros(NUM_JOINTS)
        self._pending: deque[tuple[int, Array]] = deque()
        self._efforts = np.zeros(NUM_JOINTS)
        # the substep's servo input in one compiled call, bound to these arrays' types (the
        # MjData arrays are views of its memory: the same objects for the model's life)
        self._servo_args = (
            self.lower_limits,
            self.upper_limits,
            self.data.qpos,
            self.data.qvel,
            self._qpos,
            self._dof,
            self._kp,
            self._kv,
            self.data.ctrl,
        )
        self._servo = bind_overload(
            _servo_substep, self._q_ref, self._v_ref, cfg.timestep, *self._servo_args
        )
        self.reset()

    # ------------------------------------------------------------------ lifecycle
    def reset(self) -> None:
        """Back to ``initial_pose`` at rest, time 0, holding, no pending command."""
        mujoco.mj_resetData(self.model, self.data)
        pose = np.array(self.config.initial_pose)
        self.data.qpos[self._qpos] = pose
        self.data.qvel[:] = 0.0
        self.data.ctrl[:] = 0.0
        mujoco.mj_forward(self.model, self.data)
        self._q_ref[:] = pose
        self._v_ref[:] = 0.0
        self._active[:] = 0.0
        self._pending.clear()
        self._efforts[:] = self.data.qfrc_actuator[self._dof]
        self._step = 0
        self._last_command_step: int | None = None
        self._holding = True
        self._rng = np.random.default_rng(self.config.seed)
        self.hold_events = 0

    # ------------------------------------------------------------------ commands
    def validate_command(self, velocities: ArrayLike) -> Array:
        """Checked copy of a velocity command [rad/s] (7,); ValueError if unusable."""
        try:
            arr = np.array(velocities, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"command is not numeric: {exc}") from None
        if arr.shape != (NUM_JOINTS,):
            raise ValueError(f"command must have {NUM_JOINTS} velocities, got {arr.size}")
        if not np.isfinite(arr).all():
            raise ValueError(f"command has non-finite velocities: {arr.tolist()}")
        return arr

    def apply_command(self, velocities: ArrayLike) -> None:
        """Queue a joint-velocity command [rad/s], shape (7,), in joint1..joint7 order.

        It becomes active at the control period ``command_latency_steps`` from now (0: the
        next :meth:`step_control_period`) and stays active until replaced or timed out.
        Raises ValueError (NaN/inf, wrong length, not numeric) without touching the physics.
        """
        arr = self.validate_command(velocities)
        self._pending.append((self._step + self.config.command_latency_steps, arr))

    def expire_command(self) -> None:
        """Time the active command out now: from the next :meth:`step_control_period` on the
        arm holds (zero velocity, ``q_ref`` frozen) until the next :meth:`apply_command`;
        queued, not yet active commands are dropped.  The bridge calls this when no command
        came for ``command_timeout`` of *wall* time (the simulation may lag or have been
        frozen, so the simulation-time timeout alone cannot see it)."""
        self._last_command_step = None
        self._pending.clear()

    @property
    def holding(self) -> bool:
        """True while no valid command arrived within the timeout."""
        return self._holding

    @property
    def time(self) -> float:
        """Simulation time [s] (control periods since reset x control period)."""
        return self._step * self.config.control_period

    @property
    def position_reference(self) -> Array:
        """Integrated position reference q_ref [rad], copy, shape (7,)."""
        return self._q_ref.copy()

    # ------------------------------------------------------------------ physics
    def step_control_period(self) -> SimState:
        """Advance one control period (``substeps`` physics steps) and return the state."""
        cfg = self.config
        while self._pending and self._pending[0][0] <= self._step:
            _, command = self._pending.popleft()
            self._active[:] = command
            self._last_command_step = self._step
        timed_out = (
            self._last_command_step is None
            or (self._step - self._last_command_step) * cfg.control_period
            > cfg.command_timeout + 1e-12
        )
        if timed_out and not self._holding:
            self.hold_events += 1
        self._holding = timed_out
        if timed_out:
            self._v_ref[:] = 0.0
        else:  # (np.minimum / np.maximum: np.clip's values without its wrapper's cost)
            np.minimum(
                np.maximum(self._active, -self._vmax, out=self._v_ref), self._vmax, out=self._v_ref
            )
        h, servo, servo_args = cfg.timestep, self._servo, self._servo_args
        model, data = self.model, self.data
        for _ in range(cfg.substeps):
            servo(self._q_ref, self._v_ref, h, *servo_args)
            mujoco.mj_step(model, data)
        self._efforts[:] = data.qfrc_actuator[self._dof]
        self._step += 1
        return self.state()

    def state(self) -> SimState:
        """Current measured state (fresh arrays; noisy if ``sensor_noise_std`` > 0)."""
        positions = np.array(self.data.qpos[self._qpos])
        velocities = np.array(self.data.qvel[self._dof])
        std = self.config.sensor_noise_std
        if std > 0.0:
            positions += self._rng.normal(0.0, std, NUM_JOINTS)
            velocities += self._rng.normal(0.0, std, NUM_JOINTS)
        return SimState(
            time=self.time,
            positions=positions,
            velocities=velocities,
            efforts=self._efforts.copy(),
            holding=self._holding,
            step=self._step,
        )

    def true_positions(self) -> Array:
        """Noise-free joint angles [rad], shape (7,)."""
        return np.array(self.data.qpos[self._qpos])

    def flange_position(self) -> Array:
        """Flange origin in the base frame at the current (true) state [m], shape (3,)."""
        mujoco.mj_kinematics(self.model, self.data)  # mj_step leaves the pre-step kinematics
        return np.array(self.data.site_xpos[self._site])


def config_field_names() -> tuple[str, ...]:
    """Names of the settable :class:`SimConfig` fields."""
    return tuple(f.name for f in fields(SimConfig) if f.init)
