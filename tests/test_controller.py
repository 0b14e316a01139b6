"""The whole-body controller's rules (phases, task table, servo command) without a Simulator."""

import dataclasses

import numpy as np
import pytest

from fallctl.maths.controller import (
    AIM_LIMIT_MARGIN_RAD,
    FALLBACK,
    HELD,
    IMPACT,
    PRE,
    REST,
    SOLVED,
    TRACK,
    ControllerConfig,
    PlannerStatus,
    RestAnchor,
    TrunkAim,
    aimed_posture,
    fallback_gains,
    next_phase,
    phase_tasks,
    rest_anchor,
    servo_choice,
)
from fallctl.maths.wbqp.qp import WbqpResult

V_STOP = 0.01
SLOW = np.array([0.5 * V_STOP, 0.0, 0.0])
FAST = np.array([0.0, 0.3, 0.0])
NO_PLAN = PlannerStatus(has_plan=False, stopped=False)
PLAN = PlannerStatus(has_plan=True, stopped=False)
STOPPED = PlannerStatus(has_plan=True, stopped=True)


def phase_after(phase, *, launched=True, hand=False, speed=FAST, planner=None):
    return next_phase(
        phase,
        launched=launched,
        hand_touch=hand,
        com_velocity=speed,
        planner=planner,
        v_stop=V_STOP,
    )


@pytest.mark.parametrize("planner", [None, NO_PLAN, PLAN, STOPPED])
@pytest.mark.parametrize("phase", [PRE, IMPACT, TRACK, REST])
def test_no_launch_is_pre(phase, planner):
    assert phase_after(phase, launched=False, hand=True, speed=SLOW, planner=planner) == PRE


@pytest.mark.parametrize(
    ("phase", "hand", "planner", "expected"),
    [
        (PRE, False, NO_PLAN, IMPACT),
        (PRE, True, NO_PLAN, IMPACT),  # a hand touches but no plan yet
        (IMPACT, False, PLAN, IMPACT),  # the plan arrived before the first hand contact
        (IMPACT, True, PLAN, TRACK),
        (TRACK, False, PLAN, TRACK),  # hand contact is latched: a bounce keeps TRACK
        (IMPACT, False, STOPPED, REST),
        (TRACK, True, STOPPED, REST),
        (REST, True, STOPPED, REST),
    ],
)
def test_phase_with_planner(phase, hand, planner, expected):
    assert phase_after(phase, hand=hand, planner=planner) == expected


def test_planner_phase_ignores_the_com_speed():
    """With a planner only its stop ends TRACK: a slow CoM alone does not."""
    assert phase_after(TRACK, hand=True, speed=np.zeros(3), planner=PLAN) == TRACK


@pytest.mark.parametrize(
    ("phase", "hand", "speed", "expected"),
    [
        (PRE, False, FAST, IMPACT),
        (IMPACT, False, SLOW, IMPACT),  # slow before any hand contact: not at rest
        (IMPACT, True, SLOW, TRACK),  # one TRACK tick before REST
        (TRACK, True, FAST, TRACK),
        (TRACK, False, FAST, TRACK),
        (TRACK, True, SLOW, REST),
        (TRACK, True, np.array([V_STOP, 0.0, 0.0]), TRACK),  # |sdot| < v_stop, strictly
        (REST, True, FAST, REST),  # REST latches
    ],
)
def test_phase_without_planner(phase, hand, speed, expected):
    assert phase_after(phase, hand=hand, speed=speed) == expected


@pytest.mark.parametrize(("phase", "expected"), [(IMPACT, IMPACT), (TRACK, REST), (PRE, IMPACT)])
def test_creep_rule_ends_track_only(phase, expected):
    """The planner-free creep rule (``creeping``) ends TRACK, not the phases before it."""
    got = next_phase(
        phase,
        launched=True,
        hand_touch=False,
        com_velocity=FAST,
        planner=None,
        v_stop=V_STOP,
        creeping=True,
    )
    assert got == expected


def test_rest_speed_is_the_norm_of_the_velocity():
    """Each component under v_stop, the norm above it: not at rest."""
    diagonal = np.full(3, 0.8 * V_STOP)
    assert np.linalg.norm(diagonal) > V_STOP
    assert phase_after(TRACK, hand=True, speed=diagonal) == TRACK


