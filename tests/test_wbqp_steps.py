"""The whole-body QP's steps one by one, and small programs solved by hand (eq. 1)."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.solvers import ClarabelSolver, MathematicalProgram, SolverOptions

from fallctl.errors import WbqpInputError
from fallctl.maths.dense_qp import daqp_solve
from fallctl.maths.polytope.friction import friction_pyramid
from fallctl.maths.wbqp.qp import ContactPoint, Tasks, WbqpConfig, WholeBodyQP
from fallctl.maths.wbqp.steps import (
    LAMBDA_SCALE,
    acceleration_tasks,
    add_regularisation,
    damp_hessian,
    eliminate_dynamics,
    gain_scaling,
    generalized_force_map,
    quadratic_cost,
    torque_map,
)
from fallctl.maths.wbqp.terms import VariableLayout

TIGHT = WbqpConfig(eps_abs=1e-8, eps_rel=1e-8, max_iter=50000)
RNG = np.random.default_rng(7)


def test_gain_scaling_by_hand():
    s = gain_scaling(
        np.array([0.2, -0.001]), np.array([-3.0, 0.0]), np.array([10.0, 4.0]), 0.01, 0.5
    )
    # e^ = (0.2, 0.01), v^ = (3, 0.5): sigma = tau_max / hat, alpha = e / e^, beta = v / v^.
    np.testing.assert_allclose(s.sigma_K, [50.0, 400.0])
    np.testing.assert_allclose(s.sigma_B, [10.0 / 3.0, 8.0])
    np.testing.assert_allclose(s.alpha, [1.0, -0.1])
    np.testing.assert_allclose(s.beta, [-1.0, 0.0])


def test_torque_map_by_hand():
    """Joint 0 torque controlled (tau = tau_s tau~), joint 1 compliant (tau = K e - B qdot)."""
    layout = VariableLayout(4, np.array([0]), np.array([1]))
    tau_max = np.array([20.0, 8.0])
    e, qdot = np.array([0.05]), np.array([2.0])
    s = gain_scaling(e, qdot, tau_max[[1]], 0.01, 0.1)
    T = torque_map(layout, np.array([5.0, 7.0]), tau_max, s)
    x = np.zeros(layout.nx)
    x[layout.i_tau], x[layout.i_k], x[layout.i_b] = 0.3, 0.25, 0.5
    K, B = s.sigma_K * 0.25, s.sigma_B * 0.5
    np.testing.assert_allclose(T @ x, [5.0 * 0.3, K[0] * e[0] - B[0] * qdot[0]])


def _random_system(nv=5, n_points=2):
    M = RNG.normal(size=(nv, nv))
    H = M @ M.T + nv * np.eye(nv)
    c = RNG.normal(size=nv)
    points = [
        ContactPoint(
            "lf", RNG.normal(size=(3, nv)), RNG.normal(size=3), np.eye(3), 0.6, RNG.normal(size=3)
        )
        for _ in range(n_points)
    ]
    return H, c, points


def test_eliminated_dynamics_satisfy_the_dynamics_rows():
    """qddot = A_x x + a_0 solves H qddot + c = J^T G lambda + S^T tau for any x."""
    H, c, points = _random_system()
    jv = np.array([2, 3, 4])
    layout = VariableLayout(8, np.arange(3), np.zeros(0, int))
    T = torque_map(layout, np.ones(3), np.full(3, 10.0), None)
    G = [np.eye(3)[:, [0, 1, 2, 2]] for _ in points]
    F = generalized_force_map(points, G, T, jv, 5)
    A, a0, _ = eliminate_dynamics(H, c, F)
    x = RNG.normal(size=layout.nx)
    tau = np.zeros(5)
    tau[jv] = T @ x
    contact = sum(
        p.J.T @ (LAMBDA_SCALE * G[i] @ x[4 * i : 4 * i + 4]) for i, p in enumerate(points)
    )
    np.testing.assert_allclose(H @ (A @ x + a0) + c, contact + tau, atol=1e-10)


def test_cost_is_the_sum_of_the_task_residuals():
    """0.5 x'Qx + b'x equals the directly evaluated task sum, up to one constant (the CoM
    task weighted 4x along a slide direction among them)."""
    H, c, points = _random_system()
    jv = np.array([2, 3, 4])
    layout = VariableLayout(8, np.arange(3), np.zeros(0, int))
    T = torque_map(layout, np.ones(3), np.full(3, 10.0), None)
    A, a0, _ = eliminate_dynamics(
        H, c, generalized_force_map(points, [np.eye(3)[:, [0, 1, 2, 2]]] * 2, T, jv, 5)
    )
    cfg = WbqpConfig(w_reach=3.0)
    J_com, Jd_com, s = RNG.normal(size=(3, 5)), RNG.normal(size=3), RNG.normal(size=3)
    q, v, q_ref = RNG.normal(size=3), RNG.normal(size=3), RNG.normal(size=3)
    J_reach, a_reach = RNG.normal(size=(6, 5)), RNG.normal(size=6)
    t_slide = RNG.normal(size=3)
    t_slide /= np.linalg.norm(t_slide)
    tasks = Tasks(
        com=(s + 0.1, np.zeros(3), np.zeros(3)),
        q_ref=q_ref,
        reach=(J_reach, a_reach),
        com_slide=(t_slide, 4.0),
    )
    W, r = acceleration_tasks(cfg, tasks, 5, jv, q, v, points, (s, np.zeros(3), J_com, Jd_com))
    Q, b = quadratic_cost(A, a0, W, r)

    def direct(x):
        qdd = A @ x + a0
        a_com = cfg.com_kp * 0.1 - cfg.com_kd * 0 - Jd_com
        a_post = cfg.posture_kp * (q_ref - q) - cfg.posture_kd * v
        total = cfg.w_qddot * qdd @ qdd + cfg.w_com * np.sum((J_com @ qdd - a_com) ** 2)
        total += cfg.w_com * 3.0 * (t_slide @ (J_com @ qdd - a_com)) ** 2  # 4x along t
        total += cfg.w_posture * np.sum((qdd[jv] - a_post) ** 2)
        total += cfg.w_reach * np.sum((J_reach @ qdd - a_reach) ** 2)
        for p in points:
            a_p = -(p.Jdot_v + cfg.contact_damping * p.velocity)
            total += cfg.w_contact * np.sum((p.J @ qdd - a_p) ** 2)
        return total

    gaps = [direct(x) - (0.5 * x @ Q @ x + b @ x) for x in RNG.normal(size=(4, layout.nx))]
    np.testing.assert_allclose(gaps, gaps[0], rtol=1e-9, atol=1e-8 * abs(gaps[0]))
    Q2 = add_regularisation(
        Q.copy(), layout, T, np.full(3, 10.0), (1e-6, 1e-3, 1.0), None, None, None
    )
    np.testing.assert_allclose(np.diag(Q2 - Q)[layout.i_lambda], 2e-3 * LAMBDA_SCALE**2)


def _one_joint(tau_max=50.0, max_points=0):
    return WholeBodyQP(1, [0], [tau_max], [False], [2.0], max_points, config=TIGHT)


def _posture_optimum(m, c, a, tau_max, cfg=TIGHT, w_p=1.0):
    """argmin_tau (w_q + w_p) qdd^2 - 2 w_p a qdd + w_tau (tau / tau_max)^2, qdd = (tau - c) / m."""
    w_q = cfg.w_qddot
    return ((w_q + w_p) * c / m**2 + w_p * a / m) / ((w_q + w_p) / m**2 + cfg.w_tau / tau_max**2)


def test_one_joint_posture_task_by_hand():
    m, c, q_ref = 2.0, 6.0, 0.1
    r = _one_joint().solve(
        np.array([[m]]),
        np.array([c]),
        np.zeros(1),
        np.zeros(1),
        [],
        Tasks(q_ref=np.array([q_ref]), w_posture=1.0),
        adaptive=False,
    )
    tau = _posture_optimum(m, c, TIGHT.posture_kp * q_ref, 50.0)
    assert r.success and r.reason == ""
    np.testing.assert_allclose(r.tau, [tau], rtol=1e-5)
    np.testing.assert_allclose(r.qddot, [(tau - c) / m], rtol=1e-5)


def test_one_joint_torque_limit_is_the_optimum_when_active():
    """A 1-D convex problem's constrained optimum is its unconstrained one clipped."""
    m, c = 2.0, 6.0
    r = _one_joint().solve(
        np.array([[m]]),
        np.array([c]),
        np.zeros(1),
        np.zeros(1),
        [],
        Tasks(q_ref=np.array([10.0]), w_posture=1.0),
        adaptive=False,
    )
    assert _posture_optimum(m, c, TIGHT.posture_kp * 10.0, 50.0) > 50.0
    assert r.success
    np.testing.assert_allclose(r.tau, [50.0], rtol=1e-6)
    np.testing.assert_allclose(r.qddot, [(50.0 - c) / m], rtol=1e-6)


