# SPDX-License-Identifier: Apache-2.0
"""Compiled per-tick assembly of the arm TVQPs' data and rates (numba; pure core).

The cyclic-motion problems of :mod:`.arm_problem` (eq. 21 and its time-scaled form) evaluate,
every control tick, a handful of (n,)- and (3, n)-sized expressions.  In numpy each one is a
separate call costing more than its arithmetic; here they are fused into a few loops that write
into arrays the caller allocates.  Every entry is computed by the same floating-point operations
in the same order as the numpy expression it replaces (no fastmath, no reassociation), so the
results are bit for bit the numpy ones; ``test/test_problem_kernels.py`` checks that on random
states.  The one product with a summation, J y, stays in numpy (BLAS sums in its own order) and
comes in as an argument.

When numba is not installed, or ``FOZNN_PURE_NUMPY=1`` is set, ``AVAILABLE`` is False (as in
:mod:`._kernels`) and the problems use their numpy expressions instead of these kernels.
"""

from __future__ import annotations

import math

import numpy as np

from ._kernels import AVAILABLE, RecordType, box_step, kernel, njit, ptc_flow, rates_box
from ._path_kernels import PIECE_POSE, path_sample_at, piece_pose_at
from .kinematics import _chain_pass, _flange_jacobian_dot

__all__ = [
    "AVAILABLE",
    "MEASURED_STEP_FAILED",
    "MEASURED_STEP_NOT_RUN",
    "MEASURED_STEP_RAN",
    "MeasuredStepOperands",
    "StepOperands",
    "all_finite",
    "arm_box_step",
    "arm_box_step_packed",
    "jlog3_into",
    "log3_into",
    "log3_of_product",
    "make_measured_step_operands",
    "make_step_operands",
    "measured_step",
    "phase_data_rows",
    "phase_rate_rows",
    "pose_data_rows",
    "pose_rate_rows",
    "position_data_rows",
    "position_rate_rows",
    "predict_theta",
    "smoothed_box",
    "smoothed_rows",
    "store_measurement",
    "vector_all_finite",
]

#: return codes of :func:`smoothed_rows`
ROWS_FLAT, ROWS_FILLED, ROWS_NONFINITE = 1, 0, -1
_HALF_PI = 0.5 * math.pi


@kernel
def all_finite(x):  # pragma: no cover - numba
    """True when every entry of the vector x (k,) is finite (``np.isfinite(x).all()``)."""
    finite = True
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            finite = False
            break
    return finite


def vector_all_finite(x) -> bool:
    """``np.isfinite(x).all()`` for a float64 array x: one compiled loop for a vector (k,)
    when numba is there, numpy otherwise."""
    if AVAILABLE and x.ndim == 1:
        return bool(all_finite(x))
    return bool(np.isfinite(x).all())


@kernel
def _flat_or_nonfinite(theta, start):  # pragma: no cover - numba
    """ROWS_NONFINITE, ROWS_FLAT (every joint outside both buffers) or ROWS_FILLED."""
    flat = True
    for j in range(theta.shape[0]):
        q = theta[j]
        if not math.isfinite(q):
            return ROWS_NONFINITE
        if not (q >= start[0, j] and q <= start[1, j]):
            flat = False
    return ROWS_FLAT if flat else ROWS_FILLED


@kernel
def _smoothed_side(q, start, width, velocity):  # pragma: no cover - numba
    """(bound [rad/s], d bound / d theta [1/s]) of one side of one joint at angle q [rad]:
    the operations of ``JointVelocityBounds.evaluate`` in its order."""
    s_raw = (q - start) / width  # 0 at eta, 1 at the limit
    s = min(max(s_raw, 0.0), 1.0)
    half = _HALF_PI * s
    sin_half, cos_half = math.sin(half), math.cos(half)
    outer = _HALF_PI * (sin_half * sin_half)
    sin_outer, cos_outer = math.sin(outer), math.cos(outer)
    f = sin_outer * sin_outer
    df_ds = (math.pi * math.pi) * sin_outer * cos_outer * sin_half * cos_half
    if not (s_raw > 0.0 and s_raw < 1.0):
        df_ds *= 0.0
    return velocity * (1.0 - f), -velocity * df_ds / width


