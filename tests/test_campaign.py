"""fallctl campaign: spec errors, samplers, statistics, and campaigns on a real local Ray."""

import contextlib
import io
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from fallctl.app.campaign import is_success, run_campaign
from fallctl.app.campaign_report import (
    SIDEWAYS_SPEED,
    TIPPING_IMPULSE,
    deadline_table,
    severity_table,
    support_table,
)
from fallctl.app.campaign_spec import load_campaign_spec, parse_campaign_spec
from fallctl.app.cli import main
from fallctl.app.results import append_rows, finished_pairs, part_files, read_rows
from fallctl.app.sampling import draw_samples, inverse_cdf, unit_points
from fallctl.app.scenario_keys import apply_values
from fallctl.app.stats import paired_difference, wilson_interval
from fallctl.config import load_scenario
from fallctl.errors import CampaignError

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOK = ROOT / "notebooks" / "campaign.ipynb"

# 4 samples x 2 controllers, 0.5 s each (impact at ~0.4 s). Seed 5 draws two walls at
# 0.23-0.24 m, inside the robot (those runs raise in the worker), and two at 0.66-0.77 m.
SPEC = {
    "name": "t",
    "base": "wall_fall",
    "controllers": ["pd", "low-pd"],
    "samples": 4,
    "seed": 5,
    "duration_s": 0.5,
    "vary": {
        "push.force_N": {"uniform": [150, 450]},
        "wall.distance_m": {"uniform": [0.2, 0.9]},
        "contact.mu": {"normal": [0.7, 0.1], "min": 0.5},
    },
}


def spec_with(**changes):
    data = json.loads(json.dumps(SPEC)) | changes
    return parse_campaign_spec(data)


def run_cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


# --- statistics -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "x, n, low, high",
    # Newcombe (1998), Stat. Med. 17:857, Table II, method 3 (Wilson score, no correction)
    [
        (81, 263, 0.2553, 0.3662),
        (15, 148, 0.0624, 0.1605),
        (0, 20, 0.0, 0.1611),
        (1, 29, 0.0061, 0.1718),
    ],
)
def test_wilson_interval_matches_newcombes_table(x, n, low, high):
    lo, hi = wilson_interval(x, n)
    assert lo == pytest.approx(low, abs=5e-5) and hi == pytest.approx(high, abs=5e-5)


def test_wilson_interval_is_symmetric_and_contains_the_rate():
    for n in (1, 7, 50):
        for x in range(n + 1):
            lo, hi = wilson_interval(x, n)
            lo2, hi2 = wilson_interval(n - x, n)
            assert lo == pytest.approx(1 - hi2) and hi == pytest.approx(1 - lo2)
            assert lo <= x / n <= hi


def test_paired_difference_matches_the_published_example():
    # Cavo et al.'s paired 2x2 table (59, 6 / 16, 80), Newcombe's square-and-add interval:
    # -0.0621 (-0.1186 to -0.0046) in Fagerland, Lydersen & Laake, "Statistical Analysis
    # of Contingency Tables" (2017), ch. 8.
    s1 = [1] * 59 + [1] * 6 + [0] * 16 + [0] * 80
    s2 = [1] * 59 + [0] * 6 + [1] * 16 + [0] * 80
    d = paired_difference(s1, s2)
    assert (d.both, d.only_1, d.only_2, d.neither) == (59, 6, 16, 80)
    assert d.difference == pytest.approx(-0.0621, abs=5e-5)
    assert d.low == pytest.approx(-0.1186, abs=5e-5) and d.high == pytest.approx(-0.0046, abs=5e-5)
    swapped = paired_difference(s2, s1)
    assert swapped.low == pytest.approx(-d.high) and swapped.high == pytest.approx(-d.low)


