r"""The whole-body QP's tick as named pure steps (eq. 1, qddot eliminated).

One tick of :class:`fallctl.maths.wbqp.qp.WholeBodyQP` is, in order:

1. :func:`gain_scaling` (adaptive mode): the gains' scales from this tick's errors;
2. :func:`torque_map`: the joint torques as a linear map of the variables, tau = T_x x;
3. :func:`generalized_force_map` and :func:`eliminate_dynamics`: qddot = A_x x + a_0 from
   H qddot + c = J^T G lambda + S^T tau (H Cholesky-factored once per tick);
4. :func:`acceleration_tasks`: the tasks as one weighted least-squares in qddot,
   qddot^T W qddot - 2 r^T qddot;
5. :func:`quadratic_cost`, :func:`add_regularisation` and :func:`damp_hessian`: the cost
   in x, 0.5 x^T Q x + b^T x.

Every function is a pure function of arrays (the last writes into the Q it is given), so
each can be checked on its own against a hand computation.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from fallctl.errors import WbqpInputError
from fallctl.maths.wbqp.servo_bound import (
    block_rows,
    interval_coefficients,
    interval_rows,
    interval_torque_bound,
)
from fallctl.maths.wbqp.terms import ContactPoint, Tasks, VariableLayout

LAMBDA_SCALE = 10.0  # [N] per unit of the scaled generator weights
TAU_ACCEL_SCALE = 100.0  # [rad/s^2]: a unit of scaled torque accelerates its joint this much


@dataclass(frozen=True)
class GainScaling:
    """The compliant joints' gains in units of this tick's errors.

    K = sigma_K k [N m/rad], B = sigma_B b [N m s/rad], with sigma_K = tau_max / e^ and
    sigma_B = tau_max / v^, e^ = max(|e|, e_min) [rad], v^ = max(|qdot|, v_min) [rad/s];
    then tau / tau_max = alpha k - beta b with alpha = e / e^ and beta = qdot / v^ in
    [-1, 1]. Arrays over the compliant joints; ``e_hat`` [rad] and ``v_hat`` [rad/s] are
    e^ and v^ (the interval rows of ``servo_bound`` need them).
    """

    sigma_K: np.ndarray
    sigma_B: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    e_hat: np.ndarray
    v_hat: np.ndarray


def gain_scaling(e, qdot, tau_max, e_min, v_min) -> GainScaling:
    """Scales of the gains from the errors ``e`` [rad] and rates ``qdot`` [rad/s].

    ``tau_max`` [N m], ``e_min`` [rad] and ``v_min`` [rad/s] are over the compliant joints;
    the floors are the errors at which K_max and B_max saturate the torque.
    """
    e_hat = np.maximum(np.abs(e), e_min)
    v_hat = np.maximum(np.abs(qdot), v_min)
    return GainScaling(tau_max / e_hat, tau_max / v_hat, e / e_hat, qdot / v_hat, e_hat, v_hat)


def torque_scale(H_joint_diag, tau_max) -> np.ndarray:
    """tau_s = min(H_jj TAU_ACCEL_SCALE, tau_max) [N m]: a unit of scaled torque per joint."""
    return np.minimum(np.asarray(H_joint_diag) * TAU_ACCEL_SCALE, tau_max)


def torque_map(
    layout: VariableLayout, tau_scale, tau_max, scaling: GainScaling | None
) -> np.ndarray:
    """T_x (n, nx) with tau = T_x x [N m], the joint torques of the variables.

    Torque joints: tau_j = tau_s,j tau~_j; compliant joints (adaptive mode, ``scaling``
    given): tau_j = tau_max,j (alpha_j k_j - beta_j b_j), the PD law K e - B qdot, plus
    tau_max,j p~_j with reference offsets (the law about q_impact + delta: K delta).
    """
    tau_of_x = np.zeros((len(tau_max), layout.nx))
    joints = layout.torque_joints
    tau_of_x[joints, layout.i_tau] = tau_scale[joints]
    if scaling is not None:
        S = layout.compliant_joints
        tau_of_x[S, layout.i_k] = tau_max[S] * scaling.alpha
        tau_of_x[S, layout.i_b] = -tau_max[S] * scaling.beta
        if layout.n_offset:
            tau_of_x[S, layout.i_p] = tau_max[S]
    return tau_of_x


def generalized_force_map(
    points: list[ContactPoint], generators: list[np.ndarray], tau_of_x, joint_v_index, nv
) -> np.ndarray:
    """(nv, nx): the generalised force J^T G lambda + S^T tau of the variables.

    Point i's four generator weights are columns 4i..4i+3 (lambda = LAMBDA_SCALE lambda~);
    ``generators[i]`` (3, 4) are its friction-pyramid edges (world frame); ``tau_of_x`` is
    :func:`torque_map`'s, put on the joints' velocity rows ``joint_v_index``.
    """
    force_of_x = np.zeros((nv, tau_of_x.shape[1]))
    for i, (p, G) in enumerate(zip(points, generators, strict=True)):
        force_of_x[:, 4 * i : 4 * i + 4] = LAMBDA_SCALE * (p.J.T @ G)
    force_of_x[joint_v_index] += tau_of_x
    return force_of_x


def eliminate_dynamics(H, c, force_of_x):
    """Eliminate qddot: qddot = A_x x + a_0 from the dynamics rows H qddot + c = F_x x.

    ``force_of_x`` is F_x, :func:`generalized_force_map`'s.

    Returns (A_x (nv, nx), a_0 (nv,), the lower Cholesky factor of H) [rad/s^2 per unit].

    Raises
    ------
    WbqpInputError
        If H is not positive definite (LAPACK dpotrf fails).
    """
    H_cholesky, info = lapack.dpotrf(H, lower=1)
    if info != 0:
        raise WbqpInputError(
            f"whole-body QP: the mass matrix is not positive definite (LAPACK dpotrf info {info})"
        )
    solved = lapack.dpotrs(H_cholesky, np.column_stack([force_of_x, -np.asarray(c)]), lower=1)[0]
    return solved[:, :-1], solved[:, -1], H_cholesky


def angular_momentum_task(cfg, L_ref, L, A_L, Adot_L_v):
    """The centroidal angular-momentum task as (J_t, a_t, w): w |A_L qddot - a_t|^2.

    Euler's equation, which the paper leaves out, as one more term of eq. 1's task sum
    sum_k w_k |E_k|^2, on the robot's rate of L about its CoM: dL/dt = A_L qddot + Adot_L v
    is driven to kd (L_ref - L), so
    a_t = kd (L_ref - L) - Adot_L v [N m], with kd = ``cfg.angular_momentum_kd`` [1/s]
    and w = ``cfg.w_angular_momentum`` [(N m)^-2]. ``L``, ``L_ref`` (3,) [kg m^2/s],
    ``A_L`` (3, nv), ``Adot_L_v`` (3,) [N m] (the snapshot's, from the plant's bias term).
    """
    a_t = cfg.angular_momentum_kd * (np.asarray(L_ref) - L) - np.asarray(Adot_L_v)
    return A_L, a_t, cfg.w_angular_momentum


def acceleration_tasks(cfg, tasks: Tasks, nv, joint_v_index, q, qdot, points, com):
    """The tasks as W (nv, nv), r (nv,): sum_t w_t |J_t qddot - a_t|^2 = q''^T W q'' - 2 r^T q''.

    The regulariser w_qddot |qddot|^2; the CoM task (``tasks.com`` and ``com`` = (s [m],
    sdot [m/s], J_com, Jdot_v_com, and for the angular-momentum task L, A_L, Adot_L v)),
    a_t = sddot_ref + kp (s_ref - s) + kd (sdot_ref - sdot) - Jdot_v_com, weighted
    ``factor`` times more along t when ``tasks.com_slide`` = (t, factor); the centroidal
    angular-momentum task when ``tasks.L_ref`` is set (:func:`angular_momentum_task`); the
    posture task over the joints, a_t = kp (q_ref - q) - kd qdot; the reach task
    (``tasks.reach``, weight ``cfg.w_reach``, :mod:`fallctl.maths.wbqp.reach`); one sticking task
    per contact point, a_p = -(Jdot_p v + k_v J_p v) (module docstring of ``qp``).
    Constants are dropped.
    """
    W = (cfg.w_qddot if tasks.w_qddot is None else tasks.w_qddot) * np.eye(nv)
    r = np.zeros(nv)
    if tasks.com is not None:
        w = cfg.w_com if tasks.w_com is None else tasks.w_com
        s, sdot, J_com, Jdot_v_com = com[:4]
        s_ref, sdot_ref, sddot_ref = tasks.com
        a_com = sddot_ref + cfg.com_kp * (s_ref - s) + cfg.com_kd * (sdot_ref - sdot) - Jdot_v_com
        W += w * J_com.T @ J_com
        r += w * J_com.T @ a_com
        if tasks.com_slide is not None:
            # w |J qddot - a|^2 + w (factor - 1) |t^T (J qddot - a)|^2: factor w along t.
            t_dir, factor = tasks.com_slide
            J_t = t_dir @ J_com
            W += w * (factor - 1.0) * np.outer(J_t, J_t)
            r += w * (factor - 1.0) * J_t * float(t_dir @ a_com)
    if tasks.L_ref is not None:
        if com is None or len(com) < 7 or com[6] is None:
            raise WbqpInputError(
                "whole-body QP: the angular-momentum task needs (L, A_L, Adot_L v) after the "
                "CoM terms in com"
            )
        A_L, a_L, w = angular_momentum_task(cfg, tasks.L_ref, *com[4:7])
        W += w * A_L.T @ A_L
        r += w * A_L.T @ a_L
    if tasks.q_ref is not None:
        w = cfg.w_posture if tasks.w_posture is None else tasks.w_posture
        kp = cfg.posture_kp if tasks.posture_kp is None else tasks.posture_kp
        kd = cfg.posture_kd if tasks.posture_kd is None else tasks.posture_kd
        W[joint_v_index, joint_v_index] += w
        r[joint_v_index] += w * (kp * (tasks.q_ref - q) - kd * qdot)
    if tasks.reach is not None:
        J_reach, a_reach = tasks.reach
        W += cfg.w_reach * (J_reach.T @ J_reach)
        r += cfg.w_reach * (J_reach.T @ a_reach)
    if points:
        # All points' sticking tasks in one product (stacked 3-row blocks).
        J_points = np.vstack([p.J for p in points])
        a_points = -np.concatenate(
            [np.asarray(p.Jdot_v).reshape(3) + cfg.contact_damping * p.velocity for p in points]
        )
        W += cfg.w_contact * (J_points.T @ J_points)
        r += cfg.w_contact * (J_points.T @ a_points)
    return W, r


def quadratic_cost(qddot_of_x, qddot_bias, W, r):
    """Q = 2 A_x^T W A_x, b = 2 A_x^T (W a_0 - r): the tasks as 0.5 x^T Q x + b^T x."""
    WA = W @ qddot_of_x
    return 2.0 * qddot_of_x.T @ WA, 2.0 * (qddot_of_x.T @ (W @ qddot_bias - r))


def add_regularisation(Q, layout: VariableLayout, tau_of_x, tau_max, w, scaling, K_max, B_max):
    """Add to Q (in place) the effort, force and gain terms.

    ``w`` = (w_tau, w_lambda, w_gain): w_tau |tau / tau_max|^2 (effort, and strict
    convexity in every direction); w_lambda |lambda|^2 [N^-2]; and, adaptive mode
    (``scaling`` given), the paper's gain term w_G (|K / K_max|^2 + |B / B_max|^2), the
    gains in units of their maxima ``K_max``, ``B_max`` over the compliant joints.
    """
    w_tau, w_lambda, w_gain = w
    # lambda's columns of tau_of_x are zero: the product over the other columns only.
    torques = slice(layout.n_lambda, layout.nx)
    tau_normalised = tau_of_x[:, torques] / tau_max[:, None]
    Q[torques, torques] += 2 * w_tau * tau_normalised.T @ tau_normalised
    diagonal = np.einsum("ii->i", Q)  # a writable view: no fancy (i, i) indexing
    if scaling is not None:
        gains = slice(layout.n_lambda + len(layout.torque_joints), layout.nx - layout.n_offset)
        diagonal[gains] += (
            2 * w_gain * np.concatenate([scaling.sigma_K / K_max, scaling.sigma_B / B_max]) ** 2
        )
    diagonal[: layout.n_lambda] += 2 * w_lambda * LAMBDA_SCALE**2
    return Q


def damp_hessian(Q, damping: float):
    """Q += ``damping`` max_i(Q_ii) I (in place): Tikhonov damping at the Hessian's own scale.

    fallctl's numerics, not eq. 1. The tasks leave directions of curvature 1e-12-1e-13 of
    the largest, where DAQP's active set cycles to its iteration cap: the impact phase
    drops every task but the gains', leaving the torque joints' effort alone (diagonal
    1e-5 against 5e6 on the HRP-4-class robot), and with reference offsets a joint's k
    and p~ give the same torque at alpha ~ 1 (the G1's wrists: eigenvalue 3e-4 against
    7e8). Damping them at 1e-10 of the largest diagonal bounds the condition number near
    1e10. Measured on the QP ticks DAQP missed at 1000 iterations: 158 of 158 in a G1 fall
    with reference offsets solved in 37 iterations (median; 1e-12: 18 of 158, 1e-11: all),
    20 of 20 in an HRP-4 fall in 44; on the ticks it already solved the optimum's cost
    moved by 7e-9 (HRP-4) and 6e-8 (G1) relative, median (largest 4e-7 and 3e-5).
    """
    diagonal = np.einsum("ii->i", Q)  # a writable view (2 us, Q[diag_indices] 11 us)
    diagonal += damping * diagonal.max()
    return Q


@dataclass
class TickTerms:
    """One tick's terms (steps 1-5), shared by the solve and :func:`clipped_solution`."""

    scaling: GainScaling | None
    e_S: np.ndarray | None
    v_S: np.ndarray | None
    tau_s: np.ndarray
    tau_of_x: np.ndarray
    generators: list[np.ndarray]
    qddot_of_x: np.ndarray
    qddot_bias: np.ndarray
    H_cholesky: np.ndarray
    Q: np.ndarray
    b: np.ndarray
    torque_rows: np.ndarray | None = None