@kernel
def smoothed_rows(theta, start, width, velocity, d, slope):  # pragma: no cover - numba
    """The smoothed joint-velocity bounds of :class:`.joint_bounds.JointVelocityBounds` as
    inequality rows, in one loop: d = [d^+; -d^-] [rad/s] and the diagonal of dd/dtheta =
    [d(d^+)/dtheta; -d(d^-)/dtheta] [1/s], each (2n,), at joint angles theta [rad] (n,).

    start, width, velocity (2, n): the buffers' starts (eta1; eta2), widths (eta3; eta4) and the
    velocity bounds (theta_dot^-; theta_dot^+).  Returns ROWS_FLAT (every joint outside both
    buffers: nothing written, the caller's flat constants apply), ROWS_NONFINITE (nothing
    written) or ROWS_FILLED.  The operations of ``JointVelocityBounds.evaluate`` in its order
    (libm's sin and cos may differ from numpy's in the last bit).
    """
    code = _flat_or_nonfinite(theta, start)
    if code != ROWS_FILLED:
        return code
    n = theta.shape[0]
    for j in range(n):
        upper, upper_slope = _smoothed_side(theta[j], start[1, j], width[1, j], velocity[1, j])
        lower, lower_slope = _smoothed_side(theta[j], start[0, j], width[0, j], velocity[0, j])
        d[j], slope[j] = upper, upper_slope
        d[n + j], slope[n + j] = -lower, -lower_slope
    return ROWS_FILLED


@kernel
def smoothed_box(theta, start, width, velocity, lower, upper):  # pragma: no cover - numba
    """The smoothed bounds d^- (lower) and d^+ (upper) [rad/s], each (n,), at joint angles
    theta [rad] (n,) (as :func:`smoothed_rows`; flat: the velocity bounds themselves).
    Returns ROWS_NONFINITE (nothing written), ROWS_FLAT or ROWS_FILLED."""
    code = _flat_or_nonfinite(theta, start)
    if code == ROWS_NONFINITE:
        return code
    for j in range(theta.shape[0]):
        if code == ROWS_FLAT:
            lower[j], upper[j] = velocity[0, j], velocity[1, j]
        else:
            lower[j] = _smoothed_side(theta[j], start[0, j], width[0, j], velocity[0, j])[0]
            upper[j] = _smoothed_side(theta[j], start[1, j], width[1, j], velocity[1, j])[0]
    return code


@kernel
def store_measurement(theta, command, theta_store, command_store):  # pragma: no cover - numba
    """Copy the joint angles theta [rad] and the command [rad/s] (each (n,)) into their stores
    when every entry of both is finite (True); otherwise change nothing (False)."""
    finite = True
    for i in range(theta.shape[0]):
        if not (math.isfinite(theta[i]) and math.isfinite(command[i])):
            finite = False
            break
    if finite:
        for i in range(theta.shape[0]):
            theta_store[i] = theta[i]
            command_store[i] = command[i]
    return finite


@kernel
def predict_theta(
    theta_meas, command, dt, flat_lower, flat_upper, theta
):  # pragma: no cover - numba
    """theta(t) = theta_meas + dt theta_dot_cmd [rad] into theta (n,) (theta_meas itself at
    dt = 0); returns True when every joint lies in the flat part of the smoothed bounds,
    flat_lower <= theta <= flat_upper (eta1, eta2 of :mod:`.joint_bounds`, each (n,))."""
    flat = True
    for i in range(theta.shape[0]):
        x = theta_meas[i] if dt == 0.0 else theta_meas[i] + dt * command[i]
        theta[i] = x
        if not (x >= flat_lower[i] and x <= flat_upper[i]):
            flat = False
    return flat


@kernel
def position_data_rows(
    theta, theta0, mu, w, ref_position, ref_velocity, gain, p, b
):  # pragma: no cover - numba
    """Eq. 21: p = psi = mu (theta - theta0) (n,) and b = w_d_dot + k (w_d - w) (3,), at
    theta [rad] (n,), flange position w [m] (3,), path sample (w_d [m], w_d_dot [m/s]) and
    gain k [1/s]."""
    for i in range(theta.shape[0]):
        p[i] = mu * (theta[i] - theta0[i])
    for r in range(b.shape[0]):
        b[r] = ref_velocity[r] + gain * (ref_position[r] - w[r])


