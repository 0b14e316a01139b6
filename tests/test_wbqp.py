"""The gain-adaptive whole-body QP (eq. 1) at recorded states of the wall fall."""

import dataclasses

import numpy as np
import pytest
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce

from fallctl.maths.dense_qp import program_matrices
from fallctl.maths.wbqp.qp import ContactPoint, Tasks, WholeBodyQP
from fallctl.maths.wbqp.servo_bound import interval_torque_bound
from fallctl.model.hrp4_class import ROBOT
from fallctl.model.spec import LIMB_NAMES
from fallctl.plant.model_info import load_robot_plant
from fallctl.plant.scene import make_robot_index


@pytest.fixture(scope="module")
def setup(wall_impact):
    robot, snap, surfaces = wall_impact
    compliant = np.array([j.group in LIMB_NAMES for j in ROBOT.joints])
    H_diag = np.diag(snap.H)[robot.v_index]
    qp = WholeBodyQP(snap.H.shape[0], robot.v_index, robot.tau_max, compliant, H_diag, 10)
    points, where = [], []
    for c in LIMB_NAMES:
        limb = ROBOT.limb(c)
        E = surfaces[limb.surface].E
        corners = limb.patch_corners() if limb.corner_geometries else np.zeros((1, 3))
        J = snap.J_corners[c] if limb.corner_geometries else snap.J_ee[c]
        Jd = snap.Jdot_v_corners[c] if limb.corner_geometries else snap.Jdot_v_ee[c]
        for k, corner in enumerate(corners):
            Jk, Jdk = J[3 * k : 3 * k + 3], Jd[3 * k : 3 * k + 3]
            points.append(ContactPoint(c, Jk, Jdk, E, 0.7, Jk @ snap.v))
            where.append((limb.ee_body, np.asarray(limb.p_BE) + corner))
    return robot, snap, qp, points, where, compliant


def solve(setup, adaptive, **task_kw):
    robot, snap, qp, points, _, _ = setup
    q, v = robot.joint_positions(snap.q), robot.joint_velocities(snap.v)
    q_ref = q + 0.05 * np.sign(np.sin(np.arange(len(q))))  # a posture error to act on
    tasks = Tasks(com=(snap.com, np.zeros(3), np.zeros(3)), q_ref=q_ref, **task_kw)
    result = qp.solve(
        snap.H,
        snap.c,
        q,
        v,
        points,
        tasks,
        adaptive=adaptive,
        q_gain_ref=q_ref,
        com=(snap.com, snap.com_velocity, snap.J_com, snap.Jdot_v_com),
    )
    return result, q, v, q_ref


def with_config(setup, **changes):
    """``setup`` with its QP rebuilt on a changed config."""
    robot, snap, qp, points, where, compliant = setup
    H_diag = np.diag(snap.H)[robot.v_index]
    cfg = dataclasses.replace(qp.config, **changes)
    qp = WholeBodyQP(qp.nv, qp.joint_v_index, qp.tau_max, compliant, H_diag, 10, cfg)
    return robot, snap, qp, points, where, compliant


@pytest.mark.parametrize("offsets", [0.0, 0.5])
@pytest.mark.parametrize("adaptive", [False, True])
def test_constraints_hold_at_the_solution(setup, adaptive, offsets):
    """Eq. 1's constraints, under the paper's law (offsets 0) and with moving references."""
    setup = with_config(setup, reference_offset_rad=offsets)
    robot, snap, qp, points, _, compliant = setup
    r, q, v, q_ref = solve(setup, adaptive)
    assert r.success, r.status
    tau_max = robot.tau_max
    assert np.all(np.abs(r.tau) <= tau_max * (1 + 2e-3))
    # OSQP's tolerance (eps_abs 1e-3 in units of LAMBDA_SCALE = 10 N) bounds violations.
    tol_f = 0.05  # [N]
    assert r.lam.min() >= -tol_f
    assert np.all(r.K >= 0) and np.all(r.B >= 0)
    qdd_j = r.qddot[robot.v_index]
    assert np.all(np.abs(qdd_j) <= qp.config.qddot_max * (1 + 1e-3))
    # Every force lies in its friction pyramid (eq. 12).
    for p, f in zip(points, r.forces, strict=True):
        local = p.E.T @ f
        assert local[2] >= -tol_f and np.all(np.abs(local[:2]) <= 0.7 * local[2] + tol_f)
    if adaptive:
        S = compliant
        cfg = qp.config
        # The PD law about the moved reference q_ref + delta: K (e + delta) - B qdot, P = K delta.
        P = r.offset if r.offset is not None else np.zeros_like(r.K)
        assert np.all(np.abs(P[S]) <= cfg.reference_offset_rad * r.K[S] * (1 + 1e-9) + 1e-9)
        pd = np.clip(r.K * (q_ref - q) - r.B * v + P, -tau_max, tau_max)
        np.testing.assert_allclose(r.tau[S], pd[S], atol=1e-6)
        assert np.all(r.K[S] <= qp.K_max + 1e-6) and np.all(r.B[S] <= qp.B_max + 1e-6)
        assert np.all(r.K[~S] == 0) and np.all(r.B[~S] == 0)
        # ... and within them over the servo interval too, for the velocity band.
        bound = interval_torque_bound(
            r.K[S], r.B[S], (q_ref - q)[S], v[S], cfg.control_dt, cfg.servo_velocity_jump, P[S]
        )
        assert np.all(bound <= tau_max[S] * (1 + 1e-9))
        if offsets == 0.0:  # eq. 1's law damps a joint to the bound at this state
            assert (bound / tau_max[S]).max() > 0.99
        else:  # the offsets carry torque here
            assert np.abs(P[S]).max() > 1.0
    else:
        assert np.all(r.K == 0) and np.all(r.B == 0)