def gain_rows(scaling: GainScaling, v_S, cfg, delta_v: float, offsets: bool = False):
    """The compliant joints' torque rows A [k; b (; p~)] <= u over the coming servo interval.

    ``servo_bound.interval_rows`` at this tick's scaling and velocities ``v_S`` [rad/s],
    over ``cfg.control_dt`` [s] with the band ``delta_v`` [rad/s]: the
    PD law K e - B qdot within the torque limits from the tick to the next one, not only
    at the tick (eq. 1's bound, extended); u = 1. With ``offsets`` the law is
    K (e + delta) - B qdot: the offset's torque p~ (constant over the interval) joins each
    row with the row's sign, and two rows per joint, |p~| - (delta_max / e^) k <= 0 (u = 0),
    keep |delta| <= delta_max = ``cfg.reference_offset_rad``: p = K delta is linear in the
    variables where delta itself (times K) would be bilinear.
    """
    args = (scaling.alpha, scaling.beta, scaling.e_hat, scaling.v_hat, v_S, cfg.control_dt)
    if not offsets:
        return interval_rows(*args, delta_v)
    a_k, a_b = interval_coefficients(*args, delta_v)
    m = len(scaling.alpha)
    rows, cols, p_signs, bound_p = _offset_pattern(m)
    c = offset_cap(cfg.reference_offset_rad, scaling)
    A = np.zeros((6 * m, 3 * m))
    # Written through one fixed pattern: stacking the blocks cost 0.1 ms a tick.
    A[rows, cols] = np.concatenate([a_k, a_b, p_signs, -c, -c, bound_p])
    return A


