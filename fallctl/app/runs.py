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


@lru_cache(maxsize=4)
def _robot_index(robot: str = ""):
    from fallctl.plant.robot_model import load_robot_plant, make_robot_index

    return make_robot_index(load_robot_plant(robot=robot or None), robot or None)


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
    robot = _robot_index(scenario.robot)
    metrics = compute_metrics(
        result.logs,
        tau_max=robot.tau_max,
        q_index=robot.q_index,
        joint_names=robot.joint_names,
        rest_speed_mps=scenario.rest_speed_mps,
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
    return row


def exception_message(exc: BaseException) -> str:
    """``"TypeName: first line of the message"``: an error row's ``error``."""
    message = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {message}"


__all__ = ["exception_message", "fall_row"]
