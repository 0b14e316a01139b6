"""The planner's LeafSystems and the impact detector with fixed inputs, outside a fall.

Outputs are evaluated on a default context with every input port fixed; a periodic update
is run by a Simulator of the system alone (:func:`run_ticks`), the inputs fixed between
ticks.
"""

import dataclasses

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from fallctl.config import Scenario
from fallctl.errors import NonFiniteInputError
from fallctl.maths.planner import FAILURE_CAUSES, GRAVITY_SUPPORT, ReducedModelPlanner
from fallctl.maths.surfaces import ground_surface
from fallctl.model.spec import LIMB_NAMES
from fallctl.plant.dynamics import PlantDynamics
from fallctl.plant.model_info import load_robot_plant
from fallctl.plant.scene import make_robot_index, wall_surface
from fallctl.systems.planner_stages import FdqpSystem, LmpcSystem, PolytopeSystem
from fallctl.systems.snapshot import DynamicsSystem, ImpactDetector

CONTROL_PERIOD_S, MPC_PERIOD_S, REST_SPEED_MPS = 0.005, 0.015, 0.01
FEET_ONLY = np.array([0.0, 0.0, 1.0, 1.0])  # limb_touch, LIMB_NAMES order lh rh lf rf


def run_ticks(system, context, n: int, period: float):
    """Process the system's next ``n`` periodic updates (at multiples of ``period`` [s])."""
    t_next = np.ceil(context.get_time() / period - 1e-9) * period
    Simulator(system, context).AdvanceTo(t_next + (n - 1 + 0.1) * period)


@pytest.fixture(scope="module")
def chain():
    plant = load_robot_plant()
    robot = make_robot_index(plant)
    planner = ReducedModelPlanner(robot)
    surfaces = {"ground": ground_surface(), "wall": wall_surface(Scenario())}
    builder = DiagramBuilder()
    dyn = builder.AddSystem(DynamicsSystem(plant, robot))
    poly = builder.AddSystem(PolytopeSystem(planner, surfaces, 0.7))
    fdqp = builder.AddSystem(FdqpSystem(planner))
    builder.Connect(dyn.GetOutputPort("dynamics.snapshot"), poly.GetInputPort("dynamics.snapshot"))
    builder.Connect(dyn.GetOutputPort("dynamics.snapshot"), fdqp.GetInputPort("dynamics.snapshot"))
    builder.Connect(poly.GetOutputPort("planner.polytopes"), fdqp.GetInputPort("planner.polytopes"))
    builder.ExportInput(dyn.GetInputPort("robot.state"), "robot.state")
    builder.ExportInput(poly.GetInputPort("contacts.active"), "contacts.active")
    builder.ExportOutput(poly.GetOutputPort("planner.polytopes"), "planner.polytopes")
    builder.ExportOutput(fdqp.GetOutputPort("planner.distribution"), "planner.distribution")
    return builder.Build(), plant


def test_polytopes_and_distribution_from_a_fixed_state(chain, wall_impact):
    diagram, plant = chain
    _, snap, _ = wall_impact
    context = diagram.CreateDefaultContext()
    diagram.GetInputPort("robot.state").FixValue(context, np.concatenate([snap.q, snap.v]))
    diagram.GetInputPort("contacts.active").FixValue(context, np.ones(4))
    step = diagram.GetOutputPort("planner.polytopes").Eval(context)
    assert set(step.polytopes) == set(LIMB_NAMES) and not step.limb_errors
    for p in step.polytopes.values():
        assert np.all(p.G_c @ p.vertices.T <= p.h_c[:, None] + 1e-6 * np.abs(p.h_c).max())
    dist = diagram.GetOutputPort("planner.distribution").Eval(context).distribution
    assert sum(dist.g_c[c][2] for c in dist.limbs) == pytest.approx(-9.81)
    # Only the feet: the hands leave the polytopes and the distribution.
    diagram.GetInputPort("contacts.active").FixValue(context, np.array([0, 0, 1, 1.0]))
    step = diagram.GetOutputPort("planner.polytopes").Eval(context)
    assert set(step.polytopes) == {"lf", "rf"}


