"""Tests of the force-distribution QP (fallctl.fdqp, Samy et al. 2017 eq. 22-30).

The polytopes are synthetic: friction pyramids truncated by a box for the feet (vertices by
cdd), box "needles" along the arm for the hands. Independent references: scipy ConvexHull
for polytope membership, scipy linprog (HiGHS) bisection for the largest feasible k.
"""

import cdd
import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from fallctl.errors import ModelError, NonFiniteInputError, ScenarioError
from fallctl.maths.dense_qp import program_matrices
from fallctl.maths.fdqp.distribution import (
    FdqpConfig,
    ForceDistributionQP,
    GravitySupportInfeasibleError,
    max_absorbable_k,
)

M = 39.0  # [kg]
G = np.array([0.0, 0.0, -9.81])  # [m/s^2]
SDOT0 = np.array([1.0, 0.0, -0.3])  # [m/s], toward the wall at +x and down
SOLVERS = ("two_stage", "clarabel")
MIRROR_Y = np.diag([1.0, -1.0, 1.0])


def frame(normal):
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    t1 = np.cross(n, [0.0, 1.0, 0.0] if abs(n[1]) < 0.9 else [1.0, 0.0, 0.0])
    t1 /= np.linalg.norm(t1)
    return n, t1, np.cross(n, t1)


def pyramid_box(normal, mu, fn_max, ft_max):
    """Vertices [N] of {friction pyramid (mu) about normal, f_n <= fn_max, |f_t| <= ft_max}."""
    n, t1, t2 = frame(normal)
    A = np.array([t1 - mu * n, -t1 - mu * n, t2 - mu * n, -t2 - mu * n, n, t1, -t1, t2, -t2])
    b = np.array([0, 0, 0, 0, fn_max] + [ft_max] * 4, float)
    mat = cdd.matrix_from_array(np.hstack([b[:, None], -A]), rep_type=cdd.RepType.INEQUALITY)
    gen = np.array(cdd.copy_generators(cdd.polyhedron_from_matrix(mat)).array)
    assert np.all(gen[:, 0] == 1.0)  # a polytope: vertices only, no rays
    return gen[:, 1:]


def needle(axis, length, width):
    """Vertices [N] of a box 0 <= a.f <= length, |e.f| <= width/2 across the axis a."""
    a, e1, e2 = frame(axis)
    return np.array(
        [
            s * length * a + u * width / 2 * e1 + w * width / 2 * e2
            for s in (0, 1)
            for u in (-1, 1)
            for w in (-1, 1)
        ]
    )


def wall_case(rh_length=757.0, arm_y=0.0):
    """Feet on the floor (0-3100 N normal, 150 N lateral), hands on a wall at +x."""
    lf = pyramid_box((0, 0, 1), 0.7, 3100.0, 150.0)
    return {
        "lf": lf,
        "rf": lf @ MIRROR_Y,
        "lh": needle((-1.0, arm_y, 0.35), 757.0, 245.0),
        "rh": needle((-1.0, -arm_y, 0.35), rh_length, 245.0),
    }


def segment_case(length=757.0):
    """Closed-form case: feet push only along +z, hands only along -x (k = 2 L / (M |sdot0_x|))."""
    foot = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 3100.0]])
    hand = np.array([[0.0, 0.0, 0.0], [-length, 0.0, 0.0]])
    return {"lf": foot, "rf": foot.copy(), "lh": hand, "rh": hand.copy()}


def lp_feasible(vertices, k, sdot0=SDOT0):
    """Eq. 22-27 feasible at this k? scipy linprog (HiGHS), independent of fallctl."""
    limbs = list(vertices)
    V = np.hstack([vertices[c].T for c in limbs])
    n = V.shape[1]
    A_eq = np.block([[V, np.zeros_like(V)], [np.zeros_like(V), V]])
    b_eq = np.concatenate([-M * G, -k * M * sdot0])
    A_ub, o = np.zeros((len(limbs), 2 * n)), 0
    for j, c in enumerate(limbs):
        m = len(vertices[c])
        A_ub[j, o : o + m] = A_ub[j, n + o : n + o + m] = 1.0
        o += m
    res = linprog(np.zeros(2 * n), A_ub, np.ones(len(limbs)), A_eq, b_eq, method="highs")
    return res.status == 0


