"""The polytope stage (eq. 7-13) on each robot (HRP-4-class, G1), checked against a second
plant on the HRP-4-class one."""

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from scipy.optimize import linprog

from fallctl.config import Scenario
from fallctl.errors import SingularLimbError
from fallctl.maths.planner import PlannerConfig, ReducedModelPlanner, nearest_surfaces
from fallctl.maths.polytope.force_map import limb_force_map
from fallctl.maths.polytope.limb import limb_polytope
from fallctl.maths.polytope.zonotope import torque_zonotope
from fallctl.maths.surfaces import ground_surface
from fallctl.model.hrp4_class import ROBOT
from fallctl.model.robot_file import load_robot
from fallctl.model.spec import LIMB_NAMES
from fallctl.model.urdf import build_urdf
from fallctl.plant.dynamics import PlantDynamics
from fallctl.plant.model_info import load_robot_plant
from fallctl.plant.scene import make_robot_index, set_pose, wall_surface

RNG = np.random.default_rng(7)


ROBOTS = ["hrp4_class", "g1"]


@pytest.fixture(scope="module", params=ROBOTS)
def robot_plant(request):
    robot = load_robot(request.param)
    plant = load_robot_plant(robot=robot)
    index = make_robot_index(plant, robot)
    return plant, index, PlantDynamics(plant, index)


@pytest.fixture(scope="module")
def hrp4_plant():
    plant = load_robot_plant()
    return plant, make_robot_index(plant), PlantDynamics(plant, make_robot_index(plant))


def state(plant, pose, *, lean=0.0, v_scale=0.0, seed=0, robot=None):
    robot = robot or load_robot()
    context = plant.CreateDefaultContext()
    set_pose(plant, context, robot.pose(pose), robot)
    q = plant.GetPositions(context)
    q[:4] = [np.cos(lean / 2), 0.0, np.sin(lean / 2), 0.0]  # base pitched forward
    v = np.random.default_rng(seed).normal(scale=v_scale, size=plant.num_velocities())
    return q, v


def assert_is_hull(G, h, points, n_dirs=60):
    """G x <= h is the convex hull of ``points``: the same support function (an LP on the
    H-rep, a max over the points) in random directions, robust to thin facets that float
    tools may merge."""
    scale = np.abs(points).max()
    assert (G @ points.T - h[:, None]).max() < 1e-7 * scale
    for _ in range(n_dirs):
        u = RNG.normal(size=3)
        res = linprog(-u, A_ub=G, b_ub=h, bounds=[(None, None)] * 3, method="highs")
        assert res.status == 0
        assert -res.fun == pytest.approx((points @ u).max(), abs=1e-6 * scale)


STATES = [("half_sitting", 0.0, 0.0), ("pre_impact", 0.0, 0.0), ("pre_impact", 0.4, 1.0)]


@pytest.mark.parametrize("pose, lean, v_scale", STATES)
def test_lambda_spd_and_polytopes_agree_with_hull(robot_plant, pose, lean, v_scale):
    plant, robot, dynamics = robot_plant
    snap = dynamics.snapshot(*state(plant, pose, lean=lean, v_scale=v_scale, robot=robot.spec))
    surfaces = {"ground": ground_surface(), "wall": wall_surface(Scenario())}
    for limb in LIMB_NAMES:
        H_c, J_c, Jd, c_c = snap.limb_terms(robot, limb)
        fmap = limb_force_map(limb, H_c, J_c, Jd, c_c)
        eig = np.linalg.eigvalsh(fmap.Lambda_c)
        np.testing.assert_allclose(fmap.Lambda_c, fmap.Lambda_c.T, atol=1e-9)
        assert eig.min() > 0, limb
        tau_max = robot.tau_max[robot.limb_joints[limb]]
        E = surfaces[robot.spec.limb(limb).surface].E
        closed = limb_polytope(limb, fmap.C_c, fmap.d_c, -tau_max, tau_max, 0.7, E)
        cdd = limb_polytope(limb, fmap.C_c, fmap.d_c, -tau_max, tau_max, 0.7, E, method="cdd")
        # Independent hull of the 2^n mapped torque-box vertices (the zonotope of eq. 11).
        n = len(tau_max)
        signs = np.array(np.meshgrid(*[[-1, 1]] * n)).reshape(n, -1).T
        points = (fmap.C_c @ (signs * tau_max).T).T + fmap.d_c
        for poly in (closed, cdd):
            assert_is_hull(poly.G_act, poly.h_act, points)
        # Same intersection (eq. 13) from both zonotope paths, compared by support.
        for _ in range(50):
            u = RNG.normal(size=3)
            a, b = (closed.vertices @ u).max(), (cdd.vertices @ u).max()
            assert a == pytest.approx(b, rel=1e-6, abs=1e-6)
        assert closed.origin_in_zonotope


