"""The controllers a fall diagram can use, behind one name each.

Each entry adds its systems to the builder and connects them to the servo's command input;
it returns a dict of extras: systems to inspect, ``log_ports`` to log and ``summary``, a
function of the final diagram context returning the controller's summary figures.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from fallctl.diagrams.planning import AddPlanner
from fallctl.errors import ScenarioError
from fallctl.maths.controller import PHASES
from fallctl.maths.planner import FAILURE_CAUSES, period_stats
from fallctl.maths.servo_stability import capped_damping
from fallctl.plant.trunk_aim import trunk_aim
from fallctl.systems.pd import PdController, stiff_pd_gains
from fallctl.systems.planner_stages import LmpcSystem
from fallctl.systems.snapshot import DynamicsSystem, ImpactDetector
from fallctl.systems.wbc import WholeBodyController


def _joint_mass_diagonal(scene, plant_context):
    H = scene.plant.CalcMassMatrix(plant_context)
    v = scene.robot.v_index
    return H[v, v]


def _servo_safe(scene, scenario, handles, gains):
    """The gains with B capped at the explicit 1 ms servo's stability limit.

    The cap does not bind on the HRP-4-class model (dt lambda_max(H^-1 D) = 0.91 with
    the stiff gains); on the G1 it scales the damping by about 0.2.
    """
    K, B = gains
    H = scene.plant.CalcMassMatrix(handles["plant_context"])
    return K, capped_damping(B, H, scene.robot.v_index, scenario.plant.time_step_s)


def _stiff_gains(scene, scenario, handles):
    gains = stiff_pd_gains(
        scene.robot.tau_max, _joint_mass_diagonal(scene, handles["plant_context"]), scenario.pd
    )
    return _servo_safe(scene, scenario, handles, gains)


def _add_pd(builder, scene, scenario, x0, command_input, handles):
    q_ref = scene.robot.joint_positions(x0[: scene.plant.num_positions()])
    K, B = _stiff_gains(scene, scenario, handles)
    pd = builder.AddNamedSystem("pd_controller", PdController(q_ref, K, B))
    builder.Connect(pd.GetOutputPort("servo.command"), command_input)
    return {"controller": pd, "K": K, "B": B, "log_ports": {}}


def _add_low_pd(builder, scene, scenario, x0, command_input, handles):
    """Stiff PD until the impact is predicted, then fixed compliant gains (ref. [7])."""
    plant, robot = scene.plant, scene.robot
    q_ref = robot.joint_positions(x0[: plant.num_positions()])
    H_diag = _joint_mass_diagonal(scene, handles["plant_context"])
    K, B = _servo_safe(scene, scenario, handles, stiff_pd_gains(robot.tau_max, H_diag, scenario.pd))
    low = dataclasses.replace(
        scenario.pd, saturation_error_rad=scenario.pd.low_saturation_error_rad
    )
    K1, B1 = _servo_safe(scene, scenario, handles, stiff_pd_gains(robot.tau_max, H_diag, low))
    dynamics = builder.AddNamedSystem("dynamics", DynamicsSystem(plant, robot))
    builder.Connect(plant.get_state_output_port(), dynamics.GetInputPort("robot.state"))
    impact = builder.AddNamedSystem(
        "impact_detector", ImpactDetector(robot, scene.surfaces, scenario.control_period_s)
    )
    builder.Connect(
        dynamics.GetOutputPort("dynamics.snapshot"), impact.GetInputPort("dynamics.snapshot")
    )
    builder.Connect(
        handles["contact"].GetOutputPort("contact.limb_touch"),
        impact.GetInputPort("contact.limb_touch"),
    )
    pd = builder.AddNamedSystem("pd_controller", PdController(q_ref, K, B, (K1, B1)))
    builder.Connect(impact.GetOutputPort("impact.launched"), pd.GetInputPort("impact.detected"))
    builder.Connect(pd.GetOutputPort("servo.command"), command_input)
    return {
        "controller": pd,
        "impact": impact,
        "K": K,
        "B": B,
        "K_low": K1,
        "B_low": B1,
        "log_ports": {"impact_launched": impact.GetOutputPort("impact.launched")},
    }


def _add_adaptive(builder, scene, scenario, x0, command_input, handles, with_planner: bool):
    plant, robot = scene.plant, scene.robot
    dynamics = builder.AddNamedSystem("dynamics", DynamicsSystem(plant, robot))
    builder.Connect(plant.get_state_output_port(), dynamics.GetInputPort("robot.state"))
    snapshot = dynamics.GetOutputPort("dynamics.snapshot")
    contact = handles["contact"]
    impact = builder.AddNamedSystem(
        "impact_detector", ImpactDetector(robot, scene.surfaces, scenario.control_period_s)
    )
    builder.Connect(snapshot, impact.GetInputPort("dynamics.snapshot"))
    builder.Connect(
        contact.GetOutputPort("contact.limb_touch"), impact.GetInputPort("contact.limb_touch")
    )
    q_init = robot.joint_positions(x0[: plant.num_positions()])
    K0, B0 = _stiff_gains(scene, scenario, handles)
    wbc = builder.AddNamedSystem(
        "whole_body_controller",
        WholeBodyController(
            robot,
            scene.surfaces,
            scenario.contact.pyramid_mu,
            _joint_mass_diagonal(scene, handles["plant_context"]),
            q_init,
            scenario.control_period_s,
            with_planner=with_planner,
            config=scenario.controller_config(),
            standard_gains=(K0, B0),
            trunk_aim=trunk_aim(plant, robot, x0[: plant.num_positions()], scene.surfaces),
        ),
    )
    builder.Connect(snapshot, wbc.GetInputPort("dynamics.snapshot"))
    builder.Connect(
        contact.GetOutputPort("contact.corner_touch"), wbc.GetInputPort("contact.corner_touch")
    )
    builder.Connect(
        contact.GetOutputPort("contact.limb_touch"), wbc.GetInputPort("contact.limb_touch")
    )
    builder.Connect(impact.GetOutputPort("impact.launched"), wbc.GetInputPort("impact.launched"))
    builder.Connect(impact.GetOutputPort("impact.q_ref"), wbc.GetInputPort("impact.q_ref"))
    builder.Connect(wbc.GetOutputPort("servo.command"), command_input)
    log_ports = {
        "gains": wbc.GetOutputPort("wbc.gains"),
        "phase": wbc.GetOutputPort("wbc.phase"),
        "tau_qp": wbc.GetOutputPort("wbc.tau_qp"),
        "qp_stats": wbc.GetOutputPort("wbc.qp_stats"),
        "impact_launched": impact.GetOutputPort("impact.launched"),
        "hand_clearance": impact.GetOutputPort("impact.clearance"),
    }
    extras = {
        "controller": wbc,
        "impact": impact,
        "dynamics": dynamics,
        "control_period_s": scenario.control_period_s,
    }
    if with_planner:
        planner = AddPlanner(
            builder,
            scene,
            scenario,
            snapshot,
            impact.GetOutputPort("contacts.active"),
            impact.GetOutputPort("impact.launched"),
        )
        lmpc = planner["lmpc"]
        builder.Connect(lmpc.GetOutputPort("planner.com_ref"), wbc.GetInputPort("planner.com_ref"))
        builder.Connect(lmpc.GetOutputPort("planner.status"), wbc.GetInputPort("planner.status"))
        log_ports.update(
            {
                "com_ref": lmpc.GetOutputPort("planner.com_ref"),
                "planner_status": lmpc.GetOutputPort("planner.status"),
                "planner_shares": lmpc.GetOutputPort("planner.shares"),
                "planner_times": lmpc.GetOutputPort("planner.times"),
            }
        )
        extras.update(planner)
    extras["log_ports"] = log_ports
    extras["summary"] = lambda context, logs: _adaptive_summary(extras, context, logs, robot)
    return extras


def _adaptive_summary(extras, context, logs, robot) -> dict:
    wbc = extras["controller"]
    s = wbc.state(wbc.GetMyContextFromRoot(context))
    _, stats = logs["qp_stats"]
    # Each logged sample holds the tick before it; the first is the initial (0, 1, 0, 0).
    ticked = stats[stats[:, 0] > 0] if len(stats) else np.zeros((0, 5))
    times = ticked[:, 0] if len(ticked) else np.zeros(1)
    # The deadline: a tick (snapshot to command, wall time) longer than the control
    # period would have missed it on the robot; the simulation applies it all the same.
    # Its CPU time leaves out the waits for a core (a campaign's other runs): a tick late
    # by the wall clock but not by the CPU clock was preempted, not slow.
    ticks = ticked[:, 3] if len(ticked) else np.zeros(1)
    cpu_ticks = ticked[:, 4] if len(ticked) else np.zeros(1)
    period = extras["control_period_s"]
    _, gains = logs["gains"]
    n = len(robot.joint_names)
    K, B = (
        (gains[:, :n].max(axis=0), gains[:, n:].max(axis=0))
        if len(gains)
        else (np.zeros(n), np.zeros(n))
    )
    out = {
        "qp_solves": s.n_solves,
        "qp_failures": s.n_failures,
        "qp_failure_events": [list(f) for f in s.failures],
        # Ticks DAQP could not finish, redone by Clarabel (the QP object is one per run).
        "qp_solver_fallbacks": wbc.qp.n_solver_fallbacks,
        "qp_solve_time_median_ms": float(np.median(times) * 1e3),
        "qp_solve_time_p99_ms": float(np.percentile(times, 99) * 1e3),
        **period_stats("qp_tick", ticks, period, cpu_ticks),
        # What the loop did with a late tick: the simulated clock waits for it, so its
        # command is applied as if on time (a robot would hold the previous command).
        "qp_overrun_action": "applied the late command (simulated)",
        "control_period_s": period,
        "final_phase": PHASES[s.phase],
        "launch_time_s": extras["impact"]
        .GetMyContextFromRoot(context)
        .get_abstract_state(0)
        .get_value()
        .t_launch,
        "peak_stiffness_Nm_per_rad": {
            j: float(K[i]) for i, j in enumerate(robot.joint_names) if wbc.compliant[i]
        },
        "peak_damping_Nms_per_rad": {
            j: float(B[i]) for i, j in enumerate(robot.joint_names) if wbc.compliant[i]
        },
    }
    if "lmpc" in extras:
        p = LmpcSystem.planner_state(extras["lmpc"].GetMyContextFromRoot(context))
        out.update(
            {
                "planner_plans": p.n_plans,
                "planner_fallbacks": p.n_fallbacks,
                **{
                    f"planner_fallbacks_{cause}": n
                    for cause, n in zip(FAILURE_CAUSES, p.fallback_causes, strict=True)
                },
                "planner_fallback_events": [[t, r] for t, r in p.events],
                "first_plan_time_s": p.t_first_plan,
                "stop_time_s": p.t_stop,
                "stop_rule": p.stop_rule,
            }
        )
        lmpc = extras["lmpc"]
        out.update(lmpc.deadline_summary(lmpc.GetMyContextFromRoot(context)))
        out.update(lmpc.first_plan_summary(lmpc.GetMyContextFromRoot(context)))
    else:
        out["stop_time_s"] = s.t_rest
        out["stop_rule"] = s.stop_rule
    return out


CONTROLLERS = {
    "pd": _add_pd,
    "low-pd": _add_low_pd,
    "adaptive-qp": lambda *a: _add_adaptive(*a, with_planner=False),
    "adaptive-mpc": lambda *a: _add_adaptive(*a, with_planner=True),
}


def check_controller(name: str) -> str:
    """Return ``name`` if it is a key of CONTROLLERS, else raise ScenarioError listing them.

    The one name check behind ``fallctl simulate --controller``, ``fallctl compare
    --controllers`` and ``MakeFallDiagram``.
    """
    if name not in CONTROLLERS:
        raise ScenarioError(
            f"unknown controller '{name}'; valid controllers: {', '.join(CONTROLLERS)}"
        )
    return name


def add_controller(name, builder, scene, scenario, x0, command_input, handles) -> dict:
    """Add controller ``name`` (a key of CONTROLLERS) and return its extras."""
    return CONTROLLERS[check_controller(name)](builder, scene, scenario, x0, command_input, handles)


__all__ = ["CONTROLLERS", "add_controller", "check_controller"]