def test_nan_state_is_rejected_at_the_port(chain):
    diagram, plant = chain
    context = diagram.CreateDefaultContext()
    x = np.zeros(plant.num_multibody_states())
    x[0] = 1.0
    x[10] = np.nan
    diagram.GetInputPort("robot.state").FixValue(context, x)
    diagram.GetInputPort("contacts.active").FixValue(context, np.ones(4))
    with pytest.raises(NonFiniteInputError, match="non-finite plant state"):
        diagram.GetOutputPort("planner.polytopes").Eval(context)


@pytest.fixture(scope="module")
def away_from_the_wall(wall_impact):
    """The impact snapshot with every velocity reversed: the hands move off the wall."""
    _, snap, _ = wall_impact
    plant = load_robot_plant()
    return PlantDynamics(plant, make_robot_index(plant)).snapshot(snap.q, -snap.v, snap.t)


def impact_detector(wall_impact, snap, touch):
    robot, _, surfaces = wall_impact
    detector = ImpactDetector(robot, surfaces, CONTROL_PERIOD_S)
    context = detector.CreateDefaultContext()
    detector.GetInputPort("dynamics.snapshot").FixValue(context, AbstractValue.Make(snap))
    detector.GetInputPort("contact.limb_touch").FixValue(context, touch)
    return detector, context


def out(system, context, port):
    return system.GetOutputPort(port).Eval(context)


def test_hands_moving_toward_the_wall_launch(wall_impact):
    robot, snap, _ = wall_impact
    detector, context = impact_detector(wall_impact, snap, FEET_ONLY)
    clearance = out(detector, context, "impact.clearance")
    assert np.all(clearance <= 0.0)  # predicted 15 ms ahead: about -2.5 mm
    assert out(detector, context, "impact.launched")[0] == 0.0
    run_ticks(detector, context, 1, CONTROL_PERIOD_S)
    assert out(detector, context, "impact.launched")[0] == 1.0
    q_launch = robot.joint_positions(snap.q)
    np.testing.assert_array_equal(out(detector, context, "impact.q_ref"), q_launch)
    # Launched, not yet touching: the hands count as active while the contact is pending.
    np.testing.assert_array_equal(out(detector, context, "contacts.active"), np.ones(4))
    # The posture at launch is latched: a later state does not move it.
    later = dataclasses.replace(snap, q=snap.q + 0.01)
    detector.GetInputPort("dynamics.snapshot").FixValue(context, AbstractValue.Make(later))
    np.testing.assert_array_equal(out(detector, context, "impact.q_ref"), q_launch)
    # After pending_s (0.1 s) without a hand contact the hands are no longer active.
    run_ticks(detector, context, 22, CONTROL_PERIOD_S)
    np.testing.assert_array_equal(out(detector, context, "contacts.active"), FEET_ONLY)


def test_hands_moving_away_do_not_launch(wall_impact, away_from_the_wall):
    robot, snap, _ = wall_impact
    detector, context = impact_detector(wall_impact, away_from_the_wall, FEET_ONLY)
    clearance = out(detector, context, "impact.clearance")
    assert np.all(clearance > 0.0)  # about +5.9 cm
    run_ticks(detector, context, 3, CONTROL_PERIOD_S)
    assert out(detector, context, "impact.launched")[0] == 0.0
    np.testing.assert_array_equal(out(detector, context, "contacts.active"), FEET_ONLY)
    # Before launch q_ref follows the current posture.
    np.testing.assert_array_equal(
        out(detector, context, "impact.q_ref"), robot.joint_positions(away_from_the_wall.q)
    )


def test_a_hand_touching_launches_whatever_the_prediction(wall_impact, away_from_the_wall):
    touch = np.array([1.0, 0.0, 1.0, 1.0])
    detector, context = impact_detector(wall_impact, away_from_the_wall, touch)
    run_ticks(detector, context, 1, CONTROL_PERIOD_S)
    assert out(detector, context, "impact.launched")[0] == 1.0
    state = context.get_abstract_state(0).get_value()
    assert state.t_launch == state.t_contact == 0.0
    np.testing.assert_array_equal(out(detector, context, "contacts.active"), touch)


@pytest.fixture(scope="module")
def distribution_step(chain, wall_impact):
    """The FDQP's output at the impact state, all four limbs active."""
    diagram, _ = chain
    _, snap, _ = wall_impact
    context = diagram.CreateDefaultContext()
    diagram.GetInputPort("robot.state").FixValue(context, np.concatenate([snap.q, snap.v]))
    diagram.GetInputPort("contacts.active").FixValue(context, np.ones(4))
    step = diagram.GetOutputPort("planner.distribution").Eval(context)
    assert step.distribution is not None, step.reason
    return step


