"""The FDQP at the robot's state (the wall impact of the paper's fall), checked outside fallctl.

The polytopes are the planner's own (eq. 5-13 at the impact state). References independent
of fallctl's programs and solvers: a bisection on k of the feasibility of eq. 22-27 by
scipy's HiGHS, over the vertex weights and over the facets; and the vertex form of the
FDQP against the H-form the planner solves.
"""

import numpy as np
import pytest
from scipy.optimize import linprog

from fallctl.errors import ScenarioError
from fallctl.maths.fdqp.distribution import ForceDistributionQP
from fallctl.maths.planner import PlannerConfig, ReducedModelPlanner, nearest_surfaces
from fallctl.model.spec import LIMB_NAMES

G = np.array([0.0, 0.0, -9.81])  # [m/s^2]


@pytest.fixture(scope="module")
def impact_polytopes(wall_impact):
    robot, snap, surfaces = wall_impact
    planner = ReducedModelPlanner(robot)
    step = planner.new_step(snap, LIMB_NAMES)
    planner.polytopes(snap, LIMB_NAMES, nearest_surfaces(snap, surfaces), 0.7, step)
    assert set(step.polytopes) == set(LIMB_NAMES), step.limb_errors
    return robot.mass, snap.com_velocity, step.polytopes


def feasible_vertex_form(P, M, sdot0, k):
    """Eq. 22-27 over vertex weights feasible at this k (HiGHS)."""
    Vs = [P[c].vertices for c in LIMB_NAMES]
    V = np.hstack([v.T for v in Vs])
    n = V.shape[1]
    A_eq = np.block([[V, np.zeros_like(V)], [np.zeros_like(V), V]])
    b_eq = np.concatenate([-M * G, -k * M * sdot0])
    A_ub, o = np.zeros((len(Vs), 2 * n)), 0
    for j, v in enumerate(Vs):
        A_ub[j, o : o + len(v)] = A_ub[j, n + o : n + o + len(v)] = 1.0
        o += len(v)
    return linprog(np.zeros(2 * n), A_ub, np.ones(len(Vs)), A_eq, b_eq, method="highs").status == 0


def feasible_facet_form(P, M, sdot0, k):
    """Eq. 22-27 over forces in lambda P_c, mu P_c (HiGHS): x = [f_g, f_a, lambda, mu]."""
    L = len(LIMB_NAMES)
    nx = 8 * L
    rows, b_ub = [], []
    for j, c in enumerate(LIMB_NAMES):
        Gc, hc = P[c].G_c, P[c].h_c
        for force_col, share_col in ((3 * j, 6 * L + j), (3 * (L + j), 7 * L + j)):
            A = np.zeros((len(hc), nx))
            A[:, force_col : force_col + 3], A[:, share_col] = Gc, -hc
            rows.append(A)
            b_ub.append(np.zeros(len(hc)))
        cap = np.zeros((1, nx))
        cap[0, [6 * L + j, 7 * L + j]] = 1.0
        rows.append(cap)
        b_ub.append([1.0])
    A_eq = np.zeros((6, nx))
    for j in range(L):
        A_eq[:3, 3 * j : 3 * j + 3] = A_eq[3:, 3 * (L + j) : 3 * (L + j) + 3] = np.eye(3)
    b_eq = np.concatenate([-M * G, -k * M * sdot0])
    bounds = [(None, None)] * (6 * L) + [(0, None)] * (2 * L)
    res = linprog(np.zeros(nx), np.vstack(rows), np.concatenate(b_ub), A_eq, b_eq, bounds)
    return res.status == 0


def bisection(feasible, hi, rel_tol=1e-7):
    assert feasible(0.0) and not feasible(hi)
    lo = 0.0
    while hi - lo > rel_tol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if feasible(mid) else (lo, mid)
    return lo


def test_robot_state_k_max_agrees_with_independent_bisections(impact_polytopes):
    M, sdot0, P = impact_polytopes
    r = ForceDistributionQP().solve_hrep({c: (p.G_c, p.h_c) for c, p in P.items()}, M, sdot0)
    assert r.success, r.reason
    hi = 10.0 * r.k_lp
    k_vertex = bisection(lambda k: feasible_vertex_form(P, M, sdot0, k), hi)
    k_facet = bisection(lambda k: feasible_facet_form(P, M, sdot0, k), hi)
    assert k_facet == pytest.approx(k_vertex, rel=1e-5)
    assert r.k_lp == pytest.approx(k_facet, rel=1e-5)
    # The balance QP keeps k within its 5 % slack of the maximum (paper: k maximised).
    assert 0.95 * k_facet * (1 - 1e-6) <= r.k <= k_facet * (1 + 1e-6)


@pytest.mark.parametrize("scale", [1.0, 0.3, -0.5])
def test_robot_state_hrep_matches_vertex_form(impact_polytopes, scale):
    """Same k, k_lp and eq. 28 optimum; the impact's shares (feet gravity, hands braking)."""
    M, sdot0, P = impact_polytopes
    sdot0 = scale * sdot0  # the fall slowed down, and moving away from the wall (k = 0)
    qp = ForceDistributionQP()
    rh = qp.solve_hrep({c: (p.G_c, p.h_c) for c, p in P.items()}, M, sdot0)
    rv = qp.solve({c: p.vertices for c, p in P.items()}, M, sdot0)
    assert rh.success and rv.success, (rh.reason, rv.reason)
    assert rh.k_lp == pytest.approx(rv.k_lp, rel=1e-6, abs=1e-6)
    assert rh.k == pytest.approx(rv.k, rel=1e-4, abs=1e-6)
    for r in (rh, rv):
        np.testing.assert_allclose(sum(r.f_g.values()), -M * G, atol=1e-5 * M * 9.81)
        np.testing.assert_allclose(sum(r.f_a.values()), -r.k * M * sdot0, atol=1e-3)
        for c in r.limbs:
            Gc, hc = P[c].G_c, P[c].h_c
            assert np.all(Gc @ (r.f_g[c] + r.f_a[c]) <= hc + 1e-6 * np.abs(hc).max())
    if scale > 0:
        assert rh.k > 5.0 and not rh.degenerate
        for c in rh.limbs:
            assert np.allclose(rh.f_g[c], rv.f_g[c], atol=1e-3 * M * 9.81), c
            assert np.allclose(rh.f_a[c], rv.f_a[c], atol=1e-3 * rv.k * M), c
    else:
        assert rh.k == 0.0 and rh.degenerate_reason == "k_zero"


def test_planner_solves_either_form_to_the_same_k(wall_impact):
    """The planner's FDQP option: the H-form (default) and the paper's vertex form."""
    robot, snap, surfaces = wall_impact
    k = {}
    for form in ("hrep", "vertex"):
        planner = ReducedModelPlanner(robot, PlannerConfig(fdqp_form=form))
        step = planner.plan(snap, LIMB_NAMES, nearest_surfaces(snap, surfaces), 0.7)
        assert step.success and step.distribution.form == form, step.reason
        k[form] = (step.distribution.k, step.distribution.k_lp)
    assert k["hrep"] == pytest.approx(k["vertex"], rel=1e-4)
    with pytest.raises(ScenarioError, match="fdqp_form"):
        PlannerConfig(fdqp_form="cdd")
