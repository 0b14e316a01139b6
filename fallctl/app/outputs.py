"""What a run leaves behind: the summary figures, the log file and the plots.

Everything here works on logged arrays (times and samples), not on a running diagram, so
metrics can be recomputed from a ``log.npz`` or tested on synthetic logs.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from fallctl.app.gain_plots import applied_gain_peaks, write_gain_figures
from fallctl.app.metrics import LogDict, compute_metrics
from fallctl.model.spec import LIMB_NAMES


def summarize(
    logs: LogDict,
    *,
    tau_max: np.ndarray,
    q_index: np.ndarray,
    joint_names,
    rest_speed_mps: float,
    controller: str,
    scenario: str,
    state_v_index: np.ndarray | None = None,
) -> dict:
    """The run's summary figures (see ``summary.json`` in the README).

    The figures a comparison also reports (impact, rest, peak forces and torque ratio,
    final speed, strikes, angular momentum and trunk rotation) are those of
    :func:`~fallctl.app.metrics.compute_metrics`, computed once there; the peak applied
    stiffness and damping per joint those of the servo command
    (:func:`~fallctl.app.gain_plots.applied_gain_peaks`); ``tau_max``
    [N m], ``q_index`` and ``joint_names`` are the table's, in its
    joint order, ``rest_speed_mps`` [m/s] the scenario's rest speed, ``state_v_index`` the
    joints' velocity columns in the logged state (the rest figure of
    :mod:`fallctl.app.support`).
    """
    t, wall = logs["wall_touch"]
    _, touch = logs["limb_touch"]
    m = compute_metrics(
        logs,
        tau_max=tau_max,
        q_index=q_index,
        joint_names=joint_names,
        rest_speed_mps=rest_speed_mps,
        state_v_index=state_v_index,
    )
    hands = [LIMB_NAMES.index("lh"), LIMB_NAMES.index("rh")]
    feet = [LIMB_NAMES.index("lf"), LIMB_NAMES.index("rf")]
    return {
        "scenario": scenario,
        "controller": controller,
        "sim_time_s": float(t[-1]) if t.size else 0.0,
        "impact_time_s": m.impact_time_s,
        "time_to_rest_s": m.time_to_rest_s,
        "rest_time_s": m.rest_time_s,
        "peak_contact_force_N": m.peak_force_N,
        "peak_torque_ratio": m.peak_torque_ratio,
        "peak_torque_ratio_joint": m.peak_torque_joint,
        "final_com_speed_mps": m.final_com_speed_mps,
        "both_hands_touched_wall": bool(t.size and (wall[:, hands].max(axis=0) > 0.5).all()),
        # The first sample precedes the first plant step: no contact results yet.
        "feet_on_ground_throughout": bool(t.size > 1 and (touch[1:, feet] > 0.5).all()),
        "peak_strike_force_N": m.strike_peak_N,
        "peak_angular_momentum_Nms": m.angular.peak_Nms,
        "peak_angular_momentum_time_s": m.angular.peak_time_s,
        "impact_angular_momentum_Nms": m.angular.impact_Nms,
        "peak_angular_momentum_after_50ms_Nms": m.angular.late_peak_Nms,
        "peak_angular_momentum_after_50ms_time_s": m.angular.late_peak_time_s,
        "final_angular_momentum_Nms": m.angular.final_Nms,
        "final_angular_momentum": m.angular.final,
        "trunk_rotation_rad": m.angular.trunk_rotation_rad,
        **m.support.as_row(),
        **applied_gain_peaks(logs, joint_names),
    }


def save_logs(path: Path, logs: LogDict, signals: dict, joint_names) -> None:
    """Write ``log.npz``.

    For each signal ``<name>`` its samples and ``<name>__t`` its
    times, plus ``units`` and ``descriptions`` (JSON) and the joint names.
    """
    arrays = {}
    for name, (t, x) in logs.items():
        arrays[name] = x
        arrays[f"{name}__t"] = t
    arrays["units"] = np.array(json.dumps({k: v[0] for k, v in signals.items() if k in logs}))
    arrays["descriptions"] = np.array(
        json.dumps({k: v[1] for k, v in signals.items() if k in logs})
    )
    arrays["joint_names"] = np.array(list(joint_names))
    np.savez_compressed(path, **arrays)


def load_logs(path: Path) -> tuple[LogDict, dict]:
    """Read a ``log.npz`` back: (logs, units)."""
    data = np.load(path)
    logs = {k: (data[f"{k}__t"], data[k]) for k in data.files if f"{k}__t" in data.files}
    return logs, json.loads(str(data["units"]))


def plot_run(
    out_dir: Path,
    logs: LogDict,
    *,
    tau_max,
    joint_names,
    limb_joints: dict,
    impact_time: float | None,
    title: str,
) -> list[Path]:
    """Write the standard plots.

    CoM linear momentum per axis, the centroidal angular momentum (when logged),
    contact-force norms per limb, joint torques relative to their limits. Returns the
    written paths.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []

    def mark(ax):
        if impact_time is not None:
            ax.axvline(impact_time, color="k", ls=":", lw=1)

    t, p = logs["com_momentum"]
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(t, p[:, i], color="C0")
        ax.set_ylabel(f"p_{'xyz'[i]} [kg m/s]")
        ax.grid(alpha=0.3)
        mark(ax)
    axes[0].set_title(f"CoM linear momentum - {title}")
    axes[-1].set_xlabel("time [s]")
    written.append(_save(fig, out_dir / "com_momentum.png"))
    if "angular_momentum" in logs:
        written.append(_plot_angular_momentum(plt, out_dir, logs, mark, title))

    t, f = logs["limb_forces"]
    norms = np.linalg.norm(f.reshape(len(t), 4, 3), axis=2)
    fig, ax = plt.subplots(figsize=(8, 4))
    for i, limb in enumerate(LIMB_NAMES):
        ax.plot(t, norms[:, i], label=limb)
    mark(ax)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("|F_c| [N]")
    ax.set_title(f"Contact force per limb - {title}")
    ax.legend()
    ax.grid(alpha=0.3)
    written.append(_save(fig, out_dir / "contact_forces.png"))

    t, tau = logs["tau_commanded"]
    ratio = tau / np.asarray(tau_max)
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True, sharey=True)
    for ax, (limb, idx) in zip(axes.ravel(), limb_joints.items(), strict=True):
        for j in idx:
            ax.plot(t, ratio[:, j], lw=1, label=joint_names[j])
        for y in (-1, 1):
            ax.axhline(y, color="r", lw=0.8, ls="--")
        mark(ax)
        ax.set_title(limb)
        ax.legend(fontsize=6, ncol=2)
        ax.grid(alpha=0.3)
    for ax in axes[:, 0]:
        ax.set_ylabel("tau_cmd / tau_max")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"Commanded joint torques relative to their limits - {title}")
    written.append(_save(fig, out_dir / "torque_ratios.png"))
    return written