def test_rest_anchor_latches_the_first_rest_tick():
    s, q = np.array([0.1, 0.0, 0.8]), np.arange(4.0)
    assert rest_anchor(TRACK, None, 1.0, s, q) is None
    anchor = rest_anchor(REST, None, 1.2, s, q)
    s[:] = 9.0  # the anchor holds copies, not the caller's buffers
    q[:] = 9.0
    assert anchor.t == 1.2
    np.testing.assert_array_equal(anchor.s, [0.1, 0.0, 0.8])
    np.testing.assert_array_equal(anchor.q, np.arange(4.0))
    assert rest_anchor(REST, anchor, 2.0, s, q) is anchor


CFG = ControllerConfig()
Q_INIT, Q_IMPACT = np.zeros(4), np.full(4, 0.2)
S_NOW = np.array([0.05, 0.0, 0.75])
PLAN_REF = (np.array([0.1, 0.0, 0.7]), np.array([0.2, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0]))
ANCHOR = RestAnchor(2.0, np.array([0.12, 0.01, 0.68]), np.full(4, 0.3))


def tasks_of(phase, com_ref=None, rest=ANCHOR):
    return phase_tasks(
        phase, CFG, q_init=Q_INIT, q_impact=Q_IMPACT, com_now=S_NOW, com_ref=com_ref, rest=rest
    )


def test_pre_holds_the_initial_posture_in_standard_mode():
    plan = tasks_of(PRE, com_ref=PLAN_REF)
    assert not plan.adaptive and plan.tasks.com is None
    assert plan.tasks.q_ref is Q_INIT
    assert (plan.tasks.posture_kp, plan.tasks.posture_kd) == (CFG.posture_kp_pre, 40.0)
    assert plan.tasks.w_posture == CFG.w_posture_pre


def test_impact_keeps_only_the_gain_minimisation():
    plan = tasks_of(IMPACT, com_ref=PLAN_REF)
    t = plan.tasks
    assert plan.adaptive
    assert t.com is None and t.q_ref is None and t.w_qddot == 0.0
    assert t.w_gain == CFG.w_gain
    assert t.servo_velocity_jump is None  # the configured band


def test_impact_posture_and_band_are_one_key_away():
    """fallctl's departure from section VI: the impact phase may keep a posture task on
    q_impact and bound its servo commands over a wider velocity band."""
    cfg = ControllerConfig(w_posture_impact=30.0, impact_velocity_jump=8.0)
    plan = phase_tasks(IMPACT, cfg, q_init=Q_INIT, q_impact=Q_IMPACT, com_now=S_NOW)
    t = plan.tasks
    assert plan.adaptive and t.com is None and t.q_ref is Q_IMPACT
    assert (t.w_posture, t.w_gain, t.servo_velocity_jump) == (30.0, cfg.w_gain, 8.0)


def test_track_follows_the_plan_or_damps_the_com():
    with_plan = tasks_of(TRACK, com_ref=PLAN_REF)
    assert with_plan.adaptive
    for got, want in zip(with_plan.tasks.com, PLAN_REF, strict=True):
        np.testing.assert_array_equal(got, want)
    damping = tasks_of(TRACK).tasks
    np.testing.assert_array_equal(damping.com[0], S_NOW)
    np.testing.assert_array_equal(np.concatenate(damping.com[1:]), np.zeros(6))
    for t in (with_plan.tasks, damping):
        assert t.q_ref is Q_IMPACT
        assert (t.w_posture, t.w_com, t.w_gain) == (CFG.w_posture_track, CFG.w_com, CFG.w_gain)


def test_rest_is_a_set_point_with_the_rest_posture():
    stop = (np.array([0.11, 0.0, 0.69]), np.zeros(3), np.zeros(3))
    for com_ref, target in ((stop, stop[0]), (None, ANCHOR.s)):
        plan = tasks_of(REST, com_ref=com_ref)
        assert not plan.adaptive
        np.testing.assert_array_equal(plan.tasks.com[0], target)
        np.testing.assert_array_equal(np.concatenate(plan.tasks.com[1:]), np.zeros(6))
        assert plan.tasks.q_ref is ANCHOR.q
        assert plan.tasks.w_posture == CFG.w_posture_rest > CFG.w_posture_track
        assert plan.tasks.posture_kp == CFG.posture_kp_pre