@kernel
def position_rate_rows(
    y, jy, mu, ref_velocity, ref_acceleration, gain, p_dot, b_dot
):  # pragma: no cover - numba
    """Eq. 21 rates along theta_dot = y [rad/s] (n,): p_dot = mu y (n,) and
    b_dot = w_d_ddot + k (w_d_dot - J y) (3,) [m/s^2], with jy = J y (3,) [m/s]."""
    for i in range(y.shape[0]):
        p_dot[i] = mu * y[i]
    for r in range(b_dot.shape[0]):
        b_dot[r] = ref_acceleration[r] + gain * (ref_velocity[r] - jy[r])


@kernel
def phase_data_rows(
    theta, theta0, mu, phase_pull, w, J, ref_position, ref_velocity, gain, p, A, b
):  # pragma: no cover - numba
    """The time-scaled rows (:mod:`.time_scaling`), y = [theta_dot; s_dot] (n_joints + 1,):
    p = [mu (theta - theta0); -w_s], A = [J, -w_d'(s)] (3, n_joints + 1),
    b = k (w_d(s) - w) (3,), at theta [rad] (n_joints,), w [m] (3,), J (3, n_joints) and the
    path sample at the phase s (w_d [m], w_d' = dw_d/ds [m/s])."""
    nj = theta.shape[0]
    for i in range(nj):
        p[i] = (theta[i] - theta0[i]) * mu
    p[nj] = -phase_pull
    for r in range(A.shape[0]):
        for j in range(nj):
            A[r, j] = J[r, j]
        A[r, nj] = -ref_velocity[r]
        b[r] = gain * (ref_position[r] - w[r])


@kernel
def phase_rate_rows(
    y, jy, J_dot, mu, ref_velocity, ref_acceleration, gain, p_dot, A_dot, b_dot
):  # pragma: no cover - numba
    """The time-scaled rates along y = [theta_dot; s_dot] (n_joints + 1,):
    p_dot = [mu theta_dot; 0], A_dot = [J_dot, -w_d''(s) s_dot] (3, n_joints + 1),
    b_dot = k (w_d'(s) s_dot - J theta_dot) (3,), with jy = J theta_dot (3,) [m/s] and
    J_dot (3, n_joints) = dJ/dt along theta_dot."""
    nj = y.shape[0] - 1
    s_dot = y[nj]
    for i in range(nj):
        p_dot[i] = y[i] * mu
    p_dot[nj] = 0.0
    minus_s_dot = -s_dot
    for r in range(A_dot.shape[0]):
        for j in range(nj):
            A_dot[r, j] = J_dot[r, j]
        A_dot[r, nj] = minus_s_dot * ref_acceleration[r]
        b_dot[r] = gain * (s_dot * ref_velocity[r] - jy[r])


#: below this angle [rad] log3 and Jlog3 use their Taylor series (the closed forms lose
#: digits to cancellation there); above -0.99 for cos(theta), log3 reads the axis off the
#: antisymmetric part, below it (theta > 171.9 deg, sin(theta) small) off the symmetric part
_LOG3_TAYLOR, _JLOG3_TAYLOR, _LOG3_NEAR_PI_COS = 1e-4, 1e-3, -0.99


@kernel
def log3_into(R, out):  # pragma: no cover - numba
    """The rotation vector log3(R) = theta a [rad] of a rotation matrix R (3, 3) into out (3,);
    returns theta in [0, pi] (the angle Pinocchio's ``log3`` gives; theta = atan2(sin, cos)
    from both parts of R, accurate at small angles too)."""
    ax = R[2, 1] - R[1, 2]  # 2 sin(theta) a
    ay = R[0, 2] - R[2, 0]
    az = R[1, 0] - R[0, 1]
    c = min(max(0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0), -1.0), 1.0)
    theta = math.atan2(0.5 * math.sqrt(ax * ax + ay * ay + az * az), c)
    if c > _LOG3_NEAR_PI_COS:
        if theta < _LOG3_TAYLOR:  # theta / sin(theta) = 1 + theta^2 / 6 + O(theta^4)
            t = 0.5 * (1.0 + theta * theta / 6.0)
        else:
            t = 0.5 * theta / math.sin(theta)
        out[0], out[1], out[2] = t * ax, t * ay, t * az
        return theta
    # R = c I + (1 - c) a a^T + sin(theta) [a]x: the largest diagonal entry gives the best a_i
    i = 0
    if R[1, 1] > R[i, i]:
        i = 1
    if R[2, 2] > R[i, i]:
        i = 2
    j, k = (i + 1) % 3, (i + 2) % 3
    one_c = 1.0 - c
    ai = math.sqrt(max((R[i, i] - c) / one_c, 0.0))
    aj = (R[i, j] + R[j, i]) / (2.0 * one_c * ai)
    ak = (R[i, k] + R[k, i]) / (2.0 * one_c * ai)
    out[i], out[j], out[k] = ai, aj, ak
    norm = math.sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2])
    sign = 1.0 if out[0] * ax + out[1] * ay + out[2] * az >= 0.0 else -1.0
    scale = sign * theta / norm
    for r in range(3):
        out[r] *= scale
    return theta


