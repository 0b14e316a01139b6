"""fallctl compare: runs in parallel, the CSV, the report, the replays, the notebook."""

import contextlib
import io
import json
import os
import re
from pathlib import Path

import pytest

from fallctl.app.cli import main
from fallctl.app.report import read_metrics_csv, write_metrics_csv

SCENARIOS = ("wall_fall", "ground_fall")
CONTROLLERS = ("pd", "adaptive-mpc")
NOTEBOOK = Path(__file__).resolve().parent.parent / "notebooks" / "compare_strategies.ipynb"


def run_cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def comparison(tmp_path_factory, ray_cluster):
    """2 scenarios x 2 controllers, 0.9 s each (impact at ~0.4 s / ~0.7 s), 2 processes."""
    out = tmp_path_factory.mktemp("compare")
    argv = ["compare", "--scenarios", *SCENARIOS, "--controllers", *CONTROLLERS]
    rc, stdout, stderr = run_cli(argv + ["--duration", "0.9", "--jobs", "2", "--out", str(out)])
    return out, rc, stdout, stderr


def test_compare_writes_csv_rows_in_order(comparison):
    out, rc, stdout, _ = comparison
    assert rc == 0 and "metrics.csv" in stdout
    rows = read_metrics_csv(out / "metrics.csv")
    assert [(r["scenario"], r["controller"]) for r in rows] == [
        (s, c) for s in SCENARIOS for c in CONTROLLERS
    ]
    for r in rows:
        assert r["status"] == "ok" and r["error"] is None
        assert r["sim_time_s"] == pytest.approx(0.9)
        # the floor fall's impact is the first hand contact with the floor
        assert 0.3 < r["impact_time_s"] < 0.8
        assert r["impulse_50ms_lh_Ns"] > 0 and r["impulse_50ms_rh_Ns"] > 0
        assert len([k for k in r if k.startswith("torque_ratio_")]) == 34
    wall = {r["controller"]: r for r in rows if r["scenario"] == "wall_fall"}
    assert not wall["pd"]["failure"] and not wall["adaptive-mpc"]["failure"]
    # the stiff PD commands past the limits at impact; the adaptive QP bounds its torques
    assert wall["pd"]["peak_torque_ratio"] > 2 * wall["adaptive-mpc"]["peak_torque_ratio"]


def test_csv_agrees_with_each_runs_metrics_json(comparison):
    """The parent's CSV and the worker's metrics.json are written apart: same values."""
    out = comparison[0]
    for r in read_metrics_csv(out / "metrics.csv"):
        own = json.loads((out / r["run"] / "metrics.json").read_text())
        for key, value in own.items():
            expected = None if value == "" else value
            if isinstance(value, int) and not isinstance(value, bool):
                expected = float(value)
            assert r[key] == expected, (r["run"], key)


def test_rows_carry_each_runs_deadline_accounting(comparison):
    """The planner's and the QP's timing counts reach the rows (so campaigns show them per
    fall) and agree with each run's summary.json: the steps over the period are a subset
    of the steps; pd, with neither, has empty cells."""
    out = comparison[0]
    for r in read_metrics_csv(out / "metrics.csv"):
        summary = json.loads((out / r["run"] / "summary.json").read_text())
        if r["controller"] == "pd":
            assert r.get("planner_steps") is None and r.get("qp_ticks_over_period") is None
            assert r.get("braking_distance_m") is None  # no planner, no first plan
            continue
        assert r["planner_steps"] == summary["planner_steps"] > 0
        k, speed = r["first_plan_k_per_s"], r["first_plan_com_speed_mps"]
        assert k == summary["first_plan_k_per_s"] >= 0
        if k > 0:
            assert r["braking_distance_m"] == pytest.approx(speed / (2 * k), rel=1e-12)
        else:  # the ground fall's first plan has no braking capacity
            assert r["braking_distance_m"] is None
        assert 0 <= r["planner_steps_over_period"] <= r["planner_steps"]
        assert r["qp_ticks_over_period"] == summary["qp_ticks_over_period"] <= r["qp_solves"]
        assert r["planner_step_time_p50_ms"] <= r["planner_step_time_max_ms"]


def test_csv_round_trip(tmp_path):
    rows = [
        {"scenario": "a", "controller": "pd", "status": "ok", "x": 0.1 + 0.2, "flag": True},
        {"scenario": "b", "controller": "pd", "status": "error", "error": "ValueError: 1, 2"},
    ]
    back = read_metrics_csv(write_metrics_csv(tmp_path / "m.csv", rows))
    assert back[0]["x"] == 0.1 + 0.2 and back[0]["flag"] is True and back[0]["error"] is None
    assert back[1]["x"] is None and back[1]["error"] == "ValueError: 1, 2"