def test_the_slide_weight_is_on_the_com_task_of_track_and_rest_only():
    """ControllerConfig.com_slide_factor reaches the phases with a CoM task, along the
    axis given; no axis (a level surface) or a factor of 1 leaves the paper's task."""
    axis = np.array([0.0, 1.0, 0.0])
    for phase in (PRE, IMPACT, TRACK, REST):
        slide = phase_tasks(
            phase,
            CFG,
            q_init=Q_INIT,
            q_impact=Q_IMPACT,
            com_now=S_NOW,
            com_ref=PLAN_REF,
            rest=ANCHOR,
            slide_axis=axis,
        ).tasks.com_slide
        if phase in (TRACK, REST):
            np.testing.assert_array_equal(slide[0], axis)
            assert slide[1] == CFG.com_slide_factor > 1.0
        else:
            assert slide is None
    paper = dataclasses.replace(CFG, com_slide_factor=1.0)
    for cfg, given in ((CFG, None), (paper, axis)):
        plan = phase_tasks(
            TRACK, cfg, q_init=Q_INIT, q_impact=Q_IMPACT, com_now=S_NOW, slide_axis=given
        )
        assert plan.tasks.com_slide is None


@pytest.mark.parametrize("yaw_deg, angle_deg", [(0.0, 10.0), (12.0, 20.0), (-9.0, 0.0)])
def test_the_slide_axis_is_the_wall_s_horizontal_line_and_a_floor_has_none(yaw_deg, angle_deg):
    """slide_axis: unit, horizontal, in the wall's plane, along the wall's yaw (the
    wall of fallctl.plant.scene, built from its yaw and inclination independently)."""
    from fallctl.app.variants import apply_variant
    from fallctl.config import load_scenario
    from fallctl.maths.surfaces import ground_surface, slide_axis
    from fallctl.plant.scene import wall_surface

    wall = wall_surface(
        apply_variant(load_scenario(), {"wall.yaw_deg": yaw_deg, "wall.angle_deg": angle_deg})
    )
    t = slide_axis(wall)
    psi = np.radians(yaw_deg)
    assert np.linalg.norm(t) == pytest.approx(1.0, abs=1e-12)
    assert abs(t[2]) < 1e-12 and abs(t @ wall.n) < 1e-12
    assert abs(t @ np.array([-np.sin(psi), np.cos(psi), 0.0])) == pytest.approx(1.0, abs=1e-12)
    assert slide_axis(ground_surface()) is None and slide_axis(None) is None


TAU_MAX = np.array([100.0, 50.0, 20.0, 10.0])
COMPLIANT = np.array([True, True, False, False])
STANDARD = (np.full(4, 1000.0), np.full(4, 30.0))


def solve_result(success: bool) -> WbqpResult:
    """A solve's outcome as the whole-body QP returns it (values typed by hand)."""
    return WbqpResult(
        success=success,
        status="SolutionResult.kSolutionFound" if success else "SolutionResult.kIterationLimit",
        qddot=np.zeros(10),
        forces=[],
        tau=np.array([5.0, -4.0, 3.0, -2.0]),
        K=np.array([40.0, 30.0, 0.0, 0.0]),
        B=np.array([4.0, 3.0, 0.0, 0.0]),
        lam=np.zeros(0),
        solve_time_s=1e-3,
        adaptive=True,
    )


def choose(
    success,
    phase,
    previous_phase,
    v=None,
    result=None,
    rest_elapsed=None,
    config=CFG,
    v_change=None,
):
    """servo_choice at the phase's own posture (no position error), joint rates ``v``,
    after ``result`` (default: :func:`solve_result` of ``success``)."""
    v = np.zeros(4) if v is None else v
    posture = {PRE: Q_INIT, REST: ANCHOR.q}.get(phase, Q_IMPACT)
    return servo_choice(
        solve_result(success) if result is None else result,
        tasks_of(phase, com_ref=PLAN_REF),
        previous_phase,
        q_impact=Q_IMPACT,
        compliant=COMPLIANT,
        standard_gains=STANDARD,
        tau_max=TAU_MAX,
        config=config,
        q_joints=posture,
        v_joints=v,
        rest_elapsed_s=rest_elapsed,
        v_change=v_change,
    )