@kernel
def log3_of_product(R1, R2, product, out):  # pragma: no cover - numba
    """out = log3(R1 R2^T) (3,) for rotations R1, R2 (3, 3); the product R1 R2^T is left in
    ``product`` (3, 3); returns its angle [rad]."""
    for r in range(3):
        for k in range(3):
            product[r, k] = R1[r, 0] * R2[k, 0] + R1[r, 1] * R2[k, 1] + R1[r, 2] * R2[k, 2]
    return log3_into(product, out)


@kernel
def jlog3_into(theta, log, out):  # pragma: no cover - numba
    """Pinocchio's Jlog3 (the right Jacobian of log3) at the rotation vector log = theta a
    (3,), theta [rad] its norm, into out (3, 3): alpha log log^T + beta I + [log]x / 2 with
    beta = (theta / 2) cot(theta / 2) and alpha = (1 - beta) / theta^2."""
    if theta < _JLOG3_TAYLOR:
        t2 = theta * theta
        alpha = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
        beta = 1.0 - t2 / 12.0 - t2 * t2 / 720.0
    else:
        st_1mct = math.sin(theta) / (1.0 - math.cos(theta))
        alpha = 1.0 / (theta * theta) - st_1mct / (2.0 * theta)
        beta = 0.5 * theta * st_1mct
    for r in range(3):
        for c in range(3):
            out[r, c] = alpha * log[r] * log[c]
        out[r, r] += beta
    out[0, 1] -= 0.5 * log[2]
    out[0, 2] += 0.5 * log[1]
    out[1, 0] += 0.5 * log[2]
    out[1, 2] -= 0.5 * log[0]
    out[2, 0] -= 0.5 * log[1]
    out[2, 1] += 0.5 * log[0]


@kernel
def pose_data_rows(
    theta, theta0, mu, w, R, J, S, ref_position, ref_velocity, orientation, gain, p, A, b
):  # pragma: no cover - numba
    """The pose task's rows (:mod:`.pose_task`), m = 6: p = mu (theta - theta0) (n,),
    A = [J; J_w] (6, n) with J_w = S[3:] (the angular rows of the pass's motion subspaces),
    b = [w_d_dot + k (w_d - w); omega_d + k log3(R_d R^T)] (6,), at theta [rad] (n,), flange
    position w [m] (3,) and rotation R (3, 3).  orientation = (R_d (3, 3), omega_d (3,),
    alpha_d (3,), R_e (3, 3), e (4,), Jlog (3, 3), u (2, 3)): the desired orientation and
    scratch; R_e = R_d R^T and e = [log3(R_e); its angle] are kept for the rates."""
    R_d, omega_d, R_e, e = orientation[0], orientation[1], orientation[3], orientation[4]
    n = theta.shape[0]
    for i in range(n):
        p[i] = mu * (theta[i] - theta0[i])
    for r in range(3):
        for j in range(n):
            A[r, j] = J[r, j]
            A[3 + r, j] = S[3 + r, j]
        b[r] = ref_velocity[r] + gain * (ref_position[r] - w[r])
    e[3] = log3_of_product(R_d, R, R_e, e[:3])
    for r in range(3):
        b[3 + r] = omega_d[r] + gain * e[r]


