"""One (scenario, controller) run to one summary row: the row of compare and of campaigns.

:func:`fall_row` simulates with :func:`fallctl.app.simulate.run_fall`, computes the
metrics of :mod:`fallctl.app.metrics` from the logs and returns one flat dict of scalars:
status ("ok", or "incomplete" for a simulation stopped early by a NaN or a solver error,
its metrics computed on what was logged), error, simulated and wall time, every metric.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from fallctl.config import Scenario
from fallctl.maths.planner import FAILURE_CAUSES


@lru_cache(maxsize=4)
def _robot_index(robot: str = ""):
    """(RobotIndex, the plant's nq) of a robot file."""
    from fallctl.plant.robot_model import load_robot_plant, make_robot_index

    plant = load_robot_plant(robot=robot or None)
    return make_robot_index(plant, robot or None), plant.num_positions()


def fall_row(
    scenario: Scenario,
    controller: str,
    *,
    duration_s: float | None = None,
    out_dir: str | Path | None = None,
    replay: bool = False,
    plots: bool = False,
) -> dict:
    """Simulate one fall and return its row (status, error, times, metrics).

    Parameters
    ----------
    scenario
        The fall, validated.
    controller
        A key of ``CONTROLLERS``.
    duration_s
        Simulated time [s]; None: the scenario's.
    out_dir
        Where :func:`run_fall` writes its outputs (None: nothing is written).
    replay, plots
        Write replay.html and the plots (only with ``out_dir``).

    Raises whatever building or simulating raises (a scenario the scene rejects).
    """
    from fallctl.app.metrics import compute_metrics
    from fallctl.app.simulate import run_fall

    result = run_fall(
        scenario,
        controller,
        duration=duration_s,
        out_dir=out_dir,
        replay=replay and out_dir is not None,
        plots=plots and out_dir is not None,
        progress=False,
    )
    robot, nq = _robot_index(scenario.robot)
    metrics = compute_metrics(
        result.logs,
        tau_max=robot.tau_max,
        q_index=robot.q_index,
        joint_names=robot.joint_names,
        rest_speed_mps=scenario.rest_speed_mps,
        state_v_index=nq + robot.v_index,
    )
    s = result.summary
    error = s.get("error")
    if s.get("nan_detected") and not error:
        error = f"NaN in the simulation at t = {s['nan_time_s']:.4f} s"
    row = {
        "status": "incomplete" if error else "ok",
        "error": error or "",
        "sim_time_s": s["sim_time_s"],
        "wall_time_s": s["wall_time_s"],
    }
    row.update(metrics.as_row())
    row.update(
        {
            k: s[k]
            for k in DEADLINE_COLUMNS + FIRST_PLAN_COLUMNS + PUSH_COLUMNS + STOP_COLUMNS
            if k in s
        }
    )
    return row


# The loop's own accounting, copied from summary.json so that a campaign shows it per fall:
# wall and CPU times of the planning steps and QP ticks, the steps and ticks over their period
# (the held plan then), the planner's fallbacks (by cause: planner.FAILURE_CAUSES) and the
# solvers', the real-time factor.
# Controllers without a planner (or without a QP) have no such keys: the cells stay empty.
DEADLINE_COLUMNS = (
    "real_time_factor",
    "qp_solves",
    "qp_failures",
    "qp_solver_fallbacks",
    "qp_tick_time_p50_ms",
    "qp_tick_time_p99_ms",
    "qp_tick_time_max_ms",
    "qp_ticks_over_period",
    "qp_tick_cpu_time_p99_ms",
    "qp_tick_cpu_time_max_ms",
    "qp_ticks_over_period_cpu",
    "planner_steps",
    "planner_fallbacks",
    *(f"planner_fallbacks_{cause}" for cause in FAILURE_CAUSES),
    "planner_solver_fallbacks",
    "planner_step_time_p50_ms",
    "planner_step_time_p99_ms",
    "planner_step_time_max_ms",
    "planner_steps_over_period",
    "planner_step_cpu_time_p99_ms",
    "planner_step_cpu_time_max_ms",
    "planner_steps_over_period_cpu",
    "planner_overrun_holds",
)


# The reduced model's own view of the fall at its first plan (adaptive-mpc only): the
# FDQP's braking rate k, the CoM speed and the braking distance |sdot0| / (2 k), a
# severity measure to read a campaign's outcomes against (fallctl.maths.planner).
FIRST_PLAN_COLUMNS = (
    "first_plan_k_per_s",
    "first_plan_com_speed_mps",
    "braking_distance_m",
    "first_plan_sideways_speed_mps",
)

# How hard the push tips the robot onto one foot (every controller: the scene's and the
# push's, before any control acts; fallctl.maths.tipping).
PUSH_COLUMNS = ("tipping_impulse_Nms",)

# When the adaptive controllers left their compliant phase and by which rule ("stop
# speed", or "creep": fallctl.maths.lmpc.recombine.stopping_rule), so a campaign tells
# the falls that stopped by creeping (pd and low-pd have no such phase: empty cells).
STOP_COLUMNS = ("stop_time_s", "stop_rule")


def exception_message(exc: BaseException) -> str:
    """``"TypeName: first line of the message"``: an error row's ``error``."""
    message = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {message}"


__all__ = [
    "DEADLINE_COLUMNS",
    "FIRST_PLAN_COLUMNS",
    "PUSH_COLUMNS",
    "STOP_COLUMNS",
    "exception_message",
    "fall_row",
]