def test_adaptive_solve_commands_the_qp_gains_around_the_impact_posture():
    c = choose(True, TRACK, IMPACT)
    assert c.kind == SOLVED
    np.testing.assert_array_equal(c.q_ref, Q_IMPACT)
    np.testing.assert_array_equal(c.K, [40.0, 30.0, 0.0, 0.0])
    np.testing.assert_array_equal(c.B, [4.0, 3.0, 0.0, 0.0])
    # The PD law gives the compliant joints their torque: no feed-forward there.
    np.testing.assert_array_equal(c.tau_ff, [0.0, 0.0, 3.0, -2.0])
    np.testing.assert_array_equal(c.tau, [5.0, -4.0, 3.0, -2.0])


def test_reference_offsets_move_the_servo_reference_by_offset_over_k():
    """With reference offsets (torque P = K delta) the servo gets q_impact + P / K, so that
    its law K (q_ref - q) - B qdot is the QP's K e - B qdot + P; a joint with K = 0 keeps
    q_impact (the QP gives it no offset)."""
    result = dataclasses.replace(solve_result(True), offset=np.array([8.0, -3.0, 0.0, 0.0]))
    c = choose(True, TRACK, IMPACT, result=result)
    np.testing.assert_allclose(c.q_ref, Q_IMPACT + np.array([8.0 / 40.0, -3.0 / 30.0, 0, 0]))
    q, v = Q_IMPACT - 0.01, np.full(4, 0.2)
    law = c.K * (c.q_ref - q) - c.B * v
    np.testing.assert_allclose(law, result.K * (Q_IMPACT - q) - result.B * v + result.offset)


@pytest.mark.parametrize("phase", [PRE, REST])
def test_standard_solve_commands_the_stiff_gains_around_the_phase_posture(phase):
    c = choose(True, phase, phase)
    assert c.kind == SOLVED
    np.testing.assert_array_equal(c.q_ref, Q_INIT if phase == PRE else ANCHOR.q)
    np.testing.assert_array_equal(c.K, STANDARD[0])
    np.testing.assert_array_equal(c.B, STANDARD[1])
    np.testing.assert_array_equal(c.tau_ff, [5.0, -4.0, 3.0, -2.0])
    np.testing.assert_array_equal(c.gains_K, [40.0, 30.0, 0.0, 0.0])  # reported: the QP's


def _banded(hold=0.0, rest=0.0):
    return dataclasses.replace(
        CFG,
        rest_velocity_band=rest,
        wbqp=dataclasses.replace(CFG.wbqp, hold_velocity_band=hold),
    )


def test_stiff_gains_of_a_moving_joint_in_rest_stay_within_the_limits():
    """Joint 3 (tau_max 10 N m, feed-forward -2 N m) still at -2 rad/s in REST: the stiff B
    alone would command 60 N m. Its gains are scaled until the command over the 5 ms
    interval (q extrapolated at its rate) just reaches the limit; joint 1 at 0.5 rad/s
    keeps them. Without the hold band (``wbqp.hold_velocity_band: 0``), the bound of the
    tick's velocity alone."""
    v = np.array([0.0, 0.5, 0.0, -2.0])
    c = choose(True, REST, REST, v, config=_banded())
    h = CFG.wbqp.control_dt
    np.testing.assert_array_equal(c.K[:3], STANDARD[0][:3])
    np.testing.assert_array_equal(c.B[:3], STANDARD[1][:3])
    assert c.K[3] / STANDARD[0][3] == pytest.approx(c.B[3] / STANDARD[1][3])  # one factor
    assert c.K[3] < 0.2 * STANDARD[0][3]
    s = np.linspace(0.0, h, 51)
    e = -v[3] * s  # q_ref is the anchor, q moves at v
    tau = c.tau_ff[3] + c.K[3] * e - c.B[3] * v[3]
    assert np.abs(tau).max() == pytest.approx(TAU_MAX[3], rel=1e-12)
    unscaled = c.tau_ff[3] + STANDARD[0][3] * e - STANDARD[1][3] * v[3]
    assert np.abs(unscaled).max() > 5 * TAU_MAX[3]