def test_force_map_matches_a_constrained_forward_dynamics_of_the_limb_alone(hrp4_plant, tmp_path):
    """Eq. 9 against a second plant: the limb alone on a welded trunk, KKT solve there."""
    plant, robot, dynamics = hrp4_plant
    for limb in ("rh", "lf"):
        spec = ROBOT.limb(limb)
        text = build_urdf()
        for j in ROBOT.joints:
            if j.name not in spec.joints:
                text = text.replace(
                    f'<joint name="{j.name}" type="revolute">',
                    f'<joint name="{j.name}" type="fixed">',
                )
        path = tmp_path / f"{limb}.urdf"
        path.write_text(text)
        sub = MultibodyPlant(0.0)
        Parser(sub).AddModels(str(path))
        sub.WeldFrames(sub.world_frame(), sub.GetFrameByName(ROBOT.root))
        sub.Finalize()
        assert sub.num_velocities() == len(spec.joints)

        # A state with the limb moving and everything else still (and, as the welded
        # joints of the second plant, at zero angle).
        context = plant.CreateDefaultContext()
        set_pose(
            plant, context, {k: v for k, v in ROBOT.pose("pre_impact").items() if k in spec.joints}
        )
        q = plant.GetPositions(context)
        v = np.zeros(plant.num_velocities())
        qd_limb = RNG.normal(scale=2.0, size=len(spec.joints))
        v[robot.limb_v_index[limb]] = qd_limb
        snap = dynamics.snapshot(q, v)
        fmap = limb_force_map(limb, *snap.limb_terms(robot, limb))

        ctx = sub.CreateDefaultContext()
        for name, angle in ROBOT.pose("pre_impact").items():
            if name in spec.joints:
                sub.GetJointByName(name).set_angle(ctx, angle)
        for name, rate in zip(spec.joints, qd_limb, strict=True):
            joint = sub.GetJointByName(name)
            joint.set_angular_rate(ctx, rate)
        order = [sub.GetJointByName(n).velocity_start() for n in spec.joints]
        M = sub.CalcMassMatrix(ctx)[np.ix_(order, order)]
        c = (sub.CalcBiasTerm(ctx) - sub.CalcGravityGeneralizedForces(ctx))[order]
        frame = sub.GetFrameByName(spec.ee_frame)
        W = sub.world_frame()
        J = sub.CalcJacobianTranslationalVelocity(
            ctx, JacobianWrtVariable.kV, frame, np.zeros(3), W, W
        )[:, order]
        Jd = sub.CalcBiasTranslationalAcceleration(
            ctx, JacobianWrtVariable.kV, frame, np.zeros(3), W, W
        ).ravel()
        n = len(order)
        tau_max = robot.tau_max[robot.limb_joints[limb]]
        for _ in range(3):
            tau = RNG.uniform(-tau_max, tau_max)
            kkt = np.block([[M, -J.T], [J, np.zeros((3, 3))]])
            sol = np.linalg.solve(kkt, np.concatenate([tau - c, -Jd]))
            F = sol[n:]
            np.testing.assert_allclose(fmap.C_c @ tau + fmap.d_c, F, rtol=1e-8, atol=1e-6)


# Half-sitting made symmetric: the HRP-4-class one rolls its hips and ankles unequally
# (its roll joints are dropped); the G1's is symmetric as written.
SYMMETRIC = {
    "hrp4_class": lambda q: {k: v for k, v in q.items() if "_R" not in k[-2:]},
    "g1": lambda q: q,
}
# The feet's largest normal force [N] in half-sitting, a lower bound: the HRP-4-class
# ankles (163 N m pitch) hold kN, the G1's (35 N m) hundreds of N.
FOOT_NORMAL_MIN = {"hrp4_class": 2000.0, "g1": 300.0}
# The G1 URDF is not exactly symmetric: its torso's CoM sits 0.35 mm left (y = 0.000346),
# its waist yaw link's 0.23 mm; the feet's supports differ by up to 1.5e-4 relative (measured).
MIRROR_REL = {"hrp4_class": 1e-6, "g1": 1e-3}


