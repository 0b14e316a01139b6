"""``fallctl campaign``: every controller on every sampled fall, on Ray, resumable.

``run_campaign(spec, out_dir)`` draws the spec's samples (:mod:`fallctl.app.sampling`),
runs one Ray task per (sample, controller) pair (:mod:`fallctl.app.engine`) and appends
each batch of finished rows to the Parquet dataset ``DIR/results/``
(:mod:`fallctl.app.results`) as it arrives. Under ``DIR``::

    campaign.json          the spec and every sample's values (what --resume checks)
    results/part-*.parquet one row per (sample, controller): sample, controller (with
                           variants, <controller>@<variant>: fallctl.app.variants),
                           variant, the
                           sampled values (one column per dotted key), status, error,
                           success, every metric of compare's table, wall time
    cases/<sample>.yaml    the worst cases' scenarios: fallctl simulate --scenario ...
    cases/<sample>__<controller>/  plots and replay of the worst runs (--artifacts N)
    report.md, report.html, plots/   see :mod:`fallctl.app.campaign_report`

A sample that :meth:`Scenario.validate` rejects, a run that raises and a worker that
dies each become an error row with the message; the campaign goes on. Success is the
status "ok", rest reached, no trunk or head strike, and a peak commanded torque ratio
|tau_cmd| / tau_max <= ``spec.max_torque_ratio``.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from fallctl.app.campaign_spec import CampaignSpec
from fallctl.app.results import append_rows, finished_pairs, read_rows
from fallctl.app.runs import exception_message, fall_row
from fallctl.app.sampling import draw_samples, sample_id
from fallctl.app.scenario_keys import apply_values
from fallctl.app.variants import apply_variant, split_label
from fallctl.config import Scenario
from fallctl.errors import CampaignError, FallctlError

DEFAULT_OUT = Path("out") / "campaign"


@dataclass(frozen=True)
class CampaignRun:
    """One task: ``controller`` on sample ``sample`` (its scenario and varied values)."""

    sample: str
    controller: str
    values: dict
    scenario: Scenario
    duration_s: float | None
    max_torque_ratio: float


def is_success(row: dict, max_torque_ratio: float = 1.0) -> bool:
    """Rest reached, no trunk or head strike, peak torque ratio within the limit, ran to end."""
    ratio = row.get("peak_torque_ratio")
    return bool(
        row.get("status") == "ok"
        and row.get("time_to_rest_s") is not None
        and row.get("failure") is False
        and ratio is not None
        and ratio <= max_torque_ratio
    )


def _pair_row(sample: str, controller: str, values: dict) -> dict:
    variant = split_label(controller)[1]
    run = f"{sample}__{controller}"
    return {"sample": sample, "controller": controller, "variant": variant, "run": run, **values}


def error_row(run: CampaignRun, message: str) -> dict:
    """The row of a run that could not finish: status "error", its message, not a success."""
    return _pair_row(run.sample, run.controller, run.values) | {
        "status": "error",
        "error": message,
        "success": False,
    }


def run_task(run: CampaignRun) -> dict:
    """Simulate one pair and return its summary row (a Ray task; never raises)."""
    wall0 = time.perf_counter()
    try:
        row = _pair_row(run.sample, run.controller, run.values)
        controller = split_label(run.controller)[0]
        row |= fall_row(run.scenario, controller, duration_s=run.duration_s)
        row["success"] = is_success(row, run.max_torque_ratio)
    except Exception as exc:  # noqa: BLE001 - one run's failure is its row
        row = error_row(run, exception_message(exc))
    row["run_wall_s"] = time.perf_counter() - wall0
    row["worker_max_rss_mb"] = max_rss_mb()  # the worker's peak so far, not this run's alone
    return row


def max_rss_mb() -> float:
    """Peak resident memory of this process so far [MB] (Linux: ru_maxrss in KiB)."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def prepare_out(out: Path, spec: CampaignSpec, samples: list[dict], resume: bool) -> None:
    """Write ``campaign.json``; refuse results of another spec, or any results without resume."""
    settings = {"spec": spec.as_dict(), "samples": samples}
    path = out / "campaign.json"
    if path.is_file():
        old = json.loads(path.read_text())
        if finished_pairs(out) and not resume:
            raise CampaignError(
                f"'{out}' already holds results of campaign '{old['spec']['name']}': "
                "pass --resume to finish it, or choose another --out"
            )
        if resume and old["spec"] != json.loads(json.dumps(settings["spec"])):
            changed = [k for k, v in settings["spec"].items() if old["spec"].get(k) != v]
            raise CampaignError(
                f"--resume: '{out}' holds campaign '{old['spec']['name']}' with a different "
                f"spec ({', '.join(changed)} differ); choose another --out"
            )
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(settings, indent=1) + "\n")


