"""Strategies side by side: every (scenario, controller) pair, run in parallel, with metrics.

``run_comparison(scenarios, controllers, out_dir)`` runs each pair as one Ray task on the
engine of campaigns (:mod:`fallctl.app.engine`: a grid is a campaign without randomness)
and writes, under ``out_dir``::

    <scenario>__<controller>/   what ``fallctl simulate`` writes (summary.json, log.npz,
                                the plots, replay.html), metrics.json, run.log (the
                                run's log messages) and, if it raised, error.txt
    metrics.csv                 one row per run: status, error, every scalar metric
    compare.json                the settings and the scenarios' descriptions
    report.md, report.html      the table and the plots (see :mod:`fallctl.report`)

Several robots run side by side: each scenario once per robot, named
``<scenario>@<robot>`` (the robot file's ``name``), so the report's table puts the robots'
rows of one scenario together.

A run that raises, or whose worker dies, becomes a row with status "error" and its
message; the others go on. The workers write the run folders: on a cluster of several
machines ``out_dir`` must be on a file system they share.
"""

from __future__ import annotations

import json
import logging
import sys
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from fallctl.app import engine
from fallctl.app.runs import exception_message, fall_row
from fallctl.app.scenario_files import resolve_controllers, resolve_scenarios
from fallctl.app.variants import apply_variant, arm_labels, split_label
from fallctl.errors import FallctlError
from fallctl.model.robot_file import load_robot

DEFAULT_OUT = Path("out") / "compare"


@dataclass(frozen=True)
class RunSpec:
    """One run of a comparison.

    ``scenario`` is the scenario's identifier (its file stem), ``path`` its YAML file,
    ``duration_s`` [s] the simulated time (None: the scenario's), ``out_dir`` the run's
    folder, ``replay`` whether to write replay.html, ``robot`` the robot (name or robot
    file; None: the scenario's), ``overrides`` a variant's dotted scenario overrides
    (``controller`` is then ``<controller>@<variant>``, :mod:`fallctl.app.variants`).
    """

    scenario: str
    path: str
    controller: str
    out_dir: str
    duration_s: float | None = None
    replay: bool = True
    robot: str | None = None
    overrides: dict | None = None
    robot_name: str | None = None

    @property
    def key(self) -> str:
        """The run's folder name, ``<scenario>__<controller>``."""
        return f"{self.scenario}__{self.controller}"


def _base_row(spec: RunSpec) -> dict:
    row = {"scenario": spec.scenario, "controller": spec.controller, "run": spec.key}
    variant = split_label(spec.controller)[1]
    row |= {"robot": spec.robot_name} if spec.robot_name else {}
    return row | ({"variant": variant} if variant else {})


def error_row(spec: RunSpec, message: str) -> dict:
    """The row of a run that failed with ``message`` (``"TypeName: first line"``)."""
    return _base_row(spec) | {"status": "error", "error": message}


@contextmanager
def _log_to(path: Path) -> Iterator[None]:
    """Send every log message of the block (Drake's and fallctl's) to ``path``, not stderr.

    Every run logs the same notices (Meshcat's port, the half-space wall's deformable
    contact warning) and the planner logs its fallbacks: in the run's folder they stay
    readable and out of the progress lines.
    """
    root = logging.getLogger()
    path.parent.mkdir(parents=True, exist_ok=True)
    handler = logging.FileHandler(path)
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    saved = root.handlers[:]
    root.handlers = [handler]
    try:
        yield
    finally:
        root.handlers = saved
        handler.close()


def run_one(spec: RunSpec) -> dict:
    """Run one pair and return its row (the worker of :func:`run_comparison`).

    The row is :func:`fallctl.app.runs.fall_row`'s (the row of campaigns too), written to
    ``metrics.json`` in the run's folder with the run's outputs and its log messages
    (``run.log``). Never raises: an exception becomes a row with status "error" (its
    traceback in ``error.txt``). A simulation stopped early (NaN, solver error) gives
    status "incomplete", its metrics computed on what was logged.
    """
    row = _base_row(spec)
    wall0 = time.perf_counter()
    try:
        from fallctl.config import load_scenario

        # A folder reused from an earlier comparison must not show that run's results.
        for name in ("metrics.json", "error.txt", "replay.html"):
            Path(spec.out_dir, name).unlink(missing_ok=True)

        scenario = load_scenario(spec.path, robot=spec.robot)
        scenario = apply_variant(scenario, spec.overrides or {}, spec.controller)
        with _log_to(Path(spec.out_dir) / "run.log"):
            row |= fall_row(
                scenario,
                split_label(spec.controller)[0],
                duration_s=spec.duration_s,
                out_dir=spec.out_dir,
                replay=spec.replay,
                plots=True,
            )
        row["run_wall_s"] = time.perf_counter() - wall0
        Path(spec.out_dir, "metrics.json").write_text(json.dumps(row, indent=2) + "\n")
    except Exception as exc:  # noqa: BLE001 - any failure of one run becomes its row
        message = exception_message(exc)
        row = error_row(spec, message) | {"run_wall_s": time.perf_counter() - wall0}
        try:
            Path(spec.out_dir).mkdir(parents=True, exist_ok=True)
            Path(spec.out_dir, "error.txt").write_text(traceback.format_exc())
        except OSError:
            pass  # the row still carries the message
    return row