def test_paired_difference_covers_the_true_difference():
    """Coverage over 2000 simulated paired campaigns of 60 samples: near the nominal 95 %."""
    rng = np.random.default_rng(3)
    p_both, p_only1, p_only2 = 0.5, 0.15, 0.05  # true difference 0.10
    hits = 0
    for _ in range(2000):
        u = rng.random(60)
        s1 = u < p_both + p_only1
        s2 = (u < p_both) | ((u >= p_both + p_only1) & (u < p_both + p_only1 + p_only2))
        d = paired_difference(s1, s2)
        hits += d.low <= 0.10 <= d.high
    assert 0.93 <= hits / 2000 <= 0.985


# --- samplers and the spec --------------------------------------------------------------


@pytest.mark.parametrize("sampler", ["random", "sobol", "latin"])
def test_samples_are_reproducible_and_within_their_ranges(sampler):
    spec = spec_with(sampler=sampler, samples=64)
    a, b = draw_samples(spec), draw_samples(spec)
    assert a == b
    assert draw_samples(spec_with(sampler=sampler, samples=64, seed=6)) != a
    force = np.array([s["push.force_N"] for s in a])
    mu = np.array([s["contact.mu"] for s in a])
    assert force.min() >= 150 and force.max() <= 450 and mu.min() >= 0.5
    assert np.ptp(force) > 200  # spread over the range, not one value
    # truncated normal N(0.7, 0.1) on [0.5, inf): mean 0.7 + 0.1 phi(-2) / (1 - Phi(-2)) = 0.7055
    big = spec_with(sampler=sampler, samples=4096)
    assert np.mean([s["contact.mu"] for s in draw_samples(big)]) == pytest.approx(0.7055, abs=0.006)


def test_latin_hypercube_puts_one_point_in_each_stratum():
    u = unit_points("latin", 20, 3, seed=2)
    for column in u.T:
        assert sorted(np.floor(column * 20).astype(int)) == list(range(20))


def test_inverse_cdfs():
    spec = spec_with(vary={"push.force_N": {"loguniform": [10, 1000]}})
    d = spec.vary["push.force_N"]
    assert inverse_cdf(d, np.array([0.0, 0.5])) == pytest.approx([10.0, 100.0])
    n = parse_campaign_spec(SPEC).vary["contact.mu"]
    assert inverse_cdf(n, np.array([0.0]))[0] == pytest.approx(0.5)


def test_a_sample_sets_its_keys_and_list_items():
    spec = spec_with(vary={"push.direction[1]": {"uniform": [-0.27, 0.27]}})
    base = spec.base_scenario()
    (values,) = draw_samples(spec_with(vary=spec.as_dict()["vary"], samples=1))
    sc = apply_values(base, values, "x")
    assert sc.push.direction == [1.0, values["push.direction[1]"], 0.0]
    assert base.push.direction == [1.0, 0.0, 0.0]  # the base is not touched


@pytest.mark.parametrize(
    "change, message",
    [
        ({"vary": {"push.forse_N": {"uniform": [1, 2]}}}, "unknown scenario key 'push.forse_N'"),
        (
            {"vary": {"push.force_N": {"uniform": [300, 200]}}},
            "vary.push.force_N.uniform: low = 300.0 > high",
        ),
        (
            {"vary": {"contact.mu": {"normal": [0.7, 0]}}},
            "vary.contact.mu.normal: sigma = 0.0 must be > 0",
        ),
        ({"vary": {"contact.mu": {"normal": [0.7, -1]}}}, "sigma = -1.0 must be > 0"),
        ({"vary": {"push.direction[3]": {"uniform": [0, 1]}}}, "the list has 3 items"),
        ({"vary": {"wall.enabled": {"uniform": [0, 1]}}}, "vary key 'wall.enabled'"),
        ({"samples": 0}, "samples = 0 must be > 0"),
        ({"controllers": ["pd", "mpc"]}, "unknown controller 'mpc'; valid controllers: pd, low-pd"),
        ({"sampler": "halton"}, "sampler 'halton' is not one of random, sobol, latin"),
        ({"sampels": 3}, "unknown campaign key 'sampels'"),
        ({"base": "wal_fall"}, "unknown scenario 'wal_fall'"),
        ({"robot": "g2"}, "unknown robot 'g2'; known robots:"),
    ],
)
def test_bad_specs_are_named_errors(change, message):
    with pytest.raises(CampaignError, match=None) as info:
        parse_campaign_spec(json.loads(json.dumps(SPEC)) | change)
    assert message in str(info.value)