def bisection_k(vertices, sdot0=SDOT0, rel_tol=1e-9):
    hi = sum(np.linalg.norm(v, axis=1).max() for v in vertices.values())
    hi /= M * np.linalg.norm(sdot0)
    assert lp_feasible(vertices, 0.0, sdot0) and not lp_feasible(vertices, 1.01 * hi, sdot0)
    lo, hi = 0.0, 1.01 * hi
    while hi - lo > rel_tol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if lp_feasible(vertices, mid, sdot0) else (lo, mid)
    return lo


def in_hull(points, vertices, tol=1e-6):
    """Points inside conv(vertices and the origin), tol relative to the polytope size."""
    hull = ConvexHull(np.vstack([vertices, np.zeros(3)]))
    scale = np.linalg.norm(vertices, axis=1).max()
    return np.all(
        hull.equations[:, :3] @ np.atleast_2d(points).T + hull.equations[:, 3:] <= tol * scale
    )


def halfspaces(vertices):
    """(G_c, h_c) per limb from scipy's ConvexHull of the vertices: unit rows, G f <= h."""
    out = {}
    for c, V in vertices.items():
        eq = np.unique(np.round(ConvexHull(V).equations, 12), axis=0)
        out[c] = (eq[:, :3], -eq[:, 3])
    return out


def check_sums(r, V, sdot0=SDOT0, rel=1e-6):
    """Eq. 22/23 and eq. 29/30: the shares sum to -M g, -k M sdot0, g and sdot0."""
    f_g = sum(r.f_g.values())
    f_a = sum(r.f_a.values())
    assert np.allclose(f_g, -M * G, rtol=0, atol=rel * M * 9.81)
    assert np.allclose(
        f_a, -r.k * M * sdot0, rtol=0, atol=rel * max(r.k * M * np.linalg.norm(sdot0), 1e-3)
    )
    assert np.allclose(sum(r.g_c.values()), G, rtol=0, atol=rel * 9.81)
    assert np.allclose(
        sum(r.sdot0_c.values()), sdot0, rtol=0, atol=rel * max(np.linalg.norm(sdot0), 1e-3)
    )
    for c in r.limbs if r.form == "vertex" else ():
        assert np.allclose(r.f_g[c], V[c].T @ r.alpha_g[c], atol=1e-9)
        assert np.allclose(r.f_a[c], V[c].T @ r.alpha_a[c], atol=1e-9)
        assert np.allclose(r.f_g[c], -M * r.g_c[c], atol=1e-9)
        assert np.allclose(r.f_a[c], -r.k * M * r.sdot0_c[c], atol=1e-9)
        assert r.alpha_g[c].sum() + r.alpha_a[c].sum() <= 1.0 + 1e-6
        assert min(r.alpha_g[c].min(), r.alpha_a[c].min()) >= -1e-6


@pytest.fixture(scope="module")
def wall_k():
    return bisection_k(wall_case())


@pytest.mark.parametrize("solver", SOLVERS)
def test_wall_case_sums_polytopes_and_roles(solver, wall_k):
    V = wall_case()
    r = ForceDistributionQP(FdqpConfig(solver=solver)).solve(V, M, SDOT0)
    check_sums(r, V)
    for c in r.limbs:
        # f_g and f_a are scaled points of the polytope and so is their sum (eq. 24).
        assert in_hull(np.array([r.f_g[c], r.f_a[c], r.f_g[c] + r.f_a[c]]), V[c])
    # Symmetric case: no balance to trade, so k is the largest feasible one.
    assert r.k == pytest.approx(wall_k, rel=1e-5)
    assert not r.degenerate and not r.k_capped and r.status == "kSolutionFound"
    feet_z = r.f_g["lf"][2] + r.f_g["rf"][2]
    assert feet_z == pytest.approx(M * 9.81, rel=1e-5)
    assert np.linalg.norm(r.f_g["lh"] + r.f_g["rh"]) < 1e-5 * M * 9.81
    hands_x = r.f_a["lh"][0] + r.f_a["rh"][0]
    assert hands_x / (-r.k * M * SDOT0[0]) > 0.8  # the hands brake most of the x momentum


