"""The planning step's fast path against the reference solvers, on the re-planned states of
the wall fall's reduced model (impact polytopes held, the CoM state driven by the plans).

The reference is the path before issue 13: the LMPC through Drake's OsqpSolver. The fast
path must give the same plans within OSQP's own tolerance (eps_abs 1e-4 on a unit mean
Hessian diagonal, <= 5e-3 N against Clarabel at 1e-12: tests/test_lmpc.py's F_TOL).
"""

import dataclasses

import numpy as np
import pytest

from fallctl.config import load_scenario
from fallctl.errors import ScenarioError
from fallctl.maths.fdqp.config import FdqpConfig
from fallctl.maths.lmpc.config import LmpcConfig
from fallctl.maths.lmpc.limb import LimbMpc, LimbProblem
from fallctl.maths.lmpc.recombine import PAPER_REST_SPEED_MPS
from fallctl.maths.planner import PlannerConfig, ReducedModelPlanner, nearest_surfaces
from fallctl.model.spec import LIMB_NAMES
from fallctl.model.world import GRAVITY_W as GRAVITY

F_TOL = 0.02  # [N] OSQP's error on the plans (tests/test_lmpc.py)


def replanned_states(wall_impact, planner, n_max=40):
    """The reference planner's steps from the impact until the 1 cm/s stop."""
    robot, snap, surfaces = wall_impact
    step0 = planner.new_step(snap, LIMB_NAMES)
    planner.polytopes(snap, LIMB_NAMES, nearest_surfaces(snap, surfaces), 0.7, step0)
    s, sdot, T, M = snap.com.copy(), snap.com_velocity.copy(), planner.config.lmpc.T, planner.mass
    out = []
    while len(out) < n_max and np.linalg.norm(sdot) >= PAPER_REST_SPEED_MPS:
        state = dataclasses.replace(snap, com=s, com_velocity=sdot)
        step = planner.new_step(state, LIMB_NAMES)
        step.polytopes, step.force_maps = step0.polytopes, step0.force_maps
        planner.distribute(state, step)
        planner.brake(state, step)
        assert step.success, step.reason
        out.append((state, step))
        a = sum(r.U[0] for r in step.limb_results.values()) / M + GRAVITY  # eq. 37
        s, sdot = s + T * sdot + 0.5 * T**2 * a, sdot + T * a
    return step0, out


def test_daqp_lmpc_plans_the_same_forces_as_osqp(wall_impact):
    robot = wall_impact[0]
    osqp = PlannerConfig(lmpc=LmpcConfig(solver="osqp"))
    reference = ReducedModelPlanner(robot, osqp)
    fast = ReducedModelPlanner(robot, PlannerConfig())
    assert fast.config.lmpc.solver == "daqp"
    step0, states = replanned_states(wall_impact, reference)
    assert len(states) >= 10
    worst = 0.0
    for state, ref in states:
        step = fast.new_step(state, LIMB_NAMES)
        step.polytopes, step.force_maps = step0.polytopes, step0.force_maps
        fast.distribute(state, step)
        fast.brake(state, step)
        assert step.success, step.reason
        assert step.distribution.k == ref.distribution.k  # the same FDQP, the same bits
        for c, r in step.limb_results.items():
            assert r.status.startswith("DAQP")
            worst = max(worst, float(np.abs(r.U - ref.limb_results[c].U).max()))
            # Exact active set: every force inside its polytope (unit rows, [N]).
            poly = step0.polytopes[c]
            norms = np.linalg.norm(poly.G_c, axis=1)
            assert np.max(r.U @ (poly.G_c / norms[:, None]).T - poly.h_c / norms) < 1e-6
        np.testing.assert_allclose(step.trajectory.s, ref.trajectory.s, atol=1e-6)
    print(f"\n{len(states)} re-plans: DAQP vs OSQP plans within {worst:.2g} N")
    assert worst < F_TOL
    assert fast.lmpcs.n_solver_fallbacks == 0