def test_a_campaign_on_another_robot_takes_its_scene_defaults():
    """robot: g1 loads the base on the G1, with the G1's wall distance and push point
    (its robot file's scene) where the base does not set them."""
    g1 = parse_campaign_spec(json.loads(json.dumps(SPEC)) | {"robot": "g1"}).base_scenario()
    hrp4 = parse_campaign_spec(json.loads(json.dumps(SPEC))).base_scenario()
    assert g1.robot == "g1" and hrp4.robot in (None, "", "hrp4_class")
    assert g1.wall.distance_m == 0.75 and hrp4.wall.distance_m == 0.9
    assert g1.push.point_m != hrp4.push.point_m


def test_cli_errors_come_before_any_run(tmp_path):
    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump(SPEC))
    out = tmp_path / "out"
    rc, _, err = run_cli(["campaign", str(spec), "--samples", "-1", "--out", str(out)])
    assert rc == 2 and "samples = -1 must be > 0" in err
    rc, _, err = run_cli(["campaign", str(spec), "--address", "127.0.0.1:9", "--out", str(out)])
    assert rc == 2 and "--address '127.0.0.1:9': no Ray cluster answers there" in err
    assert not part_files(out)


def test_results_append_and_read_back_with_different_columns(tmp_path):
    append_rows(tmp_path, [{"sample": "s0", "controller": "pd", "status": "error", "error": "E"}])
    append_rows(tmp_path, [{"sample": "s1", "controller": "pd", "status": "ok", "x": 1.5}])
    append_rows(tmp_path, [{"sample": "s1", "controller": "pd", "status": "ok", "x": 9.0}])
    (tmp_path / "results" / ".part-9.parquet.tmp").write_bytes(b"half a file")
    rows = read_rows(tmp_path)
    assert [(r["sample"], r["x"]) for r in rows] == [("s0", None), ("s1", 1.5)]  # first kept
    assert finished_pairs(tmp_path) == {("s0", "pd"), ("s1", "pd")}


def test_severity_table_reads_every_arm_against_the_planning_arms_distance():
    """Each sample's band comes from its planning run; the other arms' runs of that sample
    fall in the same band, and every controller's cells add up to its runs."""
    distances = {"s0": 0.01, "s1": 0.025, "s2": 0.05, "s3": 0.2, "s4": None}
    rows = []
    for i, (sample, d) in enumerate(distances.items()):
        rows.append(
            {
                "sample": sample,
                "controller": "adaptive-mpc",
                "status": "ok",
                "braking_distance_m": d,
                "success": i % 2 == 0,
            }
        )
        rows.append({"sample": sample, "controller": "pd", "status": "ok", "success": True})
    rows.append({"sample": "s5", "controller": "pd", "status": "error", "success": False})
    header, table = severity_table(rows)
    assert header == [
        "controller",
        "0-2 cm",
        "2-3 cm",
        "3-4 cm",
        "4-6 cm",
        ">= 6 cm",
        "no braking distance",
    ]
    by = {line[0]: line[1:] for line in table}
    assert by["adaptive-mpc"] == ["1 / 1", "0 / 1", "-", "1 / 1", "0 / 1", "1 / 1"]
    assert by["pd"] == ["1 / 1", "1 / 1", "-", "1 / 1", "1 / 1", "1 / 1"]  # s5 errored
    for cells in by.values():
        assert sum(int(c.split(" / ")[1]) for c in cells if c != "-") == 5
    assert severity_table([r for r in rows if r["controller"] == "pd"]) is None


