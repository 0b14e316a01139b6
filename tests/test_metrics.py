"""Fall metrics: known answers on synthetic logs, then every controller on the paper's fall."""

import math

import numpy as np
import pytest

from fallctl.app.metrics import (
    FallMetrics,
    com_travel,
    compute_metrics,
    impact_time,
    limb_impulse_vectors,
    limb_impulses,
    peak_limb_forces,
    posture_error,
    saturation_times,
    torque_ratio_peaks,
)
from fallctl.model.spec import LIMB_NAMES

DT = 0.001
LH, RH, LF, RF = (LIMB_NAMES.index(c) for c in ("lh", "rh", "lf", "rf"))


def synthetic_logs(n_q: int = 3, T: int = 1001) -> dict:
    """A 1 s log at 1 ms: the right hand hits the wall at t = 0.300 s.

    rh force: (300, 0, 400) N (|F| = 500) from t = 0.301 s on (the step that ends there);
    lf carries 200 N up throughout; joint 0 commands 15 N m (limit 10) for 100 samples,
    joint 1 -30 N m (limit 20) for 50; the CoM moves 0.12 m along x and comes back
    0.02 m; the speed stays below 1 cm/s from t = 0.701 s; the trunk touches with 5 N.
    """
    t = np.arange(T) * DT
    f = np.zeros((T, 12))
    f[t > 0.3 + 1e-9, 3 * RH : 3 * RH + 3] = [300.0, 0.0, 400.0]
    f[:, 3 * LF + 2] = 200.0
    wall = np.zeros((T, 4))
    wall[t >= 0.3 - 1e-9, RH] = 1.0
    touch = wall.copy()
    touch[:, [LF, RF]] = 1.0
    tau = np.full((T, n_q), 5.0)
    tau[100:200, 0] = 15.0
    tau[200:210, 0] = 10.0  # at the limit: not saturated
    tau[500:550, 1] = -30.0
    s = np.zeros((T, 3))
    s[:, 0] = np.interp(t, [0.0, 0.3, 0.5, 0.7, 1.0], [0.0, 0.1, 0.22, 0.2, 0.2])
    v = np.zeros((T, 3))
    v[:, 0] = np.where(t < 0.5, 1.0, 0.005)
    v[700, 0] = 0.02  # one blip above the rest speed at t = 0.700 s
    n_plant_q = n_q + 2  # joints sit at plant indices 2.. (a stand-in for the base)
    x = np.zeros((T, 2 * n_plant_q))
    q_final = np.array([0.1, -0.1, 0.2])[:n_q]
    x[:, 2 : 2 + n_q] = np.clip((t[:, None] - 0.3) / 0.5, 0.0, 1.0) * q_final
    strikes = np.zeros((T, 4))
    strikes[600:610, 2] = 5.0  # trunk
    strikes[620, 0] = 100.0  # arm
    strikes[630, 3] = 0.5  # head, below the 1 N threshold
    logs = {
        "limb_forces": f,
        "wall_touch": wall,
        "limb_touch": touch,
        "tau_commanded": tau,
        "com_position": s,
        "com_velocity": v,
        "state": x,
        "strike_forces": strikes,
    }
    return {k: (t.copy(), val) for k, val in logs.items()}


TAU_MAX = np.array([10.0, 20.0, 50.0])
Q_INDEX = np.array([2, 3, 4])
JOINTS = ("J0", "J1", "J2")


def metrics_of(logs, **kw) -> FallMetrics:
    return compute_metrics(
        logs, tau_max=TAU_MAX, q_index=Q_INDEX, joint_names=JOINTS, rest_speed_mps=0.01, **kw
    )


def test_impact_time_prefers_the_wall_then_the_floor():
    logs = synthetic_logs()
    assert impact_time(logs) == pytest.approx(0.3)
    t, wall = logs["wall_touch"]
    logs["wall_touch"] = (t, np.zeros_like(wall))
    touch = logs["limb_touch"][1].copy()
    touch[:, RH] = 0.0
    touch[t >= 0.45 - 1e-9, LH] = 1.0  # the left hand lands on the floor
    logs["limb_touch"] = (t, touch)
    assert impact_time(logs) == pytest.approx(0.45)
    touch[:, LH] = 0.0
    assert impact_time(logs) is None  # the feet alone are no impact


def test_peak_forces_and_impulses_known_answers():
    t, f = synthetic_logs()["limb_forces"]
    np.testing.assert_allclose(peak_limb_forces(f), [0.0, 500.0, 200.0, 0.0], atol=1e-12)
    # 50 ms of a constant 500 N: 25 N s, along (0.6, 0, 0.8)
    J = limb_impulse_vectors(t, f, 0.3)
    np.testing.assert_allclose(J[RH], [15.0, 0.0, 20.0], rtol=1e-9)
    np.testing.assert_allclose(limb_impulses(t, f, 0.3), [0.0, 25.0, 10.0, 0.0], rtol=1e-9)
    # a window off the sample grid weighs its partial first and last steps
    np.testing.assert_allclose(limb_impulses(t, f, 0.3004, 0.0101)[LF], 200.0 * 0.0101, rtol=1e-9)
    # the window starts before the force does: only 0.3 .. 0.32 carries it
    assert limb_impulses(t, f, 0.28, 0.04)[RH] == pytest.approx(500.0 * 0.02, rel=1e-9)


