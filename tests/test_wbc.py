"""WholeBodyController with fixed inputs at the wall fall's impact state, tick by tick.

Each test fixes the ports on a default context and runs the controller's periodic update
with a Simulator of the controller alone; the whole-body QP is the real one (OSQP).
"""

import dataclasses

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator

from fallctl.config import PdConfig, Scenario
from fallctl.maths.controller import IMPACT, PRE, REST, TRACK, ControllerConfig
from fallctl.maths.wbqp.qp import WbqpConfig
from fallctl.systems.pd import stiff_pd_gains
from fallctl.systems.servo import ServoCommand
from fallctl.systems.wbc import WholeBodyController

PERIOD_S = 0.005
FEET_CORNERS = np.r_[np.zeros(8), np.ones(8)]  # 4 corners per limb, lh rh lf rf
FEET_ONLY = np.array([0.0, 0.0, 1.0, 1.0])
ALL_LIMBS = np.ones(4)


def tick(controller, context, n: int = 1):
    """Run the controller's next ``n`` periodic updates."""
    t_next = np.ceil(context.get_time() / PERIOD_S - 1e-9) * PERIOD_S
    Simulator(controller, context).AdvanceTo(t_next + (n - 1 + 0.1) * PERIOD_S)


@pytest.fixture(scope="module")
def setup(wall_impact):
    robot, snap, surfaces = wall_impact
    H_diag = snap.H[robot.v_index, robot.v_index]
    standard = stiff_pd_gains(robot.tau_max, H_diag, PdConfig())
    q_init = robot.joint_positions(snap.q) + 0.02  # distinct from the posture at impact
    return robot, snap, surfaces, H_diag, q_init, standard


def controller(setup, *, with_planner, config=None):
    robot, snap, surfaces, H_diag, q_init, standard = setup
    wbc = WholeBodyController(
        robot,
        surfaces,
        Scenario().contact.mu,
        H_diag,
        q_init,
        PERIOD_S,
        with_planner=with_planner,
        config=config,
        standard_gains=standard,
    )
    context = wbc.CreateDefaultContext()
    fix(wbc, context, robot, snap, touch=FEET_ONLY, launched=False)
    return wbc, context


def fix(wbc, context, robot, snap, *, touch, launched, has_plan=False):
    wbc.GetInputPort("dynamics.snapshot").FixValue(context, AbstractValue.Make(snap))
    wbc.GetInputPort("contact.corner_touch").FixValue(context, FEET_CORNERS)
    wbc.GetInputPort("contact.limb_touch").FixValue(context, touch)
    wbc.GetInputPort("impact.launched").FixValue(context, [float(launched)])
    # The impact detector's q_ref: the posture at launch, the current one before.
    wbc.GetInputPort("impact.q_ref").FixValue(context, robot.joint_positions(snap.q))
    if wbc.HasInputPort("planner.com_ref"):
        plan = np.concatenate([snap.com, snap.com_velocity, np.zeros(3)])
        wbc.GetInputPort("planner.com_ref").FixValue(context, plan)
        wbc.GetInputPort("planner.status").FixValue(context, [float(has_plan), 0.0, 0.0, 30.0])


def outputs(wbc, context):
    n = len(wbc.compliant)
    gains = wbc.GetOutputPort("wbc.gains").Eval(context)
    return (
        int(wbc.GetOutputPort("wbc.phase").Eval(context)[0]),
        ServoCommand.from_vector(wbc.GetOutputPort("servo.command").Eval(context)),
        gains[:n],
        gains[n:],
        wbc.GetOutputPort("wbc.tau_qp").Eval(context),
        wbc.GetOutputPort("wbc.qp_stats").Eval(context),
    )