def test_infeasible_acceleration_bounds_are_a_failed_result():
    """qddot in [30, 40] needs tau in [66, 86] N m, beyond tau_max = 50 N m."""
    r = _one_joint().solve(
        np.array([[2.0]]),
        np.array([6.0]),
        np.zeros(1),
        np.zeros(1),
        [],
        Tasks(q_ref=np.zeros(1)),
        adaptive=False,
        qddot_bounds=(np.array([30.0]), np.array([40.0])),
    )
    assert not r.success
    assert "Infeasible" in r.status and "torque limits" in r.reason
    assert np.all(np.isfinite(r.qddot)) and np.all(np.isfinite(r.tau))


def test_a_point_contact_carries_the_weight_by_hand():
    """A mass m on a vertical slider (dof 0) standing on one contact, a free joint (dof 1).

    Only the contact task and the regularisers act: the normal force F minimises
    (w_c + w_q) ((F - m g) / m)^2 + w_lambda F^2 / (4 g_z^2), the four generators sharing
    it equally (each edge's normal component is g_z = 1 / sqrt(1 + 2 mu^2)).
    """
    m, g, mu = 5.0, 9.81, 0.5
    qp = WholeBodyQP(2, [1], [30.0], [False], [0.5], 1, config=TIGHT)
    J = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    point = ContactPoint("lf", J, np.zeros(3), np.eye(3), mu, np.zeros(3))
    r = qp.solve(
        np.diag([m, 0.5]),
        np.array([m * g, 0.0]),
        np.zeros(1),
        np.zeros(1),
        [point],
        Tasks(),
        adaptive=False,
    )
    w = TIGHT.w_contact + TIGHT.w_qddot
    g_z = 1.0 / np.sqrt(1.0 + 2.0 * mu**2)
    F = w * g / m / (w / m**2 + TIGHT.w_lambda / (4.0 * g_z**2))
    assert r.success
    assert abs(F - m * g) > 1e-5 * m * g  # the force term is visible at this tolerance
    np.testing.assert_allclose(r.forces[0], [0.0, 0.0, F], atol=1e-6 * F)
    np.testing.assert_allclose(r.qddot, [(F - m * g) / m, 0.0], atol=1e-5)
    np.testing.assert_allclose(r.tau, [0.0], atol=1e-6)