@pytest.mark.parametrize("solver", SOLVERS)
def test_mirror_symmetric_case_gives_mirror_shares(solver):
    V = wall_case(arm_y=0.3)  # arms splayed: each hand share has a y component
    r = ForceDistributionQP(FdqpConfig(solver=solver)).solve(V, M, SDOT0)
    check_sums(r, V)
    for a, b in (("lf", "rf"), ("lh", "rh")):
        for share in (r.f_g, r.f_a):
            assert np.allclose(share[a], MIRROR_Y @ share[b], atol=1e-5 * M * 9.81)
    assert abs(r.f_a["lh"][1]) > 1.0  # the case is not trivially symmetric


@pytest.mark.parametrize("solver", SOLVERS)
def test_k_is_lp_maximum_without_balance(solver):
    V = wall_case(rh_length=300.0)  # weakened right arm: balance and k conflict
    k_bis = bisection_k(V)
    cfg = FdqpConfig(solver=solver, w_gravity_balance=0.0, w_momentum_balance=0.0)
    r = ForceDistributionQP(cfg).solve(V, M, SDOT0)
    check_sums(r, V)
    assert r.k == pytest.approx(k_bis, rel=1e-5)
    assert max_absorbable_k(V, M, SDOT0) == pytest.approx(k_bis, rel=1e-6)
    if solver == "two_stage":
        assert r.k_lp == pytest.approx(k_bis, rel=1e-6)


@pytest.mark.parametrize("solver", SOLVERS)
def test_default_weights_k_below_maximum(solver):
    V = wall_case(rh_length=300.0)
    k_bis = bisection_k(V)
    cfg = FdqpConfig(solver=solver)
    r = ForceDistributionQP(cfg).solve(V, M, SDOT0)
    check_sums(r, V)
    print(f"\n{solver}: default weights give k = {r.k:.3f} 1/s = {r.k / k_bis:.3f} k_max")
    assert r.k <= k_bis * (1 + 1e-6)
    floor = 1.0 - cfg.k_slack if solver == "two_stage" else 0.6
    assert r.k >= floor * k_bis * (1 - 1e-6)
    # Balancing moves braking from the strong left hand to the weak right hand.
    r0 = ForceDistributionQP(FdqpConfig(solver=solver, w_momentum_balance=0.0)).solve(V, M, SDOT0)
    assert np.linalg.norm(r.f_a["lh"] - r.f_a["rh"]) < np.linalg.norm(r0.f_a["lh"] - r0.f_a["rh"])


