"""Euler's equation beyond the paper: the FDQP's moments, the plan's L, the WBQP's L task."""

import numpy as np
import pytest

from fallctl.config import load_scenario
from fallctl.errors import CampaignError, ScenarioError
from fallctl.maths.fdqp.distribution import FdqpConfig, ForceDistributionQP
from fallctl.maths.lmpc.recombine import recombine
from fallctl.maths.planner import nearest_surfaces
from fallctl.maths.wbqp.config import WbqpConfig
from fallctl.maths.wbqp.steps import acceleration_tasks
from fallctl.maths.wbqp.terms import Tasks
from fallctl.model.spec import LIMB_NAMES
from fallctl.model.world import GRAVITY_W

M = 40.0


def _box(half_widths, center):
    """A box polytope {f : |f - center| <= half_widths} as (G, h), and its 8 vertices."""
    G = np.vstack([np.eye(3), -np.eye(3)])
    c, w = np.asarray(center, float), np.asarray(half_widths, float)
    h = np.concatenate([c + w, w - c])
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    return (G, h), c + signs * w


@pytest.fixture(scope="module")
def impact_case(wall_impact):
    """The planner's polytopes and moment data at the paper's wall impact."""
    from fallctl.maths.planner import ReducedModelPlanner

    robot, snap, surfaces = wall_impact
    planner = ReducedModelPlanner(robot)
    step = planner.new_step(snap, LIMB_NAMES)
    planner.polytopes(snap, LIMB_NAMES, nearest_surfaces(snap, surfaces), 0.7, step)
    points = {c: snap.p_ee[c] for c in step.polytopes}
    return planner.mass, snap, step.polytopes, dict(contact_points=points, com=snap.com, L0=snap.L)


def _moments(d, points, com, L0):
    """Independent sums about the CoM of the returned forces [N m]."""
    g = sum(np.cross(points[c] - com, d.f_g[c]) for c in d.limbs)
    a = sum(np.cross(points[c] - com, d.f_a[c]) for c in d.limbs) + d.k * np.asarray(L0)
    return g, a


def test_hard_moments_hold_at_the_impact_and_the_forms_agree(impact_case):
    """At the wall impact eq. 22'-23' are feasible: both forms impose them exactly (sums of
    r_c x f computed here from the forces), find the same k, below the Newton-only k, and
    the same gravity shares (eq. 28's flat directions are fixed by the moment rows)."""
    mass, snap, polys, moments = impact_case
    qp = ForceDistributionQP()
    sdot0 = snap.com_velocity
    h = qp.solve_hrep({c: (p.G_c, p.h_c) for c, p in polys.items()}, mass, sdot0, **moments)
    v = qp.solve({c: p.vertices for c, p in polys.items()}, mass, sdot0, **moments)
    plain = qp.solve_hrep({c: (p.G_c, p.h_c) for c, p in polys.items()}, mass, sdot0)
    assert h.success and v.success and plain.success
    assert h.moments == v.moments == "hard" and plain.moments == "off"
    assert 0 < h.k < plain.k
    Mg = mass * np.linalg.norm(GRAVITY_W)
    for d in (h, v):
        res_g, res_a = _moments(d, moments["contact_points"], snap.com, snap.L)
        assert np.abs(res_g).max() < 1e-6 * Mg
        assert np.abs(res_a).max() < 1e-6 * Mg
        np.testing.assert_allclose(d.moment_residual_g, res_g, atol=1e-9 * Mg)
        # Newton still holds: eq. 22-23.
        np.testing.assert_allclose(sum(d.f_g.values()), -mass * GRAVITY_W, atol=1e-6 * Mg)
    np.testing.assert_allclose(h.k, v.k, rtol=1e-4)
    for c in h.limbs:
        np.testing.assert_allclose(h.f_g[c], v.f_g[c], atol=1e-3 * Mg)


