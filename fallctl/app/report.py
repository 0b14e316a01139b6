"""The comparison report: metrics.csv, the plots, report.md and report.html.

Everything here works from a comparison folder on disk (``metrics.csv``, ``compare.json``
and each run's ``log.npz``), so a report can be rebuilt, or read from a notebook, without
simulating again. The Markdown and the HTML are rendered from the same blocks, so they hold
the same content; the HTML is one file with no external style or script and refers to the
PNGs by relative path.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from fallctl.app.report_plots import (
    max_of,
    ordered,
    plot_momentum,
    plot_peak_hand_forces,
    plot_torque_heatmap,
)
from fallctl.app.report_render import render_html, render_markdown, write_pages
from fallctl.model.spec import FEET, HANDS, STRIKE_GROUPS

LEADING = ("scenario", "controller", "run", "status", "error", "sim_time_s", "wall_time_s")


# Report-table columns: header, row -> value, format, whether to mark the scenario's lowest.
COLUMNS = (
    ("impact [s]", lambda r: r.get("impact_time_s"), "{:.3f}", None),
    ("rest after impact [s]", lambda r: r.get("time_to_rest_s"), "{:.3f}", True),
    ("CoM travel [m]", lambda r: r.get("com_travel_m"), "{:.3f}", True),
    ("posture error [rad]", lambda r: r.get("posture_error_rad"), "{:.3f}", True),
    (
        "peak hand F [N]",
        lambda r: max_of(r, [f"peak_force_{c}_N" for c in HANDS]),
        "{:.0f}",
        True,
    ),
    (
        "hand impulse 50 ms [N s]",
        lambda r: max_of(r, [f"impulse_50ms_{c}_Ns" for c in HANDS]),
        "{:.1f}",
        True,
    ),
    ("peak foot F [N]", lambda r: max_of(r, [f"peak_force_{c}_N" for c in FEET]), "{:.0f}", True),
    ("peak tau ratio", lambda r: r.get("peak_torque_ratio"), "{:.2f}", True),
    (
        "tau ratio at command start",
        lambda r: r.get("peak_torque_ratio_command_start"),
        "{:.2f}",
        True,
    ),
    ("max saturated [s]", lambda r: r.get("max_saturated_s"), "{:.3f}", True),
    (
        "peak |L| from 50 ms [N m s]",
        lambda r: r.get("peak_angular_momentum_after_50ms_Nms"),
        "{:.2f}",
        True,
    ),
    ("trunk rotation [rad]", lambda r: r.get("trunk_rotation_rad"), "{:.3f}", True),
    ("hand support 1 s [1]", lambda r: r.get("hand_support_fraction"), "{:.2f}", None),
    ("both feet 1 s [1]", lambda r: r.get("double_foot_fraction"), "{:.2f}", None),
    ("rest joint speed [rad/s]", lambda r: r.get("rest_joint_speed_radps"), "{:.3f}", True),
)

METRIC_DEFINITIONS = (
    "**impact**: first hand contact with the wall (with the floor when there is no wall) [s].",
    "**rest after impact**: time from impact to the first instant from which the CoM speed "
    "stays below the scenario's rest speed (1 cm/s) to the end of the run [s]; *never* if "
    "it does not.",
    "**CoM travel**: max over t >= t_impact of |s(t) - s(t_impact)| [m].",
    "**posture error**: RMS over the 34 joints of q(end) - q(t_impact) [rad].",
    "**peak hand / foot F**: max over the run and over the two hands (feet) of |F_c| [N].",
    "**hand impulse 50 ms**: max over the hands of |integral of F_c over [t_impact, "
    "t_impact + 50 ms]| [N s].",
    "**peak tau ratio**: max over joints and time of |tau commanded| / tau_max, before "
    "saturation (the joint in brackets); above 1 the motor could not follow [1].",
    "**tau ratio at command start**: the same peak over only the first servo sample of each "
    "controller command (1 ms after its tick's state); the peak tau ratio above it grew "
    "between two ticks, while the gains were held [1].",
    "**max saturated**: longest time one joint spent with |tau commanded| > tau_max [s].",
    "**peak |L| from 50 ms**: max |L| from 50 ms after the impact on, L the centroidal "
    "angular momentum (about the CoM, world) [N m s]; the peak from the impact itself is "
    "the momentum the fall brings (about 10 N m s on the wall fall for every controller).",
    "**trunk rotation**: max over t >= t_impact of the torso's rotation angle from its "
    "orientation at impact [rad].",
    "**hand support 1 s** / **both feet 1 s**: the share of the first second after the "
    "impact with a hand on a surface / both feet down (a collapse of support shows there).",
    "**rest joint speed**: the largest joint speed over the last 0.5 s of the run [rad/s]: "
    "how still the rest is.",
    "**strikes**: non-limb body groups (arm, leg, trunk, head) that touched the wall or the "
    "ground with more than 1 N; **failure**: a trunk or head strike.",
    "**bold**: the lowest value of the scenario among its runs. Lower is not always "
    "better: a stiff controller travels less and a compliant one peaks lower.",
)


# --- metrics.csv ------------------------------------------------------------------------


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "" if not math.isfinite(value) else repr(value)
    return str(value)


def write_metrics_csv(path: Path, rows: list[dict]) -> Path:
    """Write ``rows`` (dicts of scalars) to ``path``: the leading columns, then the rest.

    Empty cells for missing values (an error row has no metrics), ``true``/``false`` for
    flags, full-precision floats.
    """
    columns = [c for c in LEADING if any(c in r for r in rows)]
    for row in rows:
        columns += [k for k in row if k not in columns]
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _cell(row.get(k)) for k in columns})
    return Path(path)


def _parse(text: str):
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    try:
        return float(text)
    except ValueError:
        return text


def read_metrics_csv(path: Path) -> list[dict]:
    """Read ``metrics.csv`` back: numbers as floats, flags as bools, empty cells as None."""
    with open(path, newline="") as f:
        return [{k: _parse(v) for k, v in row.items()} for row in csv.DictReader(f)]


# --- tables ------------------------------------------------------------------------------


def _fmt(value, fmt: str) -> str:
    return "-" if value is None else fmt.format(value)


def best_values(rows: list[dict]) -> dict[tuple[str, str], float]:
    """{(scenario, column header): lowest value} over the runs that did not error."""
    best = {}
    for s in ordered(rows, "scenario"):
        group = [r for r in rows if r["scenario"] == s and r.get("status") != "error"]
        for name, get, _, lower in COLUMNS:
            values = [get(r) for r in group if get(r) is not None]
            if lower and values:
                best[s, name] = min(values)
    return best


def metrics_table(
    rows: list[dict], out_dir: Path | None = None
) -> tuple[list[str], list[list[str]]]:
    """The report's main table: header and cells (Markdown inline markup).

    One line per run; the lowest value of each scenario's column in bold (a never-at-rest
    run is never the lowest); the peak torque ratio names its joint. The last column
    links the run's replay and frames (its error.txt for an error row), relative to the
    comparison folder; with ``out_dir`` given, only files that exist there.
    """
    header = ["scenario", "controller", "status"] + [c[0] for c in COLUMNS]
    header += ["strikes", "failure", "outputs"]
    best = best_values(rows)
    table = []
    for r in rows:
        error = r.get("status") == "error"
        line = [r["scenario"], r["controller"], str(r.get("status"))]
        for name, get, fmt, _ in COLUMNS:
            value = None if error else get(r)
            text = _fmt(value, fmt)
            if name.startswith("rest") and value is None and not error:
                text = "never"
            if name == "peak tau ratio" and value is not None:
                text += f" ({r.get('peak_torque_joint')})"
            if value is not None and best.get((r["scenario"], name)) == value:
                text = f"**{text}**"
            line.append(text)
        struck = [g for g in STRIKE_GROUPS if r.get(f"strike_{g}")]
        line.append("-" if error else (", ".join(struck) or "none"))
        line.append("-" if error else ("**yes**" if r.get("failure") else "no"))
        run = r["run"]
        files = ("error.txt",) if error else ("replay.html", "frames.png")
        line.append(
            " ".join(
                f"[{f.split('.')[0]}]({run}/{f})"
                for f in files
                if out_dir is None or (Path(out_dir) / run / f).is_file()
            )
        )
        table.append(line)
    return header, table


def wins_table(rows: list[dict]) -> tuple[list[str], list[list[str]]]:
    """For each metric, in how many scenarios each controller has the lowest value.

    Ties count for each tied controller; the last line counts the scenarios without a
    failure (trunk or head strike) per controller.
    """
    controllers = ordered(rows, "controller")
    header = ["metric"] + controllers
    table = []
    best = best_values(rows)
    for name, get, _, lower in COLUMNS:
        if not lower:
            continue
        wins = dict.fromkeys(controllers, 0)
        for r in rows:
            value = None if r.get("status") == "error" else get(r)
            wins[r["controller"]] += value is not None and best.get((r["scenario"], name)) == value
        table.append([name] + [str(wins[c]) for c in controllers])
    safe = [f"no failure (of {len(ordered(rows, 'scenario'))})"]
    for c in controllers:
        ok = [r for r in rows if r["controller"] == c and r.get("status") != "error"]
        safe.append(str(sum(not r.get("failure") for r in ok)))
    table.append(safe)
    return header, table


def report_blocks(out_dir: Path, rows: list[dict], settings: dict, plots: dict) -> list[tuple]:
    """The report's content: settings, scenarios, table, wins, errors, definitions, plots."""
    scenarios = ordered(rows, "scenario")
    controllers = ordered(rows, "controller")
    duration = settings.get("duration_s")
    blocks = [
        ("h1", "fallctl: fall strategies side by side"),
        (
            "p",
            f"{len(rows)} runs: {len(scenarios)} scenarios x {len(controllers)} controllers "
            f"({', '.join(controllers)}), "
            + (f"{duration} s each." if duration else "each scenario's duration."),
        ),
        ("h2", "Scenarios"),
        (
            "ul",
            [f"**{s['name']}**: {s['description']}" for s in settings.get("scenarios", [])]
            or scenarios,
        ),
        ("h2", "Metrics"),
        ("table", *metrics_table(rows, out_dir)),
        ("p", "Lowest values per scenario, counted per controller (ties count for each):"),
        ("table", *wins_table(rows)),
    ]
    failed = [r for r in rows if r.get("status") != "ok"]
    if failed:
        blocks.append(("h2", "Runs that failed or stopped early"))
        blocks.append(
            ("ul", [f"**{r['run']}** ({r.get('status')}): `{r.get('error')}`" for r in failed])
        )
    blocks += [("h2", "Definitions"), ("ul", list(METRIC_DEFINITIONS)), ("h2", "Plots")]
    for name, path in plots.items():
        blocks.append(("img", str(path.relative_to(out_dir)), name))
    return blocks


def write_report(out_dir: str | Path, rows: list[dict] | None = None) -> dict[str, Path]:
    """Write the plots, report.md and report.html of the comparison in ``out_dir``.

    ``rows`` default to ``metrics.csv``; the settings come from ``compare.json`` when it is
    there. Returns the written paths by name.
    """
    out = Path(out_dir)
    rows = read_metrics_csv(out / "metrics.csv") if rows is None else rows
    settings_path = out / "compare.json"
    settings = json.loads(settings_path.read_text()) if settings_path.is_file() else {}
    plots = {f"momentum {s}": plot_momentum(out, rows, s) for s in ordered(rows, "scenario")}
    plots["peak hand force"] = plot_peak_hand_forces(out, rows)
    plots["torque ratio heat map"] = plot_torque_heatmap(out, rows)
    blocks = report_blocks(out, rows, settings, plots)
    return write_pages(out, blocks, "fallctl comparison", plots)


__all__ = [
    "COLUMNS",
    "METRIC_DEFINITIONS",
    "best_values",
    "metrics_table",
    "read_metrics_csv",
    "render_html",
    "render_markdown",
    "report_blocks",
    "wins_table",
    "write_metrics_csv",
    "write_report",
]