@pytest.mark.parametrize("solver", SOLVERS)
def test_cost_is_scaled_eq28(solver):
    V = wall_case(rh_length=300.0)
    qp = ForceDistributionQP(FdqpConfig(solver=solver))
    r = qp.solve(V, M, SDOT0)
    cfg = qp.config
    alphas = np.concatenate([np.concatenate(list(d.values())) for d in (r.alpha_g, r.alpha_a)])
    expected = (
        cfg.w_gravity_balance * np.sum((r.f_g["rf"] - r.f_g["lf"]) ** 2) / (M * 9.81) ** 2
        + cfg.w_momentum_balance
        * np.sum((r.f_a["rh"] - r.f_a["lh"]) ** 2)
        / (cfg.k_ref * M * np.linalg.norm(SDOT0)) ** 2
        - cfg.w_k * r.k / cfg.k_ref
        + cfg.w_alpha * np.sum(alphas**2)
    )
    (cost,) = qp.program.GetAllCosts()
    x = np.zeros(qp.program.num_vars())
    n = (len(x) - 7) // 2  # x = [alpha_g, alpha_a, k, d_g, d_a]
    for c, o in zip(r.limbs, np.cumsum([0] + [qp.capacity[c] for c in r.limbs])[:-1], strict=True):
        x[o : o + len(r.alpha_g[c])] = r.alpha_g[c]
        x[n + o : n + o + len(r.alpha_a[c])] = r.alpha_a[c]
    x[2 * n] = r.k
    x[2 * n + 1 : 2 * n + 4] = (r.f_g["rf"] - r.f_g["lf"]) / (M * 9.81)
    x[2 * n + 4 :] = (r.f_a["rh"] - r.f_a["lh"]) / (cfg.k_ref * M * np.linalg.norm(SDOT0))
    assert cost.evaluator().Eval(x)[0] == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_closed_form_k_and_cap():
    V = segment_case(757.0)
    k_exact = 2 * 757.0 / (M * SDOT0[0])  # only the hands push along -x
    for solver in SOLVERS:
        r = ForceDistributionQP(FdqpConfig(solver=solver)).solve(V, M, SDOT0)
        check_sums(r, V)
        assert r.k == pytest.approx(k_exact, rel=1e-6)
        assert np.allclose(r.sdot0_c["lh"], [0.5, 0.0, 0.0], atol=1e-6)
        assert r.f_g["lf"][2] == pytest.approx(M * 9.81 / 2, rel=1e-6)  # gravity balance
    assert max_absorbable_k(V, M, SDOT0) == pytest.approx(k_exact, rel=1e-9)
    r = ForceDistributionQP(FdqpConfig(k_max=20.0)).solve(V, M, SDOT0)
    assert r.k == pytest.approx(20.0, rel=1e-6) and r.k_capped
    check_sums(r, V)


def floor_case():
    """A fall on all fours: every limb pushes on the floor, hands weaker than feet."""
    feet, hands = (pyramid_box((0, 0, 1), 0.7, fn, ft) for fn, ft in ((3100, 150), (600, 100)))
    return {"lf": feet, "rf": feet @ MIRROR_Y, "lh": hands, "rh": hands @ MIRROR_Y}


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize(
    "subset", [("lf", "rf"), ("lh", "rh"), ("rf",), ("lh",), ("lh", "lf", "rf"), ("rh", "lf")]
)
def test_contact_subsets(solver, subset):
    # On the wall case the feet alone cannot brake (k = 0, see the k_zero test) and the
    # hands alone cannot hold the weight: the floor case serves every subset.
    sdot0 = np.array([0.3, 0.1, -1.0])
    V = {c: v for c, v in floor_case().items() if c in subset}
    r = ForceDistributionQP(FdqpConfig(solver=solver)).solve(V, M, sdot0)
    assert r.limbs == tuple(c for c in ("lh", "rh", "lf", "rf") if c in subset)
    check_sums(r, V, sdot0)
    k_bis = bisection_k(V, sdot0)
    assert k_bis > 1.0
    assert (1 - 0.05 - 1e-6) * k_bis <= r.k <= k_bis * (1 + 1e-6)
    for c in r.limbs:
        assert in_hull(np.array([r.f_g[c], r.f_a[c], r.f_g[c] + r.f_a[c]]), V[c])


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("speed", [0.0, 1e-5])
def test_zero_impact_velocity(solver, speed):
    sdot0 = speed * SDOT0 / np.linalg.norm(SDOT0)
    cfg = FdqpConfig(solver=solver)
    V = wall_case()
    r = ForceDistributionQP(cfg).solve(V, M, sdot0)
    assert r.degenerate and r.degenerate_reason == "low_speed" and r.k_capped
    assert r.k == pytest.approx(cfg.k_max, rel=1e-6)
    check_sums(r, V, sdot0)
    assert all(np.all(np.isfinite(s)) for s in r.sdot0_c.values())
    assert max_absorbable_k(wall_case(), M, sdot0, k_max=cfg.k_max) == pytest.approx(cfg.k_max)