def test_infeasible_moments_become_a_cost_and_the_residual_is_reported():
    """One limb below and behind the CoM cannot hold the robot up with no moment about it
    (its force would have to point along r, which is not vertical): soft mode, and the
    reported residual is r x f_g of the returned force."""
    (G, h), V = _box([300.0, 300.0, 600.0], [0.0, 0.0, 500.0])
    r = np.array([0.3, 0.0, -0.9])
    moments = dict(contact_points={"rf": r}, com=np.zeros(3), L0=np.zeros(3))
    sdot0 = np.array([0.5, 0.0, 0.0])
    for d in (
        ForceDistributionQP().solve_hrep({"rf": (G, h)}, M, sdot0, **moments),
        ForceDistributionQP().solve({"rf": V}, M, sdot0, **moments),
    ):
        assert d.success and d.moments == "soft"
        np.testing.assert_allclose(d.f_g["rf"], -M * GRAVITY_W, atol=1e-5)
        np.testing.assert_allclose(d.moment_residual_g, np.cross(r, d.f_g["rf"]), atol=1e-9)
        assert np.linalg.norm(d.moment_residual_g) > 100.0


@pytest.mark.parametrize("form", ["hrep", "vertex"])
def test_a_mirror_symmetric_fall_keeps_mirrored_shares(form):
    """Limbs mirrored in y = 0 with mirrored polytopes, sdot0 and L0 = (0, Ly, 0) (a
    pseudo-vector: mirror-invariant): the right and left shares are mirror images, their
    y-components opposite and x, z equal; the y sum of the gravity shares is 0."""
    points = {
        "rh": [0.45, -0.25, 0.35],
        "lh": [0.45, 0.25, 0.35],
        "rf": [-0.05, -0.1, -0.8],
        "lf": [-0.05, 0.1, -0.8],
    }
    data, verts = {}, {}
    for c, p in points.items():
        hand = c.endswith("h")
        center = [-150.0, 40.0 if p[1] > 0 else -40.0, 50.0] if hand else [0.0, 0.0, 250.0]
        data[c], verts[c] = _box([200.0, 60.0, 150.0] if hand else [80.0, 60.0, 250.0], center)
    moments = dict(
        contact_points={c: np.array(p) for c, p in points.items()},
        com=np.zeros(3),
        L0=np.array([0.0, 1.2, 0.0]),
    )
    sdot0 = np.array([0.8, 0.0, -0.2])
    qp = ForceDistributionQP(FdqpConfig(gravity_pair=("rf", "lf"), momentum_pair=("rh", "lh")))
    d = (
        qp.solve_hrep(data, M, sdot0, **moments)
        if form == "hrep"
        else qp.solve(verts, M, sdot0, **moments)
    )
    assert d.success and d.moments == "hard" and d.k > 0
    mirror = np.array([1.0, -1.0, 1.0])
    for right, left in (("rh", "lh"), ("rf", "lf")):
        for shares in (d.g_c, d.sdot0_c):
            np.testing.assert_allclose(shares[left], mirror * shares[right], atol=1e-5)
    assert abs(sum(g[1] for g in d.g_c.values())) < 1e-9


def test_recombined_L_follows_euler_by_fine_integration():
    """The plan's L (exact per step) against a 2000-substep integration of
    dL/dt = sum_c (p_c - s(t)) x u_c on the same piecewise-constant forces."""
    rng = np.random.default_rng(3)
    N, T = 6, 0.015
    forces = [rng.normal(0, 200, (N, 3)) + [0, 0, 200] for _ in range(2)]
    points = [np.array([0.4, -0.2, 0.3]), np.array([0.0, 0.1, -0.8])]
    L0 = np.array([0.1, 1.2, -0.3])
    s0, sdot0 = np.array([0.0, 0.0, 0.7]), np.array([0.9, 0.1, -0.2])
    traj = recombine(s0, sdot0, forces, M, T, L0=L0, contact_points=points)
    L, fine = L0.copy(), 2000
    for k in range(N):
        for i in range(fine):
            s, _, _ = traj.sample(k * T + (i + 0.5) * T / fine)
            L = L + (T / fine) * sum(
                np.cross(p - s, U[k]) for p, U in zip(points, forces, strict=True)
            )
        np.testing.assert_allclose(traj.L[k + 1], L, atol=1e-7)
    assert traj.Ldot.shape == (N, 3)


