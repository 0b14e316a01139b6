"""Tests of the preview system (eq. 31-35), the limb MPC (eq. 32-36) and its modes."""

import numpy as np
import pytest
import scipy.linalg
from pydrake.solvers import ClarabelSolver, MathematicalProgram, SolverOptions

from fallctl.errors import ScenarioError
from fallctl.maths.dense_qp import program_matrices
from fallctl.maths.lmpc.limb import LimbMpc, LimbProblem, LmpcConfig, check_problem
from fallctl.maths.lmpc.multi import LimbMpcSet, StackedLmpc
from fallctl.maths.lmpc.preview import PreviewShapeError, PreviewSystem, get_preview_system
from fallctl.maths.lmpc.terms import (
    BlockPattern,
    control_constraint,
    control_cost,
    target_cost,
    trajectory_cost,
)

M = 39.0  # [kg]
G = np.array([0.0, 0.0, -9.81])
T, N = 0.015, 15
LIMBS = ("lh", "rh", "lf", "rf")
# OSQP at the default eps (1e-4, 1e-6) vs Clarabel at 1e-12 on 40-300 N forces with active
# rows: <= 5e-3 N measured (the flat directions of the cost converge last).
F_TOL = 0.02  # [N]


def pyramid(n, t1, mu, f_max):
    """Friction pyramid around the unit normal n (force on the robot), normal force <= f_max."""
    n, t1 = np.asarray(n, float), np.asarray(t1, float)
    t2 = np.cross(n, t1)
    G_c = np.array([t1 - mu * n, -t1 - mu * n, t2 - mu * n, -t2 - mu * n, n])
    return G_c, np.r_[np.zeros(4), f_max]


def wall_fall_problems(s0, sdot, hand_max=300.0, foot_max=2000.0, extra=0, rng=None):
    """Four limbs of a 39 kg robot leaning on a wall inclined 10 deg (FDQP-like shares).

    Feet carry gravity (g/2 each, no velocity), hands the braking (sdot/2 each, no gravity).
    ``extra`` adds redundant random rows so that the row count varies like real polytopes.
    """
    c, s = np.cos(np.radians(10.0)), np.sin(np.radians(10.0))
    hand = pyramid([-c, 0.0, s], [s, 0.0, c], 0.7, hand_max)
    foot = pyramid([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], 0.7, foot_max)
    out = []
    for limb, (G_c, h_c), g_c, share in (
        ("lh", hand, 0.0 * G, 0.5),
        ("rh", hand, 0.0 * G, 0.5),
        ("lf", foot, 0.5 * G, 0.0),
        ("rf", foot, 0.5 * G, 0.0),
    ):
        if extra:
            k = int(rng.integers(0, extra + 1))
            d = rng.standard_normal((k, 3))
            d /= np.linalg.norm(d, axis=1)[:, None]
            G_c, h_c = np.vstack([G_c, d]), np.r_[h_c, np.full(k, 5000.0)]
        out.append(
            LimbProblem(limb, np.asarray(s0, float), share * np.asarray(sdot), g_c, G_c, h_c)
        )
    return out


def hand_problem(s0=(0.0, 0.0, 0.7), sdot=(0.5, 0.0, -0.15), hand_max=300.0):
    return wall_fall_problems(s0, 2.0 * np.asarray(sdot), hand_max=hand_max)[0]


# ---------------------------------------------------------------- preview system (eq. 31-35)


def test_preview_matches_step_by_step_simulation():
    rng = np.random.default_rng(1)
    ps = PreviewSystem(T, N, M)
    x0, U, g_c = rng.standard_normal(6), 200.0 * rng.standard_normal((N, 3)), rng.standard_normal(3)
    x, expected = x0.copy(), []
    for k in range(N):
        x = ps.A @ x + ps.B @ U[k] + ps.E(g_c)
        expected.append(x)
    np.testing.assert_allclose(ps.predict(x0, U, g_c), np.array(expected), rtol=0, atol=1e-12)
    X = ps.Phi @ x0 + ps.Psi @ U.ravel() + ps.Theta @ ps.E(g_c)
    np.testing.assert_allclose(X, np.array(expected).ravel(), rtol=0, atol=1e-12)