def run_comparison(
    scenarios: list[str] | None = None,
    controllers: list[str] | None = None,
    out_dir: str | Path = DEFAULT_OUT,
    *,
    duration_s: float | None = None,
    jobs: int | None = None,
    address: str | None = None,
    replay: bool = True,
    progress: bool = True,
    worker: Callable[[RunSpec], dict] = run_one,
    robot: str | Sequence[str] | None = None,
    variants: dict[str, dict] | None = None,
) -> list[dict]:
    """Run every (scenario, controller) pair and write the CSV, the report and the runs.

    Parameters
    ----------
    scenarios
        Names (file stems in ``scenarios/``) or YAML paths; None: every file there.
    controllers
        Names of ``CONTROLLERS``; None: all of them.
    out_dir
        Output folder (default ``out/compare``).
    duration_s
        Simulated time of every run [s]; None: each scenario's ``duration_s``.
    jobs
        Parallel runs (Ray tasks in flight; default: the number of cores); the CPUs of the
        embedded cluster.
    address
        ``HOST:PORT`` of a running Ray cluster; None: an embedded local one.
    replay
        Write each run's replay.html.
    progress
        Print a line per finished run on stderr: ``[3/8] wall_fall x pd: 2.1 s``.
    worker
        The function that runs one :class:`RunSpec` (tests substitute it).
    robot
        The robot of every run (name or robot file); None: each scenario's. Several:
        every scenario once per robot, as ``<scenario>@<robot name>``.
    variants
        ``{name: {dotted key: value}}`` (:func:`fallctl.app.variants.parse_variants`):
        every controller runs once per variant, column ``<controller>@<variant>``.

    Returns
    -------
    list of dict
        The rows of ``metrics.csv``, in scenario then controller order.
    """
    from fallctl.app.report import write_metrics_csv, write_report

    jobs = engine.default_jobs() if jobs is None else jobs
    if jobs < 1:
        raise FallctlError(f"--jobs = {jobs}: the number of worker processes must be >= 1")
    named = resolve_scenarios(scenarios)
    controllers = resolve_controllers(controllers)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    variants = variants or {}
    arms = arm_labels(controllers, variants)
    robots = _robots_by_name(robot)
    specs = [
        RunSpec(
            label,
            str(path),
            c,
            str(out / f"{label}__{c}"),
            duration_s,
            replay,
            robot_arg,
            variants.get(split_label(c)[1]),
            robot_name,
        )
        for name, path in named
        for robot_name, robot_arg in robots
        for label in [name if len(robots) == 1 else f"{name}@{robot_name}"]
        for c in arms
    ]
    _write_settings(out, named, arms, duration_s, jobs, variants, [n for n, _ in robots])
    if progress:
        print(
            f"fallctl compare: {len(specs)} runs ({len(named)} scenarios x "
            f"{len(arms)} controllers), {min(jobs, len(specs))} at a time -> {out}/",
            file=sys.stderr,
        )
    by_key: dict[str, dict] = {}

    def report_progress(batch) -> None:
        for spec, row in batch:
            by_key[spec.key] = row
            if not progress:
                continue
            line = f"[{len(by_key)}/{len(specs)}] {spec.scenario} x {spec.controller}: "
            line += f"{row.get('run_wall_s', float('nan')):.1f} s"
            if row.get("status") != "ok":
                line += f" ({row.get('status')}: {row.get('error')})"
            print(line, file=sys.stderr, flush=True)

    started = engine.connect(address, jobs)
    try:
        engine.run_tasks(worker, specs, report_progress, error_row, max_in_flight=jobs)
    finally:
        if started:
            import ray

            ray.shutdown()
    rows = [by_key[s.key] for s in specs]
    write_metrics_csv(out / "metrics.csv", rows)
    write_report(out, rows)
    return rows


def _robots_by_name(robot: str | Sequence[str] | None) -> list[tuple[str | None, str | None]]:
    """The comparison's robots as ``[(robot name, robot argument)]``.

    One entry (name None: each scenario's robot) or one per robot, named by its robot
    file's ``name``; two robots of one name are refused (their runs would share folders).
    """
    if robot is None or isinstance(robot, str):
        return [(load_robot(robot).name if robot else None, robot)]
    if not robot:
        raise FallctlError("--robot: give at least one robot name or robot file")
    pairs = [(load_robot(r).name, r) for r in robot]
    names = [n for n, _ in pairs]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise FallctlError(f"--robot: robots named {', '.join(twice)} more than once")
    return pairs


def _write_settings(out: Path, named, controllers, duration_s, jobs, variants, robots) -> None:
    from fallctl.config import load_scenario

    scenarios = []
    for name, path in named:
        sc = load_scenario(path)
        scenarios.append(
            {
                "name": name,
                "path": str(path),
                "description": " ".join(sc.description.split()),
                "duration_s": sc.duration_s if duration_s is None else duration_s,
            }
        )
    settings = {
        "scenarios": scenarios,
        "controllers": controllers,
        "duration_s": duration_s,
        "jobs": jobs,
        "variants": variants,
        "robots": robots,
    }
    (out / "compare.json").write_text(json.dumps(settings, indent=2) + "\n")


__all__ = [
    "DEFAULT_OUT",
    "RunSpec",
    "error_row",
    "run_comparison",
    "run_one",
]