@pytest.mark.parametrize("solver", SOLVERS)
def test_no_limb_can_brake_gives_k_zero_and_even_split(solver):
    away = np.array([-1.0, 0.0, 0.0])  # moving away from the wall; hands push only, feet up
    V = segment_case()
    r = ForceDistributionQP(FdqpConfig(solver=solver)).solve(V, M, away)
    assert r.k == 0.0 and r.degenerate and r.degenerate_reason == "k_zero"
    for c in r.limbs:
        assert np.allclose(r.sdot0_c[c], away / 4) and np.allclose(r.f_a[c], 0.0)
    check_sums(r, V, away)
    assert max_absorbable_k(segment_case(), M, away) == pytest.approx(0.0, abs=1e-9)
    # Eq. 22/23 separate gravity from braking: a foot's braking share is itself a friction
    # pyramid point, |f_x| <= 0.7 f_z, which -k M sdot0 = k M (-1, 0, 0.3) never is.
    feet = {c: v for c, v in wall_case().items() if c in ("lf", "rf")}
    r = ForceDistributionQP(FdqpConfig(solver=solver)).solve(feet, M, SDOT0)
    assert r.k == 0.0 and r.degenerate_reason == "k_zero"
    check_sums(r, feet)


def wedge_case(mu):
    """Feet on the floor and hands on a wall at +x, friction pyramids of ``mu``, capped far
    beyond the gravity load (friction, not the caps, binds)."""
    foot = pyramid_box((0, 0, 1), mu, 3000.0, 3000.0 * mu)
    hand = pyramid_box((-1, 0, 0), mu, 3000.0, 3000.0 * mu)
    return {"lf": foot, "rf": foot.copy(), "lh": hand, "rh": hand.copy()}


@pytest.mark.parametrize("mu", [0.4, 0.7, 0.95, 1.05, 1.5])
def test_velocity_along_the_wall_is_braked_only_if_mu_squared_exceeds_one(mu):
    """Eq. 23 asks a braking force along -sdot0. Along the wall (y) that force has no
    normal component, so a floor reaction (f_x, f_y, f_z) plus a wall one (-n, f_y', f_z')
    must cancel in x and z: n = f_x <= mu f_z and f_z = -f_z' <= mu n, so f_z <= mu^2 f_z:
    zero unless mu^2 >= 1, and with no normal force no friction (the wedge, or ladder,
    bound).
    What it does in the randomised falls: fallctl.maths.fdqp.distribution's docstring."""
    V = wedge_case(mu)
    along = np.array([0.0, 0.5, 0.0])
    r = ForceDistributionQP().solve_hrep(halfspaces(V), M, along)
    assert r.success
    if mu < 1.0:
        assert r.k_lp == pytest.approx(0.0, abs=1e-7) and r.degenerate_reason == "k_zero"
        assert not lp_feasible(V, 1e-3, along)
        # With each limb's total force in P_c the gravity load's normal force carries
        # friction, and the bound is gone.
        joint = ForceDistributionQP(FdqpConfig(capacity="joint"))
        r_joint = joint.solve_hrep(halfspaces(V), M, along)
        assert r_joint.k_lp > 1.0
        k_joint = min(lp_joint_k(V, along), FdqpConfig().k_max)
        assert r_joint.k_lp == pytest.approx(k_joint, rel=1e-6)
    else:
        k_ref = bisection_k(V, along)  # large: the caps are far away
        assert k_ref > 1.0 and max_absorbable_k(V, M, along) == pytest.approx(k_ref, rel=1e-6)
        assert r.k_lp == pytest.approx(min(k_ref, FdqpConfig().k_max), rel=1e-6)
    check_sums(r, V, along)