def plan_runs(spec: CampaignSpec) -> tuple[list[dict], list[CampaignRun], list[dict]]:
    """(samples, runs, rows of invalid samples): every pair, the invalid ones as error rows."""
    base = spec.base_scenario()
    samples, runs, invalid = [], [], []
    for i, values in enumerate(draw_samples(spec)):
        sid = sample_id(i)
        samples.append({"sample": sid, **values})
        try:
            scenario = apply_values(base, values, f"{spec.name}_{sid}")
        except FallctlError as exc:
            scenario = None
            message = exception_message(exc)
        for label in spec.arms:
            variant = split_label(label)[1]
            arm = scenario
            if scenario is not None and variant:
                arm = apply_variant(scenario, spec.variants[variant], f"variants.{variant}")
            run = CampaignRun(sid, label, values, arm, spec.duration_s, spec.max_torque_ratio)
            if arm is None:
                invalid.append(error_row(run, message))
            else:
                runs.append(run)
    return samples, runs, invalid


def _progress_bar(total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    bar = tqdm(total=total, initial=initial, disable=not enabled, unit="run", file=sys.stderr)
    bar.set_description("fallctl campaign")
    return bar


def run_campaign(
    spec: CampaignSpec,
    out_dir: str | Path = DEFAULT_OUT,
    *,
    address: str | None = None,
    jobs: int | None = None,
    resume: bool = False,
    progress: bool = True,
    artifacts: int = 0,
) -> dict:
    """Run (or finish, with ``resume``) a campaign and write its results and report.

    Parameters
    ----------
    spec
        The campaign (:func:`fallctl.app.campaign_spec.load_campaign_spec`).
    out_dir
        Output folder ``DIR``.
    address
        ``HOST:PORT`` of a running Ray cluster; None: an embedded local one.
    jobs
        Runs in flight at once (default: the cluster's CPUs); the embedded cluster's CPUs.
    resume
        Skip the (sample, controller) pairs already in ``DIR/results``.
    progress
        A tqdm bar on stderr with the done and failed counts and the ETA.
    artifacts
        Re-run this many of the worst runs with plots and replay.html, in this process.

    Returns
    -------
    dict
        ``runs`` (pairs), ``ran`` (this call), ``skipped`` (already done), ``failed``
        (error rows), ``wall_s`` [s] of the runs, ``driver_max_rss_mb`` and
        ``worker_max_rss_mb`` [MB] (peak resident memory of the driver and of any worker) and the
        written ``report``.
    """
    from fallctl.app import engine
    from fallctl.app.campaign_cases import write_artifacts, write_cases
    from fallctl.app.campaign_report import write_campaign_report

    if jobs is not None and jobs < 1:
        raise CampaignError(f"--jobs = {jobs}: the number of parallel runs must be >= 1")
    if artifacts < 0:
        raise CampaignError(f"--artifacts = {artifacts} must be >= 0")
    out = Path(out_dir)
    samples, runs, invalid = plan_runs(spec)
    prepare_out(out, spec, samples, resume)
    done = finished_pairs(out)
    todo = [r for r in runs if (r.sample, r.controller) not in done]
    append_rows(out, [r for r in invalid if (r["sample"], r["controller"]) not in done])
    failed = sum(1 for r in invalid if (r["sample"], r["controller"]) not in done)
    total = len(runs) + len(invalid)
    bar = _progress_bar(total, total - len(todo), progress)
    bar.set_postfix(failed=failed)
    started = engine.connect(address, jobs) if todo else False
    wall0 = time.perf_counter()

    def write_batch(batch) -> None:
        nonlocal failed
        rows = [row for _, row in batch]
        append_rows(out, rows)
        failed += sum(r.get("status") == "error" for r in rows)
        bar.update(len(rows))
        bar.set_postfix(failed=failed)

    try:
        if todo:
            in_flight = jobs or engine.cluster_cpus()
            engine.run_tasks(run_task, todo, write_batch, error_row, max_in_flight=in_flight)
    finally:
        bar.close()
        if started:
            import ray

            ray.shutdown()
    wall = time.perf_counter() - wall0
    rows = read_rows(out)
    cases = write_cases(out, spec, rows)
    if artifacts:
        write_artifacts(out, spec, cases[:artifacts], progress=progress)
    report = write_campaign_report(out, spec, rows, cases)
    return {
        "runs": total,
        "ran": len(todo),
        "skipped": total - len(todo),
        "failed": sum(r.get("status") == "error" for r in rows),
        "wall_s": wall,
        "driver_max_rss_mb": max_rss_mb(),
        "worker_max_rss_mb": max((r.get("worker_max_rss_mb") or 0.0 for r in rows), default=0.0),
        "report": report,
    }


__all__ = [
    "DEFAULT_OUT",
    "CampaignRun",
    "error_row",
    "is_success",
    "max_rss_mb",
    "plan_runs",
    "prepare_out",
    "run_campaign",
    "run_task",
]