def lmpc_system(wall_impact, step, snap, launched=1.0):
    robot, _, _ = wall_impact
    lmpc = LmpcSystem(ReducedModelPlanner(robot), MPC_PERIOD_S, REST_SPEED_MPS)
    context = lmpc.CreateDefaultContext()
    fix_lmpc_inputs(lmpc, context, step, snap, launched)
    return lmpc, context


def fix_lmpc_inputs(lmpc, context, step, snap, launched=1.0):
    lmpc.GetInputPort("planner.distribution").FixValue(context, AbstractValue.Make(step))
    lmpc.GetInputPort("dynamics.snapshot").FixValue(context, AbstractValue.Make(snap))
    lmpc.GetInputPort("impact.launched").FixValue(context, [launched])


def test_lmpc_waits_for_the_launch(wall_impact, distribution_step):
    _, snap, _ = wall_impact
    lmpc, context = lmpc_system(wall_impact, distribution_step, snap, launched=0.0)
    run_ticks(lmpc, context, 2, MPC_PERIOD_S)
    np.testing.assert_array_equal(out(lmpc, context, "planner.status"), np.zeros(4))
    np.testing.assert_array_equal(out(lmpc, context, "planner.com_ref"), np.zeros(9))


def test_lmpc_plans_then_holds_its_plan_when_a_step_fails(wall_impact, distribution_step):
    _, snap, _ = wall_impact
    lmpc, context = lmpc_system(wall_impact, distribution_step, snap)
    run_ticks(lmpc, context, 1, MPC_PERIOD_S)
    has_plan, stopped, fallbacks, k = out(lmpc, context, "planner.status")
    assert (has_plan, stopped, fallbacks) == (1.0, 0.0, 0.0)
    assert k == pytest.approx(distribution_step.distribution.k) and k > 0.0
    # The plan starts at the measured CoM state (eq. 37; sampled before t0 it is clamped).
    com_ref = out(lmpc, context, "planner.com_ref")
    np.testing.assert_allclose(com_ref[:3], snap.com, atol=1e-12)
    np.testing.assert_allclose(com_ref[3:6], snap.com_velocity, atol=1e-9)
    # The shares are the distribution's: their sum is the CoM momentum M sdot0.
    shares = out(lmpc, context, "planner.shares")
    np.testing.assert_allclose(
        shares[:12].reshape(4, 3).sum(axis=0), snap.mass * snap.com_velocity, atol=1e-6 * snap.mass
    )
    plan = LmpcSystem.planner_state(context).trajectory
    # The FDQP's output when it has no distribution: the step fails, the plan is held.
    failed = dataclasses.replace(
        distribution_step, distribution=None, reason="FDQP: infeasible", cause=GRAVITY_SUPPORT
    )
    fix_lmpc_inputs(lmpc, context, failed, snap)
    run_ticks(lmpc, context, 1, MPC_PERIOD_S)
    state = LmpcSystem.planner_state(context)
    assert state.n_plans == 1 and state.n_fallbacks == 1
    assert dict(zip(FAILURE_CAUSES, state.fallback_causes, strict=True)) == {
        c: int(c == GRAVITY_SUPPORT) for c in FAILURE_CAUSES
    }
    times = plan.t0 + np.linspace(0.0, 0.3, 31)  # Drake copies the state: compare values
    for held, first in zip(state.trajectory.sample(times), plan.sample(times), strict=True):
        np.testing.assert_array_equal(held, first)
    assert state.events == [(pytest.approx(MPC_PERIOD_S), "FDQP: infeasible")]
    np.testing.assert_array_equal(out(lmpc, context, "planner.status")[:3], [1.0, 0.0, 1.0])


