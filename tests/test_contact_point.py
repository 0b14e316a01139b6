"""The point each limb plans with (fallctl.maths.contact_point), on real plant states.

The states are the paper's wall fall on each robot: the predicted impact, where both
feet pivot on their toes, and the first millisecond at which a palm touches the wall
(corner first on the HRP-4 class, edge first on the G1). The contact-aware polytope is
checked against an LP typed from its definition (eq. 7-8, 10, 12) with the point's
Jacobian taken from the plant, not from the snapshot's corners.
"""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.solvers import MathematicalProgram, Solve

from fallctl.config import load_scenario
from fallctl.diagrams.stepping import plant_snapshot, simulate_fall
from fallctl.diagrams.wall_fall import MakeFallDiagram
from fallctl.errors import ScenarioError
from fallctl.maths.contact_point import (
    touching_contact_point,
    touching_corners,
)
from fallctl.maths.planner import PlannerConfig, ReducedModelPlanner, nearest_surfaces
from fallctl.model.spec import HANDS, LIMB_NAMES

ROBOTS = ("hrp4_class", "g1")
FEET = tuple(c for c in LIMB_NAMES if c not in HANDS)


def _plant_contacts(fall, context) -> dict:
    """Per limb, the world points [m] where the plant applies a contact force now."""
    plant, inspector = fall.scene.plant, fall.scene.scene_graph.model_inspector()
    limb_of = {g: c for c in LIMB_NAMES for g in fall.scene.robot.spec.limb(c).contact_geometries}
    results = plant.get_contact_results_output_port().Eval(plant.GetMyContextFromRoot(context))
    points = {c: [] for c in LIMB_NAMES}
    for i in range(results.num_point_pair_contacts()):
        info = results.point_pair_contact_info(i)
        for gid in (info.point_pair().id_A, info.point_pair().id_B):
            limb = limb_of.get(inspector.GetName(gid).split("::")[-1])
            if limb is not None:
                points[limb].append(np.array(info.contact_point()))
    return points


def _state(fall, context):
    monitor = fall.diagram.GetSubsystemByName("contact_monitor")
    sub = monitor.GetMyContextFromRoot(context)
    return SimpleNamespace(
        snap=plant_snapshot(fall, context),
        corner_touch=monitor.GetOutputPort("contact.corner_touch").Eval(sub).copy(),
        limb_touch=monitor.GetOutputPort("contact.limb_touch").Eval(sub).copy(),
        contacts=_plant_contacts(fall, context),
    )


@pytest.fixture(scope="module", params=ROBOTS)
def wall_fall(request):
    """The paper's fall on a robot: its diagram, the impact state and the first hand touch."""
    fall = MakeFallDiagram(load_scenario(robot=request.param), "adaptive-mpc")
    run = simulate_fall(fall, 1.0, 0.005, until_impact=True)
    assert run.impact_found
    impact = _state(fall, run.context)
    t_end, touch = run.time_s + 0.1, None
    while touch is None and run.time_s < t_end:
        run.simulator.AdvanceTo(run.time_s + 0.001)
        state = _state(fall, run.context)
        if state.limb_touch[[LIMB_NAMES.index(h) for h in HANDS]].max() > 0.5:
            touch = state
    assert touch is not None, "no hand touched the wall within 0.1 s of the impact"
    surfaces = nearest_surfaces(impact.snap, fall.scene.surfaces)
    return SimpleNamespace(fall=fall, impact=impact, touch=touch, surfaces=surfaces)


def _point_in_contact_frame(fall, limb: str, corners) -> np.ndarray:
    """(3,) [m] The mean of ``corners`` of the robot file's patch, in the contact frame."""
    return fall.scene.robot.spec.limb(limb).patch_corners()[list(corners)].mean(axis=0)