def _table_rows(md: str) -> list[list[str]]:
    lines = [ln for ln in md.splitlines() if ln.startswith("| ") and "/replay.html" in ln]
    return [[c.strip() for c in ln.strip("|").split(" | ")] for ln in lines]


def test_report_md_and_html_hold_the_same_table_and_existing_plots(comparison):
    out = comparison[0]
    md = (out / "report.md").read_text()
    page = (out / "report.html").read_text()
    rows = _table_rows(md)
    assert [(r[0], r[1]) for r in rows] == [(s, c) for s in SCENARIOS for c in CONTROLLERS]
    # every Markdown cell appears, marked up the same way, in the HTML
    for cells in rows:
        for cell in cells[:-1]:
            html_cell = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", cell)
            assert f"<td>{html_cell}</td>" in page, cell
    md_images = re.findall(r"!\[[^]]*\]\(([^)]+)\)", md)
    html_images = re.findall(r'<img src="([^"]+)"', page)
    assert md_images == html_images and len(md_images) == len(SCENARIOS) + 2
    for src in md_images:
        assert (out / src).stat().st_size > 10_000, src
    assert "<script" not in page and "http" not in page  # self-contained, nothing fetched


def test_one_replay_per_run_and_progress_lines(comparison):
    out, _, _, stderr = comparison
    n = len(SCENARIOS) * len(CONTROLLERS)
    for s in SCENARIOS:
        for c in CONTROLLERS:
            html = (out / f"{s}__{c}" / "replay.html").read_text()
            assert len(html) > 100_000 and "meshcat" in html.lower()
            line = re.search(rf"^\[\d/{n}\] {s} x {c}: \d+\.\d s$", stderr, re.M)
            assert line, stderr
    assert sorted(re.findall(rf"^\[(\d)/{n}\]", stderr, re.M)) == [str(k) for k in range(1, n + 1)]
    assert "Meshcat listening" not in stderr  # in each run's run.log instead
    assert "Meshcat listening" in (out / "wall_fall__pd" / "run.log").read_text()


def test_notebook_shows_the_comparison(comparison, monkeypatch):
    import nbformat
    from nbclient import NotebookClient

    monkeypatch.setenv("FALLCTL_COMPARE_DIR", str(comparison[0]))
    nb = nbformat.read(NOTEBOOK, as_version=4)
    NotebookClient(
        nb,
        timeout=300,
        kernel_name="python3",
        resources={"metadata": {"path": str(NOTEBOOK.parent.parent)}},
    ).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not any(o.get("output_type") == "error" for o in outputs)
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) == len(SCENARIOS) + 2 + 1  # the report's plots and the rest bars
    markdown = "".join(o.get("data", {}).get("text/markdown", "") for o in outputs)
    for s in SCENARIOS:
        assert f"| {s} | adaptive-mpc | ok |" in markdown


def test_a_failing_run_becomes_an_error_row_and_the_others_go_on(tmp_path, ray_cluster):
    bad = tmp_path / "wall_in_robot.yaml"
    bad.write_text("name: wall_in_robot\nwall: {distance_m: 0.3}\n")
    good = tmp_path / "short.yaml"
    good.write_text("name: short\nduration_s: 0.05\n")
    out = tmp_path / "out"
    rc, stdout, stderr = run_cli(
        ["compare", "--scenarios", str(bad), str(good), "--controllers", "pd"]
        + ["--jobs", "2", "--no-replay", "--out", str(out)]
    )
    assert rc == 1 and "1 failed" in stdout
    rows = {r["scenario"]: r for r in read_metrics_csv(out / "metrics.csv")}
    assert rows["short"]["status"] == "ok" and rows["short"]["sim_time_s"] == pytest.approx(0.05)
    assert rows["wall_in_robot"]["status"] == "error"
    assert "wall intersects the robot at t = 0" in rows["wall_in_robot"]["error"]
    assert rows["wall_in_robot"]["peak_torque_ratio"] is None
    assert "Traceback" in (out / "wall_in_robot__pd" / "error.txt").read_text()
    assert "wall intersects the robot" in (out / "report.md").read_text()
    assert "(error: ScenarioError: the wall intersects" in stderr
    assert not (out / "short__pd" / "replay.html").exists()  # --no-replay


def _crash_or_raise(item):
    if item == 2:
        os._exit(3)  # a worker that dies, as a segfault would
    if item == 3:
        raise ValueError("item three is bad")
    return item * 10


