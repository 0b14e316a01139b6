"""The whole-body controller's rules, as pure functions (paper section VI and eq. 1).

Phases:

- PRE (before the impact is launched): the standard QP holding the pre-impact posture;
- IMPACT (launched, no plan yet): the adaptive QP with every task removed but the
  minimisation of the stiffness and damping;
- TRACK (a plan arrived): the adaptive QP tracking the planner's CoM trajectory, with a
  low-weight posture task toward the posture at impact. The plan is tracked from the
  first hand contact on: the planner is launched on the *predicted* contact and its first
  plan can arrive before the hands touch, when only the feet could brake (tracking it
  then made the QP stiffen the legs to the gain bounds);
- REST (the planner's stopping criterion fired): back to the standard QP, the posture
  weight increased and the CoM task a set-point at the CoM position of the stop. The
  posture reference is the posture of the stop, not the one at impact: with the hands
  held on the wall, pulling toward the impact posture kept a lateral sway going.

Without a planner (``adaptive-qp``, ref. [8]) TRACK damps the CoM velocity instead of
following a plan (an instantaneous task with no foresight: sddot_ref = 0, sdot_ref = 0,
no position target), and REST starts when the CoM speed falls below ``v_stop``.

Three rules, each a function of plain values, so that they are tested without a
Simulator: :func:`next_phase` (the phase transitions), :func:`phase_tasks` (what the
whole-body QP of eq. 1 is asked in each phase) and :func:`servo_choice` (what the joint
servos get after a solve, or after a failed one). :class:`fallctl.systems.wbc.
WholeBodyController` reads its ports, calls them and stores the result.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fallctl.maths.lmpc.recombine import CREEP_SPEED_MPS, CREEP_TIME_S, STOP_SPEED_MPS, com_stopped
from fallctl.maths.wbqp.qp import Tasks, WbqpConfig, WbqpResult
from fallctl.maths.wbqp.servo_bound import fixed_gain_scale
from fallctl.model.spec import LIMB_NAMES

PRE, IMPACT, TRACK, REST = 0, 1, 2, 3
PHASES = ("pre", "impact", "track", "rest")

# PRE's trunk aim (ControllerConfig.aim_time_s, aim_max_rad; :func:`aimed_posture`): 0.38 s
# is 0.67 rad per m/s of sideways CoM speed on the HRP-4-class robot (the docstring's).
AIM_TIME_S = 0.38
AIM_MAX_RAD = 0.6
# The CoM task's weight along a wall's horizontal line, in units of w_com (ControllerConfig).
COM_SLIDE_FACTOR = 5.0
# Room left to the trunk yaw joint's limits [rad]: the stiff servo never drives it onto them.
AIM_LIMIT_MARGIN_RAD = 0.02


@dataclass(frozen=True)
class ControllerConfig:
    """Task weights per phase and the fallback gains of the whole-body controller.

    ``posture_kp_pre`` [1/s^2] / ``posture_kd_pre`` [1/s]: the posture gains of the
    standard QP (before the impact and at rest), stiff enough to hold the pre-impact
    posture under the push (the paper assumes the pre-impact phase done; at the default
    25 / 10 the hips yielded 15 deg) and the rest posture still (at 25 / 10 the arms'
    yaw and roll and the body's lateral sway drifted at 1-2 cm/s).
    ``w_posture_impact`` and ``impact_velocity_jump`` [rad/s]: fallctl's departure from
    the impact phase of section VI, off by default (0 and None: "all tasks are removed but
    the minimisation of the stiffness and damping", with the configured servo band). A
    positive weight keeps the posture task on q_impact in IMPACT; a band bounds its servo
    commands for larger velocity jumps. Why they exist (Unitree G1, paper's wall fall,
    3 s): with the paper's impact phase the G1's elbows get K = B = 0 at the impact and
    fold at 12-20 rad/s, through 100 deg in 0.15 s (its arms' reflected inertia is about
    1/400 of the HRP-4-class's), and the robot slides down the wall with trunk and head
    strikes. A posture task in IMPACT (weight 30) holds it (no strike, at rest 1.68 s
    after impact) but the wrists' and elbows' commands reach 2.1x their limits in the
    first 5 ms, as their velocities jump by 5-7 rad/s; bounding them over an 8 rad/s band
    keeps 1.37x and the strikes come back. On 40 randomised G1 falls
    (campaigns/g1_wall_mc.yaml) a weight of 30 left 33 with a trunk or head strike against
    38 without it. The HRP-4-class fall barely moves either way (at rest 0.920-0.960 s
    against 0.946 s, torque ratio 0.79-1.04).
    ``w_posture_track`` / ``w_posture_rest``: posture weight in TRACK ("relatively low",
    against the CoM task, 10 when it was chosen) and in REST ("increased"). At 1 the robot on a
    vertical wall rolled sideways at 1-3 cm/s under the re-anchored plans and never
    stopped; 3 brought every wall fall of scenarios/ to rest.
    ``w_com``: the weight of the CoM task in eq. 1's QP, in TRACK and REST (section VI names
    the task, not its weight), against the sticking contacts' ``wbqp.w_contact`` (100), the
    posture's ``w_posture_track`` and ``w_gain``. It decides the falls pushed sideways onto
    one foot: the plan then asks more sideways braking than the stance foot can give (the
    FDQP's wedge bound), and the QP trades that task against the posture's. At 10, the
    earlier default, the posture won: on sample s0030 of campaigns/wall_mc.yaml (a 432 N
    push 9 deg off the wall's normal) the CoM kept 0.21 m/s sideways and rolled past the
    stance foot's toe edge (0.17 m out) 0.7 s after the impact, and the robot turned 150 deg
    onto the floor; at 100 the sideways speed fell from 0.28 to 0.04 m/s within 0.55 s and
    the CoM stopped 0.14 m out, inside that edge. Rests without a trunk or head strike
    (adaptive-mpc, the pads' corner spheres) on the 200 falls of campaigns/wall_mc.yaml and
    of campaigns/g1_wall_mc.yaml: 179 and 134 at 10, 183 and 142 at 30, 185 and 141 at 50,
    187 and 137 at 100; on wall_mc 183 at 300 and 159 at 1000 (7 falls over the torque
    limits, largest 3.26x: the QP then trades the sticking contacts for the CoM). 50, the
    middle of the plateau both robots share, is the default. Within the torque limits at 50:
    200 and 168 (200 and 172 at 10).
    ``com_slide_factor``: fallctl's extension of eq. 1's CoM task, beyond the paper (whose
    task weighs every direction alike): in TRACK and REST its component along the hands'
    surface, on the horizontal line of a wall (:func:`fallctl.maths.surfaces.slide_axis`),
    is weighted ``com_slide_factor`` times ``w_com`` (1: alike; a level surface, a ground
    fall, has no such line). Why: leaning on a wall, the CoM's motion into the wall and
    down is stopped by the contacts themselves, but along the wall only friction stops
    it. Once the impact's normal forces have passed, the FDQP's wedge bound leaves the
    plan no braking capacity there (k = 0) while the plan still asks 4-9 m/s^2 along the
    wall; eq. 1's least squares trades that against the task's other two directions and
    the posture, and a slide left at 0.2-0.4 m/s rolls the robot over its leading foot.
    In sample s0110 of campaigns/wall_mc.yaml (413 N, 12 deg off the wall's normal) the
    CoM still slid along the wall at 0.26 m/s 0.26 s after the impact and at 0.17 m/s
    0.46 s after it, and the robot rolled off its leading foot and struck the trunk; at
    a factor of 5 those were 0.16 and -0.01 m/s, and it was at rest 0.76 s after the
    impact. On the 200 falls of campaigns/wall_mc.yaml (adaptive-mpc) a factor of 5
    (the default) against 1: at rest with no trunk or head strike 194 against 189 (5
    gained, none lost), all 200 within the torque limits either way (factors 2 and 10:
    192 and 194); on sets never used to choose it, the 100 of campaigns/wall_wide.yaml
    89 against 87 and the G1's 200 of campaigns/g1_wall_mc.yaml 151 against 148.
    ``aim_time_s`` [s] and ``aim_max_rad`` [rad]: fallctl's pre-impact trunk aim, beyond
    the paper (which takes the pre-impact posture as given): in PRE the trunk's yaw joint
    turns toward the CoM's sideways motion, psi = v_lat aim_time_s / r, capped at
    ``aim_max_rad``, never past the line of a yawed wall (psi is kept between 0 and psi +
    wall_yaw) and 0.02 rad inside the joint's limits (:func:`aimed_posture`; r: how far
    the hands move sideways per radian of that joint; 0 turns it off).
    Why: the push acts behind the trunk's yaw axis, so its sideways part also yaws the
    robot, and the hands land one after the other; the first takes the impact alone, the
    robot turns about it, the trailing hand peels off and the robot is left on its
    leading foot, whose torque-limited polytope cannot carry M g (eq. 22 infeasible).
    Turned toward the slide, the chest undoes that yaw: in 7 of the 10 falls of
    campaigns/wall_mc.yaml that the aim at 0.85 s saves, the hands' impulses over the first
    50 ms become nearly equal (|J_lh - J_rh| / (J_lh + J_rh) from 0.40-1.00 to 0.05-0.25),
    both feet are down a median 0.47 of the first second after the impact (0.0 without
    it), and the planning steps with eq. 22 infeasible fall from 99 to 21. On a wall
    yawed against the push the push's yaw already turns the chest toward the wall, and
    turning it back made one hand land first: hence the wall clip.
    The gain: on the 15 falls of campaigns/wall_mc.yaml that failed without the aim,
    psi = k v_lat [rad, v_lat in m/s] saved 2 with k = 0.4, 5 with 0.67, 8 with 1.0 and
    11 with 1.5, 8 with 2.5 and 1 with the opposite sign (-0.67); with k = 0.67 and 1.0
    none of the 25 falls that held with the largest sideways push was lost. The default
    0.38 s is k = 0.67 at the HRP-4-class robot's r = 0.564 m, the largest tried that
    lost none of the 25; 0.85 s (k = 1.5), the best on wall_mc.yaml alone, lost falls on
    the sets it was not chosen on. Rests without a trunk or head strike (adaptive-mpc)
    against the aim off: campaigns/wall_mc.yaml 189 against 185 (4 gained, none lost);
    campaigns/wall_wide.yaml, never used to choose, 87 against 86 (default arm), 80
    against 80 (paper's law), 86 against 84 (arms); the G1's 200 (campaigns/g1_wall_mc.yaml)
    148 against 141 (14 gained, 7 lost), 169 within the torque limits against 168.
    Without the wall clip, 0.38 s gave 190 on wall_mc.yaml but 84 against 86 on
    wall_wide.yaml (its 4 losses all on walls yawed 9-14 deg against the push), and
    0.85 s gave 195, 84 and 129 against 141 on the G1.
    ``w_gain``: gain minimisation;
    ``fallback_stiffness_s`` [1/rad] and ``fallback_damping_s`` [s/rad]: the compliant
    gains K = tau_max * fallback_stiffness_s, B = tau_max * fallback_damping_s used when a
    QP fails with no earlier adaptive command to hold; ``v_stop`` [m/s]: the stop speed
    of the planner-free variant (``Scenario.stop_speed_mps``), ``v_creep`` [m/s] or None
    and ``creep_time_s`` [s] its creep rule (``Scenario.creep_speed_mps``).
    ``angular_momentum``: the centroidal angular-momentum task (damp L about the CoM,
    L_ref = 0; gain and weight in `WbqpConfig`) in the phases that have the CoM task
    (TRACK, REST); derived from ``planner.angular_momentum``.
    ``compliant_limbs``: the limbs whose joints follow eq. 1's PD law with K and B as
    variables in the adaptive phases (the set S); every other joint, the trunk's always,
    is torque controlled there (the QP's torque, held for the control period). The paper
    makes all four limbs compliant (the default: the HRP-4's servos are position
    controlled, and the PD law can only pull a joint back toward q_impact or resist its
    motion). fallctl's option for a robot with joint torque control: ``[lf, rf]`` leaves
    the arms torque controlled. On the 200 falls of campaigns/torque_arms.yaml
    (adaptive-mpc) it took the rests without a trunk or head strike from 172 to 184 (16 gained, 4
    lost) and the strikes from 27 to 16, mostly falls going sideways along the wall (at
    0.3 m/s and more, 15 of 24 against 5), with 195 against 197 falls within the torque
    limits (largest 1.11, a wrist as REST starts).
    ``reach_limbs``: the limbs the reach task (``wbqp.w_reach`` > 0,
    `fallctl.maths.wbqp.reach`) may bring back onto their surfaces (default all four).
    ``rest_band_s`` [s] or None: for this long after REST starts (its first tick always;
    None: all of REST) the stiff gains are scaled for any joint velocity within
    ``wbqp.servo_velocity_jump`` of the tick's over the coming interval, not only for the
    tick's: the stiff servo takes over a torque the adaptive law held, and the joint's
    velocity changes within the first intervals more than its tick value says. Later in
    REST a hand resting at the edge of its friction cone can stick and slip every other
    1 ms step, its wrist's velocity alternating within each interval (a G1 wrist pitch
    went 0.99 -> 1.03 tau_max within an interval, 1.4 s into REST), which None covers. On
    the 200 falls of campaigns/wall_mc.yaml (adaptive-mpc, fixed references): the first
    interval only (0.005): 196 falls within the torque limits against 195 without the
    band, no rest changed; 0.02 s: 197, no rest changed. With moving references
    (``wbqp.reference_offset_rad`` 0.5) and the last interval's velocity change
    (``servo_choice``'s ``v_change``): 199 within the limits with 0.02 s and with None
    (195 with 0.02 s before the velocity change), the same 179 rests without a strike;
    on the 100 falls of campaigns/wall_wide.yaml 82 rests with 0.02 s, 80 with None (two
    falls still creeping at 2-4 cm/s at 3 s), every fall within the limits both ways; on
    the G1's 40 falls (campaigns/g1_offsets.yaml) 18 within the limits with 0.02 s, 23
    with None (11 before the velocity change), the same 28 rests. The price of None: a
    joint whose feed-forward is within B servo_velocity_jump of its limit holds its rest
    posture with scaled-down stiff gains.
    ``rest_velocity_band`` [rad/s]: after ``rest_band_s``, REST's stiff gains are bounded
    for any velocity within this much of the tick's (and ``wbqp.hold_velocity_band``, the
    standard mode's, if larger): the stick-slip above, far smaller than the entering
    band's 3 rad/s. On the G1 a wrist yaw held at 4.7-4.95 of its 5 N m, its hand on the
    wall, changed its velocity by up to 0.21 rad/s within an interval after 0.02 over
    the last; 0.3 rad/s covers it at a price of K delta h + B delta = 0.2 N m of the
    wrist's room. Measured on the 200 falls of campaigns/g1_wall_mc.yaml (adaptive-mpc),
    with ``wbqp.hold_velocity_band`` 0.1: within the limits 147 against 134 with 0 (78
    with neither band), the same 131 rests without a strike; success 113 against 100 (58
    with neither). REST's band, not PRE's: the same 0.3 rad/s in PRE too (as
    ``wbqp.hold_velocity_band``) gave the G1 148 and 118 but lost the HRP-4-class robot 3
    rests of campaigns/wall_mc.yaml's 200 and gained 1 (a saturated chest yaw held less
    stiffly through the push changes the fall), where PRE's 0.1 changed none. With both
    bands (0.1, 0.3) the HRP-4-class robot's outcomes are those without them on
    campaigns/wall_mc.yaml (200 falls, 179 the same to the bit) and
    campaigns/wall_wide.yaml (100, 89).
    """

    w_posture_pre: float = 1.0
    posture_kp_pre: float = 400.0
    posture_kd_pre: float = 40.0
    w_posture_impact: float = 0.0
    impact_velocity_jump: float | None = None
    w_posture_track: float = 3.0
    w_posture_rest: float = 10.0
    w_com: float = 50.0
    w_gain: float = 1.0
    fallback_stiffness_s: float = 1.0
    fallback_damping_s: float = 0.2
    v_stop: float = STOP_SPEED_MPS
    v_creep: float | None = CREEP_SPEED_MPS
    creep_time_s: float = CREEP_TIME_S
    wbqp: WbqpConfig = field(default_factory=WbqpConfig)
    angular_momentum: bool = False
    compliant_limbs: tuple[str, ...] = LIMB_NAMES
    reach_limbs: tuple[str, ...] = LIMB_NAMES
    rest_band_s: float | None = 0.02
    rest_velocity_band: float = 0.3
    com_slide_factor: float = COM_SLIDE_FACTOR
    aim_time_s: float = AIM_TIME_S
    aim_max_rad: float = AIM_MAX_RAD


@dataclass(frozen=True)
class PlannerStatus:
    """What the controller reads of the planner: a plan exists; its stop fired."""

    has_plan: bool
    stopped: bool


def next_phase(
    phase: int,
    *,
    launched: bool,
    hand_touch: bool,
    com_velocity,
    planner: PlannerStatus | None,
    v_stop: float,
    creeping: bool = False,
) -> int:
    """The phase of this tick from the previous one (section VI, module docstring).

    Parameters
    ----------
    phase : int
        The previous tick's phase (PRE, IMPACT, TRACK or REST).
    launched : bool
        The impact detector has launched (it latches).
    hand_touch : bool
        A hand touches now. Hand contact is latched by the phase: once in TRACK or REST
        the robot has had it, even if a hand bounces off.
    com_velocity : array_like, shape (3,)
        Measured CoM velocity sdot [m/s], world frame; used only without a planner.
    planner : PlannerStatus or None
        The planner's status, None for the planner-free controller (adaptive-qp).
    v_stop : float
        Rest speed [m/s] of the planner-free controller (paper: 1 cm/s).
    creeping : bool
        The planner-free controller's creep rule fired (the CoM below ``v_creep`` for
        ``creep_time_s``, :func:`fallctl.maths.lmpc.recombine.slow_since`): REST too.

    Returns
    -------
    int
        PRE before the launch. With a planner: REST once its stop fired, TRACK once a plan
        exists *and* a hand has touched (a plan arriving before the first hand contact
        keeps IMPACT), IMPACT otherwise. Without: REST, latched, once |sdot| < v_stop in
        TRACK (or once ``creeping`` there); TRACK from the first hand contact; IMPACT
        before.
    """
    if not launched:
        return PRE
    had_hand_contact = phase in (TRACK, REST) or hand_touch
    if planner is not None:
        if planner.stopped:
            return REST
        return TRACK if (planner.has_plan and had_hand_contact) else IMPACT
    if phase == REST or (phase == TRACK and (creeping or com_stopped(com_velocity, v_stop))):
        return REST
    return TRACK if had_hand_contact else IMPACT


@dataclass(frozen=True)
class RestAnchor:
    """Where and when REST started: time [s], CoM s [m] (world), joint posture [rad]."""

    t: float
    s: np.ndarray
    q: np.ndarray


def rest_anchor(phase: int, anchor: RestAnchor | None, t: float, s, q_joints) -> RestAnchor | None:
    """The rest anchor, latched at the first tick in REST (None before).

    ``t`` [s], ``s`` [m] the CoM (world frame) and ``q_joints`` [rad] of this tick are
    copied when REST starts; later ticks keep the first anchor.
    """
    if phase != REST or anchor is not None:
        return anchor
    return RestAnchor(t, np.array(s, float), np.array(q_joints, float))


@dataclass(frozen=True)
class TrunkAim:
    """The joint PRE's trunk aim turns (a robot's fact, :mod:`fallctl.plant.trunk_aim`).

    ``joint``: its index over the joints (table order); ``sign``: +1 when a positive angle
    moves the hands toward the robot's left (its axis up, the hands in front), -1 when
    toward its right; ``radius_m`` [m]: how far the hands' midpoint moves along the
    robot's left per radian, at the pre-impact posture (the lever arm from the axis);
    ``lower``, ``upper`` [rad]: its position limits; ``lateral``: the robot's left, a
    horizontal unit vector (world x, y) at the pre-impact posture; ``wall_yaw`` [rad]:
    the turn from the robot's heading (toward its left) that squares the chest to the
    hands' surface, None when that surface is level (a fall onto the ground).
    """

    joint: int
    sign: float
    radius_m: float
    lower: float
    upper: float
    lateral: np.ndarray
    wall_yaw: float | None = None


def aimed_posture(q_init, aim: TrunkAim | None, com_velocity, config: ControllerConfig):
    """PRE's posture reference [rad]: ``q_init`` with the trunk turned toward the slide.

    The reference of eq. 1's posture task in PRE, and of the stiff servos there.
    psi = sign v_lat aim_time_s / r, capped at ``aim_max_rad``, v_lat [m/s] the CoM
    velocity along ``aim.lateral``; the joint's reference q_init + psi is kept
    AIM_LIMIT_MARGIN_RAD inside its limits. ``q_init`` itself without an aim joint or
    with ``aim_time_s`` 0. fallctl's extension (ControllerConfig's docstring has why).
    """
    if aim is None or config.aim_time_s <= 0.0:
        return q_init
    v_lat = float(aim.lateral @ np.asarray(com_velocity, float)[:2])
    psi = np.clip(v_lat * config.aim_time_s / aim.radius_m, -config.aim_max_rad, config.aim_max_rad)
    if aim.wall_yaw is not None:
        # Never past the wall's line: on a wall yawed against the push, the push's own
        # yaw already turns the chest toward it.
        squared = psi + aim.wall_yaw
        psi = np.clip(psi, min(0.0, squared), max(0.0, squared))
    q = np.array(q_init, float)
    lo, hi = aim.lower + AIM_LIMIT_MARGIN_RAD, aim.upper - AIM_LIMIT_MARGIN_RAD
    q[aim.joint] = np.clip(
        q[aim.joint] + aim.sign * psi, min(lo, q[aim.joint]), max(hi, q[aim.joint])
    )
    return q


@dataclass(frozen=True)
class PhaseTasks:
    """The whole-body QP's tasks for a phase and its mode (adaptive: K, B variables).

    ``reach``: the phase brings the limbs off their surfaces onto them (the controller
    adds the reach task of :mod:`fallctl.maths.wbqp.reach`, which needs the tick's
    contacts and corners).
    """

    tasks: Tasks
    adaptive: bool
    reach: bool = False


def phase_tasks(
    phase: int,
    config: ControllerConfig,
    *,
    q_init,
    q_impact,
    com_now,
    com_ref=None,
    rest: RestAnchor | None = None,
    slide_axis=None,
) -> PhaseTasks:
    """The task table of eq. 1 per phase (section VI).

    Parameters
    ----------
    phase : int
        This tick's phase.
    config : ControllerConfig
        Weights and posture gains.
    q_init : array_like
        Pre-impact posture [rad] over the joints (PRE's reference).
    q_impact : array_like
        Posture at the impact's launch [rad] (TRACK's low-weight reference).
    com_now : array_like, shape (3,)
        Current CoM s [m], world frame: the damping task's position without a planner.
    com_ref : tuple of three arrays or None
        The planner's (s_ref [m], sdot_ref [m/s], sddot_ref [m/s^2]) at this tick, world
        frame; None without a planner. In REST it is the planner's set-point at its stop.
    rest : RestAnchor or None
        The anchor of REST (its posture is REST's reference; its CoM the set-point
        without a planner). Required in REST: :func:`rest_anchor` latches it on the
        first REST tick, before the tasks are made.
    slide_axis : array_like, shape (3,), or None
        The unit horizontal direction along the hands' surface
        (:func:`fallctl.maths.surfaces.slide_axis`), None for a level one: TRACK's and
        REST's CoM task weighs it ``com_slide_factor`` times more.

    Returns
    -------
    PhaseTasks
        PRE: standard QP, posture q_init at ``posture_kp_pre`` / ``posture_kd_pre``.
        IMPACT: adaptive QP with only the gain minimisation ``w_gain`` (the acceleration
        regulariser too is removed: w_qddot = 0; the contacts stay).
        TRACK: adaptive QP, CoM task on the plan (or sdot_ref = sddot_ref = 0 at the
        current s without a planner), posture q_impact at ``w_posture_track``, ``w_gain``,
        and the reach task on the limbs off their surfaces when ``wbqp.w_reach`` > 0.
        REST: standard QP, CoM set-point, posture of the rest anchor at
        ``w_posture_rest`` with the PRE posture gains. TRACK and REST add the
        angular-momentum damping task (L_ref = 0) when ``config.angular_momentum``, and
        weigh the CoM task ``com_slide_factor`` times more along ``slide_axis``.
    """
    if phase == PRE:
        return PhaseTasks(
            Tasks(
                q_ref=q_init,
                w_posture=config.w_posture_pre,
                posture_kp=config.posture_kp_pre,
                posture_kd=config.posture_kd_pre,
            ),
            adaptive=False,
        )
    if phase == IMPACT:
        # "All tasks are removed but the minimisation of the stiffness and damping"
        # (section VI): the acceleration regulariser too, the contacts stay.
        # fallctl's option: keep the posture task on q_impact (ControllerConfig).
        posture = config.w_posture_impact > 0.0
        return PhaseTasks(
            Tasks(
                q_ref=q_impact if posture else None,
                w_posture=config.w_posture_impact if posture else None,
                w_gain=config.w_gain,
                w_qddot=0.0,
                servo_velocity_jump=config.impact_velocity_jump,
            ),
            adaptive=True,
        )
    slide = _com_slide(config, slide_axis)
    if phase == TRACK:
        return _track_tasks(config, q_impact, com_now, com_ref, slide)
    return _rest_tasks(config, rest, com_ref, slide)


def _com_slide(config: ControllerConfig, slide_axis):
    if slide_axis is None or config.com_slide_factor == 1.0:
        return None
    return np.asarray(slide_axis, float), float(config.com_slide_factor)


def _track_tasks(config: ControllerConfig, q_impact, com_now, com_ref, slide) -> PhaseTasks:
    zero3 = np.zeros(3)
    com_task = tuple(com_ref) if com_ref is not None else (com_now, zero3, zero3)
    return PhaseTasks(
        Tasks(
            com=com_task,
            q_ref=q_impact,
            w_com=config.w_com,
            w_posture=config.w_posture_track,
            w_gain=config.w_gain,
            L_ref=np.zeros(3) if config.angular_momentum else None,
            com_slide=slide,
        ),
        adaptive=True,
        reach=config.wbqp.w_reach > 0.0,
    )


def _rest_tasks(config: ControllerConfig, rest: RestAnchor, com_ref, slide) -> PhaseTasks:
    zero3 = np.zeros(3)
    target = com_ref[0] if com_ref is not None else rest.s
    return PhaseTasks(
        Tasks(
            com=(target, zero3, zero3),
            q_ref=rest.q,
            w_com=config.w_com,
            w_posture=config.w_posture_rest,
            posture_kp=config.posture_kp_pre,
            posture_kd=config.posture_kd_pre,
            L_ref=np.zeros(3) if config.angular_momentum else None,
            com_slide=slide,
        ),
        adaptive=False,
    )


def fallback_gains(tau_max, compliant, config: ControllerConfig):
    """The compliant fallback gains (K [N m/rad], B [N m s/rad]) over the joints.

    K = tau_max * ``fallback_stiffness_s``, B = tau_max * ``fallback_damping_s`` on the
    compliant joints (``compliant``: boolean mask), zero elsewhere.
    """
    tau_max = np.asarray(tau_max, float)
    K = np.where(compliant, tau_max * config.fallback_stiffness_s, 0.0)
    B = np.where(compliant, tau_max * config.fallback_damping_s, 0.0)
    return K, B


HELD, SOLVED, FALLBACK = "held", "solved", "fallback"


@dataclass(frozen=True)
class ServoChoice:
    """What the joint servos get after a tick's solve.

    ``kind``: SOLVED (a new command from the QP), FALLBACK (the compliant fallback
    gains) or HELD (the previous command is kept: every other field is None).
    ``q_ref`` [rad], ``K`` [N m/rad], ``B`` [N m s/rad], ``tau_ff`` [N m]: the command
    (v_ref is 0); ``gains_K``, ``gains_B``, ``tau``: what the controller reports as its
    gains and QP torques (``tau`` None: unchanged).
    """

    kind: str
    q_ref: np.ndarray | None = None
    K: np.ndarray | None = None
    B: np.ndarray | None = None
    tau_ff: np.ndarray | None = None
    gains_K: np.ndarray | None = None
    gains_B: np.ndarray | None = None
    tau: np.ndarray | None = None


def servo_choice(
    result: WbqpResult,
    plan: PhaseTasks,
    previous_phase: int,
    *,
    q_impact,
    compliant,
    standard_gains,
    tau_max,
    config: ControllerConfig,
    q_joints,
    v_joints,
    rest_elapsed_s: float | None = None,
    v_change=None,
) -> ServoChoice:
    """The servo command after a solve of eq. 1, or the fallback when it failed.

    Parameters
    ----------
    result : WbqpResult
        This tick's solve.
    plan : PhaseTasks
        The tasks and mode it was solved with.
    previous_phase : int
        The phase of the previous tick: IMPACT or TRACK means an adaptive command was
        sent before and is the one to hold.
    q_impact : array_like
        Posture at the launch [rad], the reference of the adaptive PD law.
    compliant : array_like of bool
        The joints whose gains are QP variables (S, the limbs' joints).
    standard_gains : tuple of two arrays
        The fixed stiff servo gains (K [N m/rad], B [N m s/rad]) of the standard mode.
    tau_max : array_like
        Torque limits [N m] over the joints.
    config : ControllerConfig
        Fallback gains; its ``wbqp.control_dt`` [s] is the time a command is held.
    q_joints, v_joints : array_like
        The joints' positions [rad] and velocities [rad/s] at this tick.
    rest_elapsed_s : float or None
        Time since REST started [s] (0 on its first tick), None outside REST: the stiff
        gains are bounded over the velocity band while it is below ``rest_band_s``
        (throughout REST when that is None).
    v_change : array_like or None
        |qdot - qdot of the previous tick| [rad/s] per joint (None: no previous tick):
        the standard mode bounds its stiff gains for any velocity within that much of
        the tick's over the coming interval too, the velocity change the last interval
        had (a push accelerating a joint held at its limit).

    Returns
    -------
    ServoChoice
        Solved, adaptive: q_ref = q_impact with the QP's K and B (plus the reference
        offsets delta = p / K, ``WbqpConfig.reference_offset_rad``), the QP torque as
        feed-forward on the non-compliant joints only (the compliant ones get theirs
        from the PD law). Solved, standard: the phase's posture with the fixed stiff
        gains and the QP torque as feed-forward: a position-controlled robot, as a real
        HRP-4 is (torque control alone, held for 5 ms between ticks, let the arms' yaw
        and roll and a lateral sway drift and grow at rest, 1-4 cm/s, whatever the
        posture gains of the QP). The stiff gains are scaled down per joint, only as far
        as keeping the commanded torque within the limits over the coming interval needs
        (:func:`~fallctl.maths.wbqp.servo_bound.fixed_gain_scale`: a joint still moving
        fast when REST starts; over the velocity band ``wbqp.servo_velocity_jump`` too
        for REST's first ``rest_band_s``, over ``controller.rest_velocity_band`` after
        them, over ``wbqp.hold_velocity_band`` throughout and over ``v_change``); a still
        robot far from its limits gets them whole.
        Failed, adaptive, with no adaptive command before: the compliant
        fallback gains around q_impact. Failed otherwise: hold the last command.
    """
    n = len(tau_max)
    if result.success:
        if plan.adaptive:
            q_ref = np.asarray(q_impact, float)
            if result.offset is not None:
                # The reference offsets' torque K delta as the servo reference
                # q_impact + delta (K = 0 carries no offset: the QP bounds |p| by K delta_max).
                K = np.asarray(result.K, float)
                safe = np.where(K > 0.0, K, 1.0)
                q_ref = q_ref + np.where(K > 0.0, result.offset / safe, 0.0)
            command = (q_ref, result.K, result.B, np.where(compliant, 0.0, result.tau))
        else:
            K0, B0 = standard_gains
            e = np.asarray(plan.tasks.q_ref) - np.asarray(q_joints)
            h = config.wbqp.control_dt
            # REST's first intervals are bounded over the adaptive rows' velocity band:
            # the stiff servo takes over a torque the adaptive law held, and the joint's
            # velocity can change within an interval more than its tick value says.
            entering = previous_phase in (IMPACT, TRACK) or (
                rest_elapsed_s is not None
                and (config.rest_band_s is None or rest_elapsed_s < config.rest_band_s - 1e-9)
            )
            if entering:
                band = config.wbqp.servo_velocity_jump
            else:
                band = config.rest_velocity_band if rest_elapsed_s is not None else 0.0
            band = max(band, config.wbqp.hold_velocity_band)
            if v_change is not None:
                band = np.maximum(band, np.abs(np.asarray(v_change, float)))
            c = fixed_gain_scale(K0, B0, e, v_joints, result.tau, tau_max, h, band)
            command = (plan.tasks.q_ref, K0 * c, B0 * c, result.tau)
        return ServoChoice(SOLVED, *command, result.K, result.B, result.tau)
    if plan.adaptive and previous_phase not in (IMPACT, TRACK):
        K, B = fallback_gains(tau_max, compliant, config)
        return ServoChoice(FALLBACK, q_impact, K, B, np.zeros(n), K, B)
    return ServoChoice(HELD)