def test_impulse_of_a_ramp_is_the_backward_rectangle_sum():
    t = np.arange(0, 0.2, DT)
    f = np.zeros((len(t), 12))
    f[:, 3 * LH] = 1000.0 * t  # F_x = a t
    got = limb_impulse_vectors(t, f, 0.1, 0.05)[LH, 0]
    k = np.arange(101, 151)  # samples whose step (t_{k-1}, t_k] lies in (0.1, 0.15]
    assert got == pytest.approx(np.sum(1000.0 * k * DT) * DT, rel=1e-9)
    # and it converges to the integral a (b^2 - a^2) / 2 at O(dt)
    assert abs(got - 1000.0 * (0.15**2 - 0.1**2) / 2) < 1000.0 * 0.05 * DT


def test_torque_ratio_and_saturation_time():
    t, tau = synthetic_logs()["tau_commanded"]
    np.testing.assert_allclose(torque_ratio_peaks(tau, TAU_MAX), [1.5, 1.5, 0.1])
    # 100 and 50 samples held 1 ms each; |tau| = tau_max does not count
    np.testing.assert_allclose(saturation_times(t, tau, TAU_MAX), [0.1, 0.05, 0.0], rtol=1e-9)


def test_com_travel_and_posture_error():
    logs = synthetic_logs()
    t, s = logs["com_position"]
    # from 0.1 m at impact to 0.22 m and back to 0.2 m: the travel is the farthest, 0.12 m
    assert com_travel(t, s, 0.3) == pytest.approx(0.12, abs=1e-9)
    assert com_travel(t, s, 0.5) == pytest.approx(0.02, abs=1e-9)
    tx, x = logs["state"]
    q = x[:, Q_INDEX]
    assert posture_error(tx, q, 0.3) == pytest.approx(math.sqrt((0.01 + 0.01 + 0.04) / 3))
    assert posture_error(tx, q, 1.0) == 0.0


def test_compute_metrics_on_synthetic_logs():
    m = metrics_of(synthetic_logs())
    assert m.impact_time_s == pytest.approx(0.3)
    assert m.time_to_rest_s == pytest.approx(0.701 - 0.3)  # after the 0.700 s blip
    assert m.com_travel_m == pytest.approx(0.12, abs=1e-9)
    assert m.impulse_Ns["rh"] == pytest.approx(25.0) and m.impulse_Ns["lh"] == 0.0
    assert m.peak_torque_ratio == pytest.approx(1.5) and m.peak_torque_joint in ("J0", "J1")
    assert m.max_saturated_s == pytest.approx(0.1)
    assert m.strikes == {"arm": True, "leg": False, "trunk": True, "head": False}
    assert m.failure  # a trunk strike
    assert m.final_com_speed_mps == pytest.approx(0.005)


def test_failure_needs_a_trunk_or_head_strike():
    logs = synthetic_logs()
    t, strikes = logs["strike_forces"]
    strikes = strikes.copy()
    strikes[:, 2] = 0.0
    logs["strike_forces"] = (t, strikes)
    m = metrics_of(logs)
    assert m.strikes["arm"] and not m.failure
    assert not metrics_of(logs, strike_threshold_N=200.0).strikes["arm"]


def test_never_at_rest_and_no_impact():
    logs = synthetic_logs()
    t, v = logs["com_velocity"]
    v = v.copy()
    v[-1, 0] = 0.5
    logs["com_velocity"] = (t, v)
    assert metrics_of(logs).time_to_rest_s is None
    for key in ("wall_touch", "limb_touch"):
        logs[key] = (t, np.zeros((len(t), 4)))
    m = metrics_of(logs)
    assert m.impact_time_s is None and m.time_to_rest_s is None
    assert m.com_travel_m is None and m.posture_error_rad is None
    assert all(v is None for v in m.impulse_Ns.values())
    assert m.peak_force_N["rh"] == pytest.approx(500.0)  # not relative to the impact


def test_row_is_flat_and_complete():
    row = metrics_of(synthetic_logs()).as_row()
    assert all(not isinstance(v, dict | list | np.ndarray) for v in row.values())
    assert row["impulse_50ms_rh_Ns"] == pytest.approx(25.0)
    assert row["torque_ratio_J1"] == pytest.approx(1.5)
    assert row["saturated_J1_s"] == pytest.approx(0.05)
    assert row["saturated_joints"] == 2 and row["strike_trunk"] is True
    assert len(row) == 15 + 4 + 2 * 4 + 2 * 4 + 2 * len(JOINTS)
    # synthetic logs without angular_momentum: the angular columns are there, empty
    assert row["peak_angular_momentum_Nms"] is None and row["trunk_rotation_rad"] is None
    # the support columns are there; the rest figure needs the joints' state columns
    assert 0.0 <= row["hand_support_fraction"] <= 1.0
    assert row["rest_joint_speed_radps"] is None