def worst_interval_excess(choice, v, band, scale, rng, n_paths=300) -> float:
    """Largest |tau(s)| - tau_max of ``choice``'s servo law over the 5 ms interval, along
    ``n_paths`` random velocity paths from the tick's ``v`` (joints at their posture),
    random walks of step ``scale`` clipped to +-``band`` [rad/s], q integrated on a
    0.1 ms grid."""
    h, ds = CFG.wbqp.control_dt, 1e-4
    s = np.arange(0.0, h + ds / 2, ds)
    excess = -np.inf
    for _ in range(n_paths):
        step = np.clip(np.cumsum(rng.normal(0, 1.0, (len(s), 4)) * scale, axis=0), -band, band)
        step[0] = 0.0
        qdot = v + step
        q_moved = np.vstack([np.zeros(4), np.cumsum(qdot[:-1] * ds, axis=0)])
        tau = choice.tau_ff - choice.K * q_moved - choice.B * qdot
        excess = max(excess, float(np.max(np.abs(tau) - TAU_MAX)))
    return excess


def test_the_first_rest_interval_holds_the_limits_for_any_velocity_in_the_band():
    """Entering REST (the tick after TRACK) the stiff gains are bounded over the adaptive
    rows' velocity band: along random velocity paths within +-servo_velocity_jump of the
    tick's (jumps included), integrated on a 0.1 ms grid, every joint's command
    tau_ff + K e(s) - B qdot(s) stays within its limit; the next REST tick, the robot
    still, gets the stiff gains whole."""
    rng = np.random.default_rng(3)
    v = np.array([0.0, 0.5, 0.0, -2.0])
    c = choose(True, REST, TRACK, v)
    band = CFG.wbqp.servo_velocity_jump
    assert np.all(c.K <= STANDARD[0]) and np.all(c.K < STANDARD[0])  # every joint scaled
    assert worst_interval_excess(c, v, band, 1.0, rng) <= 1e-9
    # The band lasts rest_band_s: a later REST tick inside it is bounded the same way, the
    # first one after it, the robot still (the hold bands off), gets the stiff gains whole.
    inside = choose(True, REST, REST, v, rest_elapsed=CFG.rest_band_s - CFG.wbqp.control_dt)
    np.testing.assert_array_equal(inside.K, c.K)
    still = choose(True, REST, REST, rest_elapsed=CFG.rest_band_s, config=_banded())
    np.testing.assert_array_equal(still.K, STANDARD[0])
    # rest_band_s None: the band holds for all of REST, a late tick bounded the same way.
    always = dataclasses.replace(CFG, rest_band_s=None)
    late = choose(True, REST, REST, v, rest_elapsed=10.0, config=always)
    np.testing.assert_array_equal(late.K, c.K)


def test_pre_holds_the_limits_for_a_velocity_changing_as_much_as_over_the_last_interval():
    """PRE, a push accelerating the joints: the tick's velocity v and the last interval's
    change dv = v - v_previous. Along velocity paths that keep changing at up to that
    rate (|qdot(s) - v| <= |dv|, integrated on a 0.1 ms grid) every joint's command
    tau_ff + K e(s) - B qdot(s) stays within its limit with v_change given; without it
    (the tick's velocity extrapolated, no band; the hold band off) some path exceeds one."""
    rng = np.random.default_rng(5)
    result = dataclasses.replace(solve_result(True), tau=np.array([99.5, -49.5, 19.5, -9.5]))
    v, dv = np.array([-0.01, 0.01, -0.01, 0.01]), np.full(4, 0.02)

    def worst(choice):
        return worst_interval_excess(choice, v, dv, 0.3 * dv, rng)

    off = _banded()
    banded = choose(True, PRE, PRE, v, result=result, v_change=dv, config=off)
    assert worst(banded) <= 1e-9
    assert np.all(banded.K <= STANDARD[0]) and np.any(banded.K < STANDARD[0])
    assert worst(choose(True, PRE, PRE, v, result=result, config=off)) > 1e-3
    still = choose(True, PRE, PRE, result=solve_result(True), v_change=np.zeros(4), config=off)
    np.testing.assert_array_equal(still.K, STANDARD[0])  # far from the limits, still