def test_pre_commands_the_stiff_gains_around_the_initial_posture(setup):
    robot, snap, _, _, q_init, (K0, B0) = setup
    wbc, context = controller(setup, with_planner=True)
    tick(wbc, context)
    phase, command, _, _, tau_qp, stats = outputs(wbc, context)
    assert phase == PRE and stats[1] == 1.0
    np.testing.assert_array_equal(command.q_ref, q_init)
    np.testing.assert_array_equal(command.K, K0)
    np.testing.assert_array_equal(command.B, B0)
    np.testing.assert_array_equal(command.tau_ff, tau_qp)
    assert np.all(np.abs(tau_qp) <= robot.tau_max)


def test_impact_phase_commands_gains_whose_pd_law_is_the_qp_torque(setup):
    """A plan before the first hand contact keeps IMPACT; the adaptive command's PD law,
    evaluated at the state, gives the QP's torques within the limits (eq. 1)."""
    robot, snap, _, _, _, _ = setup
    wbc, context = controller(setup, with_planner=True)
    fix(wbc, context, robot, snap, touch=FEET_ONLY, launched=True, has_plan=True)
    tick(wbc, context)
    phase, command, K, B, tau_qp, stats = outputs(wbc, context)
    assert phase == IMPACT and stats[1] == 1.0
    S = wbc.compliant
    q, v = robot.joint_positions(snap.q), robot.joint_velocities(snap.v)
    # The reference is q_impact (here the state), moved by at most the offsets' cap.
    delta_max = wbc.config.wbqp.reference_offset_rad
    assert np.all(np.abs(command.q_ref - q) <= delta_max + 1e-12)
    np.testing.assert_array_equal(command.q_ref[~S], q[~S])
    np.testing.assert_array_equal(command.K, K)
    np.testing.assert_array_equal(command.B, B)
    assert np.all(K[~S] == 0.0) and np.all(B[~S] == 0.0) and np.all(command.tau_ff[S] == 0.0)
    assert np.all(K >= 0.0) and np.all(B >= 0.0)
    pd_law = command.K * (command.q_ref - q) - command.B * v + command.tau_ff
    np.testing.assert_allclose(pd_law[S], tau_qp[S], atol=1e-9 * robot.tau_max.max())
    assert np.all(np.abs(pd_law[S]) <= robot.tau_max[S] * (1 + 1e-9))


def test_hand_contact_with_a_plan_tracks(setup):
    robot, snap, _, _, _, _ = setup
    wbc, context = controller(setup, with_planner=True)
    fix(wbc, context, robot, snap, touch=ALL_LIMBS, launched=True, has_plan=True)
    tick(wbc, context)
    phase, *_, stats = outputs(wbc, context)
    assert phase == TRACK and stats[1] == 1.0


def test_torque_controlled_arms_command_the_qp_torque(setup):
    """controller.compliant_limbs = feet: in TRACK the arms get K = B = 0 and the QP's
    torque as feed-forward, within the limits; the legs still follow eq. 1's PD law."""
    robot, snap, _, _, _, _ = setup
    config = ControllerConfig(compliant_limbs=("lf", "rf"))
    wbc, context = controller(setup, with_planner=True, config=config)
    groups = np.array([j.group for j in robot.spec.joints])
    arms, legs = np.isin(groups, ["lh", "rh"]), np.isin(groups, ["lf", "rf"])
    np.testing.assert_array_equal(wbc.compliant, legs)
    fix(wbc, context, robot, snap, touch=ALL_LIMBS, launched=True, has_plan=True)
    tick(wbc, context)
    phase, command, K, B, tau_qp, stats = outputs(wbc, context)
    assert phase == TRACK and stats[1] == 1.0
    assert np.all(command.K[arms] == 0.0) and np.all(command.B[arms] == 0.0)
    np.testing.assert_array_equal(command.tau_ff[arms], tau_qp[arms])
    assert np.all(np.abs(tau_qp) <= robot.tau_max * (1 + 1e-9))
    assert np.any(np.abs(tau_qp[arms]) > 1e-3 * robot.tau_max[arms])  # the arms do work
    q, v = robot.joint_positions(snap.q), robot.joint_velocities(snap.v)
    pd_law = command.K * (command.q_ref - q) - command.B * v
    np.testing.assert_allclose(pd_law[legs], tau_qp[legs], atol=1e-9 * robot.tau_max.max())