def test_a_dying_worker_or_a_raising_task_fails_only_its_own_item(ray_cluster):
    import sys

    from ray import cloudpickle

    from fallctl.app.engine import run_tasks

    # tests/ is not importable in the workers: ship this module's function by value
    cloudpickle.register_pickle_by_value(sys.modules[__name__])

    results, batches = {}, []

    def on_batch(batch):
        batches.append(len(batch))
        results.update(batch)

    run_tasks(_crash_or_raise, range(6), on_batch, lambda i, msg: msg, max_in_flight=2)
    assert sum(batches) == 6 and sorted(results) == list(range(6))
    assert [results[i] for i in (0, 1, 4, 5)] == [0, 10, 40, 50]
    assert results[2].startswith("WorkerCrashedError: ")
    assert results[3] == "ValueError: item three is bad"


def test_unknown_names_list_the_valid_ones(tmp_path):
    rc, _, err = run_cli(["compare", "--scenarios", "wal_fall", "--out", str(tmp_path)])
    assert rc == 2 and "unknown scenario 'wal_fall'; valid scenarios:" in err
    assert "wall_fall" in err and "side_wall" in err
    rc, _, err = run_cli(["compare", "--controllers", "mpc", "--out", str(tmp_path)])
    assert rc == 2 and "unknown controller 'mpc'; valid controllers: pd, low-pd" in err
    assert not (tmp_path / "metrics.csv").exists()


def test_every_scenario_file_loads_and_documents_itself():
    from fallctl.app.scenario_files import available_scenarios
    from fallctl.config import Scenario, load_scenario

    files = available_scenarios()
    assert len(files) >= 11
    for stem, path in files.items():
        sc = load_scenario(path)
        assert sc.name == stem, path
        assert sc.description != Scenario().description or stem == "wall_fall"
        assert len(sc.description.split()) >= 15, stem
    assert load_scenario(files["wall_fall"]).push == Scenario().push  # the paper's values
    assert not load_scenario(files["ground_fall"]).wall.enabled
    assert load_scenario(files["side_wall"]).wall.yaw_deg == 90.0


def compare_short_pd(tmp_path, *extra):
    """``fallctl compare`` of pd on a 0.05 s scenario with ``extra`` arguments.

    Returns the scenario file, the output folder and run_cli's (rc, stdout, stderr).
    """
    short = tmp_path / "short.yaml"
    short.write_text("name: short\nduration_s: 0.05\n")
    out = tmp_path / "out"
    argv = ["compare", "--scenarios", str(short), "--controllers", "pd", "--jobs", "2"]
    return short, out, run_cli(argv + ["--no-replay", "--out", str(out), *extra])


def test_variants_are_columns_and_their_overrides_reach_the_runs(tmp_path, ray_cluster):
    """Two variants of one short scenario: each a column <controller>@<variant> with its
    variant in its own column, and each run simulated with its overrides."""
    good, out, (rc, stdout, _) = compare_short_pd(
        tmp_path, "--variants", "base={}", "short={duration_s: 0.03}"
    )
    assert rc == 0, stdout
    rows = {r["controller"]: r for r in read_metrics_csv(out / "metrics.csv")}
    assert set(rows) == {"pd@base", "pd@short"}
    assert rows["pd@short"]["variant"] == "short"
    assert rows["pd@base"]["sim_time_s"] == pytest.approx(0.05)
    assert rows["pd@short"]["sim_time_s"] == pytest.approx(0.03)
    assert (out / "short__pd@short" / "metrics.json").is_file()
    rc, _, stderr = run_cli(
        ["compare", "--scenarios", str(good), "--variants", "x={duration_sec: 1}"]
        + ["--out", str(out)]
    )
    assert rc == 2 and "--variants.x" in stderr and "duration_sec" in stderr


def test_robots_side_by_side_run_each_scenario_once_per_robot(tmp_path, ray_cluster):
    """Two robots in one comparison: every scenario once per robot, named
    <scenario>@<robot>, each run on its own robot (its own joints' torque columns)."""
    short, out, (rc, stdout, _) = compare_short_pd(tmp_path, "--robot", "hrp4_class", "g1")
    assert rc == 0, stdout
    rows = {r["scenario"]: r for r in read_metrics_csv(out / "metrics.csv")}
    assert set(rows) == {"short@hrp4_class", "short@g1"}
    n_joints = {
        s: len([k for k, v in r.items() if k.startswith("torque_ratio_") and v is not None])
        for s, r in rows.items()
    }
    assert n_joints == {"short@hrp4_class": 34, "short@g1": 29}
    assert {r["robot"] for r in rows.values()} == {"hrp4_class", "g1"}
    assert json.loads((out / "compare.json").read_text())["robots"] == ["hrp4_class", "g1"]
    assert "short@g1" in (out / "report.md").read_text()
    rc, _, stderr = run_cli(
        ["compare", "--scenarios", str(short), "--robot", "g1", "g1", "--out", str(out)]
    )
    assert rc == 2 and "g1 more than once" in stderr