def _plot_angular_momentum(plt, out_dir: Path, logs: LogDict, mark, title: str) -> Path:
    """``angular_momentum.png``: L about the CoM per axis and |L| [kg m^2/s], world frame."""
    t, L = logs["angular_momentum"]
    fig, axes = plt.subplots(4, 1, figsize=(8, 8.5), sharex=True)
    for i, ax in enumerate(axes[:3]):
        ax.plot(t, L[:, i], color="C2")
        ax.set_ylabel(f"L_{'xyz'[i]} [kg m^2/s]")
    axes[3].plot(t, np.linalg.norm(L, axis=1), color="k")
    axes[3].set_ylabel("|L| [kg m^2/s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        mark(ax)
    axes[0].set_title(f"Centroidal angular momentum (about the CoM) - {title}")
    axes[-1].set_xlabel("time [s]")
    return _save(fig, out_dir / "angular_momentum.png")


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _mark_impact(ax, impact_time: float | None) -> None:
    if impact_time is not None:
        ax.axvline(impact_time, color="k", ls=":", lw=1)


def _plot_momentum_shares(plt, logs: LogDict, impact_time, title: str):
    """Fig. 3a: the CoM momentum M sdot [kg m/s] and the FDQP's shares M sdot0_c, right side."""
    t, shares = logs["planner_shares"]
    tp, p = logs["com_momentum"]
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(tp, p[:, i], "k", lw=1.5, label="M sdot (CoM)")
        for limb, style in (("rh", "C1"), ("rf", "C0")):
            k = LIMB_NAMES.index(limb)
            ax.step(t, shares[:, 3 * k + i], where="post", color=style, label=f"M sdot0_{limb}")
        ax.set_ylabel(f"{'xyz'[i]} [kg m/s]")
        ax.grid(alpha=0.3)
        _mark_impact(ax, impact_time)
    axes[0].legend(fontsize=8)
    axes[0].set_title(f"Fig. 3a: linear momentum and its shares - {title}")
    axes[-1].set_xlabel("time [s]")
    return fig


def _plot_gravity_shares(plt, logs: LogDict, impact_time, title: str):
    """Fig. 3b: the gravity support -M g [N] (sum over limbs) and its shares -M g_c."""
    t, shares = logs["planner_shares"]
    gravity = -shares[:, 12:].reshape(len(t), len(LIMB_NAMES), 3)
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for i, ax in enumerate(axes):
        for limb, style in (("rh", "C1"), ("rf", "C0")):
            k = LIMB_NAMES.index(limb)
            ax.step(t, gravity[:, k, i], where="post", color=style, label=f"-M g_{limb}")
        support = gravity[:, :, i].sum(axis=1)
        ax.step(t, support, where="post", color="k", lw=1.5, label="-M g (sum)")
        ax.set_ylabel(f"{'xyz'[i]} [N]")
        ax.grid(alpha=0.3)
        _mark_impact(ax, impact_time)
    axes[0].legend(fontsize=8)
    axes[0].set_title(f"Fig. 3b: gravity support and its shares - {title}")
    axes[-1].set_xlabel("time [s]")
    return fig


def plot_paper_figures(
    out_dir: Path,
    logs: LogDict,
    *,
    joint_names,
    impact_time: float | None,
    title: str,
    joints=(),
) -> list[Path]:
    """The paper's figures from a run's logs, right side only as in the paper.

    Fig. 3a: the CoM linear momentum M sdot and the FDQP's momentum shares M sdot0_c;
    Fig. 3b: the gravity support -M g and its shares -M g_c (the FDQP's gravity split);
    Fig. 4 and 5: the stiffness K and damping B the servos apply to ``joints`` at every
    instant, phases shaded (:mod:`fallctl.app.gain_plots`: the servo command, not the
    QP's gains, which are zero while the stiff standard gains hold the robot). A figure is
    skipped when its signals were not logged (no planner; no servo command).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    if "planner_shares" in logs:
        fig = _plot_momentum_shares(plt, logs, impact_time, title)
        written.append(_save(fig, out_dir / "fig3a_momentum_shares.png"))
        fig = _plot_gravity_shares(plt, logs, impact_time, title)
        written.append(_save(fig, out_dir / "fig3b_gravity_shares.png"))
    written += write_gain_figures(
        plt, _save, out_dir, logs, joint_names, joints, impact_time, title
    )
    return written
