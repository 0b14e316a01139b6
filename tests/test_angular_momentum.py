"""The centroidal angular momentum L: from the plant, by hand, through A_L, and its balance."""

import json

import numpy as np
import pytest
from pydrake.math import RotationMatrix
from pydrake.multibody.tree import BodyIndex, JacobianWrtVariable
from pydrake.systems.analysis import Simulator

from fallctl.app.centroidal import (
    angular_metrics,
    angular_momentum_peak,
    rotation_angles,
    trunk_rotation,
)
from fallctl.app.cli import main
from fallctl.config import load_scenario
from fallctl.diagrams.wall_fall import MakeFallDiagram
from fallctl.plant.dynamics import PlantDynamics
from fallctl.plant.robot_model import load_robot_plant, make_robot_index


def _skew(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def _hand_centroidal_momentum(plant, context):
    """(s, L) written by hand: s = sum m_B p_Bcm / M and
    L = sum_B (p_Bcm - s) x m_B v_Bcm + R_B I_Bcm R_B^T w_B, from each body's spatial inertia
    about its origin Bo (shifted to Bcm here) and its spatial velocity in the world."""
    bodies = [plant.get_body(BodyIndex(i)) for i in range(1, plant.num_bodies())]
    rows = []
    for body in bodies:
        M_BBo_B = body.CalcSpatialInertiaInBodyFrame(context)
        m, p_BoBcm_B = M_BBo_B.get_mass(), M_BBo_B.get_com()
        I_BBo_B = M_BBo_B.CalcRotationalInertia().CopyToFullMatrix3()
        # Parallel axis theorem, Bo -> Bcm: I_Bcm = I_Bo - m (|p|^2 1 - p p^T).
        I_Bcm_B = I_BBo_B - m * (p_BoBcm_B @ p_BoBcm_B * np.eye(3) - np.outer(p_BoBcm_B, p_BoBcm_B))
        X_WB = body.EvalPoseInWorld(context)
        V_WB = body.EvalSpatialVelocityInWorld(context)
        R = X_WB.rotation().matrix()
        w, v_Bo = V_WB.rotational(), V_WB.translational()
        r = R @ p_BoBcm_B
        rows.append((m, X_WB.translation() + r, v_Bo + np.cross(w, r), R @ I_Bcm_B @ R.T, w))
    mass = sum(m for m, *_ in rows)
    s = sum(m * p for m, p, *_ in rows) / mass
    L = sum(np.cross(p - s, m * v) + I_W @ w for m, p, v, I_W, w in rows)
    return s, L


def test_plant_L_matches_the_sum_over_bodies_and_A_L(pd_fall):
    """At recorded states of the fall (before, at and after impact) the logged L (Drake's
    spatial momentum about the CoM), the hand-written sum over bodies and A_L v agree."""
    fall = MakeFallDiagram(load_scenario(), "pd")
    plant, robot = fall.scene.plant, fall.scene.robot
    context = plant.CreateDefaultContext()
    dynamics = PlantDynamics(plant, robot)
    t, x = pd_fall.logs["state"]
    _, L_log = pd_fall.logs["angular_momentum"]
    _, s_log = pd_fall.logs["com_position"]
    impact = pd_fall.summary["impact_time_s"]
    n_q = plant.num_positions()
    for time in (0.2, impact, impact + 0.02, impact + 0.3):
        k = int(np.searchsorted(t, time))
        plant.SetPositionsAndVelocities(context, x[k])
        s, L = _hand_centroidal_momentum(plant, context)
        assert np.linalg.norm(L) > 0.05  # a moving robot: not a check of zeros
        np.testing.assert_allclose(s, s_log[k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(L_log[k], L, rtol=0, atol=1e-9 * np.linalg.norm(L))
        snap = dynamics.snapshot(x[k, :n_q], x[k, n_q:], t[k])
        assert snap.A_L.shape == (3, plant.num_velocities())
        np.testing.assert_allclose(snap.L, L, rtol=0, atol=1e-9 * np.linalg.norm(L))
        np.testing.assert_allclose(snap.A_L @ snap.v, snap.L, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "time_step, tolerance",
    # Measured drift of L over 0.3 s: 2.2e-10 (continuous, accuracy 1e-8), 2.4e-3 (SAP,
    # 1 ms, the fall's plant: its constraint solver's tolerance; M sdot drifts alike).
    [(0.0, 1e-6), (1e-3, 1e-2)],
)
def test_L_is_conserved_in_flight(time_step, tolerance):
    """The robot in the air, servos off (zero actuation), joints moving: no contact and no
    gravity moment about the CoM, so L stays L(0) while M sdot gains M g t."""
    plant = load_robot_plant(time_step=time_step)
    context = plant.CreateDefaultContext()
    plant.get_actuation_input_port().FixValue(context, np.zeros(plant.num_actuated_dofs()))
    rng = np.random.default_rng(3)
    v0 = np.zeros(plant.num_velocities())
    v0[:3] = [0.3, -0.5, 0.2]
    v0[6:] = rng.uniform(-1.0, 1.0, len(v0) - 6)
    plant.SetVelocities(context, v0)
    simulator = Simulator(plant, context)
    if time_step == 0.0:
        simulator.get_mutable_integrator().set_target_accuracy(1e-8)
    mass = plant.CalcTotalMass(context)

    def momenta():
        s = plant.CalcCenterOfMassPositionInWorld(context)
        h = plant.CalcSpatialMomentumInWorldAboutPoint(context, s)
        return h.rotational().copy(), h.translational().copy()

    L0, P0 = momenta()
    assert np.linalg.norm(L0) > 1.0
    for t in np.arange(0.05, 0.301, 0.05):
        simulator.AdvanceTo(t)
        L, P = momenta()
        assert np.linalg.norm(L - L0) < tolerance * np.linalg.norm(L0), t
        P_expected = P0 + mass * np.array([0, 0, -9.81]) * t
        assert np.linalg.norm(P - P_expected) < tolerance * np.linalg.norm(P_expected), t
    # the joints moved: L was carried by a changing posture, not by a frozen one
    assert np.abs(plant.GetVelocities(context)[6:] - v0[6:]).max() > 0.1


def test_euler_balance_from_logged_contact_moments(pd_fall, default_scenario):
    """L(t) - L(t_0) = int sum_c (p_c - s) x f_c dt after the push (Euler's equation: gravity
    has no moment about the CoM), from the logged contact wrench and CoM, through the
    impact. Measured: 1.4e-4 of max |L| over 1.2 s."""
    t, L = pd_fall.logs["angular_momentum"]
    _, moment = pd_fall.logs["contact_moment_com"]
    push = default_scenario.push
    dt = default_scenario.plant.time_step_s
    # Contact wrenches logged at t_k act over the step that ends at t_k.
    impulse = np.vstack([np.zeros(3), np.cumsum(moment[1:] * dt, axis=0)])
    after = np.flatnonzero(t >= push.start_s + push.duration_s + dt)
    k0 = after[0]
    change, predicted = L[after] - L[k0], impulse[after] - impulse[k0]
    assert np.abs(change).max() > 5.0  # the impact changes L by several N m s
    # About s(t_k) instead of s(t_{k-1}) the residual was 6.3e-3: this tells them apart.
    assert np.abs(change - predicted).max() < 2e-3 * np.abs(L).max()


def test_trunk_rotation_agrees_with_rotation_matrices(pd_fall):
    """The quaternion angle 2 acos|<q0, q>| equals the angle of R0^T R from its trace."""
    t, quat = pd_fall.logs["torso_orientation"]
    impact = pd_fall.summary["impact_time_s"]
    k0 = int(np.searchsorted(t, impact))
    R0 = RotationMatrix(_quaternion(quat[k0])).matrix()
    by_trace = []
    for q in quat[k0:]:
        R = RotationMatrix(_quaternion(q)).matrix()
        by_trace.append(np.arccos(np.clip((np.trace(R0.T @ R) - 1) / 2, -1, 1)))
    by_trace = np.array(by_trace)
    np.testing.assert_allclose(rotation_angles(quat[k0:], quat[k0]), by_trace, atol=1e-6)
    assert trunk_rotation(t, quat, impact) == pytest.approx(by_trace.max(), abs=1e-6)
    assert 0.005 < by_trace.max() < np.pi / 2  # the trunk turns, the robot does not tumble


def _quaternion(wxyz):
    from pydrake.common.eigen_geometry import Quaternion

    return Quaternion(wxyz / np.linalg.norm(wxyz))


def test_angular_metrics_on_synthetic_logs():
    """A known L(t) and a torso turning about z at 1 rad/s from t = 1 s."""
    t = np.arange(0.0, 3.0005, 0.001)
    L = np.zeros((len(t), 3))
    L[:, 1] = np.where(t < 1.0, 0.0, 4.0 * np.exp(-((t - 1.2) ** 2) / 0.01))
    L[:, 0] = 0.3 * (t >= 1.0)
    angle = np.clip(t - 1.0, 0.0, 0.5)
    quat = np.column_stack([np.cos(angle / 2), 0 * t, 0 * t, np.sin(angle / 2)])
    logs = {"angular_momentum": (t, L), "torso_orientation": (t, quat)}
    peak, at = angular_momentum_peak(t, L, 1.0)
    assert at == pytest.approx(1.2) and peak == pytest.approx(np.hypot(4.0, 0.3))
    m = angular_metrics(logs, t_impact=1.0, t_rest=2.5)
    assert m.final_Nms == pytest.approx(0.3, abs=1e-9) and m.final[0] == pytest.approx(0.3)
    assert m.impact_Nms == pytest.approx(np.hypot(0.3, 4.0 * np.exp(-4.0)))
    # 50 ms after the impact the Gaussian is still rising: the late peak is its top too;
    # 0.3 s after, only its tail from t = 1.3 s on.
    assert m.late_peak_Nms == pytest.approx(m.peak_Nms) and m.late_peak_time_s == m.peak_time_s
    tail = angular_metrics(logs, t_impact=1.0, t_rest=2.5, window_s=0.3)
    assert tail.late_peak_time_s == pytest.approx(1.3)
    assert tail.late_peak_Nms == pytest.approx(np.hypot(0.3, 4.0 * np.exp(-1.0)))
    assert m.trunk_rotation_rad == pytest.approx(0.5, abs=1e-9)
    assert angular_metrics(logs, t_impact=None, t_rest=None).peak_Nms is None
    assert angular_metrics({}, 1.0, None).final_Nms is None
    # a diverging run logs |L| ~ 1e167 before its NaN: the norms stay finite
    huge = {"angular_momentum": (t, L * 1e167)}
    assert angular_metrics(huge, 1.0, None).peak_Nms == pytest.approx(np.hypot(4, 0.3) * 1e167)


def test_simulate_writes_angular_momentum(tmp_path):
    """``fallctl simulate`` writes L in log.npz (with its unit), its plot and its summary
    figures, consistent with the logged L."""
    args = ["simulate", "--controller", "pd", "--duration", "0.6", "--out", str(tmp_path)]
    assert main([*args, "--quiet"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    data = np.load(tmp_path / "log.npz")
    units = json.loads(str(data["units"]))
    assert units["angular_momentum"] == "kg m^2/s"
    t, L = data["angular_momentum__t"], data["angular_momentum"]
    after = t >= summary["impact_time_s"]
    norms = np.linalg.norm(L[after], axis=1)
    assert summary["peak_angular_momentum_Nms"] == pytest.approx(norms.max())
    assert summary["final_angular_momentum_Nms"] == pytest.approx(np.linalg.norm(L[-1]))
    assert (tmp_path / "angular_momentum.png").stat().st_size > 10_000


@pytest.mark.parametrize("robot", ["hrp4_class", "g1"])
def test_com_rows_from_the_base_rows_match_drakes_com_queries(robot):
    """J_com = H_v / M and Jdot_com v = (C v)_v / M (the snapshot's identity) against Drake's
    own CoM Jacobian and bias acceleration, at random states of a pitched, spinning robot."""
    plant = load_robot_plant(robot=robot)
    dynamics = PlantDynamics(plant, make_robot_index(plant, robot))
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(7)
    W = plant.world_frame()
    for _ in range(5):
        q = plant.GetPositions(context).copy()
        q[:4] = rng.normal(size=4)
        q[:4] /= np.linalg.norm(q[:4])
        q[7:] += rng.uniform(-0.5, 0.5, size=len(q) - 7)
        v = rng.normal(scale=2.0, size=plant.num_velocities())
        snap = dynamics.snapshot(q, v)
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        J_com = plant.CalcJacobianCenterOfMassTranslationalVelocity(
            context, JacobianWrtVariable.kV, W, W
        )
        Jd_com = plant.CalcBiasCenterOfMassTranslationalAcceleration(
            context, JacobianWrtVariable.kV, W, W
        )
        assert np.allclose(snap.J_com, J_com, rtol=0, atol=1e-12 * np.abs(J_com).max())
        scale = max(np.abs(Jd_com).max(), 1.0)
        assert np.allclose(snap.Jdot_v_com, np.ravel(Jd_com), rtol=0, atol=1e-10 * scale)
        assert np.allclose(snap.com_velocity, J_com @ v, atol=1e-12 * max(np.abs(v).max(), 1))