@pytest.mark.parametrize("solver", SOLVERS)
def test_infeasible_gravity_names_eq22_and_residual(solver):
    V = {c: pyramid_box((0, 0, 1), 0.7, 100.0, 150.0) for c in ("lf", "rf")}  # 200 N < M g
    qp = ForceDistributionQP(FdqpConfig(solver=solver))
    for r in (qp.solve(V, M, SDOT0), qp.solve_hrep(halfspaces(V), M, SDOT0)):
        # A failed solve is a result, not an exception (as the LMPC and the WBQP).
        assert not r.success and r.status == "infeasible_gravity" and "eq. 22" in r.reason
        assert not r.g_c and not r.f_g
        err = r.diagnosis
        assert np.allclose(err.residual, [0.0, 0.0, M * 9.81 - 200.0], atol=1e-3)
        assert np.allclose(err.closest + err.residual, -M * G)
        assert err.program is not None and err.result is not None and not err.result.is_success()
        assert "lf" in str(err) and "182.6" in str(err)
        with pytest.raises(GravitySupportInfeasibleError, match=r"eq\. 22"):
            r.raise_for_failure()
    with pytest.raises(GravitySupportInfeasibleError):
        max_absorbable_k(V, M, SDOT0)
    r = ForceDistributionQP().solve({}, M, SDOT0)
    assert not r.success and np.allclose(r.diagnosis.residual, -M * G)


HREP_CASES = {
    "wall": (wall_case(), SDOT0),
    "wall_splayed": (wall_case(arm_y=0.3), SDOT0),
    "wall_weak_arm": (wall_case(rh_length=300.0), SDOT0),
    "floor": (floor_case(), np.array([0.3, 0.1, -1.0])),
    "away": (wall_case(), -SDOT0),
}


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("case", sorted(HREP_CASES))
def test_hrep_form_matches_vertex_form(solver, case):
    """Eq. 22-27 over facets (f in lambda P_c) and over vertex weights give one answer."""
    V, sdot0 = HREP_CASES[case]
    qp = ForceDistributionQP(FdqpConfig(solver=solver))
    rv, rh = qp.solve(V, M, sdot0), qp.solve_hrep(halfspaces(V), M, sdot0)
    assert rv.success and rh.success and rh.form == "hrep"
    assert all(a.shape == (0,) for a in rh.alpha_g.values())
    check_sums(rh, V, sdot0)
    # The one-stage QP trades k against the regulariser, which differs between the forms
    # (w_alpha |alpha|^2 against w_alpha (lambda^2 + mu^2)): k moves by ~4e-5 relative.
    assert rh.k == pytest.approx(rv.k, rel=1e-5 if solver == "two_stage" else 1e-4, abs=1e-6)
    if solver == "two_stage":
        assert rh.k_lp == pytest.approx(rv.k_lp, rel=1e-6, abs=1e-6)
    for c in rh.limbs:
        # f_g and f_a are in lambda P_c and mu P_c (scipy's hull), so their sum is in P_c.
        assert in_hull(np.array([rh.f_g[c], rh.f_a[c], rh.f_g[c] + rh.f_a[c]]), V[c])
        assert rh.lambda_c[c] + rh.mu_c[c] <= 1 + 1e-6
    # Eq. 28's balance terms reach the same optimum in both forms.
    s_a = 10.0 * M * np.linalg.norm(sdot0)
    for pair, f, scale in ((("rf", "lf"), "f_g", M * 9.81), (("rh", "lh"), "f_a", s_a)):
        bal_h, bal_v = (
            np.sum((getattr(r, f)[pair[0]] - getattr(r, f)[pair[1]]) ** 2) for r in (rh, rv)
        )
        tol = 1e-6 if solver == "two_stage" else 1e-3
        assert bal_h / scale**2 == pytest.approx(bal_v / scale**2, rel=tol, abs=1e-6)
    if case in ("wall", "wall_splayed"):
        # Here eq. 22-28 fix every share (symmetry and the hands' full braking capacity);
        # elsewhere (k = 0 moving away, the floor's hands or a weak arm) shares along
        # eq. 28's flat directions are set by the regulariser and differ between forms.
        for c in rh.limbs:
            assert np.allclose(rh.f_g[c], rv.f_g[c], atol=1e-4 * M * 9.81), c
            assert np.allclose(rh.f_a[c], rv.f_a[c], atol=1e-4 * rv.k * M), c