def test_symmetric_half_sitting_feet_are_mirror_images(robot_plant):
    """In the symmetric pose the two feet's polytopes mirror each other (y -> -y)."""
    plant, robot, dynamics = robot_plant
    context = plant.CreateDefaultContext()
    pose = SYMMETRIC[robot.spec.name](robot.spec.pose("half_sitting"))
    set_pose(plant, context, pose, robot.spec)
    snap = dynamics.snapshot(plant.GetPositions(context), np.zeros(plant.num_velocities()))
    polys = {}
    for limb in ("lf", "rf"):
        fmap = limb_force_map(limb, *snap.limb_terms(robot, limb))
        tau_max = robot.tau_max[robot.limb_joints[limb]]
        polys[limb] = limb_polytope(limb, fmap.C_c, fmap.d_c, -tau_max, tau_max, 0.7, np.eye(3))
        # Generators of hip yaw, hip roll and ankle roll become near-parallel in this
        # pose; the closed form stays exact (checked against the mapped box vertices).
        centre, gens = torque_zonotope(fmap.C_c, fmap.d_c, -tau_max, tau_max, limb=limb)
        p = polys[limb]
        signs = np.array(np.meshgrid(*[[-1, 1]] * gens.shape[1])).reshape(gens.shape[1], -1)
        pts = (centre[:, None] + gens @ signs).T
        assert np.all(p.G_act @ pts.T <= p.h_act[:, None] + 1e-6)
    mirror = np.diag([1.0, -1.0, 1.0])
    for _ in range(100):
        u = RNG.normal(size=3)
        a = (polys["lf"].vertices @ u).max()
        b = (polys["rf"].vertices @ (mirror @ u)).max()
        assert a == pytest.approx(b, rel=MIRROR_REL[robot.spec.name], abs=1e-3)
    assert polys["lf"].vertices[:, 2].max() > FOOT_NORMAL_MIN[robot.spec.name]


def test_stretched_arm_is_singular(hrp4_plant):
    plant, robot, dynamics = hrp4_plant
    snap = dynamics.snapshot(*state(plant, "zero"))
    with pytest.raises(SingularLimbError, match="limb 'lh'.*condition number"):
        limb_force_map("lh", *snap.limb_terms(robot, "lh"))


@pytest.mark.parametrize("euler", [False, True])
@pytest.mark.parametrize("impact", ["wall_impact", "wall_impact_g1"])
def test_planner_step_at_the_wall_impact(impact, euler, request):
    """FDQP at the impact state: the feet hold the vertical gravity (paper Fig. 3b), the
    hands brake, and the shares sum to the whole. With Euler's rows (fallctl's
    extension) the hands take part of the weight so that the gravity shares have no
    moment about the CoM (8.5 % on the HRP-4-class robot): the feet hold 85-100 %."""
    robot, snap, surfaces = request.getfixturevalue(impact)
    planner = ReducedModelPlanner(robot, PlannerConfig(angular_momentum=euler))
    step = planner.plan(snap, LIMB_NAMES, nearest_surfaces(snap, surfaces), 0.7)
    assert step.success, step.reason
    d = step.distribution
    g = np.array([0, 0, -9.81])
    np.testing.assert_allclose(sum(np.asarray(d.g_c[c]) for c in d.limbs), g, atol=1e-6)
    np.testing.assert_allclose(
        sum(np.asarray(d.sdot0_c[c]) for c in d.limbs), snap.com_velocity, atol=1e-6
    )
    feet_z = sum(d.g_c[c][2] for c in ("lf", "rf"))
    if euler:
        assert d.moments == "hard"
        assert -9.81 - 0.05 < feet_z < -0.85 * 9.81
    else:
        assert d.moments == "off"
        assert feet_z == pytest.approx(-9.81, abs=0.05)
    assert d.k > 5.0
    hands_x = sum(d.sdot0_c[c][0] for c in ("lh", "rh"))
    assert hands_x > 0.8 * snap.com_velocity[0]
    for c in d.limbs:
        assert step.polytopes[c].origin_in_zonotope
        U = step.limb_results[c].U
        G, h = step.polytopes[c].G_c, step.polytopes[c].h_c
        assert np.all(G @ U.T <= h[:, None] + 0.05)
    # The predicted virtual-CoM velocities decrease toward zero over the horizon.
    for c in d.limbs:
        X = step.limb_results[c].X
        assert np.linalg.norm(X[-1, 3:]) < 0.5 * max(np.linalg.norm(d.sdot0_c[c]), 1e-3) + 0.02
