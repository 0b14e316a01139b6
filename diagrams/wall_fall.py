"""The fall diagram: plant + scene, push, joint servos, a controller, monitors and logs.

``MakeFallDiagram(scenario, controller)`` returns a built diagram and the handles a script
needs (the plant, the loggers, the initial state). The diagram owns the rates: the plant
steps at ``scenario.plant.time_step_s`` (1 ms), the servos run at every plant step, the
controllers at their own periods (5 ms, and 15 ms for the planner). Building a diagram
sets numpy's and scipy's OpenBLAS to one thread (``fallctl.diagrams.threads``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Role
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, PassThrough, VectorLogSink

from fallctl.config import Scenario
from fallctl.diagrams.controllers import add_controller, check_controller
from fallctl.diagrams.fall_logs import (
    com_logs,
    contact_logs,
    contact_moment_log,
    push_log,
    torque_logs,
)
from fallctl.diagrams.threads import limit_blas_threads
from fallctl.plant.scene import Scene, add_scene, initial_state
from fallctl.systems.monitors import ContactMonitor
from fallctl.systems.push import PushSystem
from fallctl.systems.servo import JointServo, ServoCommand

# Logged signals: name -> (unit, description).
SIGNALS = {
    "state": ("rad, m, rad/s, m/s", "plant state [q; v]"),
    "tau_commanded": ("N m", "servo torque before saturation, table joint order"),
    "tau_applied": ("N m", "servo torque after saturation, table joint order"),
    "limb_forces": ("N", "environment force on lh, rh, lf, rf (x, y, z each), world"),
    "limb_touch": ("1", "limb contact geometry touching the environment (lh, rh, lf, rf)"),
    "wall_touch": ("1", "limb touching the wall (lh, rh, lf, rf)"),
    "strike_forces": ("N", "force norm on non-limb bodies: arm, leg, trunk, head"),
    "com_position": ("m", "CoM position, world"),
    "com_velocity": ("m/s", "CoM velocity, world"),
    "com_momentum": ("kg m/s", "CoM linear momentum, world"),
    "angular_momentum": ("kg m^2/s", "centroidal angular momentum L (about the CoM), world"),
    "torso_orientation": ("1", "torso body orientation R_WT, unit quaternion (w, x, y, z)"),
    "contact_wrench": ("N m, N", "environment contact moment about the world origin, force"),
    "contact_moment_com": ("N m", "environment contact moment about the CoM, world"),
    "push_force": ("N", "push force, world"),
    "servo_command": ("rad, rad/s, N m/rad, N m s/rad, N m", "servo q_ref, v_ref, K, B, tau_ff"),
    "gains": ("N m/rad, N m s/rad", "whole-body QP stiffness K then damping B, table order"),
    "phase": ("1", "controller phase: 0 pre, 1 impact, 2 track, 3 rest"),
    "tau_qp": ("N m", "joint torques of the whole-body QP, table order"),
    "qp_stats": (
        "s, 1, m/s^2, s, s",
        "QP solve time, success, contact residual, tick wall time, tick CPU time",
    ),
    "impact_launched": ("1", "1 once the impact is predicted (planner launched)"),
    "hand_clearance": ("m", "predicted clearance of lh, rh to the surfaces in 15 ms"),
    "com_ref": ("m, m/s, m/s^2", "planner CoM reference s, sdot, sddot"),
    "planner_status": ("1, 1, 1, 1/s", "has plan, stopped, fallbacks, FDQP k"),
    "planner_shares": ("kg m/s, N", "M sdot0_c per limb then M g_c per limb (lh rh lf rf)"),
    "planner_times": ("s", "planning step: polytopes, FDQP, LMPC, recombination"),
}


@dataclass
class FallDiagram:
    """A built fall diagram and its handles."""

    diagram: Diagram
    scene: Scene
    scenario: Scenario
    controller: str
    loggers: dict[str, VectorLogSink]
    x0: np.ndarray
    push: PushSystem
    visualizer: MeshcatVisualizer | None = None
    extras: dict = field(default_factory=dict)

    def create_context(self):
        """A diagram context at the scenario's initial state."""
        context = self.diagram.CreateDefaultContext()
        plant_context = self.scene.plant.GetMyMutableContextFromRoot(context)
        self.scene.plant.SetPositionsAndVelocities(plant_context, self.x0)
        return context

    def logs(self, context) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Every signal of ``SIGNALS`` as (times [s], samples (T, k)).

        The loop records the state, the servo command and the contact summary at the plant
        step; the other plant-rate signals are derived from them (``fall_logs``).
        """
        raw = {}
        for name, sink in self.loggers.items():
            log = sink.FindLog(context)
            raw[name] = (log.sample_times().copy(), log.data().T.copy())
        plant = self.scene.plant
        out = {"state": raw.pop("state")}
        out.update(
            torque_logs(out["state"], raw["servo_command"], self.scene.robot, plant.num_positions())
        )
        out.update(contact_logs(raw.pop("contact_summary")))
        torso = plant.GetBodyByName(self.scene.robot.spec.torso_body)
        out.update(com_logs(out["state"], plant, torso))
        out["contact_moment_com"] = contact_moment_log(out["com_position"], out["contact_wrench"])
        out["push_force"] = push_log(out["state"][0], self.push)
        out.update(raw)
        return out


def MakeFallDiagram(
    scenario: Scenario,
    controller: str = "pd",
    *,
    meshcat: Meshcat | None = None,
    model_path=None,
    log_period_s: float | None = None,
) -> FallDiagram:
    """Build the fall of ``scenario`` under ``controller`` (one of ``CONTROLLERS``).

    ``meshcat``: when given, a MeshcatVisualizer (illustration role) is added so the run
    can be recorded. ``log_period_s``: logging period of the plant signals, default the
    plant step; controller signals are logged at the control period.
    """
    check_controller(controller)
    scenario.validate()
    limit_blas_threads(1)
    builder = DiagramBuilder()
    scene = add_scene(builder, scenario, model_path)
    plant = scene.plant
    x0 = initial_state(scene, scenario)

    torso = plant.GetBodyByName(scene.robot.spec.torso_body)
    direction = np.asarray(scenario.push.direction, float)
    push = builder.AddNamedSystem(
        "push",
        PushSystem(
            torso.index(),
            scenario.push.point_m,
            scenario.push.force_N * direction / np.linalg.norm(direction),
            scenario.push.start_s,
            scenario.push.duration_s,
        ),
    )
    builder.Connect(
        push.GetOutputPort("push.spatial_force"), plant.get_applied_spatial_force_input_port()
    )

    n_joints = len(scene.robot.joint_names)
    servo = builder.AddNamedSystem(
        "servo", JointServo(scene.robot, plant.num_positions(), plant.num_velocities())
    )
    builder.Connect(plant.get_state_output_port(), servo.GetInputPort("robot.state"))
    builder.Connect(servo.GetOutputPort("robot.actuation"), plant.get_actuation_input_port())
    # The controller's command reaches the servo through a (C++) pass-through, whose
    # output a logger can read at every step without calling the controller again.
    command = builder.AddNamedSystem("servo_command", PassThrough(ServoCommand.size(n_joints)))
    builder.Connect(command.get_output_port(), servo.GetInputPort("servo.command"))

    contact = builder.AddNamedSystem(
        "contact_monitor",
        ContactMonitor(plant, scene.scene_graph, scene.robot.spec, scene.environment_geometries),
    )
    builder.Connect(
        plant.get_contact_results_output_port(), contact.GetInputPort("contact_results")
    )

    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, x0)
    extras = add_controller(
        controller,
        builder,
        scene,
        scenario,
        x0,
        command.get_input_port(),
        {"contact": contact, "plant_context": context},
    )

    period = log_period_s or scenario.plant.time_step_s
    # Only these are logged at the plant step; FallDiagram.logs derives the rest.
    ports = {
        "state": plant.get_state_output_port(),
        "servo_command": command.get_output_port(),
        "contact_summary": contact.GetOutputPort("contact.summary"),
    }
    loggers = {name: LogVectorOutput(port, builder, period) for name, port in ports.items()}
    # Controller signals change at the control period; logging them at the plant step
    # would also re-evaluate their inputs (the whole-body dynamics) every millisecond.
    for name, port in extras.pop("log_ports", {}).items():
        loggers[name] = LogVectorOutput(port, builder, scenario.control_period_s)

    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder,
            scene.scene_graph,
            meshcat,
            MeshcatVisualizerParams(role=Role.kIllustration, publish_period=1 / 60),
        )
    diagram = builder.Build()
    diagram.set_name(f"fall[{scenario.name}, {controller}]")
    return FallDiagram(diagram, scene, scenario, controller, loggers, x0, push, visualizer, extras)


__all__ = ["SIGNALS", "FallDiagram", "MakeFallDiagram"]