def test_sideways_speed_table_bands_in_metres_per_second():
    rows = [
        {"sample": f"s{i}", "controller": "adaptive-mpc", "status": "ok", "success": ok}
        | {"first_plan_sideways_speed_mps": v}
        for i, (v, ok) in enumerate([(0.05, True), (0.15, True), (0.25, False), (0.6, False)])
    ]
    header, table = severity_table(rows, SIDEWAYS_SPEED)
    assert header[1:] == ["0-0.1 m/s", "0.1-0.2 m/s", "0.2-0.3 m/s", ">= 0.3 m/s"] + [
        "no sideways speed"
    ]
    assert table == [["adaptive-mpc", "1 / 1", "1 / 1", "0 / 1", "0 / 1", "-"]]


def test_tipping_impulse_table_bands_a_pd_only_campaign():
    """The push's tipping impulse is every arm's (the scene's, not a plan's): a campaign
    of pd alone has the table, and an impulse of 0 falls in the first band."""
    impulses = [0.0, 0.0, 1.0, 3.0, 12.0]
    rows = [
        {"sample": f"s{i}", "controller": "pd", "status": "ok", "success": i < 3}
        | {"tipping_impulse_Nms": v}
        for i, v in enumerate(impulses)
    ]
    header, table = severity_table(rows, TIPPING_IMPULSE)
    assert header[1:] == [
        "0-0.5 N m s",
        "0.5-2 N m s",
        "2-4 N m s",
        "4-8 N m s",
        ">= 8 N m s",
        "no tipping impulse",
    ]
    assert table == [["pd", "2 / 2", "1 / 1", "0 / 1", "-", "0 / 1", "-"]]


def test_deadline_table_sums_the_runs_by_wall_and_cpu_clock():
    """Counts are summed over a controller's runs, the largest times are the max; a run
    without CPU columns (an older result) leaves them out; pd (no planner, no QP) has no
    line; an errored run does not count."""
    rows = [
        {"controller": "pd", "sample": "s0000", "status": "ok"},
        *(
            {
                "controller": "adaptive-mpc",
                "sample": f"s{i:04d}",
                "status": "ok",
                "planner_steps": 20,
                "planner_steps_over_period": i,
                "planner_step_time_max_ms": 10.0 + i,
                "qp_solves": 600,
                "qp_ticks_over_period": 2 * i,
                "qp_tick_time_max_ms": 4.0 + i,
                **(
                    {}
                    if i == 2
                    else {
                        "planner_steps_over_period_cpu": 0,
                        "planner_step_cpu_time_max_ms": 9.0 + i / 10,
                        "qp_ticks_over_period_cpu": i % 2,
                        "qp_tick_cpu_time_max_ms": 3.0,
                    }
                ),
            }
            for i in range(3)
        ),
        {"controller": "adaptive-mpc", "sample": "s0003", "status": "error", "planner_steps": 99},
    ]
    header, table = deadline_table(rows)
    assert len(header) == 7 and [line[0] for line in table] == ["adaptive-mpc"]
    assert table[0][1:] == ["60", "3 / 0", "12.0 / 9.1", "1800", "6 / 1", "6.0 / 3.0"]
    assert deadline_table(rows[:1]) is None


def test_support_table_splits_the_runs_by_the_steps_that_found_no_support():
    """A run counts under each cause it had a step of, under "neither" with none; an
    errored run, or one without the columns (pd), does not count."""

    def run(i, gravity, no_limb, success, status="ok"):
        return {
            "controller": "adaptive-mpc",
            "sample": f"s{i:04d}",
            "status": status,
            "success": success,
            "planner_fallbacks_gravity_support": gravity,
            "planner_fallbacks_no_limb": no_limb,
        }

    rows = [
        {"controller": "pd", "sample": "s0000", "status": "ok", "success": False},
        run(0, 0, 0, True),
        run(1, 0, 0, False),
        run(2, 3, 0, False),
        run(3, 2, 5, True),
        run(4, 0, 1, False),
        run(5, 9, 9, False, status="error"),
    ]
    header, table = support_table(rows)
    assert header[-1] == "neither" and len(header) == 4
    assert table == [["adaptive-mpc", "1 / 2", "1 / 2", "1 / 2"]]
    assert support_table(rows[:1]) is None


