"""The landing limb's servo band (``impact_band``): which limb lands, its band, its effect.

The last tests integrate one joint by hand at the servo's 1 ms over a control period
whose velocity jumps as a wrist's did at a hand landing, under the gains the whole-body
QP chooses with and without the landing band.
"""

import dataclasses

import numpy as np
import pytest

from fallctl.maths.controller import ControllerConfig
from fallctl.maths.surfaces import Surface
from fallctl.maths.wbqp.impact_band import closing_speed, landing_band
from fallctl.maths.wbqp.qp import Tasks, WbqpConfig, WholeBodyQP

H_STEP = 0.005  # [s] control period
DT_SERVO = 0.001  # [s]
WALL = Surface("wall", np.zeros(3), np.array([1.0, 0.0, 0.0]), np.eye(3))


def _corners(gaps_m, normal_rates_mps):
    """Corners at ``gaps_m`` from WALL, one generalised velocity per corner's normal rate."""
    k = len(gaps_m)
    points = np.column_stack([gaps_m, np.arange(k) * 0.01, np.zeros(k)])
    J = np.zeros((3 * k, k))
    J[3 * np.arange(k), np.arange(k)] = 1.0  # corner i's x velocity is v_i
    return points, J, np.asarray(normal_rates_mps, float)


@pytest.mark.parametrize(
    ("gaps_mm", "rates", "expected"),
    [
        ([3.0, 6.0, -1.0, -1.0], [-1.0, -1.0, -0.5, 0.2], 1.0),  # lands in 3 ms < 5 ms
        ([3.0, 6.0, -1.0, -1.0], [-0.5, -1.0, -0.4, 0.2], 0.4),  # only the closing one in
        ([6.0, 8.0, 2.0, -1.0], [-1.0, -1.0, 0.1, 0.3], 0.0),  # none within 5 ms
        ([-2.0, -2.0, -2.0, -2.0], [0.0, 0.1, 0.2, 0.0], 0.0),  # in, not closing
    ],
)
def test_closing_speed_counts_the_corners_that_land_within_the_interval(gaps_mm, rates, expected):
    """A corner counts when v_n < 0 and d + v_n h <= 0: hand-solved cases around h."""
    points, J, v = _corners(np.asarray(gaps_mm) * 1e-3, rates)
    assert closing_speed(points, J, v, WALL, H_STEP) == pytest.approx(expected, abs=1e-15)


def test_landing_band_widens_only_the_landing_limbs_joints():
    """max(Delta_0, kappa |v_n|) on the landing limb's joints; Delta_0 elsewhere, and on a
    limb landing so slowly that kappa |v_n| < Delta_0."""
    joints = {"lh": np.array([0, 1]), "rh": np.array([2, 3]), "lf": np.array([4]), "rf": [5]}
    band = landing_band({"lh": 0.0, "rh": 2.0, "lf": 0.5, "rf": 0.0}, joints, 7, 3.0, 2.5)
    np.testing.assert_array_equal(band, [3.0, 3.0, 5.0, 5.0, 3.0, 3.0, 3.0])


def _one_wrist(band_floor=None):
    """A wrist-like joint at rest (tau_max 12 N m, H_ii 0.05 kg m^2) that the QP is asked to
    damp as hard as it may; returns (K, B, tau_max, inertia) of its solve."""
    tau_max, inertia = 12.0, 0.05
    cfg = WbqpConfig(
        control_dt=H_STEP,
        servo_dt=DT_SERVO,
        landing_jump_per_speed=2.5,
        reference_offset_rad=0.0,  # eq. 1's law: the damping ceiling is what is checked
    )
    qp = WholeBodyQP(1, [0], [tau_max], [True], [inertia], 0, config=cfg)
    q0 = np.array([0.0])
    tasks = Tasks(q_ref=q0, w_posture=1.0, posture_kp=0.0, posture_kd=2000.0)
    if band_floor is not None:
        tasks = dataclasses.replace(tasks, servo_band_floor=np.array([band_floor]))
    r = qp.solve(
        np.array([[inertia]]),
        np.zeros(1),
        q0,
        np.array([0.05]),
        [],
        tasks,
        adaptive=True,
        q_gain_ref=q0,
    )
    assert r.success
    return r.K[0], r.B[0], tau_max, inertia


def _peak_ratio(K, B, tau_max, inertia, jump, jump_at=3, qdot=0.05):
    """Peak |K e - B qdot| / tau_max over the interval at 1 ms, the velocity jumping by
    ``jump`` before sample ``jump_at`` (semi-implicit Euler, torque saturated)."""
    q, peak = 0.0, 0.0
    for step in range(round(H_STEP / DT_SERVO) + 1):
        if step == jump_at:
            qdot += jump
        tau = K * (0.0 - q) - B * qdot
        peak = max(peak, abs(tau) / tau_max)
        qdot += DT_SERVO * np.clip(tau, -tau_max, tau_max) / inertia
        q += DT_SERVO * qdot
    return peak


