"""Run a fall: build its diagram, simulate it with a progress bar, write its outputs."""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

from fallctl.app.frames import plot_frames
from fallctl.app.outputs import plot_paper_figures, plot_run, save_logs, summarize
from fallctl.config import Scenario
from fallctl.diagrams.wall_fall import SIGNALS, MakeFallDiagram
from fallctl.errors import NonFiniteInputError
from fallctl.plant.scene import check_initial_clearance
from fallctl.plant.tipping import push_tipping_impulse


@dataclass
class RunResult:
    """What :func:`run_fall` returns: the summary, the logs and where they were written."""

    summary: dict
    logs: dict
    out_dir: Path | None


class _Progress:
    def __init__(self, total: float, enabled: bool, width: int = 30):
        self.total, self.enabled, self.width = total, enabled, width
        self.t0 = time.perf_counter()

    def update(self, t: float):
        if not self.enabled:
            return
        frac = min(t / self.total, 1.0) if self.total > 0 else 1.0
        bar = "#" * int(frac * self.width)
        sys.stderr.write(
            f"\r[{bar:<{self.width}}] {t:5.2f}/{self.total:.2f} s sim, "
            f"{time.perf_counter() - self.t0:5.1f} s wall"
        )
        sys.stderr.flush()

    def close(self):
        if self.enabled:
            sys.stderr.write("\n")


_MESHCAT: Meshcat | None = None


def _meshcat() -> Meshcat:
    """The process's Meshcat, emptied.

    A Meshcat keeps its server (a port of 7000-7099 and its threads) until the process
    exits, so runs in one process share one.
    """
    global _MESHCAT
    if _MESHCAT is None:
        _MESHCAT = Meshcat()
    _MESHCAT.Delete()
    _MESHCAT.DeleteRecording()
    return _MESHCAT


def write_plots(
    out_dir: Path, logs: dict, summary: dict, fall, *, title: str, model_path=None
) -> list[Path]:
    """The standard plots, the paper's figures (when logged) and the key frames."""
    robot = fall.scene.robot
    impact = summary["impact_time_s"]
    written = plot_run(
        out_dir,
        logs,
        tau_max=robot.tau_max,
        joint_names=robot.joint_names,
        limb_joints=robot.limb_joints,
        impact_time=impact,
        title=title,
    )
    written += plot_paper_figures(
        out_dir,
        logs,
        joint_names=robot.joint_names,
        impact_time=impact,
        title=title,
        joints=robot.spec.figure_joints,
    )
    t, x = logs["state"]
    if t.size:
        t_hit = impact if impact is not None else t[-1] / 3
        times = np.unique(
            np.clip([0.0, t_hit, t_hit + 0.1, t_hit + 0.3, t_hit + 0.8, t[-1]], 0.0, t[-1])
        )
        written.append(
            plot_frames(
                out_dir / "frames.png",
                t,
                x,
                times,
                fall.scene.surfaces,
                title,
                model_path=model_path,
                robot=robot.spec,
            )
        )
    return written


def run_fall(
    scenario: Scenario,
    controller: str = "pd",
    *,
    duration: float | None = None,
    out_dir: str | Path | None = None,
    progress: bool = False,
    replay: bool = True,
    plots: bool = True,
    model_path=None,
    chunk_s: float = 0.05,
) -> RunResult:
    """Simulate a fall and write its outputs.

    Simulate ``scenario`` under ``controller`` for ``duration`` [s] (default the
    scenario's) and, if ``out_dir`` is given, write summary.json, log.npz, the plots and
    replay.html there. A NaN in the plant state stops the run; what was logged so far is
    kept and ``summary["nan_detected"]`` says so.
    """
    duration = scenario.duration_s if duration is None else duration
    meshcat = _meshcat() if (out_dir is not None and replay) else None
    fall = MakeFallDiagram(scenario, controller, meshcat=meshcat, model_path=model_path)
    context = fall.create_context()
    check_initial_clearance(fall.scene, context)
    simulator = Simulator(fall.diagram, context)
    plant = fall.scene.plant
    nan_at = []

    def monitor(root_context):
        x = plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(root_context))
        if not np.all(np.isfinite(x)):
            nan_at.append(root_context.get_time())
            return EventStatus.Failed(plant, "NaN in the plant state")
        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    if fall.visualizer is not None:
        # A side view of the fall (x forward, z up), framing the robot and the wall.
        meshcat.SetCameraPose(camera_in_world=[0.5, -2.8, 1.2], target_in_world=[0.5, 0.0, 0.7])
        fall.visualizer.StartRecording(set_transforms_while_recording=False)
    bar = _Progress(duration, progress)
    error = None
    wall0 = time.perf_counter()
    simulator.Initialize()
    t = 0.0
    try:
        while t < duration - 1e-12:
            t = min(t + chunk_s, duration)
            simulator.AdvanceTo(t)
            bar.update(t)
    except NonFiniteInputError as exc:
        nan_at.append(context.get_time())
        error = str(exc)
    except RuntimeError as exc:
        message = str(exc).splitlines()[0]
        if "NaN" in message or nan_at:
            nan_at.append(context.get_time())
        error = message
    bar.close()
    wall_time = time.perf_counter() - wall0

    logs = fall.logs(context)
    robot = fall.scene.robot
    summary = summarize(
        logs,
        tau_max=robot.tau_max,
        q_index=robot.q_index,
        joint_names=robot.joint_names,
        rest_speed_mps=scenario.rest_speed_mps,
        controller=controller,
        scenario=scenario.name,
        state_v_index=plant.num_positions() + robot.v_index,
    )
    summary.update(
        {
            "sim_time_s": float(context.get_time()),
            "wall_time_s": wall_time,
            "real_time_factor": float(context.get_time()) / wall_time if wall_time > 0 else None,
            "nan_detected": bool(nan_at),
            "nan_time_s": nan_at[0] if nan_at else None,
            "error": error,
            "tipping_impulse_Nms": push_tipping_impulse(
                plant, robot, fall.x0[: plant.num_positions()], fall.push
            ),
        }
    )
    summary.update(fall.extras.get("summary", lambda c, logs: {})(context, logs))
    if nan_at:
        print(
            f"fallctl: NaN in the simulation at t = {nan_at[0]:.4f} s: simulation stopped; "
            "the outputs hold what was logged so far",
            file=sys.stderr,
        )

    written = None
    if out_dir is not None:
        written = Path(out_dir)
        written.mkdir(parents=True, exist_ok=True)
        save_logs(written / "log.npz", logs, SIGNALS, robot.joint_names)
        if plots:
            write_plots(
                written,
                logs,
                summary,
                fall,
                title=f"{scenario.name}, {controller}",
                model_path=model_path,
            )
        if fall.visualizer is not None:
            fall.visualizer.StopRecording()
            fall.visualizer.PublishRecording()
            (written / "replay.html").write_text(meshcat.StaticHtml())
        (written / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return RunResult(summary, logs, written)