def test_lmpc_stops_under_the_rest_speed(wall_impact, distribution_step):
    _, snap, _ = wall_impact
    slow = dataclasses.replace(snap, com_velocity=np.array([0.006, 0.0, -0.006]))
    assert np.linalg.norm(slow.com_velocity) < REST_SPEED_MPS
    # Slow before any plan: no stop (the criterion applies once a plan exists).
    lmpc, context = lmpc_system(wall_impact, distribution_step, slow)
    run_ticks(lmpc, context, 1, MPC_PERIOD_S)
    assert out(lmpc, context, "planner.status")[1] == 0.0
    run_ticks(lmpc, context, 1, MPC_PERIOD_S)
    state = LmpcSystem.planner_state(context)
    assert state.stopped and state.t_stop == pytest.approx(MPC_PERIOD_S) and state.n_plans == 1
    assert state.stop_rule == "stop speed"
    np.testing.assert_array_equal(
        out(lmpc, context, "planner.com_ref"), np.concatenate([snap.com, np.zeros(6)])
    )
    # Stopped is final: a fast state afterwards does not re-plan.
    fix_lmpc_inputs(lmpc, context, distribution_step, snap)
    run_ticks(lmpc, context, 2, MPC_PERIOD_S)
    assert LmpcSystem.planner_state(context).n_plans == 1
    assert out(lmpc, context, "planner.status")[1] == 1.0


def test_lmpc_stops_on_a_creep(wall_impact, distribution_step):
    """At 4 cm/s, above the 3 cm/s stop and below the 6 cm/s creep speed: the planner
    plans, then stops once the CoM has been that slow for creep_time_s (0.3 s: the
    first slow tick after the first plan at 15 ms, the stop 20 ticks later), and never
    stops with the rule off."""
    robot, snap, _ = wall_impact
    creeping = dataclasses.replace(snap, com_velocity=np.array([0.04, 0.0, 0.0]))
    for v_creep, stop in ((0.06, 21 * MPC_PERIOD_S), (None, None)):
        lmpc = LmpcSystem(
            ReducedModelPlanner(robot), MPC_PERIOD_S, 0.03, v_creep=v_creep, creep_time_s=0.3
        )
        context = lmpc.CreateDefaultContext()
        fix_lmpc_inputs(lmpc, context, distribution_step, creeping)
        run_ticks(lmpc, context, 25, MPC_PERIOD_S)
        state = LmpcSystem.planner_state(context)
        if stop is None:
            assert not state.stopped and state.n_plans == 25
        else:
            assert state.stopped and state.t_stop == pytest.approx(stop)
            assert state.n_plans == 21 and state.stop_rule == "creep"


@pytest.mark.parametrize("hold", [False, True])
def test_lmpc_times_every_step_and_holds_on_overrun(wall_impact, distribution_step, hold):
    """Four planning steps, each timed; with a deadline no step can meet (1 ns) and
    ``hold_on_overrun``, only the first plan (no plan before it) is used."""
    robot, snap, _ = wall_impact
    deadline = 1e-9 if hold else None
    lmpc = LmpcSystem(ReducedModelPlanner(robot), MPC_PERIOD_S, REST_SPEED_MPS, hold, deadline)
    context = lmpc.CreateDefaultContext()
    fix_lmpc_inputs(lmpc, context, distribution_step, snap)
    run_ticks(lmpc, context, 4, MPC_PERIOD_S)
    state = LmpcSystem.planner_state(context)
    assert len(state.step_times) == 4 and min(state.step_times) > 0.0
    assert state.n_fallbacks == 0
    summary = lmpc.deadline_summary(context)
    assert summary["planner_steps"] == 4 and summary["planner_solver_fallbacks"] == 0
    assert summary["planner_step_time_p50_ms"] <= summary["planner_step_time_max_ms"]
    over = int(np.sum(np.asarray(state.step_times) > (deadline or MPC_PERIOD_S)))
    assert summary["planner_steps_over_period"] == state.n_overruns == over
    # One thread's CPU time cannot exceed the wall time it spans (both clocks read within
    # microseconds of each other), so no step is late by CPU time and not by wall time.
    cpu, wall = np.asarray(state.step_cpu_times), np.asarray(state.step_times)
    assert len(cpu) == 4 and np.all(cpu > 0.0) and np.all(cpu <= wall + 5e-5)
    assert summary["planner_steps_over_period_cpu"] <= summary["planner_steps_over_period"]
    assert summary["planner_step_cpu_time_max_ms"] == pytest.approx(1e3 * cpu.max())
    if hold:
        assert state.n_overruns == 4 and state.n_plans == 1 and state.n_overrun_holds == 3
        assert state.trajectory is not None and "held" in summary["planner_overrun_action"]
    else:
        assert state.n_plans == 4 and state.n_overrun_holds == 0