def test_daqp_fdqp_finds_the_interior_point_solvers_k_and_shares(wall_impact):
    """The default FDQP (both stages by DAQP) against Clp and Clarabel at 1e-10.

    Both exact, and with ``w_force`` the balance QP's solution is unique, at k's cap too
    (k = k_max in the last re-plans, where eq. 28 alone leaves the braking split between
    hands and feet free: the two solvers were up to 99 N apart there without it). So k and
    every share must agree, at every state (measured: k to 2e-8 relative, shares to 1e-3 N).
    """
    robot = wall_impact[0]
    exact = FdqpConfig(qp_solver="clarabel", lp_solver="clp", clarabel_tol=1e-10)
    reference = ReducedModelPlanner(robot, PlannerConfig(fdqp=exact))
    fast = ReducedModelPlanner(robot, PlannerConfig())
    assert (fast.config.fdqp.qp_solver, fast.config.fdqp.lp_solver) == ("daqp", "daqp")
    step0, states = replanned_states(wall_impact, reference)
    worst = {"k": 0.0, "k_lp": 0.0, "f_g": 0.0, "f_a": 0.0}
    n_capped = 0
    for state, ref in states:
        step = fast.new_step(state, LIMB_NAMES)
        step.polytopes, step.force_maps = step0.polytopes, step0.force_maps
        fast.distribute(state, step)
        a, b = step.distribution, ref.distribution
        assert a is not None and a.success, step.reason  # eq. 22-27 verified
        worst["k"] = max(worst["k"], abs(a.k - b.k) / b.k)
        worst["k_lp"] = max(worst["k_lp"], abs(a.k_lp - b.k_lp) / b.k_lp)
        n_capped += b.k_capped
        for c in b.limbs:
            worst["f_g"] = max(worst["f_g"], float(np.abs(a.f_g[c] - b.f_g[c]).max()))
            worst["f_a"] = max(worst["f_a"], float(np.abs(a.f_a[c] - b.f_a[c]).max()))
    print(f"\n{len(states)} FDQP solves ({n_capped} at k's cap), DAQP vs Clp + Clarabel: {worst}")
    assert n_capped >= 1 and len(states) - n_capped >= 3
    assert worst["k"] < 1e-7 and worst["k_lp"] < 1e-7
    assert worst["f_g"] < 0.01 and worst["f_a"] < 0.01
    assert fast.fdqp.n_solver_fallbacks == 0


def test_the_solver_options_come_from_a_scenario_and_bad_ones_name_their_key():
    s = load_scenario(text="lmpc: {solver: osqp}\nfdqp: {qp_solver: daqp}")
    cfg = s.planner_config()
    assert cfg.lmpc.solver == "osqp" and cfg.fdqp.qp_solver == "daqp"
    default = PlannerConfig()
    assert (default.lmpc.solver, default.fdqp.qp_solver, default.fdqp.lp_solver) == ("daqp",) * 3
    for text, key in (
        ("lmpc: {solver: cvx}", "LmpcConfig.solver"),
        ("fdqp: {qp_solver: osqp}", "FdqpConfig.qp_solver"),
        ("fdqp: {lp_solver: highs}", "FdqpConfig.lp_solver"),
    ):
        with pytest.raises(ScenarioError, match=key):
            load_scenario(text=text)


def test_an_infeasible_limb_plan_fails_naming_the_solver_exit():
    """An empty polytope (u_x <= -1 and -u_x <= -1): no plan, DAQP's exit as the reason."""
    G_c = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    h_c = np.array([-1.0, -1.0, 10.0, 10.0])
    problem = LimbProblem("lh", np.zeros(3), np.array([1.0, 0.0, 0.0]), np.zeros(3), G_c, h_c)
    for solver in ("daqp", "osqp"):
        mpc = LimbMpc(39.0, LmpcConfig(solver=solver), "lh")
        r = mpc.solve(problem)
        assert not r.success and "lh" in r.reason
        assert r.status.startswith(solver.upper()) and r.status.split()[1] in r.reason
        assert np.isnan(r.U).all() or solver == "osqp"  # OSQP leaves its last iterate
    assert mpc.n_solver_fallbacks == 0