@pytest.mark.parametrize("adaptive", [False, True])
def test_accelerations_are_the_plants_forward_dynamics(setup, adaptive):
    """Drake's own forward dynamics (a continuous plant, articulated-body algorithm) under
    the QP's torques and contact forces gives the QP's accelerations."""
    robot, snap, _, points, where, _ = setup
    r, _, _, _ = solve(setup, adaptive)
    plant = load_robot_plant(time_step=0.0)
    index = make_robot_index(plant)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, snap.q)
    plant.SetVelocities(context, snap.v)
    plant.get_actuation_input_port().FixValue(context, index.to_actuation(r.tau))
    forces = []
    for (body, p_BQ), f in zip(where, r.forces, strict=True):
        F = ExternallyAppliedSpatialForce()
        F.body_index = plant.GetBodyByName(body).index()
        F.p_BoBq_B = p_BQ
        F.F_Bq_W = SpatialForce(np.zeros(3), f)
        forces.append(F)
    plant.get_applied_spatial_force_input_port().FixValue(context, forces)
    vdot = plant.get_generalized_acceleration_output_port().Eval(context)
    np.testing.assert_allclose(r.qddot, vdot, rtol=1e-6, atol=1e-6 * np.abs(vdot).max())


def test_standing_standard_qp_holds_the_weight(setup):
    """Standard QP, all contacts, posture and CoM at rest: the contact forces carry the
    weight and the robot barely accelerates."""
    robot, snap, qp, points, _, _ = setup
    q, v = robot.joint_positions(snap.q), np.zeros(len(robot.joint_names))
    r = qp.solve(
        snap.H,
        snap.c,
        q,
        v,
        points,
        Tasks(q_ref=q, com=(snap.com, np.zeros(3), np.zeros(3))),
        adaptive=False,
        com=(snap.com, np.zeros(3), snap.J_com, snap.Jdot_v_com),
    )
    assert r.success
    total = sum(r.forces)
    assert total[2] > 0.5 * snap.mass * 9.81  # the contacts push the robot up


def test_reference_offsets_meet_their_cap_the_pd_law_and_never_cost_more(setup):
    """wbqp.reference_offset_rad: the servo reference may move by delta off q_impact.

    The offsets' torque P = K delta stays within delta_max K; each compliant joint's torque
    is the law about the moved reference, K (e + delta) - B qdot, within the limits over
    the servo interval; and since delta = 0 is feasible, the program's optimum can only be
    lower than without offsets (the same tasks, a larger set), an exact check of the
    formulation: a wrong sign or scale in the new column would break it."""
    robot, snap, qp, points, _, compliant = setup
    H_diag = np.diag(snap.H)[robot.v_index]
    cfg = dataclasses.replace(qp.config, reference_offset_rad=0.5)
    qp_off = WholeBodyQP(qp.nv, qp.joint_v_index, qp.tau_max, compliant, H_diag, 10, cfg)
    paper = dataclasses.replace(qp.config, reference_offset_rad=0.0)  # eq. 1's fixed q_ref
    qp = WholeBodyQP(qp.nv, qp.joint_v_index, qp.tau_max, compliant, H_diag, 10, paper)
    r0, q, v, q_ref = solve((robot, snap, qp, points, None, compliant), True)
    r, _, _, _ = solve((robot, snap, qp_off, points, None, compliant), True)
    assert r0.success and r.success and r0.offset is None
    S = compliant
    assert np.all(np.abs(r.offset[S]) <= 0.5 * r.K[S] * (1 + 1e-9) + 1e-9)
    assert np.all(r.offset[~S] == 0.0) and np.abs(r.offset[S]).max() > 1.0  # it is used
    e = q_ref - q
    pd = np.clip(r.K * e - r.B * v + r.offset, -robot.tau_max, robot.tau_max)
    np.testing.assert_allclose(r.tau[S], pd[S], atol=1e-6)
    bound = interval_torque_bound(
        r.K[S], r.B[S], e[S], v[S], cfg.control_dt, cfg.servo_velocity_jump, r.offset[S]
    )
    assert np.all(bound <= robot.tau_max[S] * (1 + 1e-9))

    def objective(wbqp, x):
        prog = wbqp._program(True, len(points), False).prog
        return sum(c.evaluator().Eval(x)[0] for c in prog.GetAllCosts())

    # Both programs hold this tick's cost (updated in place); x without the offsets is
    # x with p~ = 0 (the same variables first, the offsets last).
    x0 = np.concatenate([r0.x, np.zeros(int(S.sum()))])
    assert objective(qp_off, r.x) <= objective(qp_off, x0) + 1e-9
    assert objective(qp_off, x0) == pytest.approx(objective(qp, r0.x), rel=1e-9, abs=1e-9)
    assert objective(qp_off, r.x) < objective(qp, r0.x) - 1e-6  # and the offsets help here


