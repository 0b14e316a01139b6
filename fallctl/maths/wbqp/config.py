"""Weights, task gains, bounds and solver settings of the whole-body QP (eq. 1)."""

from __future__ import annotations

from dataclasses import dataclass

from fallctl.errors import ScenarioError


@dataclass(frozen=True)
class WbqpConfig:
    """Weights, task gains, bounds and solver settings of the whole-body QP.

    Task residuals are accelerations: the CoM task's in [m/s^2], the posture task's in
    [rad/s^2], the contact task's in [m/s^2]; ``w_lambda`` is per [N^2]; ``w_gain`` per
    unit of the scaled gains (fractions of K_max, B_max); ``w_qddot`` regularises all
    accelerations [(rad/s^2)^-2]. ``com_kp`` [1/s^2], ``com_kd`` [1/s], ``posture_kp``
    [1/s^2] and ``posture_kd`` [1/s] turn position/velocity errors into desired
    accelerations; ``contact_damping`` [1/s] is k_v. ``stiffness_max_over_tau`` [1/rad] and
    ``damping_max_over_tau`` [s/rad] set K_max = tau_max * stiffness_max_over_tau and
    B_max = tau_max * damping_max_over_tau, B_max also capped at ``servo_damping_cap``
    H_ii / ``servo_dt`` so that the explicit 1 ms servo stays stable. The servo applies
    the law at 1 ms with the gains held for ``control_dt`` [s] (the control period)
    while q and qdot move: with B_max = 5 tau_max s/rad and the bound at the tick only,
    the commanded torque of the wrists overshot their limits 3-17 times between ticks.
    The QP therefore bounds K e - B qdot over the whole interval (``servo_bound``),
    for any joint velocity within ``servo_velocity_jump`` [rad/s] of the tick's (0 keeps
    only the tick's bound and that on the end of the interval with q extrapolated at
    constant qdot). The default 3 rad/s is above qddot_max x control_dt = 2.5 rad/s
    (every acceleration the QP may choose) and covers the wrist that jumped by 3 rad/s in
    5 ms at a hand impact (scenarios/friction_1.0: 1.17 tau_max with a 2.5 rad/s band,
    1.00 with 4). The limb joints' velocity change within an interval of the adaptive
    phases is larger still at times (5611 intervals of the 22 runs of scenarios/: median
    0.2, 99th percentile 4.0, largest 11 rad/s), but a wider band lowers the damping the
    impact may use: over the paper's impact (launch to impact + 10 ms) sum |B qdot| /
    sum |K e| is 8.1 with no band, 1.31 at 2.5, 1.10 at 3, 0.93 at 3.5, 0.82 at 4 and
    0.71 at 5 rad/s, stiffness overtaking damping against the paper's Fig. 4-5 from
    3.5 rad/s on. ``landing_jump_per_speed`` [rad/s per m/s] widens the band only on the
    joints of a limb that lands within the interval, to kappa times its fastest closing
    corner's speed (``impact_band``: a wrist's jump at a hand landing was 1.2-3.2 rad/s
    per m/s of the palm's approach, median 1.8). On the 200 falls of
    ``campaigns/landing_band.yaml`` (adaptive-mpc) kappa = 2.5 took the falls within the
    torque limits from 179 to 196 and within 1.1 tau_max from 187 to 200 (largest peak
    1.58 -> 1.10), but those at rest with no trunk or head strike from 166 to 165 and the
    strikes from 26 to 27 (paired: 5 rests lost, 4 gained); kappa = 3: 197, 199, 163, 27.
    2.5 is the default: the rests moved within the campaign's noise (paired, 5 lost and 4
    gained; on the tree with the deferred polytope vertices 6 and 3, McNemar's exact
    p = 0.51, success 74.5 -> 80.0 %), while staying within the torque limits is the
    method's promise; 0 keeps one band for every joint (the runs before, bit for bit).
    ``hold_velocity_band`` [rad/s] (fallctl's extension: eq. 1's bound over the servo
    interval, ``servo_bound``, carried to the standard QP, which the paper does not
    bound between ticks): the standard mode's band (PRE, and REST after its
    entering band ``controller.rest_band_s``; ``controller.rest_velocity_band`` may widen
    REST's): its stiff gains are scaled, per joint and only as far as needed, so that the
    PD law stays within the limits over the coming interval for any velocity within this
    much of the tick's, besides the change the last interval had
    (``controller.servo_choice``). Why: the tick sees a joint's velocity every 5 ms only,
    and a joint held at its limit can change it within an interval far more than between
    the last two ticks. On the G1 (the first 40 falls of campaigns/g1_wall_mc.yaml,
    adaptive-mpc) 15 of the 28 falls at rest without a strike went over the limits, 12 of
    them in the standard mode: 5 at an ankle pitch held at 34.5 of its 35 N m during the
    push, whose velocity changed by 0.019 rad/s within an interval after 0.003 over the
    last (a foot starting to tip; 1.0002 tau_max at the interval's end), and 7 at wrists
    in REST (``controller.rest_velocity_band``). Measured on the 200 falls of
    campaigns/g1_wall_mc.yaml (adaptive-mpc, before REST's band): 0.1 rad/s took the
    falls within the limits from 78 to 134, the same 131 rests without a strike (10
    gained, 10 lost), success 29.0 -> 50.0 % (43 gained, 1 lost); on the HRP-4-class
    robot it changed no outcome of campaigns/wall_mc.yaml's 200 falls (194 of them the
    same to the bit) nor of campaigns/wall_wide.yaml's 100. The price: a joint within
    K delta h + B delta of its limit keeps only the room left (the G1's ankle 0.32 N m
    of 35 at 0.1 rad/s); a joint farther from its limit keeps the stiff gains whole.
    ``qddot_max``
    [rad/s^2] bounds joint accelerations, ``force_max`` [N] each generator weight.
    ``daqp_miss``: what a tick does when DAQP cannot finish (iteration limit, cycling):
    "clarabel" (default) redoes it with Clarabel (exact; on the G1 with reference offsets,
    whose failing programs have Hessians of condition ~6e11, a miss took 0.2-0.5 s with
    DAQP at 10000 iterations, most of it DAQP's own); "hold" reports the tick failed, and
    the controller holds its last command (``controller.servo_choice``), as a real-time
    loop whose solver missed its deadline would; both count the misses
    (``qp_solver_fallbacks``). On the G1's fall s0000 of campaigns/g1_wall_mc.yaml with
    reference offsets, "hold" held 99 ticks and the fall ended with strikes at 4.8x a
    wrist's limit, where "clarabel" came to rest within the limits.
    ``daqp_iter_limit``: DAQP's iterations before a miss. The misses run to it: 10000 took
    200 ms of a failing G1 program (1000: 13 ms, 100: 1.7 ms), and the G1 fall above took
    29-46 s of wall time for 3 s at 10000, 8.5 s at 1000 (158 misses, every one redone by
    Clarabel, the largest tick 57 ms).
    ``hessian_damping`` [-]: hessian_damping times the Hessian's largest diagonal entry
    is added to its diagonal (``steps.damp_hessian``), so that no direction is flatter
    than that fraction of the stiffest; 0 is eq. 1's cost as it stands. On the 400 falls of
    campaigns/reference_offsets.yaml the QP ticks DAQP missed went from 51 (fixed reference)
    and 62 (offsets) to 0, the largest tick from 73 and 113 ms of CPU to 8.8 and 9.7 ms;
    on the G1 with reference offsets from 4303 misses in 20 falls of
    campaigns/g1_wall_mc.yaml (a median of 184 a fall, 10 s of wall time per 3 s fall) to
    none in 40 (3.7 s).
    ``reference_offset_rad`` [rad]: fallctl's departure from eq. 1, on by default (0.5; 0
    is the paper's law about the fixed posture at impact, tau = K (q_impact - q) - B qdot).
    Each compliant joint's servo reference may move by delta, |delta| <= reference_offset_rad,
    in the adaptive phases: tau = K (q_impact + delta - q) - B qdot, still a position
    servo, whose law can then push a joint where the task needs it and not only pull it
    back toward q_impact or resist its motion. The QP's variable is the offset's torque
    p = K delta (linear, where K delta with both variables would be bilinear), with
    |p| <= reference_offset_rad K and the torque over the servo interval bounded with p in
    it (``steps.gain_rows``); the servo gets q_impact + p / K. The law changes character:
    on the paper's fall, from launch to 10 ms after the impact, sum |B qdot| is 1 N m and
    sum |K e| 7 N m with offsets, against 241 and 37 N m without (the paper's Fig. 4-5,
    damping dominating), and 10 ms after the impact the stiffness summed over the joints
    is 0.8 against 22.6 kN m/rad: a soft spring about a moved reference, the offset
    carrying the torque as a torque-controlled joint would. Measured on the 200 falls of
    campaigns/reference_offsets.yaml (adaptive-mpc, this tree): at rest without a trunk or
    head strike 179 against 173 (8 gained, 2 lost), strikes 19 against 27, within the
    torque limits 195 against 198, all 200 within 1.1x both (largest 1.09 against 1.01).
    On 40 falls of campaigns/g1_wall_mc.yaml: 30 against 2, strikes 9 against 38, within
    1.1x 38 against 20 (largest 1.19 against 2.43). 0.25 and 1.0 rad saved as many of the
    fixed reference's failed falls (8 and 7 of 28, on an earlier tree) as 0.5, with more
    torque above the limits on them (25 and 25 of 28 within, against 27 at 0.5).
    ``w_reach`` [(m/s^2)^-2] (3 by default, 0 turns it off), ``reach_gap_m`` [m],
    ``reach_speed_mps`` and ``reach_min_speed_mps`` [m/s], ``reach_kp`` and ``reach_kd``
    [1/s]: the reach task of TRACK (fallctl's extension, ``fallctl.maths.wbqp.reach``,
    where it is measured), on the patch corners of each limb off its surface within
    reach_gap_m: they approach it along its normal at min(v_max, v_min + k_p d), k_d the
    rate of the velocity tracking.
    ``solver``: "daqp" (default: a dense active-set method, exact, see
    `fallctl.maths.dense_qp`), "clarabel" (interior point through Drake, exact, 10-60x
    slower) or "osqp" (first-order, through Drake). ``eps_abs``, ``eps_rel``, ``max_iter``:
    OSQP's tolerances (scaled units) and iteration limit. OSQP at 1e-3 leaves the
    *objective* within 1e-3 of the optimum, but this program's Hessian spans 8 orders of
    magnitude and the solution itself can be far off: replaying the TRACK ticks of a
    randomised wall fall, its CoM acceleration was 0.82 m/s^2 (median) from the optimum
    while the task asked 2-3 m/s^2, enough to let the robot fall sideways off the wall
    (1e-5: 0.02 m/s^2 but 13 ms per solve).
    ``w_angular_momentum`` [(N m)^-2] and
    ``angular_momentum_kd`` [1/s]: the centroidal angular-momentum task (fallctl's
    extension, on when ``Tasks.L_ref`` is set), |A_L qddot + Adot_L v - kd (L_ref - L)|^2:
    L about the CoM driven to L_ref at the rate kd. 1 (N m)^-2 against the CoM task's
    10 (m/s^2)^-2: the HRP-4-class robot's centroidal inertia at the wall impact has
    eigenvalues 1.2, 6.1, 6.3 kg m^2 (A_L's base angular columns), so a whole-body
    rotation residual of 1 rad/s^2 weighs 1.4-39 against a CoM residual of 1 m/s^2's 10.
    OSQP options: no polishing (it prints on every
    solve with no active row), ``adaptive_rho_interval`` 25 (OSQP's default adapts rho on
    measured setup time, so two runs of one fall could differ; a fixed interval does not).
    """

    w_com: float = 10.0
    w_posture: float = 0.1
    w_gain: float = 1.0
    w_lambda: float = 1e-3
    w_qddot: float = 1e-3
    w_tau: float = 1e-6
    w_contact: float = 100.0
    w_angular_momentum: float = 1.0
    angular_momentum_kd: float = 10.0
    contact_damping: float = 20.0
    com_kp: float = 100.0
    com_kd: float = 20.0
    posture_kp: float = 25.0
    posture_kd: float = 10.0
    stiffness_max_over_tau: float = 50.0
    damping_max_over_tau: float = 1.0
    servo_damping_cap: float = 0.9
    servo_dt: float = 0.001
    control_dt: float = 0.005
    servo_velocity_jump: float = 3.0
    hold_velocity_band: float = 0.1
    landing_jump_per_speed: float = 2.5
    qddot_max: float = 500.0
    force_max: float = 5000.0
    reference_offset_rad: float = 0.5
    w_reach: float = 3.0
    reach_gap_m: float = 0.3
    reach_speed_mps: float = 0.5
    reach_min_speed_mps: float = 0.1
    reach_kp: float = 5.0
    reach_kd: float = 20.0
    daqp_miss: str = "clarabel"
    daqp_iter_limit: int = 1000
    hessian_damping: float = 1e-10
    solver: str = "daqp"
    eps_abs: float = 1e-3
    eps_rel: float = 1e-3
    max_iter: int = 4000

    def __post_init__(self):
        if not self.reference_offset_rad >= 0.0:
            raise ScenarioError(
                f"WbqpConfig.reference_offset_rad = {self.reference_offset_rad} must be >= 0 [rad]"
            )
        if not self.w_reach >= 0.0:
            raise ScenarioError(f"WbqpConfig.w_reach = {self.w_reach} must be >= 0")
        for name in (
            "reach_gap_m",
            "reach_speed_mps",
            "reach_min_speed_mps",
            "reach_kp",
            "reach_kd",
        ):
            if not getattr(self, name) > 0.0:
                raise ScenarioError(f"WbqpConfig.{name} = {getattr(self, name)} must be > 0")
        if not self.reach_min_speed_mps <= self.reach_speed_mps:
            raise ScenarioError(
                f"WbqpConfig.reach_min_speed_mps = {self.reach_min_speed_mps} must be <= "
                f"reach_speed_mps = {self.reach_speed_mps} [m/s]"
            )
        if not 0.0 <= self.hessian_damping < 1.0:
            raise ScenarioError(
                f"WbqpConfig.hessian_damping = {self.hessian_damping} must be in [0, 1)"
            )
        if self.daqp_miss not in DAQP_MISSES:
            raise ScenarioError(
                f"WbqpConfig.daqp_miss: unknown {self.daqp_miss!r} (one of "
                f"{', '.join(DAQP_MISSES)})"
            )
        if self.solver not in WBQP_SOLVERS:
            raise ScenarioError(
                f"WbqpConfig.solver: unknown {self.solver!r} (one of {', '.join(WBQP_SOLVERS)})"
            )


WBQP_SOLVERS = ("daqp", "clarabel", "osqp")
DAQP_MISSES = ("clarabel", "hold")


__all__ = ["DAQP_MISSES", "WBQP_SOLVERS", "WbqpConfig"]