def lp_support(fall, snap, limb: str, p_E, mu: float, E, direction) -> float:
    """max u.F over eq. 7-8, 10 and 12 at the point p_E of the limb's contact frame.

    Typed from the polytope's definition with the plant's own terms, independent of the
    force map: H_c qdd_c + c_c = J_c^T F + tau, J_c qdd_c + Jdot v = 0, |tau| <= the
    actuators' effort limits, E^T F in the friction pyramid.
    """
    plant = fall.scene.plant
    spec = fall.scene.robot.spec.limb(limb)
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, snap.q)
    plant.SetVelocities(ctx, snap.v)
    joints = [plant.GetJointByName(name) for name in spec.joints]
    idx = np.array([j.velocity_start() for j in joints])
    effort = {
        plant.get_joint_actuator(a).joint().name(): a for a in plant.GetJointActuatorIndices()
    }
    tau_max = np.array([plant.get_joint_actuator(effort[j.name()]).effort_limit() for j in joints])
    frame, W = plant.GetFrameByName(spec.ee_frame), plant.world_frame()
    V = JacobianWrtVariable.kV
    J = plant.CalcJacobianTranslationalVelocity(ctx, V, frame, p_E, W, W)[:, idx]
    Jd = plant.CalcBiasTranslationalAcceleration(ctx, V, frame, p_E, W, W)[:, 0]
    H = plant.CalcMassMatrix(ctx)[np.ix_(idx, idx)]
    c = (plant.CalcBiasTerm(ctx) - plant.CalcGravityGeneralizedForces(ctx))[idx]
    n = len(idx)
    prog = MathematicalProgram()
    F, qdd, tau = (
        prog.NewContinuousVariables(k, name) for k, name in ((3, "F"), (n, "a"), (n, "t"))
    )
    prog.AddLinearEqualityConstraint(
        np.hstack((-J.T, H, -np.eye(n))), -c, np.concatenate((F, qdd, tau))
    )
    prog.AddLinearEqualityConstraint(J, -Jd, qdd)
    prog.AddBoundingBoxConstraint(-tau_max, tau_max, tau)
    t1, t2, normal = E.T
    for t in (t1, t2):
        prog.AddLinearConstraint((t - mu * normal)[None], [-np.inf], [0.0], F)
        prog.AddLinearConstraint((-t - mu * normal)[None], [-np.inf], [0.0], F)
    prog.AddLinearCost(-np.asarray(direction, float), F)
    result = Solve(prog)
    assert result.is_success(), f"{limb}: LP {result.get_solver_id().name()} failed"
    return float(np.asarray(direction) @ result.GetSolution(F))


def _directions(normal: np.ndarray) -> np.ndarray:
    """The normal, 6 directions around it and 2 tangents, unit vectors [-]."""
    t1 = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(normal, t1)
    out = [normal, t1, -t2]
    for a in np.linspace(0.0, 2 * np.pi, 6, endpoint=False):
        out.append(normal + 0.6 * (np.cos(a) * t1 + np.sin(a) * t2))
    return np.array([u / np.linalg.norm(u) for u in out])


def _check_polytope_against_lp(wall_fall, state, limb, point, mu):
    planner = ReducedModelPlanner(
        wall_fall.fall.scene.robot, PlannerConfig(contact_point="touching")
    )
    surface = wall_fall.surfaces[limb]
    _, poly = planner.limb_polytope(state.snap, limb, surface, mu)
    p_E = _point_in_contact_frame(wall_fall.fall, limb, point.corners)
    for u in _directions(surface.n):
        polytope = float(np.max(poly.vertices @ u))
        lp = lp_support(wall_fall.fall, state.snap, limb, p_E, mu, surface.E, u)
        assert polytope == pytest.approx(lp, rel=1e-5, abs=1e-3), (limb, u)
    return poly


def test_tipping_feet_plan_on_the_touching_toe_edge(wall_fall):
    """At the impact the feet pivot: the plan's point is the edge the plant touches with."""
    snap, mu = wall_fall.impact.snap, wall_fall.fall.scenario.contact.mu
    robot = wall_fall.fall.scene.robot
    nominal = ReducedModelPlanner(robot, PlannerConfig(contact_point="nominal"))
    for foot in FEET:
        surface = wall_fall.surfaces[foot]
        point = touching_contact_point(snap, foot, surface)
        assert point.kind == "edge"
        # The state tips: the patch centre is in the air, the chosen edge on the floor.
        assert surface.signed_distance(snap.p_ee[foot]) > 0.02
        assert abs(surface.signed_distance(point.p)) < 1e-3
        # The chosen corners are the ones whose corner spheres the plant has in contact.
        i = LIMB_NAMES.index(foot)
        touching = tuple(
            int(k) for k in np.flatnonzero(wall_fall.impact.corner_touch[4 * i : 4 * i + 4])
        )
        assert point.corners == touching
        poly = _check_polytope_against_lp(wall_fall, wall_fall.impact, foot, point, mu)
        # A foot braced on its toes resists less than a flat one (eq. 9's lever shrinks).
        _, flat = nominal.limb_polytope(snap, foot, surface, mu)
        assert np.max(poly.vertices @ surface.n) < 0.9 * np.max(flat.vertices @ surface.n)