def test_generators_are_unit_edges_of_the_eq_12_cone():
    """Checked against eq. 12's rows from friction_pyramid (an independent expression)."""
    angle = 0.3
    E = np.array([[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]])
    G = _one_joint(max_points=1).generators(
        ContactPoint("lh", np.zeros((3, 1)), np.zeros(3), E, 0.4, np.zeros(3))
    )
    rows = friction_pyramid(0.4, E)
    np.testing.assert_allclose(np.linalg.norm(G, axis=0), 1.0)
    assert np.linalg.matrix_rank(G) == 3
    # Each edge lies on two faces of the pyramid (rows . g = 0 twice) and inside the rest.
    for g in G.T:
        assert np.all(rows @ g <= 1e-12) and np.sum(np.abs(rows @ g) < 1e-12) == 2
        assert E[:, 2] @ g > 0


def test_invalid_inputs_raise_named_errors():
    qp = _one_joint(max_points=1)
    p = ContactPoint("rh", np.zeros((3, 1)), np.zeros(3), np.eye(3), 0.5, np.zeros(3))
    with pytest.raises(WbqpInputError, match="2 contact points exceed the capacity 1"):
        qp.solve(np.eye(1), np.zeros(1), np.zeros(1), np.zeros(1), [p, p], Tasks(), adaptive=False)
    with pytest.raises(WbqpInputError, match="not positive definite"):
        qp.solve(-np.eye(1), np.zeros(1), np.zeros(1), np.zeros(1), [], Tasks(), adaptive=False)