@kernel
def pose_rate_rows(
    y, jy, J_dot, S, V, mu, ref_velocity, ref_acceleration, orientation, gain, p_dot, A_dot, b_dot
):  # pragma: no cover - numba
    """The pose task's rates along theta_dot = y [rad/s] (n,): p_dot = mu y, A_dot = [J_dot;
    J_w_dot] (6, n) (J_w_dot: the angular part of V_j x S_j, V (6, n) as
    ``kinematics._flange_jacobian_dot`` left it), b_dot = [w_d_ddot + k (w_d_dot - J y);
    alpha_d + k Jlog3(R_e) (R_e^T omega_d - J_w y)], with jy = J y (3,) and R_e, e from
    :func:`pose_data_rows` (same orientation tuple)."""
    omega_d, alpha_d, R_e, e, jlog, u = orientation[1:]
    n = y.shape[0]
    for i in range(n):
        p_dot[i] = mu * y[i]
    for j in range(n):
        for r in range(3):
            A_dot[r, j] = J_dot[r, j]
        A_dot[3, j] = V[4, j] * S[5, j] - V[5, j] * S[4, j]
        A_dot[4, j] = V[5, j] * S[3, j] - V[3, j] * S[5, j]
        A_dot[5, j] = V[3, j] * S[4, j] - V[4, j] * S[3, j]
    for r in range(3):
        b_dot[r] = ref_acceleration[r] + gain * (ref_velocity[r] - jy[r])
        omega = 0.0
        for j in range(n):
            omega += S[3 + r, j] * y[j]
        u[0, r] = R_e[0, r] * omega_d[0] + R_e[1, r] * omega_d[1] + R_e[2, r] * omega_d[2] - omega
    jlog3_into(e[3], e[:3], jlog)
    for r in range(3):
        e_dot = jlog[r, 0] * u[0, 0] + jlog[r, 1] * u[0, 1] + jlog[r, 2] * u[0, 2]
        b_dot[3 + r] = alpha_d[r] + gain * e_dot