@pytest.mark.parametrize(
    "path", sorted((Path(__file__).parents[1] / "campaigns").glob("*.yaml")), ids=lambda p: p.name
)
def test_every_campaign_file_loads_and_its_samples_make_valid_scenarios(path):
    """Each shipped spec parses (its variants applied to the base, which validates them),
    and its first samples make scenarios that validate."""
    spec = load_campaign_spec(path, samples=4)
    base = spec.base_scenario()
    for i, values in enumerate(draw_samples(spec)):
        apply_values(base, values, f"s{i}").validate()


# --- campaigns on Ray -------------------------------------------------------------------


@pytest.fixture(scope="module")
def campaign(tmp_path_factory, ray_cluster):
    out = tmp_path_factory.mktemp("campaign")
    spec = parse_campaign_spec(SPEC)
    done = run_campaign(spec, out, progress=False, artifacts=1)
    return spec, out, done, read_rows(out)


def test_every_pair_once_with_its_sampled_values(campaign):
    spec, out, done, rows = campaign
    samples = draw_samples(spec)
    assert done["runs"] == done["ran"] == 8 and done["skipped"] == 0
    assert sorted((r["sample"], r["controller"]) for r in rows) == sorted(
        (f"s{i:04d}", c) for i in range(4) for c in ("pd", "low-pd")
    )
    for r in rows:
        values = samples[int(r["sample"][1:])]
        assert {k: r[k] for k in values} == values  # the row holds the sample's values
        assert 150 <= r["push.force_N"] <= 450 and r["contact.mu"] >= 0.5
    stored = json.loads((out / "campaign.json").read_text())
    assert stored["samples"] == [{"sample": f"s{i:04d}", **s} for i, s in enumerate(samples)]


def test_a_sample_that_raises_is_an_error_row_and_the_others_run(campaign):
    _, out, done, rows = campaign
    errors = [r for r in rows if r["status"] == "error"]
    ran = [r for r in rows if r["status"] != "error"]
    assert errors and ran and done["failed"] == len(errors)
    for r in errors:
        assert "ScenarioError: the wall intersects the robot at t = 0" in r["error"]
        assert r["success"] is False and r["peak_torque_ratio"] is None
    # the physics: a wall closer than every wall that ran, never farther
    assert max(r["wall.distance_m"] for r in errors) < min(r["wall.distance_m"] for r in ran)
    for r in ran:
        assert r["status"] == "ok" and r["sim_time_s"] == pytest.approx(0.5)
        assert 0.1 < r["impact_time_s"] < 0.5  # the hands reach the wall within the run
        assert r["success"] is is_success(r)
        assert len([k for k in r if k.startswith("torque_ratio_")]) == 34
    assert "wall intersects the robot" in (out / "report.md").read_text()


def test_a_case_file_replays_its_row(campaign):
    """The worst run's scenario file, simulated again, gives the row's metrics exactly."""
    from fallctl.app.runs import fall_row

    spec, out, _, rows = campaign
    worst = json.loads((out / "cases" / "worst.json").read_text())
    assert worst and all(w["case"] == f"cases/{w['sample']}.yaml" for w in worst)
    first = worst[0]
    row = next(
        r for r in rows if (r["sample"], r["controller"]) == (first["sample"], first["controller"])
    )
    again = fall_row(load_scenario(out / first["case"]), first["controller"])
    for key in ("impact_time_s", "peak_torque_ratio", "peak_force_lh_N", "com_travel_m"):
        assert again[key] == row[key], key
    assert (out / "cases" / f"{first['sample']}__{first['controller']}" / "replay.html").is_file()