def test_preview_step_is_exact_zero_order_hold_with_inverse_mass():
    # Independent of eq. 31: expm of the continuous model sddot = u/M + g_c (above eq. 31).
    ps = PreviewSystem(T, N, M)
    Ac = np.zeros((10, 10))  # state (6), force (3), constant 1 carrying g_c
    Ac[0:3, 3:6] = np.eye(3)
    Ac[3:6, 6:9] = np.eye(3) / M  # force input, with the 1/M eq. 31 lacks
    Ac[3:6, 9] = [0.3, -0.2, -9.81]  # g_c as a constant input
    Ad = scipy.linalg.expm(Ac * T)
    np.testing.assert_allclose(ps.A, Ad[:6, :6], atol=1e-12)
    np.testing.assert_allclose(ps.B, Ad[:6, 6:9], atol=1e-12)
    np.testing.assert_allclose(ps.E(np.array([0.3, -0.2, -9.81])), Ad[:6, 9], atol=1e-12)


def test_preview_is_cached_and_read_only():
    ps = get_preview_system(T, N, M)
    assert get_preview_system(T, N, M) is ps
    with pytest.raises(ValueError):
        ps.Psi[0, 0] = 1.0
    np.testing.assert_allclose(ps.zeta(G), ps.Theta @ ps.E(G), atol=1e-15)


def test_preview_rejects_bad_input():
    with pytest.raises(ScenarioError, match="T"):
        PreviewSystem(0.0, N, M)
    with pytest.raises(ScenarioError, match="mass"):
        PreviewSystem(T, N, -1.0)
    with pytest.raises(PreviewShapeError, match="U"):
        PreviewSystem(T, N, M).predict(np.zeros(6), np.zeros((N - 1, 3)), G)


# ------------------------------------------------------------------- cost and constraint terms


@pytest.mark.parametrize("cost", [target_cost, trajectory_cost])
def test_condensed_state_cost_matches_direct_evaluation(cost):
    rng = np.random.default_rng(2)
    ps = get_preview_system(T, N, M)
    x0, g_c, x_t = rng.standard_normal(6), rng.standard_normal(3), rng.standard_normal(6)
    w_x = rng.uniform(1.0, 100.0, 6)
    Q, lin = cost(ps, x0, g_c, x_t, w_x)
    steps = [N - 1] if cost is target_cost else range(N)

    def direct(U):
        X = ps.predict(x0, U, g_c)
        return sum((X[k] - x_t) @ (w_x * (X[k] - x_t)) for k in steps)

    for _ in range(3):
        U = 100.0 * rng.standard_normal(3 * N)
        np.testing.assert_allclose(U @ Q @ U + 2 * lin @ U, direct(U) - direct(0 * U), rtol=1e-9)


def test_control_cost_penalises_deviation_from_gravity_share():
    u_ref = -M * 0.5 * G
    Q, lin = control_cost(N, 2e-3, u_ref)
    U = np.tile(u_ref, N)
    # U^T Q U + 2 l^T U + w_u N |u_ref|^2 = w_u sum |u - u_ref|^2 = 0 at U = tile(u_ref).
    assert U @ Q @ U + 2 * lin @ U + 2e-3 * N * u_ref @ u_ref == pytest.approx(0.0, abs=1e-9)


def test_block_pattern_matches_kron_for_varying_rows():
    rng = np.random.default_rng(3)
    Gs = [rng.standard_normal((m, 3)) for m in (5, 12, 1, 30)]
    A = BlockPattern(N, tuple(len(g) for g in Gs)).fill(Gs).toarray()
    expected = scipy.linalg.block_diag(
        *[control_constraint(N, g, np.zeros(len(g)))[0].toarray() for g in Gs]
    )
    np.testing.assert_array_equal(A, expected)
    A_c, b_c = control_constraint(N, Gs[0], np.arange(5.0))
    U = rng.standard_normal((N, 3))
    np.testing.assert_allclose(A_c @ U.ravel() - b_c, (U @ Gs[0].T - np.arange(5.0)).ravel())


# ------------------------------------------------------------------------------ the limb MPC