def test_gain_minimisation_alone_gives_zero_gains(setup):
    """With only the gain term (the paper's impact phase) and no contact to keep, nothing
    asks for torque; with the contacts, the gains the sticking task needs appear."""
    robot, snap, qp, points, _, compliant = setup
    H_diag = np.diag(snap.H)[robot.v_index]
    q, v = robot.joint_positions(snap.q), robot.joint_velocities(snap.v)
    only_gains = Tasks(w_qddot=0.0)
    r = qp.solve(snap.H, snap.c, q, v, [], only_gains, adaptive=True, q_gain_ref=q)
    assert r.success
    assert r.K.max() < 1e-3 * qp.K_max.max() and r.B.max() < 1e-3 * qp.B_max.max()
    # At impact the error is zero and the joints move: under eq. 1's law (a fixed
    # reference) only damping can act. The interval rows couple k to b (K moves the
    # torque by K qdot s within the interval), and at the default tolerance OSQP left K
    # at up to 6 % of K_max there, on a flat cost: the optimum, at a tight tolerance, has
    # none. (With moving references the offset's torque K delta acts instead.)
    tight = dataclasses.replace(
        qp.config, eps_abs=1e-7, eps_rel=1e-7, max_iter=100000, reference_offset_rad=0.0
    )
    qp_tight = WholeBodyQP(qp.nv, qp.joint_v_index, qp.tau_max, compliant, H_diag, 10, tight)
    r = qp_tight.solve(snap.H, snap.c, q, v, points, only_gains, adaptive=True, q_gain_ref=q)
    assert r.success and r.B.max() > 1.0
    assert r.K.max() < 1e-3 * qp.K_max.max()


@pytest.mark.parametrize("adaptive", [False, True])
def test_daqp_and_clarabel_give_the_same_solution(setup, adaptive):
    """Two independent methods (dual active set, interior point) on eq. 1 at the impact:
    the same accelerations, CoM acceleration and torques."""
    robot, snap, qp, points, _, compliant = setup
    answers = {}
    for solver in ("daqp", "clarabel"):
        other = WholeBodyQP(
            snap.H.shape[0],
            robot.v_index,
            robot.tau_max,
            compliant,
            np.diag(snap.H)[robot.v_index],
            10,
            config=dataclasses.replace(qp.config, solver=solver),
        )
        r, _, _, _ = solve((robot, snap, other, points, None, None), adaptive)
        assert r.success, (solver, r.status)
        answers[solver] = r
    a, b = answers["daqp"], answers["clarabel"]
    com_acc = [snap.J_com @ r.qddot + snap.Jdot_v_com for r in (a, b)]
    np.testing.assert_allclose(com_acc[0], com_acc[1], atol=1e-3)  # [m/s^2]
    np.testing.assert_allclose(a.tau, b.tau, atol=1e-3 * robot.tau_max.max())


