"""A campaign's report: success rates with Wilson intervals, paired differences, ECDFs, maps.

Built from the rows of the Parquet dataset (:func:`fallctl.app.results.read_rows`), so it
can be rebuilt, or read from a notebook, without simulating again; rendered to
``report.md`` and ``report.html`` from the same blocks (:mod:`fallctl.app.report_render`).

A controller's success rate counts the samples on which its run did not error (an
error row is a fault of the run, not an outcome of the fall; the errors are listed). A
paired difference counts the samples on which neither controller's run errored, and its
interval is Newcombe's for paired proportions (:func:`fallctl.app.stats.paired_difference`).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path

from fallctl.app.campaign_plots import plot_ecdfs, plot_outcome_maps
from fallctl.app.campaign_spec import CampaignSpec
from fallctl.app.report_plots import ordered
from fallctl.app.report_render import write_pages
from fallctl.app.stats import paired_difference, wilson_interval
from fallctl.app.variants import split_label

DEFINITIONS = (
    "**success**: the run reached the end, the CoM came to rest (speed below the "
    "scenario's rest speed, 1 cm/s, to the end of the run), no trunk or head strike, and "
    "the peak commanded torque ratio |tau_cmd| / tau_max stayed within the spec's limit.",
    "**95 % interval** of a rate: Wilson's score interval; of a paired difference: "
    "Newcombe's square-and-add interval for paired proportions (Stat. Med. 1998, "
    "method 10), which uses the correlation of the two controllers' outcomes per sample.",
    "**runs**: runs that did not error; **errors**: runs that raised, whose worker died, "
    "or whose sample the scenario rules reject (left out of the rates).",
)


def _pct(x: float) -> str:
    return "-" if x != x else f"{100 * x:.1f} %"


def success_rates(rows: list[dict]) -> dict[str, dict]:
    """Per controller: runs, errors, successes, rate, Wilson interval, at rest, no failure."""
    out = {}
    for c in ordered(rows, "controller"):
        mine = [r for r in rows if r["controller"] == c]
        ran = [r for r in mine if r.get("status") != "error"]
        k = sum(bool(r.get("success")) for r in ran)
        out[c] = {
            "runs": len(ran),
            "errors": len(mine) - len(ran),
            "successes": k,
            "rate": k / len(ran) if ran else float("nan"),
            "interval": wilson_interval(k, len(ran)),
            "at_rest": sum(r.get("time_to_rest_s") is not None for r in ran),
            "no_failure": sum(r.get("failure") is False for r in ran),
        }
    return out


def success_table(rows: list[dict], max_torque_ratio: float) -> tuple[list[str], list[list[str]]]:
    """The success table: one line per controller."""
    header = ["controller", "runs", "errors", "successes", "rate", "95 % Wilson"]
    header += ["at rest", "no trunk/head strike", f"peak tau ratio <= {max_torque_ratio:g}"]
    table = []
    for c, s in success_rates(rows).items():
        ran = [r for r in rows if r["controller"] == c and r.get("status") != "error"]
        within = sum((r.get("peak_torque_ratio") or 0.0) <= max_torque_ratio for r in ran)
        lo, hi = s["interval"]
        table.append(
            [c, str(s["runs"]), str(s["errors"]), str(s["successes"]), _pct(s["rate"])]
            + [f"{_pct(lo)} - {_pct(hi)}", str(s["at_rest"]), str(s["no_failure"]), str(within)]
        )
    return header, table


def paired_differences(rows: list[dict]) -> list[tuple[str, str, object]]:
    """(controller 1, controller 2, PairedDifference) for every pair, on shared samples."""
    outcome = {(r["sample"], r["controller"]): r for r in rows if r.get("status") != "error"}
    out = []
    for c1, c2 in itertools.combinations(ordered(rows, "controller"), 2):
        samples = [s for s in ordered(rows, "sample") if (s, c1) in outcome and (s, c2) in outcome]
        s1 = [bool(outcome[s, c1].get("success")) for s in samples]
        s2 = [bool(outcome[s, c2].get("success")) for s in samples]
        out.append((c1, c2, paired_difference(s1, s2)))
    return out


def paired_table(rows: list[dict]) -> tuple[list[str], list[list[str]]]:
    """The paired differences: one line per pair of controllers."""
    header = ["A - B", "samples", "both", "only A", "only B", "neither", "difference"]
    header.append("95 % Newcombe")
    table = [
        [f"{c1} - {c2}", str(d.n), str(d.both), str(d.only_1), str(d.only_2), str(d.neither)]
        + [_pct(d.difference), f"{_pct(d.low)} - {_pct(d.high)}"]
        for c1, c2, d in paired_differences(rows)
    ]
    return header, table


@dataclass(frozen=True)
class Severity:
    """A per-sample severity column (runs.FIRST_PLAN_COLUMNS, runs.PUSH_COLUMNS), banded.

    ``name`` names the measure (the report's heading is "Success by <name>"), ``bands``
    are the band edges in the column's unit (SI), ``scale`` and ``unit`` how the header
    prints them, ``text`` the report's explanation.
    """

    column: str
    name: str
    bands: tuple[float, ...]
    scale: float
    unit: str
    text: str

    @property
    def title(self) -> str:
        """The report's heading."""
        return f"Success by {self.name}"


# On the 200 falls of campaigns/wall_mc.yaml adaptive-mpc succeeded on 83 of the 85
# under 2 cm of braking distance, 5 of the 18 from 6 cm on.
BRAKING_DISTANCE = Severity(
    "braking_distance_m",
    "braking distance",
    (0.0, 0.02, 0.03, 0.04, 0.06, float("inf")),
    100.0,
    "cm",
    "Successes / runs per band of the sample's braking distance: the CoM travel to stop "
    "under the largest braking force of eq. 23 at the first plan, |sdot0| / (2 k), the "
    "reduced model's own measure of how hard the fall is to stop.",
)
# On the 200 falls of campaigns/wall_mc.yaml adaptive-mpc succeeded on 76 of the 80
# under 0.1 m/s of sideways speed, 5 of the 24 from 0.3 m/s on.
SIDEWAYS_SPEED = Severity(
    "first_plan_sideways_speed_mps",
    "sideways speed",
    (0.0, 0.1, 0.2, 0.3, float("inf")),
    1.0,
    "m/s",
    "Successes / runs per band of the sample's CoM speed along the wall at the first "
    "plan (its horizontal tangent), which no normal force brakes: only friction does, "
    "while the robot must also stop rolling about its feet.",
)
# On the 200 falls of campaigns/wall_mc.yaml adaptive-mpc succeeded on all 121 under
# 0.5 N m s of tipping impulse, and on 6 of the 12 from 8 N m s on with PRE's trunk aim
# (3815487), 9 of the 12 with the CoM task's slide weight too (7f26ab4; fallctl.maths.tipping).
TIPPING_IMPULSE = Severity(
    "tipping_impulse_Nms",
    "tipping impulse",
    (0.0, 0.5, 2.0, 4.0, 8.0, float("inf")),
    1.0,
    "N m s",
    "Successes / runs per band of the push's tipping impulse: its moment about the "
    "leading sole's outer edge beyond gravity's, times its duration, the roll momentum "
    "that lifts the trailing foot (0: the push cannot tip the robot onto one foot; "
    "fallctl.maths.tipping, at the initial state, the same for every controller).",
)
SEVERITIES = (BRAKING_DISTANCE, SIDEWAYS_SPEED, TIPPING_IMPULSE)


def sample_severities(rows: list[dict], column: str) -> dict[str, float | None]:
    """Per sample, ``column`` of its first run that has it (in arm order)."""
    out: dict[str, float | None] = {}
    for r in rows:
        if r.get(column) is not None and out.get(r["sample"]) is None:
            out[r["sample"]] = r[column]
    return out


def severity_table(
    rows: list[dict], measure: Severity = BRAKING_DISTANCE
) -> tuple[list[str], list[list[str]]] | None:
    """Successes / runs of every controller per band of the sample's severity ``measure``.

    The measure is the sample's: the planning arm's (e.g. the braking distance |sdot0| /
    (2 k) at its first plan) or the push's (its tipping impulse, the same in every arm), so
    every controller is read against the same severity of the same fall. None when no arm
    has it.
    """
    distance = sample_severities(rows, measure.column)
    if not distance:
        return None
    bands = list(itertools.pairwise(measure.bands))
    s, unit = measure.scale, measure.unit
    names = [
        f"{s * lo:g}-{s * hi:g} {unit}" if hi < float("inf") else f">= {s * lo:g} {unit}"
        for lo, hi in bands
    ]
    header = ["controller", *names, f"no {measure.name}"]
    table = []
    for c in ordered(rows, "controller"):
        ran = [
            (distance.get(r["sample"]), bool(r.get("success")))
            for r in rows
            if r["controller"] == c and r.get("status") != "error"
        ]
        cells = []
        for band in [*bands, None]:
            if band is None:
                mine = [ok for d, ok in ran if d is None]
            else:
                mine = [ok for d, ok in ran if d is not None and band[0] <= d < band[1]]
            cells.append(f"{sum(mine)} / {len(mine)}" if mine else "-")
        table.append([c, *cells])
    return header, table


def _count_and_max(ran: list[dict], count_key: str, max_key: str) -> tuple[str, str]:
    """(sum of ``count_key``, largest ``max_key`` [ms]) over the runs that have them."""
    counts = [r[count_key] for r in ran if r.get(count_key) is not None]
    peaks = [r[max_key] for r in ran if r.get(max_key) is not None]
    return (str(int(sum(counts))) if counts else "-", f"{max(peaks):.1f}" if peaks else "-")


def deadline_table(rows: list[dict]) -> tuple[list[str], list[list[str]]] | None:
    """The loop's deadlines per controller: planning steps and QP ticks over their period.

    Each count is by the wall clock and by the CPU clock (the planner's or controller's
    thread): on a machine the campaign's other runs share, a step late by the wall clock
    only waited for a core. None when no controller has a planner or a QP.
    """
    header = ["controller", "planning steps", "over period (wall / CPU)", "largest [ms]"]
    header += ["QP ticks", "over period (wall / CPU)", "largest [ms]"]
    table = []
    for c in ordered(rows, "controller"):
        ran = [r for r in rows if r["controller"] == c and r.get("status") != "error"]
        steps = [r["planner_steps"] for r in ran if r.get("planner_steps") is not None]
        ticks = [r["qp_solves"] for r in ran if r.get("qp_solves") is not None]
        if not steps and not ticks:
            continue
        cells = [c]
        for n, prefix, unit in (
            (steps, "planner_steps", "planner_step"),
            (ticks, "qp_ticks", "qp_tick"),
        ):
            wall, wall_max = _count_and_max(ran, f"{prefix}_over_period", f"{unit}_time_max_ms")
            cpu, cpu_max = _count_and_max(
                ran, f"{prefix}_over_period_cpu", f"{unit}_cpu_time_max_ms"
            )
            cells += [str(int(sum(n))) if n else "-", f"{wall} / {cpu}", f"{wall_max} / {cpu_max}"]
        table.append(cells)
    return (header, table) if table else None


# The planner's failed steps that say the robot had no support within the motors' limits
# (runs.DEADLINE_COLUMNS, causes of fallctl.maths.planner.FAILURE_CAUSES).
SUPPORT_LOSSES = (
    ("planner_fallbacks_gravity_support", "eq. 22 infeasible at a step"),
    ("planner_fallbacks_no_limb", "no limb in contact at a step"),
)


def support_table(rows: list[dict]) -> tuple[list[str], list[list[str]]] | None:
    """Successes / runs of each planning controller by whether it ever lost its support.

    A run lost it when one of its planning steps failed for a cause of ``SUPPORT_LOSSES``:
    eq. 22 had no solution (the torque-limited polytopes of the limbs in contact could not
    carry M g) or no limb was in contact. The two columns can share runs; "neither" counts
    the runs with no such step. None when no controller has the columns (no planner).
    """
    header = ["controller", *(name for _, name in SUPPORT_LOSSES), "neither"]
    table = []
    for c in ordered(rows, "controller"):
        ran = [
            r
            for r in rows
            if r["controller"] == c
            and r.get("status") != "error"
            and all(r.get(key) is not None for key, _ in SUPPORT_LOSSES)
        ]
        if not ran:
            continue
        lost = [[r for r in ran if r[key] > 0] for key, _ in SUPPORT_LOSSES]
        kept = [r for r in ran if all(r[key] == 0 for key, _ in SUPPORT_LOSSES)]
        cells = [f"{sum(bool(r.get('success')) for r in g)} / {len(g)}" for g in [*lost, kept]]
        table.append([c, *cells])
    return (header, table) if table else None


SUPPORT_TEXT = (
    "Successes / runs of the planning controllers by whether a planning step found "
    "the robot without support within the motors' limits: eq. 22 infeasible (the "
    "torque-limited polytopes of the limbs in contact cannot carry M g between them) "
    "or no limb in contact. The planner then holds its last plan."
)
DEADLINE_TEXT = (
    "Each planning step and whole-body QP tick times itself (summary.json); a step "
    "over the planner's period or a tick over the control period would have missed its "
    "deadline on the robot (the simulation applies it all the same). The CPU time "
    "leaves out the waits for a core that the campaign's other runs cause."
)


def _table_section(title: str, text: str, table) -> list[tuple]:
    """A heading, its paragraph and its table; nothing when the table is None."""
    return [] if table is None else [("h2", title), ("p", text), ("table", *table)]


def worst_table(worst: list[dict], out_dir: Path) -> tuple[list[str], list[list[str]]]:
    """The worst runs with their scenario files and the command that replays each.

    Links are relative to ``out_dir`` (the report's folder), the commands name the files
    as ``out_dir/cases/...``.
    """
    header = ["sample", "controller", "status", "at rest", "failure", "peak tau ratio"]
    header += ["scenario file", "replay"]
    table = []
    for r in worst:
        ratio = r.get("peak_torque_ratio")
        case = r.get("case")
        command = f"`fallctl simulate --scenario {Path(out_dir, case or '')} "
        command += f"--controller {split_label(r['controller'])[0]}`"
        artifacts = f" [outputs]({r['artifacts']}/replay.html)" if r.get("artifacts") else ""
        table.append(
            [r["sample"], r["controller"], str(r.get("status"))]
            + ["no" if r.get("time_to_rest_s") is None else "yes"]
            + ["**yes**" if r.get("failure") else "no", "-" if ratio is None else f"{ratio:.2f}"]
            + [f"[{case}]({case})" if case else "-", (command if case else "-") + artifacts]
        )
    return header, table


def _variant_blocks(spec: CampaignSpec) -> list[tuple]:
    """The variants' overrides (each a column ``<controller>@<variant>``), if any."""
    if not spec.variants:
        return []
    items = [
        f"`@{name}`: " + (", ".join(f"`{k}` = {v}" for k, v in o.items()) or "no override")
        for name, o in spec.variants.items()
    ]
    return [("h2", "Variants (scenario overrides per column)"), ("ul", items)]


def _vary_items(spec: CampaignSpec) -> list[str]:
    items = []
    for key, d in spec.vary.items():
        text = f"{d.kind} ({d.a:g}, {d.b:g})"
        if d.min is not None or d.max is not None:
            text += f" truncated to [{d.min if d.min is not None else '-inf'}, "
            text += f"{d.max if d.max is not None else 'inf'}]"
        items.append(f"`{key}`: {text}")
    return items or ["nothing: every sample is the base scenario"]


def report_blocks(
    spec: CampaignSpec, rows: list[dict], worst: list[dict], plots: dict, out_dir: Path
) -> list:
    """The report's content: settings, success table, paired differences, plots, worst cases."""
    samples = ordered(rows, "sample")
    blocks = [
        ("h1", f"fallctl campaign: {spec.name}"),
        (
            "p",
            f"{len(rows)} runs: {len(samples)} samples of `{spec.base}` x "
            f"{len(spec.arms)} controllers ({', '.join(spec.arms)}); sampler "
            f"{spec.sampler}, seed {spec.seed}, "
            + (f"{spec.duration_s} s each." if spec.duration_s else "the base's duration."),
        ),
        ("h2", "Varied parameters"),
        ("ul", _vary_items(spec)),
        *_variant_blocks(spec),
        ("h2", "Success rates"),
        ("table", *success_table(rows, spec.max_torque_ratio)),
        ("h2", "Paired differences of the success rates"),
        ("table", *paired_table(rows)),
        *(
            block
            for m in SEVERITIES
            for block in _table_section(m.title, m.text, severity_table(rows, m))
        ),
        *_table_section("Success by support", SUPPORT_TEXT, support_table(rows)),
        *_table_section("Deadlines", DEADLINE_TEXT, deadline_table(rows)),
        ("h2", f"Worst {len(worst)} runs"),
        ("table", *worst_table(worst, out_dir)),
    ]
    errors = [r for r in rows if r.get("status") == "error"]
    if errors:
        blocks.append(("h2", f"Runs that errored ({len(errors)})"))
        blocks.append(("ul", [f"**{r['run']}**: `{r.get('error')}`" for r in errors]))
    blocks += [("h2", "Definitions"), ("ul", list(DEFINITIONS)), ("h2", "Plots")]
    blocks += [("img", f"plots/{Path(p).name}", name) for name, p in plots.items()]
    return blocks


def write_campaign_report(
    out_dir: Path, spec: CampaignSpec, rows: list[dict], worst: list[dict]
) -> dict[str, Path]:
    """Write the plots, ``report.md`` and ``report.html``; the written paths by name."""
    out = Path(out_dir)
    # Rows arrive in completion order: order them as the spec does, so that tables and
    # plots list controllers (and pair them) the same way in every run.
    rank = {c: i for i, c in enumerate(spec.arms)}
    rows = sorted(rows, key=lambda r: (r["sample"], rank.get(r["controller"], len(rank))))
    plots = plot_ecdfs(out, rows)
    plots.update(plot_outcome_maps(out, rows, list(spec.vary)))
    blocks = report_blocks(spec, rows, worst, plots, out)
    return write_pages(out, blocks, f"fallctl campaign {spec.name}", plots)


__all__ = [
    "DEFINITIONS",
    "deadline_table",
    "paired_differences",
    "paired_table",
    "report_blocks",
    "SEVERITIES",
    "Severity",
    "TIPPING_IMPULSE",
    "sample_severities",
    "severity_table",
    "success_rates",
    "success_table",
    "worst_table",
    "write_campaign_report",
]
