"""The comparison's plots: momentum per scenario, peak hand forces, torque-ratio heat map.

Each reads the rows of ``metrics.csv`` (and, for the momentum, each run's ``log.npz``) and
writes one PNG under ``<comparison>/plots/``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fallctl.model.spec import HANDS


def ordered(rows: list[dict], key: str) -> list[str]:
    """The distinct values of ``row[key]`` in their first-seen order."""
    return list(dict.fromkeys(r[key] for r in rows))


def max_of(row: dict, keys) -> float | None:
    """Max of the numeric values of ``row`` at ``keys``; None if there is none."""
    values = [row.get(k) for k in keys]
    values = [v for v in values if isinstance(v, int | float) and not isinstance(v, bool)]
    return max(values) if values else None


def _num(value) -> float:
    return np.nan if value is None else float(value)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_momentum(out_dir: Path, rows: list[dict], scenario: str) -> Path:
    """|M sdot| [kg m/s] against time, one line per controller, for ``scenario``."""
    plt = _plt()
    controllers = ordered(rows, "controller")
    fig, ax = plt.subplots(figsize=(8, 3.6))
    for r in rows:
        log = out_dir / r["run"] / "log.npz"
        if r["scenario"] != scenario or r.get("status") == "error" or not log.is_file():
            continue
        with np.load(log) as data:
            t, p = data["com_momentum__t"], data["com_momentum"]
        # One colour per controller, the same in every scenario's figure.
        color = f"C{controllers.index(r['controller'])}"
        ax.plot(t, np.linalg.norm(p, axis=1), color=color, label=r["controller"])
        if r.get("impact_time_s") is not None:
            ax.axvline(r["impact_time_s"], color=color, ls=":", lw=1)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("|p| = |M sdot| [kg m/s]")
    ax.set_title(f"CoM linear momentum - {scenario} (dotted: impact)")
    ax.grid(alpha=0.3)
    if ax.lines:
        ax.legend(fontsize=8)
    return _save(fig, out_dir / "plots" / f"momentum_{scenario}.png")


def plot_peak_hand_forces(out_dir: Path, rows: list[dict]) -> Path:
    """Grouped bars: peak hand force [N] (max of lh, rh) per scenario and controller."""
    plt = _plt()
    scenarios, controllers = ordered(rows, "scenario"), ordered(rows, "controller")
    width = 0.8 / max(len(controllers), 1)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.1 * len(scenarios) + 2), 4))
    x = np.arange(len(scenarios))
    for j, c in enumerate(controllers):
        values = []
        for s in scenarios:
            row = next((r for r in rows if r["scenario"] == s and r["controller"] == c), {})
            v = max_of(row, [f"peak_force_{h}_N" for h in HANDS])
            values.append(np.nan if v is None else v)
        ax.bar(x + (j - (len(controllers) - 1) / 2) * width, values, width, label=c)
    ax.set_xticks(x, scenarios, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("peak hand force [N]")
    ax.set_title("Peak hand contact force (max of both hands)")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    return _save(fig, out_dir / "plots" / "peak_hand_force.png")


def plot_torque_heatmap(out_dir: Path, rows: list[dict]) -> Path:
    """Heat map of the peak torque ratio |tau_cmd| / tau_max, runs x joints (1 = limit)."""
    from matplotlib.colors import TwoSlopeNorm

    plt = _plt()
    prefix = "torque_ratio_"
    joints = list(dict.fromkeys(k[len(prefix) :] for r in rows for k in r if k.startswith(prefix)))
    runs = [r for r in rows if r.get("status") != "error"]
    R = np.array([[_num(r.get(prefix + j)) for j in joints] for r in runs], float)
    R = R.reshape(len(runs), len(joints))
    if R.size == 0:
        R = np.full((1, 1), np.nan)
    fig, ax = plt.subplots(figsize=(max(8.0, 0.3 * len(joints) + 3), 0.28 * len(runs) + 2.5))
    vmax = max(2.0, float(np.nanmax(R)) if np.isfinite(R).any() else 2.0)
    image = ax.imshow(
        R, aspect="auto", cmap="coolwarm", norm=TwoSlopeNorm(vcenter=1.0, vmin=0.0, vmax=vmax)
    )
    ax.set_xticks(range(len(joints)), joints, rotation=90, fontsize=7)
    ax.set_yticks(
        range(len(runs)), [f"{r['scenario']} x {r['controller']}" for r in runs], fontsize=7
    )
    fig.colorbar(image, ax=ax, label="peak |tau_cmd| / tau_max")
    ax.set_title("Peak commanded torque ratio per joint (red: above the limit, 1)")
    return _save(fig, out_dir / "plots" / "torque_ratio_heatmap.png")


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


__all__ = [
    "max_of",
    "ordered",
    "plot_momentum",
    "plot_peak_hand_forces",
    "plot_torque_heatmap",
]