def test_report_tables_count_the_rows(campaign):
    _, out, _, rows = campaign
    md, page = (out / "report.md").read_text(), (out / "report.html").read_text()
    for c in ("pd", "low-pd"):
        ran = [r for r in rows if r["controller"] == c and r["status"] != "error"]
        k = sum(r["success"] for r in ran)
        lo, hi = wilson_interval(k, len(ran))
        line = f"| {c} | {len(ran)} | {4 - len(ran)} | {k} | {100 * k / len(ran):.1f} % | "
        line += f"{100 * lo:.1f} % - {100 * hi:.1f} % |"
        assert line in md, line
    assert "| pd - low-pd |" in md and "fallctl simulate --scenario" in md
    images = [ln for ln in md.splitlines() if ln.startswith("![")]
    assert len(images) == 3 + 3  # three ECDFs, three pairs of varied keys
    for ln in images:
        assert (out / ln.split("(")[1].rstrip(")")).stat().st_size > 5_000
    assert "<script" not in page and "http" not in page


def test_rerun_without_resume_refuses_and_resume_has_nothing_to_do(campaign):
    spec, out, _, rows = campaign
    with pytest.raises(CampaignError, match="pass --resume"):
        run_campaign(spec, out, progress=False)
    with pytest.raises(CampaignError, match="different spec"):
        run_campaign(spec_with(seed=6), out, resume=True, progress=False)
    done = run_campaign(spec, out, resume=True, progress=False)
    assert done["ran"] == 0 and done["skipped"] == 8 and len(read_rows(out)) == len(rows)


def test_notebook_loads_the_parquet(campaign):
    import nbformat
    from nbclient import NotebookClient

    _, out, _, rows = campaign
    nb = nbformat.read(NOTEBOOK, as_version=4)
    os.environ["FALLCTL_CAMPAIGN_DIR"] = str(out)
    try:
        NotebookClient(
            nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(ROOT)}}
        ).execute()
    finally:
        del os.environ["FALLCTL_CAMPAIGN_DIR"]
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not any(o.get("output_type") == "error" for o in outputs)
    text = "".join(o.get("text", "") for o in outputs)
    assert f"{len(rows)} rows" in text
    assert len([o for o in outputs if "image/png" in o.get("data", {})]) >= 2


def test_a_killed_campaign_resumes_with_every_pair_once(tmp_path, ray_cluster):
    spec = dict(SPEC, samples=8, controllers=["pd"], vary={"push.force_N": {"uniform": [150, 450]}})
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "fallctl.app.cli", "campaign", str(path), "--out", str(out)]
    proc = subprocess.Popen(cmd + ["--address", ray_cluster, "--quiet"], cwd=ROOT)
    try:
        deadline = time.monotonic() + 120
        while not part_files(out) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert proc.poll() is None, "the campaign finished before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    before = finished_pairs(out)
    assert 1 <= len(before) < 8
    done = run_campaign(parse_campaign_spec(spec), out, resume=True, progress=False)
    assert done["skipped"] == len(before) and done["ran"] == 8 - len(before)
    rows = read_rows(out)
    pairs = [(r["sample"], r["controller"]) for r in rows]
    assert sorted(pairs) == [(f"s{i:04d}", "pd") for i in range(8)]  # each exactly once
    raw = sum(len(pq_rows) for pq_rows in map(_rows_in, part_files(out)))
    assert raw == 8  # no duplicate on disk either, not just after de-duplication
    assert all(r["status"] == "ok" and math.isfinite(r["peak_torque_ratio"]) for r in rows)


def _rows_in(path):
    import pyarrow.parquet as pq

    return pq.read_table(path).to_pylist()


def test_a_sample_the_scenario_rules_reject_is_an_error_row_naming_the_key():
    from fallctl.app.campaign import plan_runs

    spec = spec_with(samples=16, vary={"wall.angle_deg": {"uniform": [30, 60]}})
    samples, runs, invalid = plan_runs(spec)
    steep = {s["sample"] for s in samples if s["wall.angle_deg"] > 45}
    assert steep and len(steep) < 16
    assert {r["sample"] for r in invalid} == steep and len(invalid) == 2 * len(steep)
    for r in invalid:
        assert r["status"] == "error" and "wall.angle_deg" in r["error"]
        assert "outside [-45, 45] deg" in r["error"]
    assert len(runs) == 2 * (16 - len(steep))
    assert all(r.scenario.wall.angle_deg <= 45 for r in runs)