def test_corner_first_hand_plans_at_the_corner_the_plant_touches(wall_fall):
    """At the first hand contact the palm touches with a corner (HRP-4 class: the next is
    9 mm off the wall) or an edge (G1), and the plant's contact is at a planned corner."""
    state, mu = wall_fall.touch, wall_fall.fall.scenario.contact.mu
    checked = 0
    for hand in HANDS:
        if state.limb_touch[LIMB_NAMES.index(hand)] < 0.5:
            continue
        surface = wall_fall.surfaces[hand]
        point = touching_contact_point(state.snap, hand, surface)
        assert point.kind in ("corner", "edge")
        contacts = np.array(state.contacts[hand])
        corners = state.snap.p_corners[hand]
        # Every plant contact point of the pad is nearest one of the chosen corners.
        for p in contacts:
            assert int(np.argmin(np.linalg.norm(corners - p, axis=1))) in point.corners
        _check_polytope_against_lp(wall_fall, state, hand, point, mu)
        checked += 1
    assert checked >= 1


def test_corner_average_is_the_plants_jacobian_at_the_point(wall_fall):
    """J and Jdot v of an edge midpoint, from two corners' rows, equal the plant's there."""
    snap = wall_fall.impact.snap
    plant = wall_fall.fall.scene.plant
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, snap.q)
    plant.SetVelocities(ctx, snap.v)
    for foot in FEET:
        point = touching_contact_point(snap, foot, wall_fall.surfaces[foot])
        p_E = _point_in_contact_frame(wall_fall.fall, foot, point.corners)
        frame = plant.GetFrameByName(wall_fall.fall.scene.robot.spec.limb(foot).ee_frame)
        V, W = JacobianWrtVariable.kV, plant.world_frame()
        J = plant.CalcJacobianTranslationalVelocity(ctx, V, frame, p_E, W, W)
        Jd = plant.CalcBiasTranslationalAcceleration(ctx, V, frame, p_E, W, W)[:, 0]
        X = frame.CalcPoseInWorld(ctx)
        np.testing.assert_allclose(point.J, J, atol=1e-12)
        np.testing.assert_allclose(point.Jdot_v, Jd, atol=1e-9 * max(1.0, np.abs(Jd).max()))
        np.testing.assert_allclose(point.p, X.multiply(p_E), atol=1e-12)


def test_flat_feet_plan_at_the_patch_centre(wall_fall):
    """Standing (t = 0) the soles are flat: the touching point is the paper's, bit for bit."""
    fall = wall_fall.fall
    context = fall.create_context()
    snap = plant_snapshot(fall, context)
    surfaces = nearest_surfaces(snap, fall.scene.surfaces)
    robot, mu = fall.scene.robot, fall.scenario.contact.mu
    touching = ReducedModelPlanner(robot, PlannerConfig(contact_point="touching"))
    nominal = ReducedModelPlanner(robot, PlannerConfig(contact_point="nominal"))
    for foot in FEET:
        point = touching_contact_point(snap, foot, surfaces[foot])
        assert point.kind == "patch" and len(point.corners) == 4
        assert point.J is snap.J_ee[foot] and point.p is snap.p_ee[foot]
        fmap_t, poly_t = touching.limb_polytope(snap, foot, surfaces[foot], mu)
        fmap_n, poly_n = nominal.limb_polytope(snap, foot, surfaces[foot], mu)
        assert np.array_equal(fmap_t.C_c, fmap_n.C_c) and np.array_equal(fmap_t.d_c, fmap_n.d_c)
        assert np.array_equal(poly_t.vertices, poly_n.vertices)