@kernel
def arm_box_step(
    dt,
    mu,
    gain,
    phase_pull,
    theta_meas,
    command,
    constants,
    ref_position,
    ref_velocity,
    ref_acceleration,
    path,
    flow,
    orientation,
    buffers,
    state,
    scratch,
):  # pragma: no cover - numba
    """One structured solver step of an arm TVQP in one call: the data at t_k+1, the step, the
    rates at t_k+1 (what ``MeasuredArmTVQP.data``, ``_kernels.box_step``,
    ``MeasuredArmTVQP.rates`` and ``_kernels.rates_box`` do in turn, by the same kernels), for
    eq. 21 (phase_pull < 0: y = theta_dot, n = n_joints, m = 3), the pose task (phase_pull <
    0 and A of 6 rows: m = 6, :mod:`.pose_task`) or the time-scaled problem (phase_pull = w_s
    > 0: y = [theta_dot; s_dot], n = n_joints + 1, :mod:`.time_scaling`).

    Arguments: dt = t_k+1 - t_meas [s], mu [1/s], the task gain k [1/s], phase_pull, the
    measurement theta_meas [rad] and command [rad/s] (n_joints,);
    constants = (theta0 (n_joints,), flat_lower, flat_upper (n_joints,), the bounds' buffer
    start, width and velocity (2, n_joints), d_flat (2n,), then the ten arguments of
    ``kinematics._chain_pass`` from ``parent`` to ``op`` (support the eighth), then the
    pass's parent columns (n_joints,));
    ref_* = the path sample (position [m], velocity [m/s], acceleration [m/s^2]) (3,) each, at
    t_k+1 or at the phase s(t_k+1); path = (kind, t, period, size, frame, out): kind >= 0
    samples the path's compiled form first, ``_path_kernels.path_sample_at(t, period, kind,
    size, frame, out)``, into out (3, 3), whose rows ref_* then are (kind -1: ref_* as given,
    the rest unused), and kind PIECE_POSE also the target piece's R_d, omega_d, omega_d_dot
    into orientation[:3] (``_path_kernels.piece_pose_at``); flow = (on, t0, t1, zeta, kappa,
    alpha, t_c): on > 0 runs the solver's step 1 first, the PTC flow of eps (scratch[1]) from
    t0 to t1 [s] into the goal (state[2]) by ``_kernels.ptc_flow`` (on = 0: the goal as
    given); orientation: the pose task's
    desired orientation and scratch (:func:`pose_data_rows`; unused by the other rows);
    buffers = (theta (n_joints,), rows (5, 2n), position (3,), rotation (3, 3), J (3,
    n_joints), S (6, n_joints), V (6, n_joints), J_dot (3, n_joints), A and A_dot (m, n; J and
    J_dot themselves for eq. 21), pb (4, >= n), Om (n, n), dOm (n, n) zero);
    state = (z, correction, goal, qz_rho, om0, A0) and scratch = (prm, eps, lam1, lam2, vec,
    mats, piv, smat, spiv, stats): ``_kernels.box_step``'s arguments before and after the data.

    The data: theta = theta_meas + dt command (:func:`predict_theta`); the inequality rows d,
    dd/dtheta into rows[0], rows[1] (d_flat and zero slopes in the flat part, else
    :func:`smoothed_rows`, time-scaled into rows[3], rows[4] and then with the rows of
    0 <= s_dot <= 1 added); one kinematics pass into position, rotation, J, S; p into pb[0], A
    and b into pb[2, :m] (:func:`position_data_rows` / :func:`phase_data_rows`).  The step:
    ``_kernels.box_step``.  The rates, on a healthy step only (stats[5] == 1), along y =
    z[:n]: J_dot (V scratch), p_dot into pb[1], A_dot, b_dot into pb[3, :m], d_dot into
    rows[2], then Q z + rho into qz_rho (``_kernels.rates_box``, Omega_dot = dOm = 0).

    Returns False, having changed nothing but theta, the path sample and the goal, for a
    non-finite prediction (the numpy path then names the problem) and for a flow that
    ``ptc_flow`` leaves to the numpy flow (||eps||^2 outside [1e-300, 1e300]).
    """
    kind = path[0]
    if kind >= 0:  # a compiled path form, sampled here (ref_* are the rows of path[5])
        path_sample_at(path[1], path[2], kind, path[3], path[4], path[5])
        if kind == PIECE_POSE:  # and the target piece's orientation, for the pose rows
            piece_pose_at(path[1], path[4], orientation[0], orientation[1], orientation[2])
    if flow[0] > 0.0 and not ptc_flow(
        scratch[1], flow[1], flow[2], flow[3], flow[4], flow[5], flow[6], state[2]
    ):
        return False
    theta0, flat_lower, flat_upper, start, width, velocity, d_flat = constants[:7]
    chain, support, pass_parent = constants[7:17], constants[14], constants[17]
    theta, rows, position, rotation, J, S, V, J_dot, A, A_dot, pb, Om, dOm = buffers
    nj = theta.shape[0]
    n = Om.shape[0]
    m = A.shape[0]
    scaled = phase_pull >= 0.0
    pose = m == 6
    flat = predict_theta(theta_meas, command, dt, flat_lower, flat_upper, theta)
    d, slope, d_dot = rows[0], rows[1], rows[2]
    if not flat:
        # eq. 21's rows are the joint rows; the time-scaled ones add s_dot's rows around them
        dj, sj = (rows[3, : 2 * nj], rows[4, : 2 * nj]) if scaled else (d, slope)
        code = smoothed_rows(theta, start, width, velocity, dj, sj)
        if code == ROWS_NONFINITE:
            return False
        if code == ROWS_FLAT:  # (flat by the buffers' own test)
            flat = True
        elif scaled:  # d = [d^+; 1; -d^-; 0], the phase rows without slope
            for j in range(nj):
                d[j], slope[j] = dj[j], sj[j]
                d[n + j], slope[n + j] = dj[nj + j], sj[nj + j]
            d[nj], slope[nj] = 1.0, 0.0
            d[n + nj], slope[n + nj] = 0.0, 0.0
    if flat:
        for k in range(2 * n):
            d[k] = d_flat[k]
            slope[k] = 0.0
    _chain_pass(theta, *chain, position, rotation, J, S, True)
    p, p_dot, b, b_dot = pb[0, :n], pb[1, :n], pb[2, :m], pb[3, :m]
    if scaled:
        phase_data_rows(
            theta, theta0, mu, phase_pull, position, J, ref_position, ref_velocity, gain, p, A, b
        )
    elif pose:
        pose_data_rows(
            theta,
            theta0,
            mu,
            position,
            rotation,
            J,
            S,
            ref_position,
            ref_velocity,
            orientation,
            gain,
            p,
            A,
            b,
        )
    else:
        position_data_rows(theta, theta0, mu, position, ref_position, ref_velocity, gain, p, b)
    box_step(*state, Om, p, A, b, d, *scratch)
    z, lam1, qz_rho, stats, vec = state[0], scratch[2], state[3], scratch[9], scratch[4]
    if stats[5] != 1.0:
        return True
    y = z[:n]
    theta_dot = z[:nj]
    _flange_jacobian_dot(S, pass_parent, support, position, J, theta_dot, V, J_dot)
    jy = vec[8, :3]  # free after the step (box_step's sv scratch)
    for r in range(3):
        acc = 0.0
        for j in range(nj):
            acc += J[r, j] * theta_dot[j]
        jy[r] = acc
    if scaled:
        phase_rate_rows(
            y, jy, J_dot, mu, ref_velocity, ref_acceleration, gain, p_dot, A_dot, b_dot
        )
    elif pose:
        pose_rate_rows(
            y,
            jy,
            J_dot,
            S,
            V,
            mu,
            ref_velocity,
            ref_acceleration,
            orientation,
            gain,
            p_dot,
            A_dot,
            b_dot,
        )
    else:
        position_rate_rows(y, jy, mu, ref_velocity, ref_acceleration, gain, p_dot, b_dot)
    if flat:  # zero slopes: d_dot = 0 exactly
        for k in range(2 * n):
            d_dot[k] = 0.0
    else:
        for j in range(n):
            d_dot[j] = slope[j] * y[j]
            d_dot[n + j] = slope[n + j] * y[j]
    rates_box(z, dOm, p_dot, A_dot, b_dot, d_dot, n, m, lam1, qz_rho)
    return True


