"""The paper's result, end to end: the adaptive-compliance closed loop on the wall fall."""

import numpy as np
import pytest

from fallctl.app.simulate import run_fall
from fallctl.config import load_scenario
from fallctl.model.hrp4_class import ROBOT
from fallctl.model.spec import LIMB_NAMES
from fallctl.plant.model_info import load_robot_plant
from fallctl.plant.scene import make_robot_index


@pytest.fixture(scope="module")
def mpc_fall():
    return run_fall(load_scenario(), "adaptive-mpc", duration=1.8, replay=False, plots=False)


@pytest.fixture(scope="module")
def paper_law_fall():
    """The fall under eq. 1's law as printed, the servo reference fixed at q_impact
    (``wbqp.reference_offset_rad: 0``), through the impact."""
    scenario = load_scenario(text="wbqp: {reference_offset_rad: 0.0}")
    return run_fall(scenario, "adaptive-mpc", duration=0.6, replay=False, plots=False)


@pytest.fixture(scope="module")
def robot():
    return make_robot_index(load_robot_plant())


def test_comes_to_rest_on_the_wall(mpc_fall):
    s = mpc_fall.summary
    assert s["impact_time_s"] is not None and s["launch_time_s"] <= s["impact_time_s"]
    assert s["launch_time_s"] > s["impact_time_s"] - 0.03  # predicted at most 15 ms + a tick
    assert s["stop_time_s"] is not None and s["stop_time_s"] > s["impact_time_s"]
    assert s["stop_rule"] == "stop speed"  # the momentum absorbed, not a creep
    assert s["time_to_rest_s"] is not None and s["final_com_speed_mps"] < 0.01
    print(f"\nat rest {s['time_to_rest_s']:.3f} s after impact (paper: about 1.5 s)")
    assert s["both_hands_touched_wall"] and s["feet_on_ground_throughout"]
    assert max(s["peak_strike_force_N"].values()) == 0.0, "no head, trunk or arm strike"
    # From the rest instant on: the planner's stop can fall at the apex of the hands'
    # rebound off the wall (with controller.w_com 100 it came at 0.555 s, the hands
    # landing back at 0.618 s; at 50 it comes at 0.660 s, after they land).
    t, touch = mpc_fall.logs["limb_touch"]
    rest_at = s["impact_time_s"] + s["time_to_rest_s"]
    assert (touch[t >= rest_at][:, :2] > 0.5).all(), "hands stay on the wall at rest"


def test_no_qp_failure_and_plans_held_rarely(mpc_fall):
    s = mpc_fall.summary
    assert s["qp_failures"] == 0
    # A plan every 15 ms from the first until the stop: the planner ran at its rate.
    steps = round((s["stop_time_s"] - s["first_plan_time_s"]) / load_scenario().mpc_period_s)
    assert steps >= 5 and s["planner_plans"] + s["planner_fallbacks"] == steps
    assert s["planner_fallbacks"] <= 2
    assert s["final_phase"] == "rest"


def test_phase_sequence_of_section_vi(mpc_fall):
    t, phase = mpc_fall.logs["phase"]
    phase = phase[:, 0].astype(int)
    order = [p for i, p in enumerate(phase) if i == 0 or p != phase[i - 1]]
    assert order == [0, 1, 2, 3], order  # pre -> impact -> track -> rest
    s = mpc_fall.summary
    t_track = t[np.argmax(phase == 2)]
    assert s["first_plan_time_s"] <= t_track + 1e-9


def test_braking_distance_agrees_with_the_logged_plan_and_state(mpc_fall):
    """The summary's braking distance |sdot0| / (2 k) at the first plan, against the k the
    planner's status port logged then and the CoM velocity of the logged plant state
    (fall_logs, from q and v); and the CoM's travel from there to the planner's stop is of
    that order (the capacity changes as the limbs move, so it is no strict bound)."""
    s = mpc_fall.summary
    t_plan = s["first_plan_time_s"]
    t, status = mpc_fall.logs["planner_status"]
    i = int(np.searchsorted(t, t_plan - 1e-9))
    assert status[i, 0] > 0.5 and (i == 0 or status[i - 1, 0] < 0.5), "first plan logged then"
    assert s["first_plan_k_per_s"] == pytest.approx(status[i, 3], rel=1e-12)
    tv, v = mpc_fall.logs["com_velocity"]
    speed = np.linalg.norm(v[int(np.searchsorted(tv, t_plan - 1e-9))])
    assert s["first_plan_com_speed_mps"] == pytest.approx(speed, rel=1e-9)
    assert s["braking_distance_m"] == pytest.approx(speed / (2 * status[i, 3]), rel=1e-9)
    # The paper's wall is not yawed: its horizontal tangent is the world's y axis.
    vy = v[int(np.searchsorted(tv, t_plan - 1e-9)), 1]
    assert s["first_plan_sideways_speed_mps"] == pytest.approx(abs(vy), rel=1e-9, abs=1e-12)
    tc, com = mpc_fall.logs["com_position"]
    j = int(np.searchsorted(tc, t_plan - 1e-9))
    travel = np.linalg.norm(com[np.searchsorted(tc, s["stop_time_s"])] - com[j])
    d = s["braking_distance_m"]
    print(f"\nbraking distance {100 * d:.1f} cm, CoM travel to the stop {100 * travel:.1f} cm")
    assert 0.5 * d < travel < 10 * d  # paper's fall: 2.5 and 2.8 cm


