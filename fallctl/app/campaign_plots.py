"""A campaign's plots: ECDFs of three outcomes per controller, and outcome maps.

Each function reads the rows of the Parquet dataset (dicts) and writes one PNG under
``DIR/plots/``; error rows are left out.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from fallctl.app.report_plots import _plt, _save, max_of, ordered
from fallctl.app.stats import ecdf
from fallctl.model.spec import HANDS

# (file stem, axis label, row -> value): the ECDFs of the report.
ECDF_METRICS = (
    ("ecdf_time_to_rest", "time to rest after impact [s]", lambda r: r.get("time_to_rest_s")),
    ("ecdf_peak_torque_ratio", "peak |tau_cmd| / tau_max [1]", lambda r: r["peak_torque_ratio"]),
    (
        "ecdf_peak_hand_force",
        "peak hand force [N]",
        lambda r: max_of(r, [f"peak_force_{h}_N" for h in HANDS]),
    ),
)
MAX_MAPS = 6  # outcome maps: the first pairs of varied keys


def _ran(rows: list[dict]) -> list[dict]:
    return [r for r in rows if r.get("status") != "error"]


def plot_ecdf(out_dir: Path, rows: list[dict], stem: str, label: str, get) -> Path:
    """One ECDF per controller of ``get(row)``.

    A run without a value (never at rest) is not in its curve, which then ends below 1:
    its height is the share of runs with a value.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    ran = _ran(rows)
    for i, c in enumerate(ordered(ran, "controller")):
        values = [get(r) for r in ran if r["controller"] == c]
        x, F = ecdf([np.nan if v is None else v for v in values])
        share = len(x) / max(len(values), 1)
        ax.step(x, F * share, where="post", color=f"C{i}", label=f"{c} ({len(x)}/{len(values)})")
    if "torque" in stem:
        ax.axvline(1.0, color="k", ls=":", lw=1)
    ax.set_xlabel(label)
    ax.set_ylabel("fraction of runs")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    if ax.lines:
        ax.legend(fontsize=8)
    return _save(fig, out_dir / "plots" / f"{stem}.png")


def plot_ecdfs(out_dir: Path, rows: list[dict]) -> dict[str, Path]:
    """The ECDFs of time to rest, peak torque ratio and peak hand force, by title."""
    return {label: plot_ecdf(out_dir, rows, s, label, get) for s, label, get in ECDF_METRICS}


def plot_outcome_map(out_dir: Path, rows: list[dict], x_key: str, y_key: str) -> Path:
    """Success (o) and failure (x) of every run over two varied keys, a panel per controller."""
    plt = _plt()
    ran = _ran(rows)
    controllers = ordered(ran, "controller") or ["-"]
    fig, axes = plt.subplots(
        1, len(controllers), figsize=(3.4 * len(controllers) + 0.6, 3.4), squeeze=False
    )
    for ax, c in zip(axes[0], controllers, strict=True):
        mine = [r for r in ran if r["controller"] == c]
        for ok, marker, color, name in ((True, "o", "C2", "success"), (False, "x", "C3", "fail")):
            pts = [(r[x_key], r[y_key]) for r in mine if bool(r.get("success")) is ok]
            if pts:
                ax.scatter(*zip(*pts, strict=True), marker=marker, color=color, s=18, label=name)
        ax.set_title(c, fontsize=9)
        ax.set_xlabel(x_key, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(y_key, fontsize=8)
    if axes[0][0].collections:
        axes[0][0].legend(fontsize=7)
    stem = f"outcome_{x_key}__{y_key}".replace("[", "_").replace("]", "")
    return _save(fig, out_dir / "plots" / f"{stem}.png")


def plot_outcome_maps(out_dir: Path, rows: list[dict], keys: list[str]) -> dict[str, Path]:
    """Outcome maps over the first ``MAX_MAPS`` pairs of varied keys, by title."""
    pairs = list(itertools.combinations(keys, 2))[:MAX_MAPS]
    return {f"outcome map {x} x {y}": plot_outcome_map(out_dir, rows, x, y) for x, y in pairs}


__all__ = ["ECDF_METRICS", "plot_ecdf", "plot_ecdfs", "plot_outcome_map", "plot_outcome_maps"]