# ------------------------------------------------------------------ the step's operands, packed
if AVAILABLE:  # pragma: no cover - numba
    from numba.experimental import structref as _structref

    @_structref.register
    class _StepOperandsType(RecordType):
        pass

    class StepOperands(_structref.StructRefProxy):
        """The fixed arrays of :func:`arm_box_step` in one native record, made once per solver
        state: ``arm_box_step_packed`` takes it as one argument, where the same fifty-odd
        arrays in tuples cost numba about 3 us of unboxing per call.  The record holds
        references to the caller's arrays (the same memory), so the kernel writes into them.

        Fields: constants, orientation, buffers (as :func:`arm_box_step`), theta_meas and
        command (n_joints,), state = (z, correction, qz_rho, om0, A0) (the solver's state but
        the goal) and scratch (as :func:`arm_box_step`).
        """

    _structref.define_proxy(
        StepOperands,
        _StepOperandsType,
        ["constants", "orientation", "buffers", "theta_meas", "command", "state", "scratch"],
    )

    @njit(cache=True, fastmath=False)  # opens a record: needs numba's runtime
    def make_step_operands(constants, orientation, buffers, theta_meas, command, state, scratch):
        """A :class:`StepOperands` record of these arrays, made in compiled code: calling the
        proxy class from Python compiles its constructor afresh in every process (numba keeps
        it in memory only: 2.3 s at each start of a planner process), this function is
        cached on disk like the kernels."""
        return StepOperands(constants, orientation, buffers, theta_meas, command, state, scratch)

else:  # pragma: no cover - exercised with FOZNN_PURE_NUMPY=1
    StepOperands = None
    make_step_operands = None


@njit(cache=True, fastmath=False)  # opens a record: needs numba's runtime
def arm_box_step_packed(
    dt,
    mu,
    gain,
    phase_pull,
    ref_position,
    ref_velocity,
    ref_acceleration,
    path,
    flow,
    goal,
    operands,
):  # pragma: no cover - numba
    """:func:`arm_box_step` with its fixed arrays in ``operands`` (a :class:`StepOperands`);
    the goal (the solver's state[2]) and the per-step values as :func:`arm_box_step`'s."""
    s = operands.state
    return arm_box_step(
        dt,
        mu,
        gain,
        phase_pull,
        operands.theta_meas,
        operands.command,
        operands.constants,
        ref_position,
        ref_velocity,
        ref_acceleration,
        path,
        flow,
        operands.orientation,
        operands.buffers,
        (s[0], s[1], goal, s[2], s[3], s[4]),
        operands.scratch,
    )


