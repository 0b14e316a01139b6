"""The scene and the stiff-PD fall in Drake: physics that could fail."""

import json

import numpy as np
import pytest

from fallctl.app.cli import main
from fallctl.app.simulate import run_fall
from fallctl.config import load_scenario
from fallctl.errors import ScenarioError
from fallctl.model.spec import LIMB_NAMES
from fallctl.plant.scene import wall_surface

HANDS = [LIMB_NAMES.index("lh"), LIMB_NAMES.index("rh")]
FEET = [LIMB_NAMES.index("lf"), LIMB_NAMES.index("rf")]


def test_wall_surface_geometry(default_scenario):
    wall = wall_surface(default_scenario)
    th = np.radians(10)
    np.testing.assert_allclose(wall.n, [-np.cos(th), 0, np.sin(th)], atol=1e-12)
    np.testing.assert_allclose(wall.E.T @ wall.E, np.eye(3), atol=1e-12)
    assert np.linalg.det(wall.E) == pytest.approx(1.0)
    np.testing.assert_allclose(wall.E[:, 2], wall.n)
    # the top leans away: higher points of the surface are farther from the robot
    up = wall.E[:, 0]
    assert up[0] > 0 and up[2] > 0.9
    assert wall.signed_distance(np.zeros(3)) == pytest.approx(0.9 * np.cos(th))


def test_pd_robot_stands_still_without_push():
    scenario = load_scenario(text="push: {force_N: 0}")
    r = run_fall(scenario, "pd", duration=2.0, replay=False, plots=False)
    t, s = r.logs["com_position"]
    _, v = r.logs["com_velocity"]
    _, touch = r.logs["limb_touch"]
    # The PD sags under gravity (a few mm of joint error), sways and then holds still.
    settled = t > 1.0
    assert np.linalg.norm(s - s[0], axis=1).max() < 0.02
    assert np.linalg.norm(s[settled] - s[settled][0], axis=1).max() < 0.002
    assert np.linalg.norm(v[settled], axis=1).max() < 0.01
    assert (touch[1:, FEET] > 0.5).all() and (touch[:, HANDS] < 0.5).all()
    assert r.summary["impact_time_s"] is None and not r.summary["nan_detected"]


def test_push_makes_the_robot_fall_onto_the_wall(pd_fall):
    s = pd_fall.summary
    t, com = pd_fall.logs["com_position"]
    _, wall = pd_fall.logs["wall_touch"]
    _, touch = pd_fall.logs["limb_touch"]
    assert com[-1, 0] - com[0, 0] > 0.2  # forward
    assert s["impact_time_s"] is not None and 0.25 < s["impact_time_s"] < 0.8
    assert (wall[:, HANDS].max(axis=0) > 0.5).all(), "both hands touch the wall"
    assert (touch[1:, FEET] > 0.5).all(), "both feet stay on the ground"
    assert s["feet_on_ground_throughout"] and s["both_hands_touched_wall"]
    assert max(s["peak_strike_force_N"].values()) == 0.0, "no other body touches"
    assert not s["nan_detected"]


def test_applied_torques_within_limits(pd_fall):
    from fallctl.plant.model_info import load_robot_plant
    from fallctl.plant.scene import make_robot_index

    tau_max = make_robot_index(load_robot_plant()).tau_max
    _, applied = pd_fall.logs["tau_applied"]
    _, commanded = pd_fall.logs["tau_commanded"]
    assert (np.abs(applied) <= tau_max + 1e-9).all()
    # the stiff PD does ask for more than the motors give at impact
    assert (np.abs(commanded) > tau_max).any()


def test_momentum_balance_from_logged_forces(pd_fall, default_scenario):
    """M (sdot(t) - sdot(0)) = sum of the impulses of contact forces, push and gravity."""
    t, p = pd_fall.logs["com_momentum"]
    _, f = pd_fall.logs["limb_forces"]
    _, push = pd_fall.logs["push_force"]
    mass = p[1, 0] / pd_fall.logs["com_velocity"][1][1, 0]
    dt = default_scenario.plant.time_step_s
    total = f.reshape(len(t), 4, 3).sum(axis=1) + push + mass * np.array([0, 0, -9.81])
    # Forces logged at t_k act over the step that ends at t_k (sampled output ports).
    impulse = np.vstack([np.zeros(3), np.cumsum(total[1:] * dt, axis=0)])
    err = np.abs((p - p[0]) - impulse).max()
    assert err < 0.02 * np.abs(p).max(), err


def test_wall_intersecting_robot_at_start_is_named():
    scenario = load_scenario(text="wall: {distance_m: 0.3}")
    with pytest.raises(ScenarioError, match="wall intersects the robot at t = 0: geometry"):
        run_fall(scenario, "pd", duration=0.01, replay=False, plots=False)


def test_nan_stops_the_run_and_keeps_the_log(tmp_path):
    scenario = load_scenario(text="push: {force_N: 1.0e9}")
    r = run_fall(scenario, "pd", duration=0.3, out_dir=tmp_path, replay=False, plots=False)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["nan_detected"] and summary["nan_time_s"] < 0.3
    data = np.load(tmp_path / "log.npz")
    assert 0.09 < data["state__t"][-1] < 0.3
    assert r.summary["sim_time_s"] < 0.3


def test_cli_simulate_writes_every_output(tmp_path, capsys):
    rc = main(
        ["simulate", "--controller", "pd", "--duration", "0.6", "--out", str(tmp_path), "--quiet"]
    )
    assert rc == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    for key in (
        "controller",
        "sim_time_s",
        "wall_time_s",
        "impact_time_s",
        "time_to_rest_s",
        "peak_contact_force_N",
        "peak_torque_ratio",
        "final_com_speed_mps",
        "nan_detected",
    ):
        assert key in summary
    assert summary["controller"] == "pd" and summary["sim_time_s"] == pytest.approx(0.6)
    assert set(summary["peak_contact_force_N"]) == set(LIMB_NAMES)
    data = np.load(tmp_path / "log.npz")
    units = json.loads(str(data["units"]))
    assert units["limb_forces"] == "N" and "com_momentum" in units
    assert data["state"].shape[0] == data["state__t"].shape[0] > 500
    for png in ("com_momentum.png", "contact_forces.png", "torque_ratios.png"):
        assert (tmp_path / png).stat().st_size > 10_000
    html = (tmp_path / "replay.html").read_text()
    assert len(html) > 100_000 and "meshcat" in html.lower()
    assert "impact at" in capsys.readouterr().out


def test_cli_bad_inputs_named(tmp_path, capsys):
    assert main(["simulate", "--controller", "stiff", "--out", str(tmp_path)]) == 2
    assert "unknown controller 'stiff'; valid controllers: pd" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("wall: {angel_deg: 5}\n")
    assert main(["simulate", "--scenario", str(bad), "--out", str(tmp_path)]) == 2
    assert "wall.angel_deg" in capsys.readouterr().err
    assert main(["simulate", "--model", str(tmp_path / "x.urdf"), "--out", str(tmp_path)]) == 2
    assert "x.urdf' does not exist" in capsys.readouterr().err


def test_cli_model_info_json(capsys):
    assert main(["model-info", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["n_joints"] == 34 and len(info["joints"]) == 34