@pytest.mark.parametrize("rest_band_s", [0.02, None])
def test_without_planner_rest_starts_on_the_com_speed(setup, rest_band_s):
    robot, snap, _, _, _, (K0, _) = setup
    # The hold bands off: REST's entering band alone (the hold bands: test_controller).
    config = ControllerConfig(
        rest_band_s=rest_band_s, rest_velocity_band=0.0, wbqp=WbqpConfig(hold_velocity_band=0.0)
    )
    wbc, context = controller(setup, with_planner=False, config=config)
    fix(wbc, context, robot, snap, touch=ALL_LIMBS, launched=True)
    tick(wbc, context)
    assert outputs(wbc, context)[0] == TRACK
    slow = dataclasses.replace(snap, com_velocity=np.array([0.005, 0.0, 0.0]), q=snap.q + 0.01)
    fix(wbc, context, robot, slow, touch=ALL_LIMBS, launched=True)
    tick(wbc, context)
    phase, command, *_ = outputs(wbc, context)
    state = wbc.state(context)
    assert phase == REST and state.t_rest == pytest.approx(PERIOD_S)
    np.testing.assert_array_equal(state.rest.s, snap.com)
    # The rest posture is the posture of the stop, held with the stiff gains.
    np.testing.assert_array_equal(command.q_ref, robot.joint_positions(slow.q))
    # REST's ticks (all of them by default, else the first controller.rest_band_s) bound
    # the stiff gains over the velocity band (a joint's velocity may change within an
    # interval where the stiff servo takes over); a finite band's first tick after it
    # gives them whole at this state.
    assert np.all(command.K <= K0) and np.any(command.K < K0)
    n_band = round((rest_band_s or 0.02) / PERIOD_S)
    tick(wbc, context, n_band - 1)
    assert np.any(outputs(wbc, context)[1].K < K0)
    tick(wbc, context)
    if rest_band_s is None:
        assert np.any(outputs(wbc, context)[1].K < K0)
    else:
        np.testing.assert_array_equal(outputs(wbc, context)[1].K, K0)


def test_failed_solves_hold_or_fall_back(setup):
    """OSQP stopped after one iteration: the standard QP holds the initial command, the
    first adaptive tick falls back to compliant gains, the next one holds them."""
    robot, snap, _, _, _, _ = setup
    config = ControllerConfig(wbqp=WbqpConfig(solver="osqp", max_iter=1))
    wbc, context = controller(setup, with_planner=True, config=config)
    initial = wbc.GetOutputPort("servo.command").Eval(context).copy()
    tick(wbc, context)
    assert outputs(wbc, context)[-1][1] == 0.0
    np.testing.assert_array_equal(wbc.GetOutputPort("servo.command").Eval(context), initial)
    fix(wbc, context, robot, snap, touch=FEET_ONLY, launched=True)
    tick(wbc, context)
    phase, command, K, B, _, stats = outputs(wbc, context)
    assert phase == IMPACT and stats[1] == 0.0
    S = wbc.compliant
    np.testing.assert_allclose(command.K, np.where(S, robot.tau_max * 1.0, 0.0))
    np.testing.assert_allclose(command.B, np.where(S, robot.tau_max * 0.2, 0.0))
    np.testing.assert_array_equal(command.q_ref, robot.joint_positions(snap.q))
    np.testing.assert_array_equal(command.tau_ff, np.zeros(len(S)))
    np.testing.assert_array_equal(K, command.K)
    fallback = wbc.GetOutputPort("servo.command").Eval(context).copy()
    tick(wbc, context)
    np.testing.assert_array_equal(wbc.GetOutputPort("servo.command").Eval(context), fallback)
    state = wbc.state(context)
    assert state.n_solves == state.n_failures == 3
    assert [phase for _, phase, _ in state.failures] == ["pre", "impact", "impact"]