#: :func:`measured_step`: the step ran (the kernel's True).
MEASURED_STEP_RAN = 1
#: :func:`measured_step`: the step's kernel ran and answered False (the numpy path decides).
MEASURED_STEP_FAILED = 0
#: :func:`measured_step`: nothing ran (a non-finite measurement or path time): the caller's
#: own set_measurement and step name the problem.
MEASURED_STEP_NOT_RUN = -1

if AVAILABLE:  # pragma: no cover - numba

    @_structref.register
    class _MeasuredStepOperandsType(RecordType):
        pass

    class MeasuredStepOperands(_structref.StructRefProxy):
        """What :func:`measured_step` needs besides the measurement, in one native record:
        the step's :class:`StepOperands`, the path's compiled form (kind, frame, its sample
        (3, 3) with the rows position, velocity, acceleration), the solver's goal buffer
        (N,) and consts = [mu [1/s], phase_pull, the form's shift [s], period [s], size [m],
        then the PTC flow's zeta, kappa, alpha, t_c].  Made by
        ``MeasuredArmTVQP``'s bound step (:meth:`.arm_problem._FormStep.measured_operands`)."""

    _structref.define_proxy(
        MeasuredStepOperands,
        _MeasuredStepOperandsType,
        [
            "operands",
            "kind",
            "frame",
            "sample",
            "position",
            "velocity",
            "acceleration",
            "goal",
            "consts",
        ],
    )

    @njit(cache=True, fastmath=False)  # opens a record: needs numba's runtime
    def make_measured_step_operands(
        operands, kind, frame, sample, position, velocity, acceleration, goal, consts
    ):
        """A :class:`MeasuredStepOperands` record, made in compiled code (cached on disk)."""
        return MeasuredStepOperands(
            operands, kind, frame, sample, position, velocity, acceleration, goal, consts
        )

    @njit(cache=True, fastmath=False)  # opens a record: needs numba's runtime
    def measured_step(rec, theta, command, t0, h, t1, phase, s_dot, gain, result):
        """``set_measurement(t0, theta, command)`` (for the time-scaled problem also
        ``set_phase(phase, s_dot)``; else both unused) and the bound step of h [s] to
        t1 = t0 + h [s] (the PTC flow, the data, the structured step, the rates:
        :func:`arm_box_step_packed`) in one call, the same arithmetic as the Python calls in
        turn.  theta [rad], command [rad/s] (n_joints,);
        gain: the task gain k [1/s] of the step.  result[0] = the path time sampled [s].

        Returns :data:`MEASURED_STEP_NOT_RUN` (a non-finite theta, command or path time;
        nothing stored where theta or command is non-finite), or :data:`MEASURED_STEP_RAN`
        / :data:`MEASURED_STEP_FAILED` (the kernel's answer; the measurement is stored).
        """
        operands = rec.operands
        if not store_measurement(theta, command, operands.theta_meas, operands.command):
            return MEASURED_STEP_NOT_RUN
        c = rec.consts
        scaled = c[1] >= 0.0  # (phase_pull: the time-scaled problem's)
        t_path = phase + (t1 - t0) * s_dot if scaled else t1
        if not math.isfinite(t_path):
            return MEASURED_STEP_NOT_RUN
        result[0] = t_path
        operands.scratch[0][0] = h  # prm[0]: the step (box_step's prm)
        ok = arm_box_step_packed(
            t1 - t0,
            c[0],
            gain,
            c[1],
            rec.position,
            rec.velocity,
            rec.acceleration,
            (rec.kind, t_path - c[2], c[3], c[4], rec.frame, rec.sample),
            (1.0, t0, t1, c[5], c[6], c[7], c[8]),
            rec.goal,
            operands,
        )
        return MEASURED_STEP_RAN if ok else MEASURED_STEP_FAILED

else:  # pragma: no cover - exercised with FOZNN_PURE_NUMPY=1
    MeasuredStepOperands = None
    make_measured_step_operands = None
    measured_step = None