@pytest.mark.parametrize("offsets", [0.0, 0.5])
@pytest.mark.parametrize("adaptive", [False, True])
def test_program_hands_daqp_its_own_qp_to_the_bit(setup, adaptive, offsets):
    """DAQP solves the matrices each tick made; the program written from them reads the same."""
    robot, snap, qp, points, _, compliant = setup
    H_diag = np.diag(snap.H)[robot.v_index]
    cfg = dataclasses.replace(qp.config, reference_offset_rad=offsets)
    wbqp = WholeBodyQP(qp.nv, qp.joint_v_index, qp.tau_max, compliant, H_diag, 10, cfg)
    r, _, _, _ = solve((robot, snap, wbqp, points, None, compliant), adaptive)
    assert r.success
    programs = list(wbqp._programs.values())
    assert programs and all(p.matrices is not None for p in programs)
    for program in programs:
        read = program_matrices(program.prog)
        for field in ("Q", "b", "x_lower", "x_upper", "A", "lower", "upper"):
            np.testing.assert_array_equal(getattr(program.matrices, field), getattr(read, field))


@pytest.mark.parametrize("adaptive", [False, True])
def test_a_daqp_miss_is_redone_on_the_program_written_for_its_tick(setup, adaptive):
    """DAQP stopped after one iteration misses; Clarabel then solves the program, which the
    QP writes only for it: the answer of an exact solve of the same tick, not of the tick
    before (whose program, other CoM weight, would give other torques)."""
    exact, missing = with_config(setup), with_config(setup, daqp_iter_limit=1)
    previous, _, _, _ = solve(missing, adaptive, w_com=0.0)
    before = missing[2].n_solver_fallbacks
    r, _, _, _ = solve(missing, adaptive)
    reference, _, _, _ = solve(exact, adaptive)
    assert missing[2].n_solver_fallbacks == before + 1, r.status
    assert r.success and reference.success
    tau_max = setup[0].tau_max.max()
    np.testing.assert_allclose(r.tau, reference.tau, atol=1e-3 * tau_max)
    assert np.abs(previous.tau - reference.tau).max() > 1e-2 * tau_max


def test_reach_task_drives_a_lifted_foot_toward_its_target(setup):
    """At the wall impact with the left foot taken off the contacts, the reach task
    (wbqp.reach) brings the foot's corner accelerations toward the task's a_k: nearer
    them than without it, and the sole's mean normal acceleration toward the floor."""
    from fallctl.maths.surfaces import ground_surface
    from fallctl.maths.wbqp.reach import reach_task

    robot, snap, qp, points, where, compliant = with_config(setup, w_reach=10.0)
    lifted = [p for p in points if p.limb != "lf"]
    surfaces = {c: ground_surface() for c in LIMB_NAMES}
    J, a = reach_task(snap, surfaces, ["lf"], qp.config)
    residual, normal = {}, {}
    for name, reach in (("without", None), ("with", (J, a))):
        r, _, _, _ = solve((robot, snap, qp, lifted, where, compliant), True, reach=reach)
        assert r.success
        accel = J @ r.qddot + snap.Jdot_v_corners["lf"]
        residual[name] = np.linalg.norm(J @ r.qddot - a)
        normal[name] = accel.reshape(4, 3)[:, 2].mean()
    assert residual["with"] < 0.5 * residual["without"]
    assert normal["with"] < normal["without"]


def test_the_slide_weight_brakes_along_the_wall_first_and_factor_1_is_the_paper_task(
    setup, wall_impact
):
    """At the wall impact, TRACK-like (adaptive), the CoM task braking sdot to zero:
    weighting it along the wall's horizontal line (ControllerConfig.com_slide_factor)
    never lets that residual grow as the factor grows and at 25 halves it at least;
    factor 1 is the unweighted task itself."""
    from fallctl.maths.surfaces import slide_axis

    _, snap, _ = setup[:3]
    wall = wall_impact[2]["wall"]
    t = slide_axis(wall)
    assert abs(t[2]) < 1e-12 and abs(t @ wall.n) < 1e-12 and abs(np.linalg.norm(t) - 1) < 1e-12
    cfg = setup[2].config
    a_com = -cfg.com_kd * snap.com_velocity - snap.Jdot_v_com  # s_ref = s, sdot_ref = 0

    def along_wall(factor):
        r, _, _, _ = solve(setup, True, com_slide=None if factor is None else (t, factor))
        assert r.success, r.status
        return abs(t @ (snap.J_com @ r.qddot - a_com)), r.qddot

    residual = {f: along_wall(f) for f in (None, 1.0, 2.0, 5.0, 25.0)}
    np.testing.assert_allclose(residual[1.0][1], residual[None][1], atol=1e-9)
    chain = [residual[f][0] for f in (1.0, 2.0, 5.0, 25.0)]
    assert np.all(np.diff(chain) <= 1e-6 * np.array(chain[:-1]) + 1e-9), chain
    assert chain[-1] < 0.5 * chain[0], chain