def test_a_landing_jump_stays_within_the_limit_with_the_landing_band():
    """The worst landing measured: a wrist jumping by 4.95 rad/s 4 ms after its tick, the
    palm closing at 2.04 m/s. With the scalar band (3 rad/s) the QP damps at the ceiling
    12 / 3.05 N m s/rad and the jump takes the command to 1.6 tau_max; with the landing
    band kappa |v_n| = 2.5 x 2.04 = 5.1 rad/s on its joint the same jump stays within it."""
    jump, speed = 4.95, 2.04
    K, B, tau_max, inertia = _one_wrist()
    np.testing.assert_allclose(B, tau_max / (0.05 + 3.0), rtol=1e-4)
    assert _peak_ratio(K, B, tau_max, inertia, jump) > 1.5
    band = 2.5 * speed
    K, B, tau_max, inertia = _one_wrist(band_floor=band)
    np.testing.assert_allclose(B, tau_max / (0.05 + band), rtol=1e-4)  # the new ceiling
    assert _peak_ratio(K, B, tau_max, inertia, jump) <= 1.0 + 1e-6
    assert _peak_ratio(K, B, tau_max, inertia, -jump) <= 1.0 + 1e-6  # either direction


def test_a_floor_below_the_band_changes_nothing():
    """A floor under Delta_0 (a slow landing) leaves the QP's gains exactly as without."""
    np.testing.assert_array_equal(_one_wrist(band_floor=1.0), _one_wrist())


def test_the_controller_floors_the_landing_hand_at_the_wall_impact(wall_impact):
    """At the paper's impact launch, with the right palm moved onto the wall: the floor is
    kappa times the palm's fastest closing corner on the right arm's joints, 0 elsewhere;
    with kappa = 0 (the default) there is none."""
    from fallctl.config import Scenario
    from fallctl.maths.planner import nearest_surfaces
    from fallctl.systems.wbc import WholeBodyController

    robot, snap, surfaces = wall_impact
    nearest = nearest_surfaces(snap, surfaces)
    wall = nearest["rh"]
    p = snap.p_corners["rh"]
    on_wall = p - np.outer(wall.signed_distance(p) - 1e-3, wall.n)  # 1 mm off the wall
    landed = dataclasses.replace(snap, p_corners={**snap.p_corners, "rh": on_wall})
    v_n = np.einsum("i,kij,j->k", wall.n, snap.J_corners["rh"].reshape(4, 3, -1), snap.v)
    assert v_n.min() < -0.3  # the palm closes on the wall at the launch

    def floor(per_speed):
        wbqp = WbqpConfig(landing_jump_per_speed=per_speed)
        config = ControllerConfig(wbqp=wbqp)
        H_diag = snap.H[robot.v_index, robot.v_index]
        q_init = robot.joint_positions(snap.q)
        wbc = WholeBodyController(
            robot,
            surfaces,
            Scenario().contact.mu,
            H_diag,
            q_init,
            H_STEP,
            with_planner=False,
            config=config,
        )
        return wbc.landing_floor(landed, nearest_surfaces(landed, surfaces))

    assert floor(0.0) is None
    band = floor(2.5)
    rh = [robot.joint_names.index(j) for j in robot.spec.limb("rh").joints]
    others = np.setdiff1d(np.arange(len(band)), rh)
    np.testing.assert_allclose(band[rh], 2.5 * -v_n.min(), rtol=1e-12)
    # The feet stand (not closing faster than 1 m/s): their joints keep Delta_0 = 3 rad/s.
    assert band[others].max() < WbqpConfig().servo_velocity_jump


def test_closing_speed_is_the_plant_kinematics_rate(wall_impact):
    """At the paper's impact launch, each hand's corner normal rates n^T J_i v (the
    snapshot's Jacobians, used by closing_speed) match a central difference of the plant's
    own corner positions along the motion, q -/+ N(q) v dt (quaternion rates included);
    with a look-ahead long enough for every closing corner, closing_speed is their
    fastest."""
    from fallctl.plant.dynamics import PlantDynamics
    from fallctl.plant.robot_model import load_robot_plant

    robot, snap, surfaces = wall_impact
    plant = load_robot_plant()
    dynamics = PlantDynamics(plant, robot)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, snap.q)
    qdot = plant.MapVelocityToQDot(context, snap.v)
    dt = 1e-6
    ahead, behind = (dynamics.snapshot(snap.q + s * dt * qdot, snap.v) for s in (1.0, -1.0))
    for hand in ("lh", "rh"):
        wall = surfaces["wall"]
        rate_fd = (ahead.p_corners[hand] - behind.p_corners[hand]) @ wall.n / (2 * dt)
        J = snap.J_corners[hand].reshape(4, 3, -1)
        rate = np.einsum("i,kij,j->k", wall.n, J, snap.v)
        np.testing.assert_allclose(rate, rate_fd, atol=1e-6)
        far = float(wall.signed_distance(snap.p_corners[hand]).max()) / max(-rate.min(), 1e-9)
        speed = closing_speed(snap.p_corners[hand], snap.J_corners[hand], snap.v, wall, far)
        assert speed == pytest.approx(max(-rate.min(), 0.0), abs=1e-12)
