"""The controllers a fall diagram can use, behind one name each.

Each entry adds its systems to the builder and connects them to the servo's command input;
it returns a dict of extras (systems to inspect, ``log_ports`` to log).
"""

from __future__ import annotations

from fallctl.robot import ROBOT
from fallctl.systems.pd import PdController, stiff_pd_gains


def _joint_mass_diagonal(scene, plant_context):
    H = scene.plant.CalcMassMatrix(plant_context)
    v = scene.robot.v_index
    return H[v, v]


def _add_pd(builder, scene, scenario, x0, command_input, handles):
    robot = scene.robot
    q_ref = robot.joint_positions(x0[: scene.plant.num_positions()])
    K, B = stiff_pd_gains(
        robot.tau_max, _joint_mass_diagonal(scene, handles["plant_context"]), scenario.pd
    )
    pd = builder.AddNamedSystem("pd_controller", PdController(q_ref, K, B))
    builder.Connect(pd.GetOutputPort("servo.command"), command_input)
    return {"controller": pd, "K": K, "B": B, "log_ports": {}}


CONTROLLERS = {
    "pd": _add_pd,
}


def add_controller(name, builder, scene, scenario, x0, command_input, handles) -> dict:
    """Add controller ``name`` (a key of CONTROLLERS) and return its extras."""
    return CONTROLLERS[name](builder, scene, scenario, x0, command_input, handles)


__all__ = ["CONTROLLERS", "add_controller", "ROBOT"]