@pytest.mark.parametrize(
    "phase, config",
    [(PRE, _banded(hold=0.3)), (REST, _banded(hold=0.3)), (REST, _banded(rest=0.3))],
    ids=["pre-hold", "rest-hold", "rest-rest"],
)
def test_the_hold_band_keeps_the_limits_where_the_last_interval_showed_no_change(phase, config):
    """A joint held near its limit whose velocity the last interval left unchanged
    (v_change = 0), then moving within +-0.3 rad/s over the coming one (a foot starting to
    tip under a saturated ankle, a wrist slipping on the wall): with the band
    (``wbqp.hold_velocity_band`` in PRE and REST, ``controller.rest_velocity_band`` in
    REST) every joint's command tau_ff + K e(s) - B qdot(s), integrated on a 0.1 ms grid
    along random paths, stays within its limit; with no band some path exceeds one. Far
    from the limits, the robot still, the stiff gains stay whole; nearer, they keep only
    the room the band's own torque K delta h + B delta leaves."""
    rng = np.random.default_rng(11)
    band = 0.3
    result = dataclasses.replace(solve_result(True), tau=np.array([99.5, -49.5, 19.5, -9.5]))
    v = np.array([-0.01, 0.01, -0.01, 0.01])
    h = CFG.wbqp.control_dt
    elapsed = None if phase == PRE else 10.0  # REST long after its entering band

    def worst(choice):
        return worst_interval_excess(choice, v, band, 0.3 * band, rng)

    kwargs = dict(result=result, rest_elapsed=elapsed, v_change=np.zeros(4))
    banded = choose(True, phase, phase, v, config=config, **kwargs)
    assert worst(banded) <= 1e-9
    assert worst(choose(True, phase, phase, v, config=_banded(), **kwargs)) > 1e-3
    still = choose(
        True, phase, phase, result=solve_result(True), rest_elapsed=elapsed, config=config
    )
    K0, B0 = STANDARD
    room = TAU_MAX - np.abs(solve_result(True).tau)
    expected = np.minimum(1.0, room / (K0 * band * h + B0 * band))
    np.testing.assert_allclose(still.K, K0 * expected, rtol=1e-12)
    assert expected[:3].tolist() == [1.0, 1.0, 1.0] and expected[3] < 1.0


def test_the_rest_band_acts_in_rest_only():
    """``controller.rest_velocity_band`` widens REST's band only: in PRE, the robot still
    (joint 3 within the band's torque of its limit), the stiff gains stay whole; in REST
    joint 3's are scaled."""
    config = _banded(rest=0.3)
    pre = choose(True, PRE, PRE, result=solve_result(True), config=config)
    np.testing.assert_array_equal(pre.K, STANDARD[0])
    rest = choose(True, REST, REST, result=solve_result(True), rest_elapsed=10.0, config=config)
    assert rest.K[3] < STANDARD[0][3]


@pytest.mark.parametrize("phase", [IMPACT, TRACK])
def test_failed_first_adaptive_solve_falls_back_to_compliant_gains(phase):
    c = choose(False, phase, PRE)
    assert c.kind == FALLBACK
    np.testing.assert_array_equal(c.q_ref, Q_IMPACT)
    # K = tau_max * 1 /rad and B = tau_max * 0.2 s/rad on the limbs' joints only.
    np.testing.assert_allclose(c.K, [100.0, 50.0, 0.0, 0.0])
    np.testing.assert_allclose(c.B, [20.0, 10.0, 0.0, 0.0])
    np.testing.assert_array_equal(c.tau_ff, np.zeros(4))
    assert c.tau is None  # the reported QP torque stays the last good one
    np.testing.assert_array_equal(c.gains_K, c.K)


@pytest.mark.parametrize(
    ("phase", "previous_phase"),
    [(IMPACT, IMPACT), (TRACK, IMPACT), (TRACK, TRACK), (PRE, PRE), (REST, TRACK), (REST, REST)],
)
def test_failed_solve_holds_the_last_command(phase, previous_phase):
    """After an adaptive command, or in the standard QP, a failure holds what was sent."""
    c = choose(False, phase, previous_phase)
    assert c.kind == HELD
    assert c.q_ref is None and c.K is None and c.tau is None