def test_active_acceleration_bound_is_met_through_the_rows():
    """The unconstrained optimum (qddot ~ 2.5 rad/s^2) breaks qddot <= 1: the program is
    solved again with the acceleration rows, and the 1-D optimum is the bound itself."""
    m, c = 2.0, 6.0
    qp = _one_joint()
    r = qp.solve(
        np.array([[m]]),
        np.array([c]),
        np.zeros(1),
        np.zeros(1),
        [],
        Tasks(q_ref=np.array([0.1]), w_posture=1.0),
        adaptive=False,
        qddot_bounds=(np.array([-1.0]), np.array([1.0])),
    )
    assert r.success and qp.n_accel_row_solves == 1
    np.testing.assert_allclose(r.qddot, [1.0], rtol=1e-5)
    np.testing.assert_allclose(r.tau, [c + m * 1.0], rtol=1e-5)


def test_hessian_damping_bounds_the_condition_number():
    """Q + d max(Q_ii) I for Q >= 0: no eigenvalue below d max(Q_ii), none moved above by more."""
    B = RNG.normal(size=(12, 6)) * np.logspace(0, 2, 6)
    B = np.hstack([B, B[:, :3]])  # columns 6-8 repeat 0-2: Q = B^T B is singular
    Q = B.T @ B
    damping = 1e-6
    damped = damp_hessian(Q.copy(), damping)
    off = ~np.eye(len(Q), dtype=bool)
    np.testing.assert_array_equal(damped[off], Q[off])
    floor = damping * np.diag(Q).max()
    roundoff = 1e-14 * np.diag(Q).max()  # eigvalsh's error, well below the floor
    before, after = np.linalg.eigvalsh(Q), np.linalg.eigvalsh(damped)
    assert before[0] < 1e-3 * floor
    np.testing.assert_allclose(after, before + floor, atol=roundoff)  # a shift by d max I


def _program(m, Q):
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(len(m["b"]), "x")
    prog.AddQuadraticCost(Q, m["b"], x, is_convex=True)
    prog.AddBoundingBoxConstraint(m["x_lower"], m["x_upper"], x)
    prog.AddLinearConstraint(m["A"], m["lower"], m["upper"], x)
    return prog


def test_damped_g1_tick_is_solved_by_daqp_at_the_undamped_optimum():
    """A QP tick DAQP missed on the G1 with reference offsets (Hessian condition ~2e12).

    Recorded in the G1 fall s0000 of campaigns/g1_wall_mc.yaml with
    ``wbqp.reference_offset_rad`` 0.5, before the damping. Damped by the default 1e-10,
    DAQP solves it at the default iteration cap, and its answer is feasible and optimal for the
    undamped program to 1e-6 of Clarabel's cost (an interior-point method, unaffected by
    the active set's cycling).
    """
    m = dict(np.load(Path(__file__).parent / "data" / "g1_offsets_tick.npz"))
    Q = m["Q"]
    undamped = daqp_solve(_program(m, Q), m["x_start"], iter_limit=1000)
    assert not undamped.success  # the miss this damping is for
    damped = daqp_solve(_program(m, damp_hessian(Q.copy(), 1e-10)), m["x_start"], iter_limit=1000)
    assert damped.success, damped.status
    options = SolverOptions()
    for key in ("tol_gap_abs", "tol_gap_rel", "tol_feas"):
        options.SetOption(ClarabelSolver.id(), key, 1e-10)
    exact = ClarabelSolver().Solve(_program(m, Q), None, options)
    assert exact.is_success()

    def cost(x):
        return 0.5 * x @ Q @ x + m["b"] @ x

    x = damped.x
    assert np.all(x >= m["x_lower"] - 1e-6) and np.all(x <= m["x_upper"] + 1e-6)
    assert np.all(m["A"] @ x <= m["upper"] + 1e-6)
    optimum = cost(exact.GetSolution())
    assert abs(cost(x) - optimum) <= 1e-6 * abs(optimum)
