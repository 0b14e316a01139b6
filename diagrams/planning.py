"""The planner subgraph: polytopes -> FDQP -> LMPC (paper sections III-V)."""

from __future__ import annotations

from fallctl.maths.planner import PlannerConfig, ReducedModelPlanner
from fallctl.systems.planner_stages import FdqpSystem, LmpcSystem, PolytopeSystem


def AddPlanner(
    builder,
    scene,
    scenario,
    snapshot_port,
    active_port,
    launched_port,
    config: PlannerConfig | None = None,
) -> dict:
    """Add the three planner systems, connected to the given output ports.

    ``snapshot_port``: a ``dynamics.snapshot`` output; ``active_port``: the limbs in
    contact (``contacts.active``); ``launched_port``: ``impact.launched``. Returns the
    systems and the shared :class:`ReducedModelPlanner`; the LMPC system's outputs
    (``planner.com_ref``, ``planner.status``, ``planner.shares``) are for the caller to
    connect. ``config``: default ``scenario.planner_config()``, whose LMPC period is
    ``scenario.mpc_period_s`` and whose stop speed is ``scenario.stop_speed_mps``.
    """
    config = config or scenario.planner_config()
    planner = ReducedModelPlanner(scene.robot, config)
    polytopes = builder.AddNamedSystem(
        "planner_polytopes", PolytopeSystem(planner, scene.surfaces, scenario.contact.pyramid_mu)
    )
    fdqp = builder.AddNamedSystem("planner_fdqp", FdqpSystem(planner))
    lmpc = builder.AddNamedSystem(
        "planner_lmpc",
        LmpcSystem(
            planner,
            scenario.mpc_period_s,
            config.v_stop,
            v_creep=config.v_creep,
            creep_time_s=config.creep_time_s,
        ),
    )
    builder.Connect(snapshot_port, polytopes.GetInputPort("dynamics.snapshot"))
    builder.Connect(active_port, polytopes.GetInputPort("contacts.active"))
    builder.Connect(
        polytopes.GetOutputPort("planner.polytopes"), fdqp.GetInputPort("planner.polytopes")
    )
    builder.Connect(snapshot_port, fdqp.GetInputPort("dynamics.snapshot"))
    builder.Connect(
        fdqp.GetOutputPort("planner.distribution"), lmpc.GetInputPort("planner.distribution")
    )
    builder.Connect(snapshot_port, lmpc.GetInputPort("dynamics.snapshot"))
    builder.Connect(launched_port, lmpc.GetInputPort("impact.launched"))
    return {"planner": planner, "polytopes": polytopes, "fdqp": fdqp, "lmpc": lmpc}