def test_fallback_gains_scale_with_the_config():
    cfg = ControllerConfig(fallback_stiffness_s=3.0, fallback_damping_s=0.5)
    K, B = fallback_gains(TAU_MAX, COMPLIANT, cfg)
    np.testing.assert_allclose(K, [300.0, 150.0, 0.0, 0.0])
    np.testing.assert_allclose(B, [50.0, 25.0, 0.0, 0.0])


AIM = TrunkAim(joint=1, sign=1.0, radius_m=0.6, lower=-0.6, upper=0.6, lateral=np.array([0.0, 1.0]))


def test_aimed_posture_turns_the_trunk_toward_the_slide_and_only_it():
    """psi = v_lat T / r along the robot's left, antisymmetric in the velocity, no turn
    for a velocity along the robot's heading; every other joint keeps q_init."""
    config = ControllerConfig(aim_time_s=0.9, aim_max_rad=0.6)
    q_init = np.array([0.3, 0.1, -0.2])
    left = aimed_posture(q_init, AIM, [1.5, 0.2, -0.4], config)
    right = aimed_posture(q_init, AIM, [1.5, -0.2, -0.4], config)
    assert left[1] - q_init[1] == pytest.approx(0.2 * 0.9 / 0.6)
    assert right[1] - q_init[1] == pytest.approx(-(left[1] - q_init[1]))
    np.testing.assert_array_equal(left[[0, 2]], q_init[[0, 2]])
    np.testing.assert_array_equal(aimed_posture(q_init, AIM, [2.0, 0.0, -1.0], config), q_init)
    # A joint whose positive angle moves the hands to the right turns the other way.
    down = dataclasses.replace(AIM, sign=-1.0)
    assert aimed_posture(q_init, down, [1.5, 0.2, 0.0], config)[1] == pytest.approx(q_init[1] - 0.3)


def test_aimed_posture_is_capped_and_kept_inside_the_joint_limits():
    q_init = np.array([0.3, 0.1, -0.2])
    capped = ControllerConfig(aim_time_s=0.9, aim_max_rad=0.2)
    assert aimed_posture(q_init, AIM, [0.0, 5.0, 0.0], capped)[1] == pytest.approx(0.3)
    wide = ControllerConfig(aim_time_s=0.9, aim_max_rad=3.0)
    assert aimed_posture(q_init, AIM, [0.0, 5.0, 0.0], wide)[1] == pytest.approx(
        AIM.upper - AIM_LIMIT_MARGIN_RAD
    )
    assert aimed_posture(q_init, AIM, [0.0, -5.0, 0.0], wide)[1] == pytest.approx(
        AIM.lower + AIM_LIMIT_MARGIN_RAD
    )


def test_the_aim_never_turns_past_the_wall_s_line():
    """On a wall yawed the push's way the aim is unchanged; yawed against it, the turn
    stops at the wall's line (psi + wall_yaw), and when the wall is yawed more than the
    aim would turn, there is no turn (the push's yaw already faces the chest to it)."""
    config = ControllerConfig(aim_time_s=0.9, aim_max_rad=0.6)
    q_init = np.array([0.3, 0.1, -0.2])
    psi = 0.2 * 0.9 / 0.6
    v = [1.5, 0.2, 0.0]
    for wall_yaw, turn in ((0.2, psi), (0.0, psi), (-0.1, psi - 0.1), (-0.5, 0.0)):
        yawed = dataclasses.replace(AIM, wall_yaw=wall_yaw)
        assert aimed_posture(q_init, yawed, v, config)[1] - q_init[1] == pytest.approx(turn)
        mirrored = aimed_posture(
            q_init, dataclasses.replace(AIM, wall_yaw=-wall_yaw), [1.5, -0.2, 0.0], config
        )
        assert mirrored[1] - q_init[1] == pytest.approx(-turn)


def test_without_an_aim_pre_holds_q_init():
    q_init = np.array([0.3, 0.1, -0.2])
    off = ControllerConfig(aim_time_s=0.0)
    assert aimed_posture(q_init, AIM, [0.0, 0.5, 0.0], off) is q_init
    assert aimed_posture(q_init, None, [0.0, 0.5, 0.0], ControllerConfig()) is q_init