def test_the_L_task_drives_L_rate_to_its_target():
    """acceleration_tasks with only the L task (and a tiny regulariser) on a 4-dof case:
    the minimiser qddot = W^-1 r meets A_L qddot + Adot_L v = kd (L_ref - L)."""
    cfg = WbqpConfig(w_qddot=1e-9, w_angular_momentum=1.0, angular_momentum_kd=8.0)
    A_L = np.array([[2.0, 0.0, 0.5, 0.1], [0.0, 3.0, 0.0, 0.2], [0.1, 0.0, 1.0, 0.0]])
    L, Adot_L_v, L_ref = np.array([0.2, -1.0, 0.4]), np.array([0.5, 0.0, -0.3]), np.zeros(3)
    com = (np.zeros(3), np.zeros(3), np.zeros((3, 4)), np.zeros(3), L, A_L, Adot_L_v)
    tasks = Tasks(L_ref=L_ref)
    W, r = acceleration_tasks(cfg, tasks, 4, np.arange(4), None, None, [], com)
    qddot = np.linalg.solve(W, r)
    np.testing.assert_allclose(A_L @ qddot + Adot_L_v, 8.0 * (L_ref - L), atol=1e-6)


def test_adot_L_v_matches_a_finite_difference_of_A_L(pd_fall):
    """The snapshot's Adot_L v (from the bias term) against (A_L(q + h qdot) -
    A_L(q - h qdot)) v / 2h on the plant, at the fastest joint motion of the 0.2 s after
    the impact."""
    from fallctl.diagrams.wall_fall import MakeFallDiagram
    from fallctl.plant.dynamics import PlantDynamics

    fall = MakeFallDiagram(load_scenario(), "pd")
    plant = fall.scene.plant
    dynamics = PlantDynamics(plant, fall.scene.robot)
    t, x = pd_fall.logs["state"]
    n_q = plant.num_positions()
    t_impact = pd_fall.summary["impact_time_s"]
    window = np.flatnonzero((t > t_impact) & (t < t_impact + 0.2))
    k = int(window[np.argmax(np.abs(x[window, n_q:]).max(axis=1))])
    q, v = x[k, :n_q], x[k, n_q:]
    snap = dynamics.snapshot(q, v)
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    qdot = plant.MapVelocityToQDot(ctx, v)
    h = 1e-6
    A = [dynamics.snapshot(q + sign * h * qdot, v).A_L for sign in (1.0, -1.0)]
    fd = (A[0] - A[1]) @ v / (2 * h)
    assert np.linalg.norm(fd) > 0.1
    np.testing.assert_allclose(snap.Adot_L_v, fd, atol=1e-5 * np.linalg.norm(fd) + 1e-6)


def test_the_switch_is_one_key_and_its_errors_name_it():
    on = load_scenario(text="planner: {angular_momentum: true}")
    assert on.planner_config().angular_momentum and on.controller_config().angular_momentum
    default = load_scenario()  # the paper's method
    assert not default.planner_config().angular_momentum
    assert not default.controller_config().angular_momentum
    off = load_scenario(text="planner: {angular_momentum: false}")
    assert not off.planner_config().angular_momentum
    assert not off.controller_config().angular_momentum
    with pytest.raises(ScenarioError, match="planner.angular_momentum"):
        load_scenario(text="planner: {angular_momentum: 1}")
    with pytest.raises(ScenarioError, match="controller.angular_momentum"):
        load_scenario(text="controller: {angular_momentum: true}")


def test_variants_cross_the_controllers_and_errors_name_the_key():
    from fallctl.app.campaign_spec import parse_campaign_spec
    from fallctl.app.variants import parse_variant_args

    spec = parse_campaign_spec(
        {
            "name": "v",
            "base": "wall_fall",
            "controllers": ["pd", "adaptive-mpc"],
            "samples": 2,
            "variants": {"paper": {}, "L": {"planner.angular_momentum": True}},
        }
    )
    assert spec.arms == ["pd@paper", "pd@L", "adaptive-mpc@paper", "adaptive-mpc@L"]
    with pytest.raises(CampaignError, match="variants.L.*planner.angular_momentum"):
        parse_campaign_spec(
            {
                "name": "v",
                "base": "wall_fall",
                "controllers": ["pd"],
                "samples": 2,
                "variants": {"L": {"planner.angular_momentum": "yes"}},
            }
        )
    with pytest.raises(CampaignError, match="planner.angular_momentm"):
        parse_variant_args(["L={planner.angular_momentm: true}"], load_scenario())