def reference_solution(problem, config, constrained=True):
    """The same QP built independently (least squares or Clarabel on the stacked form)."""
    ps = get_preview_system(config.T, config.N, M)
    x0 = np.r_[problem.s0, problem.sdot0_c]
    steps = range(N) if config.state_cost == "trajectory" else [N - 1]
    w = np.sqrt(np.r_[np.full(3, config.w_p), np.full(3, config.w_v)])
    X_t = np.r_[problem.s0, np.zeros(3)]
    rows_A, rows_b = [], []
    for k in steps:  # sqrt(W_x) (x^{k+1} - x_t) with x^{k+1} = Phi_k x0 + Psi_k U + zeta_k
        blk = slice(6 * k, 6 * k + 6)
        rows_A.append(w[:, None] * ps.Psi[blk])
        rows_b.append(-w * (ps.Phi[blk] @ x0 + ps.zeta(problem.g_c)[blk] - X_t))
    rows_A.append(np.sqrt(config.w_u) * np.eye(3 * N))
    rows_b.append(np.sqrt(config.w_u) * np.tile(-M * problem.g_c, N))
    rows_A.append(np.sqrt(config.regularisation) * np.eye(3 * N))
    rows_b.append(np.zeros(3 * N))
    A_ls, b_ls = np.vstack(rows_A), np.concatenate(rows_b)
    if not constrained:
        return np.linalg.lstsq(A_ls, b_ls, rcond=None)[0].reshape(N, 3)
    prog = MathematicalProgram()
    U = prog.NewContinuousVariables(3 * N)
    prog.AddQuadraticCost(2 * A_ls.T @ A_ls, -2 * A_ls.T @ b_ls, U, is_convex=True)
    A_in = np.kron(np.eye(N), problem.G_c)
    prog.AddLinearConstraint(A_in, np.full(A_in.shape[0], -np.inf), np.tile(problem.h_c, N), U)
    options = SolverOptions()
    for key in ("tol_gap_abs", "tol_gap_rel", "tol_feas", "tol_ktratio"):
        # default 1e-8 leaves 0.02 N in the flat directions (last forces): tighten
        options.SetOption(ClarabelSolver.id(), key, 1e-12)
    result = ClarabelSolver().Solve(prog, None, options)
    assert result.is_success()
    return result.GetSolution(U).reshape(N, 3)


@pytest.mark.parametrize("state_cost", ["trajectory", "terminal"])
def test_unconstrained_solution_matches_closed_form(state_cost):
    config = LmpcConfig(state_cost=state_cost)
    box = np.vstack([np.eye(3), -np.eye(3)])  # |u_i| <= 5 kN: inactive
    problem = LimbProblem("lh", np.array([0.0, 0.0, 0.7]), np.array([0.5, 0.1, -0.15]),
                          np.array([0.1, 0.0, -3.0]), box, np.full(6, 5000.0))  # fmt: skip
    result = LimbMpc(M, config, "lh").solve(problem)
    assert result.success, result.reason
    assert result.max_violation < -1.0  # constraints really inactive
    np.testing.assert_allclose(result.U, reference_solution(problem, config, False), atol=5e-3)
    ps = get_preview_system(T, N, M)
    np.testing.assert_allclose(result.X, ps.predict(np.r_[problem.s0, problem.sdot0_c], result.U,
                                                    problem.g_c), atol=1e-12)  # fmt: skip


def test_tabulated_linear_term_matches_the_cost_functions():
    rng = np.random.default_rng(6)
    for state_cost in ("trajectory", "terminal"):
        mpc = LimbMpc(M, LmpcConfig(state_cost=state_cost), "lh")
        for _ in range(3):
            s0, v, g_c = rng.standard_normal(3), rng.standard_normal(3), rng.standard_normal(3)
            problem = LimbProblem("lh", s0, v, g_c, None, None)
            np.testing.assert_allclose(mpc.L @ np.r_[s0, v, g_c], mpc.linear_term(problem),
                                       rtol=1e-10, atol=1e-12)  # fmt: skip


def test_feet_with_no_velocity_share_hold_their_gravity_share():
    problem = wall_fall_problems([0.0, 0.0, 0.7], [1.0, 0.0, -0.3])[2]
    result = LimbMpc(M, LmpcConfig(), "lf").solve(problem)
    np.testing.assert_allclose(result.U, np.tile(-M * problem.g_c, (N, 1)), atol=1e-2)


def test_active_constraints_hold_and_match_clarabel():
    config = LmpcConfig()
    problem = hand_problem(hand_max=40.0)
    result = LimbMpc(M, config, "lh").solve(problem)
    assert result.success, result.reason
    norms = np.linalg.norm(problem.G_c, axis=1)
    slack = (result.U @ problem.G_c.T - problem.h_c) / norms  # margins in N
    assert slack.max() > -1e-3  # the cap is active at some step
    assert np.all(slack <= config.violation_tol)
    assert result.max_violation == pytest.approx(slack.max())
    np.testing.assert_allclose(result.U, reference_solution(problem, config), atol=F_TOL)