def test_planner_uses_the_touching_points_in_its_step(wall_fall):
    """A whole step in "touching" mode keeps the points it planned with, moment arms too."""
    snap, mu = wall_fall.impact.snap, wall_fall.fall.scenario.contact.mu
    config = PlannerConfig(contact_point="touching", angular_momentum=True)
    planner = ReducedModelPlanner(wall_fall.fall.scene.robot, config)
    step = planner.plan(snap, LIMB_NAMES, wall_fall.surfaces, mu)
    assert step.success, step.reason
    for c in LIMB_NAMES:
        expected = touching_contact_point(snap, c, wall_fall.surfaces[c])
        assert step.contact_points[c].corners == expected.corners
        np.testing.assert_array_equal(step.contact_points[c].p, expected.p)
    # Eq. 22' at the planned points: the gravity shares' net moment about the CoM is zero.
    d = step.distribution
    moment = sum(
        np.cross(step.contact_points[c].p - snap.com, planner.mass * np.asarray(d.g_c[c]))
        for c in d.limbs
    )
    assert np.linalg.norm(moment) < 1e-6 * planner.mass * 9.81


def test_touching_corners_band():
    gaps = np.array([0.0101, 0.0100, 0.0352, 0.0450])
    assert touching_corners(gaps, 0.002) == (0, 1)
    assert touching_corners(gaps - 0.02, 0.002) == (0, 1)  # penetrating: same corners
    assert touching_corners(gaps, 0.03) == (0, 1, 2)
    assert touching_corners(np.array([0.02, 0.0, 0.02, 0.03]), 0.002) == (1,)


@pytest.mark.parametrize(
    "lift_m, kind, corners",
    [
        ((0.0, 0.05, 0.0, 0.05), "patch", (0, 2)),  # rolled about a diagonal: the centre
        ((0.0, 0.0, 0.0, 0.05), "patch", (0, 1, 2)),
        ((0.05, 0.0, 0.0, 0.05), "edge", (1, 2)),
        ((0.0, 0.05, 0.05, 0.0), "edge", (0, 3)),  # the edge closing the cyclic order
        ((0.05, 0.05, 0.0, 0.05), "corner", (2,)),
    ],
)
def test_point_kind_from_the_corner_gaps(wall_fall, lift_m, kind, corners):
    """Corners lifted off the floor by hand: corner, edge (adjacent corners) or centre."""
    snap = wall_fall.impact.snap
    foot = FEET[0]
    surface = wall_fall.surfaces[foot]
    p_k = snap.p_corners[foot]
    on_floor = p_k - np.outer(surface.signed_distance(p_k), surface.n)
    lifted = dict(snap.p_corners, **{foot: on_floor + np.outer(lift_m, surface.n)})
    point = touching_contact_point(dataclasses.replace(snap, p_corners=lifted), foot, surface)
    assert (point.kind, point.corners) == (kind, corners)
    if kind == "patch":
        assert point.J is snap.J_ee[foot]
    else:
        np.testing.assert_allclose(point.p, lifted[foot][list(corners)].mean(axis=0))


def test_contact_point_keys_from_a_scenario():
    s = load_scenario(text="planner: {contact_point: touching, contact_band_m: 0.004}")
    assert s.planner_config().contact_point == "touching"
    assert s.planner_config().contact_band_m == 0.004
    assert load_scenario().planner_config().contact_point == "nominal"
    with pytest.raises(ScenarioError, match="planner.contact_point"):
        load_scenario(text="planner: {contact_point: toes}")
    with pytest.raises(ScenarioError, match="planner.contact_band_m"):
        load_scenario(text="planner: {contact_band_m: 0.0}")


def test_a_limb_with_bad_corner_arrays_leaves_the_step_with_its_reason(wall_fall):
    """The planner does not raise: that limb gets an error naming it, the others a polytope."""
    snap, mu = wall_fall.impact.snap, wall_fall.fall.scenario.contact.mu
    foot = FEET[0]
    bad = dataclasses.replace(snap, J_corners=dict(snap.J_corners, **{foot: snap.J_ee[foot]}))
    planner = ReducedModelPlanner(
        wall_fall.fall.scene.robot, PlannerConfig(contact_point="touching")
    )
    step = planner.new_step(bad, LIMB_NAMES)
    planner.polytopes(bad, LIMB_NAMES, wall_fall.surfaces, mu, step)
    assert f"limb '{foot}'" in step.limb_errors[foot] and "J_corners" in step.limb_errors[foot]
    assert set(step.polytopes) == set(LIMB_NAMES) - {foot}