def test_damping_dominates_stiffness_at_impact(paper_law_fall, robot):
    """Paper Fig. 4-5: at impact the error is near zero while the joints move fast, so
    the damping term B qdot carries the compliant torque, not K e.

    Under the paper's law (fixed reference). With fallctl's default moving references the
    offset's torque K delta carries it instead, B ~ 0 (README, "Where this departs").

    The split is set to OSQP's tolerance: at the impact the gains barely change the cost,
    and the solver stops where its warm start leads. Summed over this window, B qdot / K e
    was 2.35 with eps 1e-3 and 1.40 with eps 5e-4 (same code, one program at the
    point capacity), 1.77 with eps 1e-3 and one program per point count: the claim
    checked is the paper's, damping above stiffness.
    """
    s = paper_law_fall.summary
    t, gains = paper_law_fall.logs["gains"]
    tx, x = paper_law_fall.logs["state"]
    nq = 7 + len(robot.joint_names)
    n = len(robot.joint_names)
    q_ref = x[np.searchsorted(tx, s["launch_time_s"]), :nq][robot.q_index]
    window = (t >= s["launch_time_s"]) & (t <= s["impact_time_s"] + 0.01)
    k_part = b_part = 0.0
    for i in np.flatnonzero(window):
        xi = x[np.searchsorted(tx, t[i])]
        q, v = xi[:nq][robot.q_index], xi[nq:][robot.v_index]
        k_part += np.abs(gains[i, :n] * (q_ref - q)).sum()
        b_part += np.abs(gains[i, n:] * v).sum()
    print(
        f"\nfirst 30 ms after impact: sum |K e| = {k_part:.0f} N m, sum |B qdot| = {b_part:.0f} N m"
    )
    assert b_part > k_part


def test_commanded_torques_stay_near_the_limits(mpc_fall, robot):
    """The QP bounds K e - B qdot over each 5 ms interval the servos hold its gains (for a
    velocity band, ``servo_bound``): on the paper's fall the command, before saturation,
    stays within the limits at every 1 ms servo step, the impact included."""
    t, tau = mpc_fall.logs["tau_commanded"]
    ratio = np.abs(tau) / robot.tau_max
    assert ratio.max() <= 1.0
    _, applied = mpc_fall.logs["tau_applied"]
    assert np.all(np.abs(applied) <= robot.tau_max + 1e-9)


def test_the_rest_is_still_and_the_palms_forces_steady(mpc_fall):
    """At rest the joints are still and each palm's force steady from one 1 ms step to the
    next. With one box per palm (point contact at its deepest corner) the contact point
    jumped between two corners 56 mm apart every few steps and the wrists kept moving at
    0.05 rad/s, the palm forces changing by 1.3-2.2 N a step."""
    assert mpc_fall.summary["rest_joint_speed_radps"] < 1e-3
    t, forces = mpc_fall.logs["limb_forces"]
    rest = t > t[-1] - 0.5
    for hand in ("lh", "rh"):
        i = LIMB_NAMES.index(hand)
        f = np.linalg.norm(forces[rest, 3 * i : 3 * i + 3], axis=1)
        assert f.min() > 10.0  # leaning on the wall
        assert np.abs(np.diff(f)).max() < 0.05


def test_summary_reports_the_controller_figures(mpc_fall):
    s = mpc_fall.summary
    for key in (
        "planner_fallbacks",
        "qp_failures",
        "stop_time_s",
        "peak_stiffness_Nm_per_rad",
        "peak_damping_Nms_per_rad",
        "qp_solve_time_median_ms",
        "qp_ticks_over_period",
        "qp_overrun_action",
        "planner_steps_over_period",
        "planner_overrun_action",
    ):
        assert key in s
    # Deadline accounting: a tick (snapshot to command) contains its solve.
    assert s["qp_solve_time_median_ms"] <= s["qp_tick_time_p50_ms"]
    assert s["qp_tick_time_p50_ms"] <= s["qp_tick_time_p99_ms"] <= s["qp_tick_time_max_ms"]
    over = s["qp_ticks_over_period"]
    assert 0 <= over <= s["qp_solves"]
    assert (over > 0) == (s["qp_tick_time_max_ms"] > 1e3 * s["control_period_s"])
    # The ticks' CPU time (this thread's) is within their wall time: late by the CPU clock
    # implies late by the wall clock.
    assert 0 < s["qp_tick_cpu_time_max_ms"] <= s["qp_tick_time_max_ms"] + 0.05
    assert s["qp_ticks_over_period_cpu"] <= over
    # The ticks' and steps' total is a part of the run: more than its longest tick and
    # than the median tick times the solves, less than the run's own wall time.
    for stem, count in (("qp_tick", s["qp_solves"]), ("planner_step", s["planner_steps"])):
        total = s[f"{stem}_time_total_s"]
        assert 1e-3 * s[f"{stem}_time_max_ms"] <= total < s["wall_time_s"]
        assert total >= 0.5 * (count - 1) * 1e-3 * s[f"{stem}_time_p50_ms"]
    assert s["qp_tick_time_total_s"] + s["planner_step_time_total_s"] < s["wall_time_s"]
    compliant = [j.name for j in ROBOT.joints if j.group in LIMB_NAMES]
    assert set(s["peak_stiffness_Nm_per_rad"]) == set(compliant)
    assert max(s["peak_damping_Nms_per_rad"].values()) > 0


@pytest.mark.parametrize("controller", ["adaptive-qp", "low-pd"])
def test_other_controllers_run_the_fall(controller):
    r = run_fall(load_scenario(), controller, duration=0.9, replay=False, plots=False)
    s = r.summary
    assert s["impact_time_s"] is not None and not s["nan_detected"] and s["error"] is None
    assert max(s["peak_strike_force_N"].values()) == 0.0
    if controller == "adaptive-qp":
        assert s["qp_failures"] == 0 and "planner_plans" not in s
