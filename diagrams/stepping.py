"""Running a fall diagram in fixed steps, until the impact is predicted or to a time.

One home for the loop that ``fallctl inspect``, the tests' wall-impact fixture and the
benchmarks' recordings share: advance a :class:`~fallctl.diagrams.wall_fall.FallDiagram`
by ``step_s``, look after each step, stop at ``end_s`` or (``until_impact``) at the first
step after which the impact detector has launched the planner.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context

from fallctl.diagrams.wall_fall import FallDiagram
from fallctl.maths.snapshot import DynamicsSnapshot
from fallctl.plant.dynamics import PlantDynamics

__all__ = ["FallRun", "impact_launched", "plant_snapshot", "simulate_fall"]


@dataclass
class FallRun:
    """A fall diagram's simulation, stopped: its context and simulator, to read or resume.

    ``impact_found``: the loop stopped because the impact was predicted (``until_impact``).
    """

    fall: FallDiagram
    context: Context
    simulator: Simulator
    impact_found: bool

    @property
    def time_s(self) -> float:
        """The simulated time [s] the run stopped at."""
        return self.context.get_time()


def impact_launched(fall: FallDiagram, context: Context) -> bool:
    """True once the fall's impact detector has predicted the impact (its launch flag)."""
    impact = fall.extras["impact"]
    return (
        impact.GetOutputPort("impact.launched").Eval(impact.GetMyContextFromRoot(context))[0] > 0.5
    )


def plant_snapshot(fall: FallDiagram, context: Context) -> DynamicsSnapshot:
    """The whole-body dynamics snapshot of the plant's state in ``context``."""
    plant = fall.scene.plant
    plant_context = plant.GetMyContextFromRoot(context)
    return PlantDynamics(plant, fall.scene.robot).snapshot(
        plant.GetPositions(plant_context), plant.GetVelocities(plant_context), context.get_time()
    )


def simulate_fall(
    fall: FallDiagram,
    end_s: float,
    step_s: float,
    *,
    until_impact: bool = False,
    on_step: Callable[[Context], None] | None = None,
) -> FallRun:
    """Simulate ``fall`` from its initial state in steps of ``step_s`` [s] up to ``end_s`` [s].

    After each step ``on_step(context)`` is called (to record); with ``until_impact`` the
    run stops after the first step at whose end :func:`impact_launched` holds (the
    detector runs at the control period, so a step of 1 ms stops within 1 ms of the
    launch). ``until_impact`` needs a controller with an impact detector (every one but
    ``pd``).
    """
    context = fall.create_context()
    simulator = Simulator(fall.diagram, context)
    t = 0.0
    while t < end_s - 1e-12:
        t = min(t + step_s, end_s)
        simulator.AdvanceTo(t)
        if on_step is not None:
            on_step(context)
        if until_impact and impact_launched(fall, context):
            return FallRun(fall, context, simulator, True)
    return FallRun(fall, context, simulator, False)