def lp_joint_k(vertices, sdot0):
    """Largest k with each limb's total force in its hull (scipy linprog, HiGHS): max k s.t.
    sum_c sum_i beta_c,i v_c,i = -M g - k M sdot0, sum_i beta_c,i <= 1, beta >= 0."""
    limbs = list(vertices)
    V = np.hstack([vertices[c].T for c in limbs])
    n = V.shape[1]
    A_eq = np.hstack([V, (M * np.asarray(sdot0))[:, None]])  # V beta + k M sdot0 = -M g
    A_ub, o = np.zeros((len(limbs), n + 1)), 0
    for j, c in enumerate(limbs):
        A_ub[j, o : o + len(vertices[c])] = 1.0
        o += len(vertices[c])
    cost = np.zeros(n + 1)
    cost[-1] = -1.0
    res = linprog(cost, A_ub, np.ones(len(limbs)), A_eq, -M * G, method="highs")
    assert res.status == 0
    return res.x[-1]


@pytest.mark.parametrize("case", sorted(HREP_CASES))
def test_joint_capacity_k_is_the_lp_maximum_over_total_forces(case):
    """capacity = joint: each limb's total force f_g,c + f_a,c in P_c, not each share in a
    scaled copy (eq. 24). Its max-k LP equals an independent LP over vertex weights of the
    totals, is never below the split form's, and every total lies in its hull."""
    V, sdot0 = HREP_CASES[case]
    joint = ForceDistributionQP(FdqpConfig(capacity="joint")).solve_hrep(halfspaces(V), M, sdot0)
    split = ForceDistributionQP().solve_hrep(halfspaces(V), M, sdot0)
    assert joint.success and split.success
    k_ref = lp_joint_k(V, sdot0)
    assert joint.k_lp == pytest.approx(k_ref, rel=1e-6, abs=1e-6)
    assert joint.k_lp >= split.k_lp * (1 - 1e-9)
    check_sums(joint, V, sdot0)
    for c in joint.limbs:
        assert in_hull(joint.f_g[c] + joint.f_a[c], V[c])
        assert np.isnan(joint.lambda_c[c]) and np.isnan(joint.mu_c[c])  # no split reported


def test_joint_capacity_lets_feet_brake_with_the_friction_of_their_gravity_load():
    """Feet alone, CoM toward +x and down: in the split form no foot's braking share fits a
    friction pyramid (k = 0); with the total force in P_c the feet brake until their
    150 N lateral caps bind: k M |sdot0_x| = 2 x 150 N, k = 300 / 39 1/s (the 0.7 friction
    of the gravity load would allow 0.7 |g| / (1 - 0.7 x 0.3) = 8.69 1/s)."""
    feet = {c: v for c, v in wall_case().items() if c in ("lf", "rf")}
    r = ForceDistributionQP(FdqpConfig(capacity="joint")).solve_hrep(halfspaces(feet), M, SDOT0)
    assert r.success and r.k_lp == pytest.approx(300.0 / M, rel=1e-6)
    assert r.k == pytest.approx(r.k_lp, rel=0.05)  # the balance QP gives up at most k_slack
    check_sums(r, feet)
    for c in r.limbs:
        total = r.f_g[c] + r.f_a[c]
        assert total[0] < 0.0 and abs(total[0]) <= 0.7 * total[2] + 1e-6  # friction holds
    with pytest.raises(ScenarioError, match="capacity"):
        ForceDistributionQP(FdqpConfig(capacity="joint")).solve(feet, M, SDOT0)
    with pytest.raises(ScenarioError, match="capacity"):
        FdqpConfig(capacity="shared")


def test_solvers_agree():
    for V in (wall_case(), wall_case(arm_y=0.3), segment_case()):
        a, b = (ForceDistributionQP(FdqpConfig(solver=s)).solve(V, M, SDOT0) for s in SOLVERS)
        assert a.k == pytest.approx(b.k, rel=1e-5)
        for c in a.limbs:
            assert np.allclose(a.g_c[c], b.g_c[c], atol=1e-5 * 9.81)
            assert np.allclose(a.sdot0_c[c], b.sdot0_c[c], atol=1e-5)