# --- on simulated falls -------------------------------------------------------------------


@pytest.fixture(scope="module")
def robot_index():
    from fallctl.plant.model_info import load_robot_plant
    from fallctl.plant.scene import make_robot_index

    return make_robot_index(load_robot_plant())


def test_robot_only_index_matches_the_scene(robot_index):
    """The comparison reads joint angles with the robot-only plant's q_index."""
    from fallctl.config import load_scenario
    from fallctl.diagrams.wall_fall import MakeFallDiagram

    scene_robot = MakeFallDiagram(load_scenario(), "pd").scene.robot
    np.testing.assert_array_equal(scene_robot.q_index, robot_index.q_index)
    np.testing.assert_array_equal(scene_robot.tau_max, robot_index.tau_max)


def test_metrics_agree_with_summary_and_momentum_balance(pd_fall, robot_index):
    logs, s = pd_fall.logs, pd_fall.summary
    m = compute_metrics(
        logs,
        tau_max=robot_index.tau_max,
        q_index=robot_index.q_index,
        joint_names=robot_index.joint_names,
        rest_speed_mps=0.01,
    )
    assert m.impact_time_s == s["impact_time_s"]
    assert m.time_to_rest_s == s["time_to_rest_s"]
    assert m.peak_torque_ratio == pytest.approx(s["peak_torque_ratio"], rel=1e-12)
    for c in LIMB_NAMES:
        assert m.peak_force_N[c] == pytest.approx(s["peak_contact_force_N"][c], rel=1e-12)
    # eq. 37 over the 50 ms window: sum_c J_c + J_push + M g dt = M (sdot(t1) - sdot(t0))
    t, p = logs["com_momentum"]
    _, f = logs["limb_forces"]
    _, push = logs["push_force"]
    k0 = int(np.searchsorted(t, m.impact_time_s))
    k1 = int(np.searchsorted(t, m.impact_time_s + 0.05 - 1e-9))
    window = t[k1] - t[k0]
    mass = robot_index.mass
    J = limb_impulse_vectors(t, f, t[k0], window).sum(axis=0)
    J += limb_impulse_vectors(t, np.hstack([push, np.zeros((len(t), 9))]), t[k0], window)[0]
    J += mass * np.array([0.0, 0.0, -9.81]) * window
    dp = p[k1] - p[k0]
    assert np.linalg.norm(dp) > 20.0  # the hands take most of the fall's momentum here
    np.testing.assert_allclose(J, dp, atol=0.02 * np.abs(p).max())


@pytest.mark.parametrize("controller", ["pd", "low-pd", "adaptive-qp", "adaptive-mpc"])
def test_every_controller_yields_every_metric(controller, robot_index):
    from fallctl.app.simulate import run_fall
    from fallctl.config import load_scenario
    from fallctl.plant.robot_model import load_robot_plant

    r = run_fall(load_scenario(), controller, duration=0.8, replay=False, plots=False)
    m = compute_metrics(
        r.logs,
        tau_max=robot_index.tau_max,
        q_index=robot_index.q_index,
        joint_names=robot_index.joint_names,
        rest_speed_mps=0.01,
        state_v_index=load_robot_plant().num_positions() + robot_index.v_index,
    )
    row = m.as_row()
    missing = [k for k, v in row.items() if v is None and k != "time_to_rest_s"]
    assert not missing, missing
    assert 0.3 < m.impact_time_s < 0.6
    assert m.time_to_rest_s is None or 0.0 <= m.time_to_rest_s < 0.8 - m.impact_time_s
    # both hands land and take momentum; a 39 kg robot at ~1 m/s brings ~40 kg m/s
    assert min(m.impulse_Ns["lh"], m.impulse_Ns["rh"]) > 5.0
    assert 0.0 < m.com_travel_m < 0.3
    assert not m.failure and len(m.torque_ratio) == 34
    assert all(0.0 <= v <= 0.8 for v in m.saturated_s.values())


def test_command_start_ratio_separates_growth_between_ticks():
    """One joint, commands held 5 samples: B = 2 N m s/rad with qdot jumping from 1 to
    4 rad/s inside the second interval. At the commands' first samples |tau| is 2 N m
    (ratio 0.2); within the interval the law reaches 8 N m (0.8)."""
    from fallctl.app.metrics import command_start_torque_ratio
    from fallctl.systems.servo import servo_law

    T = 15
    v = np.ones(T)
    v[7:10] = 4.0  # the jump, after the second command's first sample (index 5)
    command = np.zeros((T, 5))
    command[:, 3] = 2.0  # B
    command[5:10, 4] = 1e-9  # a new command (its feed-forward differs) at 5 and at 10
    tau = servo_law(np.zeros((T, 1)), v[:, None], command)
    tau_max = np.array([10.0])
    assert command_start_torque_ratio(tau, command, tau_max) == pytest.approx(0.2)
    assert torque_ratio_peaks(tau, tau_max)[0] == pytest.approx(0.8)
    assert command_start_torque_ratio(np.zeros((0, 1)), np.zeros((0, 5)), tau_max) == 0.0
