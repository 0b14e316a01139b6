"""A campaign's worst cases: ranked, written as replayable scenario files, re-run on request.

The worst runs are the ones that did run (status "ok" or "incomplete"), ordered by how
they failed: not a success first, then a trunk or head strike, then never at rest, then
the highest peak commanded torque ratio. Each gets ``DIR/cases/<sample>.yaml``, the
sample's whole scenario (``fallctl simulate --scenario DIR/cases/<sample>.yaml
--controller <controller>`` replays it; ``<sample>@<variant>.yaml`` with a variant's
overrides); so does every sample with an error row that
reached a worker, to reproduce the error.
"""

from __future__ import annotations

import json
from pathlib import Path

from fallctl.app.campaign_spec import CampaignSpec
from fallctl.app.scenario_keys import apply_values, scenario_yaml
from fallctl.app.variants import SEPARATOR, apply_variant, split_label
from fallctl.errors import FallctlError

CASES_DIR = "cases"


def severity(row: dict) -> tuple:
    """Sort key, worst first: (success, no failure, at rest, -peak torque ratio)."""
    ratio = row.get("peak_torque_ratio")
    return (
        bool(row.get("success")),
        not row.get("failure"),
        row.get("time_to_rest_s") is not None,
        -(ratio if ratio is not None else 0.0),
    )


def worst_runs(rows: list[dict], count: int) -> list[dict]:
    """The ``count`` worst rows that ran (error rows left out), worst first."""
    ran = [r for r in rows if r.get("status") != "error"]
    return sorted(ran, key=severity)[:count]


def _case_file(out: Path, spec: CampaignSpec, base, row: dict) -> str | None:
    values = {k: row[k] for k in spec.vary}
    variant = split_label(row["controller"])[1]
    try:
        scenario = apply_values(base, values, f"{spec.name}_{row['sample']}")
        if variant:
            scenario = apply_variant(scenario, spec.variants[variant], f"variants.{variant}")
    except FallctlError:
        return None  # an invalid sample: no scenario to replay
    scenario.description = (
        f"Sample {row['sample']} of campaign {spec.name} (base {spec.base}): "
        + ", ".join(f"{k} = {v:.6g}" for k, v in values.items())
    )
    if spec.duration_s is not None:
        scenario.duration_s = spec.duration_s
    stem = f"{row['sample']}{SEPARATOR}{variant}" if variant else row["sample"]
    path = out / CASES_DIR / f"{stem}.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(scenario_yaml(scenario))
    return str(path.relative_to(out))


def write_cases(out: Path, spec: CampaignSpec, rows: list[dict]) -> list[dict]:
    """Write the worst runs' (and error rows') scenario files; the worst runs, each with ``case``.

    ``case`` is the file's path relative to ``out`` (None for an invalid sample).
    """
    base = spec.base_scenario()
    worst = [dict(r) for r in worst_runs(rows, spec.worst_cases)]
    errors = [dict(r) for r in rows if r.get("status") == "error"]
    for row in worst + errors:
        row["case"] = _case_file(out, spec, base, row)
    (out / CASES_DIR).mkdir(parents=True, exist_ok=True)
    listing = [{k: r.get(k) for k in ("sample", "controller", "status", "case")} for r in worst]
    (out / CASES_DIR / "worst.json").write_text(json.dumps(listing, indent=1) + "\n")
    return worst


def write_artifacts(out: Path, spec: CampaignSpec, worst: list[dict], *, progress: bool) -> None:
    """Re-run ``worst`` in this process with plots and replay.html, each in its own folder."""
    import sys

    from fallctl.app.runs import fall_row
    from fallctl.config import load_scenario

    for row in worst:
        if row.get("case") is None:
            continue
        folder = out / CASES_DIR / row["run"]
        if progress:
            print(f"fallctl campaign: artifacts of {row['run']} -> {folder}/", file=sys.stderr)
        fall_row(
            load_scenario(out / row["case"]),
            split_label(row["controller"])[0],
            duration_s=spec.duration_s,
            out_dir=folder,
            replay=True,
            plots=True,
        )
        row["artifacts"] = str(folder.relative_to(out))


__all__ = ["CASES_DIR", "severity", "worst_runs", "write_artifacts", "write_cases"]