def test_warm_start_gives_the_same_answer():
    config = LmpcConfig()
    first = hand_problem(hand_max=200.0)
    second = hand_problem(s0=(0.007, 0.0, 0.698), sdot=(0.42, 0.0, -0.12), hand_max=200.0)
    warm = LimbMpc(M, config, "lh")
    warm.solve(first)
    assert warm.initial_guess() is not None
    r_warm = warm.solve(second)
    r_cold = LimbMpc(M, config, "lh").solve(second, warm_start=False)
    assert r_warm.success and r_cold.success
    np.testing.assert_allclose(r_warm.U, r_cold.U, atol=F_TOL)
    np.testing.assert_allclose(r_warm.U, reference_solution(second, config), atol=F_TOL)


def test_row_capacity_padding_and_growth_give_the_same_answer():
    rng = np.random.default_rng(4)
    padded = LimbMpc(M, LmpcConfig(row_capacity=8), "lh")
    exact = LimbMpc(M, LmpcConfig(), "lh")
    for extra in (0, 3, 25, 60, 2):  # 5 .. 65 rows: fits, fills, doubles twice
        base = hand_problem(hand_max=60.0)
        d = rng.standard_normal((extra, 3))
        d /= np.maximum(np.linalg.norm(d, axis=1)[:, None], 1e-9)
        G_c, h_c = np.vstack([base.G_c, d]), np.r_[base.h_c, np.full(extra, 900.0)]
        problem = LimbProblem("lh", base.s0, base.sdot0_c, base.g_c, G_c, h_c)
        r_pad, r_exact = padded.solve(problem), exact.solve(problem)
        assert r_pad.success and r_exact.success, (r_pad.reason, r_exact.reason)
        np.testing.assert_allclose(r_pad.U, r_exact.U, atol=F_TOL)


def test_infeasible_polytope_is_reported_not_raised():
    mpc = LimbMpc(M, LmpcConfig(max_iter=500), "rh")
    G_c = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])  # u_z <= -1 and u_z >= 1
    bad = LimbProblem("rh", np.zeros(3), np.zeros(3), np.zeros(3), G_c, np.array([-1.0, -1.0]))
    result = mpc.solve(bad)
    assert not result.success
    assert "rh" in result.reason
    assert mpc.initial_guess() is None  # a failed plan is not used as warm start
    assert mpc.solve(hand_problem()).success  # and the limb recovers at the next solve


def test_non_finite_input_is_reported_and_bad_shapes_raise():
    problem = hand_problem()
    nan_h = LimbProblem("lh", problem.s0, problem.sdot0_c, problem.g_c, problem.G_c,
                        np.where(np.arange(5) == 4, np.nan, problem.h_c))  # fmt: skip
    result = LimbMpc(M, LmpcConfig(), "lh").solve(nan_h)
    assert not result.success and result.status == "NotSolved" and "h_c" in result.reason
    bad = LimbProblem(
        "lh", problem.s0, problem.sdot0_c, problem.g_c, problem.G_c[:, :2], problem.h_c
    )
    with pytest.raises(PreviewShapeError, match="lh"):
        LimbMpc(M, LmpcConfig(), "lh").solve(bad)


def test_config_validation():
    with pytest.raises(ScenarioError, match="w_v"):
        LmpcConfig(w_v=0.0)
    with pytest.raises(ScenarioError, match="state_cost"):
        LmpcConfig(state_cost="both")
    with pytest.raises(ScenarioError, match="adaptive_rho_interval"):
        LmpcConfig(check_termination=5, adaptive_rho_interval=12)
    with pytest.raises(ScenarioError, match="mode"):
        LimbMpcSet(M, mode="gpu")


# ------------------------------------------------------------------------ four limbs together