@functools.lru_cache(maxsize=8)
def _offset_pattern(m: int):
    """The nonzero entries of :func:`gain_rows`' (6m, 3m) rows with offsets, over [k, b, p~].

    (rows, columns, p~'s signs in the torque rows, p~'s in the bound rows): the 4m torque
    rows' k, b and p~ entries (p~ with the row's sign, +, -, +, - by block), then the 2m
    bound rows' k (-c) and p~ (+1, -1) entries.
    """
    r4, j4 = block_rows(m)  # the torque rows: servo_bound's own pattern
    j2, r2 = np.tile(np.arange(m), 2), 4 * m + np.arange(2 * m)
    rows = np.concatenate([r4, r4, r4, r2, r2])
    cols = np.concatenate([j4, m + j4, 2 * m + j4, j2, 2 * m + j2])
    arrays = (rows, cols, np.repeat([1.0, -1.0, 1.0, -1.0], m), np.repeat([1.0, -1.0], m))
    for a in arrays:  # made by concatenation: new arrays, made read-only for the cache
        a.flags.writeable = False
    return arrays


def offset_cap(delta_max: float, scaling: GainScaling) -> np.ndarray:
    """The factor c of |p~| <= c k that keeps |delta| <= delta_max (p = K delta = tau_max p~).

    delta moves eq. 1's PD reference (fallctl's extension, ``WbqpConfig.reference_offset_rad``).

    K = tau_max / e^ k, so |tau_max p~| <= delta_max tau_max / e^ k: c = delta_max / e^.
    """
    return delta_max / scaling.e_hat


