"""Fig. 4 and 5: the stiffness and damping the joint servos apply, with the phases marked.

The paper's Fig. 4-5 show the adaptive QP's K and B. The QP's own gains (the ``gains``
log) are zero outside the adaptive phases, while the servos then hold the robot with the
stiff standard gains (PRE, REST) and hold each command for a control period: what acts
on the robot is the logged servo command, read here (``servo_command``: q_ref, v_ref, K,
B, tau_ff per joint, at every plant step).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fallctl.app.metrics import LogDict

PHASE_NAMES = ("pre", "impact", "track", "rest")
# Shading per phase (colour, its name in the title); PRE is left unshaded.
PHASE_COLORS = {1: ("#f4a261", "orange"), 2: ("#8ecae6", "blue"), 3: ("#95d5b2", "green")}


def applied_gains(logs: LogDict, n_joints: int):
    """(t [s], K (T, n) [N m/rad], B (T, n) [N m s/rad]) the servos apply, from the log."""
    t, command = logs["servo_command"]
    command = np.asarray(command, float)
    return t, command[:, 2 * n_joints : 3 * n_joints], command[:, 3 * n_joints : 4 * n_joints]


def applied_gain_peaks(logs: LogDict, joint_names) -> dict[str, dict[str, float]]:
    """Peak applied stiffness [N m/rad] and damping [N m s/rad] per joint over the run.

    Two dicts, ``peak_applied_stiffness_Nm_per_rad`` and ``peak_applied_damping_Nms_per_rad``
    {joint: max_t K_j(t) (B_j(t))}, from the servo command (any controller); empty
    without a ``servo_command`` log or samples.
    """
    names = list(joint_names)
    if "servo_command" not in logs or len(logs["servo_command"][0]) == 0:
        return {"peak_applied_stiffness_Nm_per_rad": {}, "peak_applied_damping_Nms_per_rad": {}}
    _, K, B = applied_gains(logs, len(names))
    return {
        "peak_applied_stiffness_Nm_per_rad": _keyed(names, K.max(axis=0)),
        "peak_applied_damping_Nms_per_rad": _keyed(names, B.max(axis=0)),
    }


def _keyed(names, values) -> dict[str, float]:
    return {n: float(v) for n, v in zip(names, values, strict=True)}


def phase_spans(logs: LogDict) -> list[tuple[float, float, int]]:
    """(start [s], end [s], phase) of each run of one controller phase; [] without a log.

    The phase logged at t_k is the controller's after its tick at t_k; it holds until
    the next sample (the last span ends at the last state sample).
    """
    if "phase" not in logs or len(logs["phase"][0]) == 0:
        return []
    t, phase = logs["phase"]
    phase = np.asarray(phase, float).reshape(len(t)).round().astype(int)
    t_end = float(logs["state"][0][-1]) if "state" in logs else float(t[-1])
    changes = np.flatnonzero(np.diff(phase)) + 1
    starts = np.concatenate([[0], changes])
    ends = np.concatenate([changes, [len(t)]])
    return [
        (float(t[a]), float(t[b]) if b < len(t) else t_end, int(phase[a]))
        for a, b in zip(starts, ends, strict=True)
    ]


def plot_applied_gain(plt, logs: LogDict, joints: dict, impact_time, what: str, title: str):
    """Fig. 4 (``what`` = "K") or 5 ("B"): the applied gain of ``joints`` {name: column}.

    Log scale (the stiff standard gains are 10-100 times the adaptive ones; symmetric-log,
    linear below 1, so that a zero gain shows), phases shaded, the impact dotted.
    """
    n = len(logs["servo_command"][1][0]) // 5 if len(logs["servo_command"][0]) else 0
    t, K, B = applied_gains(logs, n)
    gain = K if what == "K" else B
    label, unit, fig_no = (
        ("stiffness K", "N m/rad", 4) if what == "K" else ("damping B", "N m s/rad", 5)
    )
    fig, ax = plt.subplots(figsize=(9, 4.2))
    for start, end, phase in phase_spans(logs):
        if phase in PHASE_COLORS:
            ax.axvspan(start, end, color=PHASE_COLORS[phase][0], alpha=0.35, lw=0)
    for name, column in joints.items():
        ax.step(t, gain[:, column], where="post", lw=1.2, label=name)
    if impact_time is not None:
        ax.axvline(impact_time, color="k", ls=":", lw=1)
    ax.set_yscale("symlog", linthresh=1.0)
    shown = gain[:, list(joints.values())] if joints else np.zeros(1)
    ax.set_ylim(0.0, 2.0 * max(float(shown.max()), 1.0))  # gains are >= 0
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"applied {label} [{unit}]")
    shaded = ", ".join(f"{PHASE_NAMES[p]} {word}" for p, (_, word) in PHASE_COLORS.items())
    ax.set_title(f"Fig. {fig_no}: {label} the servos apply - {title}\n(shaded: {shaded})")
    ax.legend(fontsize=8, ncol=2, loc="lower left")
    ax.grid(alpha=0.3, which="both")
    return fig


def write_gain_figures(plt, save, out_dir: Path, logs, joint_names, joints, impact_time, title):
    """Write fig4_stiffness.png and fig5_damping.png; [] without a servo command log."""
    if "servo_command" not in logs or len(logs["servo_command"][0]) == 0:
        return []
    names = list(joint_names)
    columns = {j: names.index(j) for j in joints if j in names}
    written = []
    for what, fname in (("K", "fig4_stiffness.png"), ("B", "fig5_damping.png")):
        fig = plot_applied_gain(plt, logs, columns, impact_time, what, title)
        written.append(save(fig, Path(out_dir) / fname))
    return written


__all__ = [
    "PHASE_NAMES",
    "applied_gain_peaks",
    "applied_gains",
    "phase_spans",
    "plot_applied_gain",
    "write_gain_figures",
]