def test_sequential_threads_and_stacked_agree():
    rng = np.random.default_rng(5)
    config = LmpcConfig()
    solvers = LimbMpcSet(M, LIMBS, config)
    s0, sdot = np.array([0.0, 0.0, 0.7]), np.array([1.0, 0.0, -0.3])
    try:
        for _ in range(3):  # successive warm-started re-plans with varying row counts
            problems = wall_fall_problems(s0, sdot, extra=30, rng=rng)
            refs = [reference_solution(p, config) for p in problems]
            for mode in ("sequential", "threads", "stacked"):
                results = solvers.solve(problems, mode=mode)
                assert [r.limb for r in results] == list(LIMBS)
                assert all(r.success for r in results), (mode, [r.reason for r in results])
                for r, ref in zip(results, refs, strict=True):
                    np.testing.assert_allclose(r.U, ref, atol=F_TOL, err_msg=f"{mode} {r.limb}")
            sdot = 0.8 * sdot
            s0 = s0 + 0.003
    finally:
        solvers.close()


def test_stacked_rejects_wrong_limb_order():
    stacked = StackedLmpc(M, LIMBS)
    problems = wall_fall_problems([0, 0, 0.7], [1.0, 0.0, -0.3])
    with pytest.raises(ScenarioError, match="stacked"):
        stacked.solve(problems[::-1])


def closed_loop(config, t_max):
    """Re-plan every T from the simulated point mass; return (stop time, results, travel)."""
    s0 = np.array([0.0, 0.0, 0.7])
    s, sdot, t = s0.copy(), np.array([1.0, 0.0, -0.3]), 0.0
    solvers, results = LimbMpcSet(M, LIMBS, config), []
    while np.linalg.norm(sdot) >= 0.01 and t < t_max:
        plans = solvers.solve(wall_fall_problems(s, sdot))
        results.extend(plans)
        a = sum(r.U[0] for r in plans) / M + G  # eq. 37 on the first step, exact ZOH
        s, sdot, t = s + config.T * sdot + 0.5 * config.T**2 * a, sdot + config.T * a, t + config.T
    return (t if np.linalg.norm(sdot) < 0.01 else None), results, np.linalg.norm(s - s0)


def test_closed_loop_wall_fall_reaches_the_stop_velocity():
    config = LmpcConfig()
    t_stop, results, travel = closed_loop(config, t_max=1.0)
    print(f"\nreduced-model wall fall: |sdot| < 1 cm/s after {t_stop} s, CoM travel {travel:.3f} m")
    assert t_stop is not None and t_stop < 0.4
    assert all(r.success for r in results), [r.reason for r in results if not r.success]
    assert max(r.max_violation for r in results) <= config.violation_tol


def test_closed_loop_with_terminal_cost_is_slower_but_stops():
    t_stop, results, travel = closed_loop(LmpcConfig(state_cost="terminal"), t_max=2.5)
    print(f"\nterminal cost: |sdot| < 1 cm/s after {t_stop} s, CoM travel {travel:.3f} m")
    assert t_stop is not None and t_stop > 0.5  # brakes on a time constant ~ N T
    assert all(r.success for r in results)


@pytest.mark.parametrize("row_capacity", [0, 64])
def test_update_returns_the_programs_qp_to_rounding(row_capacity):
    """DAQP solves the matrices update() returns instead of reading the program back.

    The same QP to a few units in the last place, with the same zeros: the two sides
    compute Q's products in different orders (numpy here, Eigen in Drake), and on one
    2-core machine Q[44, 32] differed by one ulp (0.175643881826245 against
    0.17564388182624502) where another machine gave the same bits.
    """
    rng = np.random.default_rng(3)
    mpc = LimbMpc(39.0, LmpcConfig(row_capacity=row_capacity), limb="lh")
    for m in (30, 42, 30):  # row counts change between solves, as the polytopes do
        G, h = rng.normal(size=(m, 3)), rng.uniform(100.0, 500.0, m)
        problem, _ = check_problem(
            LimbProblem("lh", rng.normal(size=3), rng.normal(size=3), rng.normal(size=3), G, h)
        )
        written, read = mpc.update(problem), program_matrices(mpc.program)
        for field in ("Q", "b", "x_lower", "x_upper", "A", "lower", "upper"):
            w, r = getattr(written, field), getattr(read, field)
            np.testing.assert_array_equal(np.isfinite(w), np.isfinite(r), field)
            np.testing.assert_array_equal(w == 0.0, r == 0.0, field)
            finite = np.isfinite(w)
            np.testing.assert_array_equal(w[~finite], r[~finite], field)
            np.testing.assert_array_max_ulp(w[finite], r[finite], maxulp=4)
