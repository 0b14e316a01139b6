"""Side-view key frames of a fall (a PNG that shows the posture without a browser)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fallctl.model.robot_file import load_robot
from fallctl.plant.robot_model import load_robot_plant

_SIDE_WORD = {"R": "right", "L": "left", "": ""}


def _points(plant, context, names):
    out = []
    for name in names:
        frame = (
            plant.GetFrameByName(name)
            if plant.HasFrameNamed(name)
            else plant.GetBodyByName(name).body_frame()
        )
        out.append(frame.CalcPoseInWorld(context).translation())
    return np.array(out)


def plot_frames(
    path: Path,
    t: np.ndarray,
    x: np.ndarray,
    times,
    surfaces: dict,
    title: str = "",
    model_path=None,
    robot=None,
) -> Path:
    """Draw the robot at ``times`` [s] in the vertical plane facing the wall.

    x-z for a wall ahead, y-z for a wall to the side, with the ground and the wall's trace.
    ``x`` holds logged states (rows [q; v] at times ``t``); the right side is drawn bold.
    ``robot``: the robot description (default: the default robot) whose sketch chains
    are drawn.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    wall = surfaces.get("wall")
    h = 1 if (wall is not None and abs(wall.n[1]) > abs(wall.n[0])) else 0  # horizontal axis
    robot = robot if robot is not None else load_robot()
    plant = load_robot_plant(model_path, robot=robot)
    context = plant.CreateDefaultContext()
    nq = plant.num_positions()
    fig, axes = plt.subplots(1, len(times), figsize=(2.6 * len(times), 3.6), sharey=True)
    axes = np.atleast_1d(axes)
    for ax, ti in zip(axes, times, strict=True):
        k = int(np.clip(np.searchsorted(t, ti), 0, len(t) - 1))
        plant.SetPositions(context, x[k, :nq])
        for kind, chain in robot.sketch_chains.items():
            for side in ("R", "L") if kind != "trunk" else ("",):
                names = [n.format(s=side, c=side.lower(), side=_SIDE_WORD[side]) for n in chain]
                p = _points(plant, context, names)
                ax.plot(
                    p[:, h],
                    p[:, 2],
                    "-o",
                    ms=2,
                    lw=2 if side != "L" else 1,
                    color={"trunk": "k", "leg": "C0", "arm": "C1"}[kind],
                    alpha=1.0 if side != "L" else 0.4,
                )
        head = _points(plant, context, [robot.sketch_chains["trunk"][-1]])[0]
        ax.add_patch(plt.Circle((head[h], head[2] + 0.02), 0.075, fill=False, color="k"))
        ax.axhline(0.0, color="0.4", lw=1)
        if wall is not None:
            a, b = wall.p0, wall.p0 + 2.0 * wall.E[:, 0]
            ax.plot([a[h], b[h]], [a[2], b[2]], color="saddlebrown", lw=3)
        ax.set_title(f"t = {t[k]:.2f} s", fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlim(-0.3, 1.3)
        ax.set_xlabel("xy"[h] + " [m]", fontsize=7)
        ax.set_ylim(-0.05, 1.6)
        ax.tick_params(labelsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)


__all__ = ["plot_frames"]