def assert_same(r, fresh):
    assert r.limbs == fresh.limbs and r.k == pytest.approx(fresh.k, rel=1e-6)
    for c in r.limbs:
        assert np.allclose(r.f_g[c], fresh.f_g[c], atol=1e-5)
        assert np.allclose(r.f_a[c], fresh.f_a[c], atol=1e-5)
        assert r.alpha_g[c].shape == (len(fresh.alpha_g[c]),)


@pytest.mark.parametrize("solver", SOLVERS)
def test_in_place_update_matches_fresh_programs(solver):
    cfg = FdqpConfig(solver=solver)
    qp = ForceDistributionQP(cfg)
    A = wall_case()
    rng = np.random.default_rng(0)
    B = {c: v[rng.permutation(len(v))[: len(v) - 2]] for c, v in wall_case(300.0, 0.2).items()}
    big = pyramid_box(frame((0.1, 0.0, 1.0))[0], 0.5, 2500.0, 80.0)
    C = dict(A, lf=np.vstack([big, 0.5 * big]))  # more vertices than its slots: rebuild
    for case, sdot0, builds in ((A, SDOT0, 1), (B, 0.5 * SDOT0, 1), (A, SDOT0, 1), (C, SDOT0, 2)):
        r = qp.solve(case, M, sdot0)
        assert qp.n_builds == builds
        assert_same(r, ForceDistributionQP(cfg).solve(case, M, sdot0))
    assert qp.capacity["lf"] >= len(C["lf"])
    feet = {c: A[c] for c in ("lf", "rf")}
    assert_same(qp.solve(feet, M, SDOT0), ForceDistributionQP(cfg).solve(feet, M, SDOT0))
    assert qp.n_builds == 3
    # Back to the four limbs (a hand landing again): their programs were kept.
    for case in (A, feet, A):
        assert_same(qp.solve(case, M, SDOT0), ForceDistributionQP(cfg).solve(case, M, SDOT0))
    assert qp.n_builds == 3


def test_input_and_config_errors():
    with pytest.raises(ModelError, match="unknown limb"):
        ForceDistributionQP().solve({"head": np.eye(3)}, M, SDOT0)
    with pytest.raises(ModelError, match="mass"):
        ForceDistributionQP().solve(wall_case(), -1.0, SDOT0)
    with pytest.raises(NonFiniteInputError, match="lh"):
        ForceDistributionQP().solve(dict(wall_case(), lh=np.full((2, 3), np.nan)), M, SDOT0)
    with pytest.raises(ScenarioError):
        FdqpConfig(solver="osqp")
    with pytest.raises(ScenarioError):
        FdqpConfig(gravity_pair=("rf", "rf"))
    r = ForceDistributionQP().solve(wall_case(), M, SDOT0)
    with pytest.raises(ValueError):
        r.g_c["lf"][0] = 1.0  # results are read-only


@pytest.mark.parametrize("capacity", ["split", "joint"])
@pytest.mark.parametrize("with_moments", [False, True])
def test_hrep_programs_hand_daqp_their_own_qp_to_the_bit(capacity, with_moments):
    """DAQP solves each H-form program's matrices as written, not a read-back: the same."""
    qp = ForceDistributionQP(FdqpConfig(capacity=capacity))
    for case in sorted(HREP_CASES):
        V, sdot0 = HREP_CASES[case]
        extra = {}
        if with_moments:
            points = {c: np.array([0.4 if c.endswith("h") else 0.0, 0.0, -0.5]) for c in V}
            extra = dict(contact_points=points, com=np.zeros(3), L0=np.array([0.0, 1.0, 0.0]))
        qp.solve_hrep(halfspaces(V), M, sdot0, **extra)
        programs = [p for form in qp._forms.values() for p in form[2:4] if p is not None]
        assert programs and all(p.matrices is not None for p in programs)
        for program in programs:
            read = program_matrices(program.prog)
            for field in ("Q", "b", "x_lower", "x_upper", "A", "lower", "upper"):
                np.testing.assert_array_equal(
                    getattr(program.matrices, field), getattr(read, field), f"{case} {field}"
                )