def clipped_solution(
    xs,
    layout: VariableLayout,
    tick: TickTerms,
    tau_max,
    K_max,
    B_max,
    joint_v_index,
    servo_interval=(0.0, 0.0),
    offset_max: float = 0.0,
):
    """(qddot, tau, K, B, P) of the solution ``xs``, the gains and torques within bounds.

    ``tau_max`` [N m] over the joints, ``K_max`` [N m/rad] and ``B_max`` [N m s/rad] over
    the compliant ones; ``joint_v_index`` the joints' velocity indices;
    ``servo_interval``: (h [s], Delta_v [rad/s]) of the interval rows (``servo_bound``).

    OSQP meets the bounds to its tolerance; the servos apply exactly the clipped
    gains and the plant clamps the torques, so the torques and accelerations returned
    are those of the clipped values (qddot corrected through H^-1). A compliant joint
    whose clipped gains exceed the interval bound g (OSQP's tolerance, or a negative b
    clipped to 0 that was cancelling K e: 4.6 % over on a wrist at the recorded wall
    impact) has both gains scaled by tau_max / g, which meets it exactly: g is
    positively homogeneous of degree 1 in (K, B). P [N m] is the reference offsets'
    torque K delta (``offset_max`` [rad] the largest |delta|; zero without offsets),
    scaled with the gains.
    """
    K = np.zeros(len(tau_max))
    B = np.zeros(len(tau_max))
    P = np.zeros(len(tau_max))
    scaling, e_S, v_S = tick.scaling, tick.e_S, tick.v_S
    tau_x = tick.tau_of_x @ xs
    tau = tau_x.copy()
    if scaling is not None:
        S = layout.compliant_joints
        K[S] = np.clip(scaling.sigma_K * xs[layout.i_k], 0.0, K_max)
        B[S] = np.clip(scaling.sigma_B * xs[layout.i_b], 0.0, B_max)
        if layout.n_offset:
            # p = K delta with |delta| <= delta_max: clipped with K (a K clipped to 0
            # leaves no offset to apply).
            reach = offset_max * K[S]
            P[S] = np.clip(tau_max[S] * xs[layout.i_p], -reach, reach)
        g = interval_torque_bound(K[S], B[S], e_S, v_S, *servo_interval, P[S])
        shrink = np.minimum(1.0, tau_max[S] / np.maximum(g, 1e-300))
        K[S] *= shrink
        B[S] *= shrink
        P[S] *= shrink
        tau[S] = K[S] * e_S - B[S] * v_S + P[S]
    tau = np.clip(tau, -tau_max, tau_max)
    delta = np.zeros(len(tick.qddot_bias))
    delta[joint_v_index] = tau - tau_x
    correction = lapack.dpotrs(tick.H_cholesky, delta, lower=1)[0]
    qddot = tick.qddot_of_x @ xs + tick.qddot_bias + correction
    return qddot, tau, K, B, P


__all__ = [
    "LAMBDA_SCALE",
    "TAU_ACCEL_SCALE",
    "GainScaling",
    "TickTerms",
    "acceleration_tasks",
    "add_regularisation",
    "angular_momentum_task",
    "clipped_solution",
    "damp_hessian",
    "eliminate_dynamics",
    "gain_rows",
    "gain_scaling",
    "generalized_force_map",
    "quadratic_cost",
    "torque_map",
    "torque_scale",
]
