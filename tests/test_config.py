"""Scenario dataclasses and their YAML loading."""

import pytest

from fallctl.config import Scenario, load_scenario
from fallctl.errors import ScenarioError


def test_defaults_are_the_papers():
    s = Scenario()
    assert s.push.force_N == 300.0 and s.push.duration_s == 0.15
    assert s.wall.angle_deg == 10.0 and s.contact.mu == 0.7
    assert s.control_period_s == 0.005 and s.mpc_period_s == 0.015
    assert s.plant.time_step_s == 0.001 and s.plant.discrete_contact_approximation == "sap"
    assert s.rest_speed_mps == 0.01


def test_yaml_overrides_keep_other_defaults(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("name: steep\nwall: {angle_deg: 20}\npush: {force_N: 4.5e2}\n")
    s = load_scenario(path)
    assert s.name == "steep" and s.wall.angle_deg == 20.0 and s.push.force_N == 450.0
    assert s.wall.distance_m == Scenario().wall.distance_m
    assert s.push.duration_s == 0.15
    s2 = load_scenario(path, text="contact: {mu: 1e0}")
    assert s2.contact.mu == 1.0 and s2.wall.angle_deg == 20.0


@pytest.mark.parametrize(
    "text, match",
    [
        ("push: {forse_N: 3}", r"unknown scenario key 'push.forse_N'.*force_N"),
        ("walls: {angle_deg: 3}", r"unknown scenario key 'walls'"),
        ("push: {force_N: strong}", r"'push.force_N': expected a number, got 'strong'"),
        ("wall: {enabled: 1}", r"'wall.enabled': expected true/false"),
        ("push: {direction: [1, 0]}", r"push.direction must be 3 finite numbers"),
        ("push: {direction: [1, x, 0]}", r"'push.direction\[1\]': expected a number"),
        ("duration_s: -1", r"duration_s = -1.0 must be > 0"),
        ("contact: {mu: 0}", r"contact.mu = 0.0 must be > 0"),
        ("control_period_s: 0.0042", r"control_period_s = 0.0042 is not a multiple"),
        ("plant: {discrete_contact_approximation: fast}", r"'fast' is not one of"),
        ("[1, 2]", r"expected a mapping"),
        ("push: {force_N: [1}", r"not valid YAML"),
    ],
)
def test_bad_scenarios_named(text, match):
    with pytest.raises(ScenarioError, match=match):
        load_scenario(text=text)


def test_missing_scenario_file(tmp_path):
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(tmp_path / "nope.yaml")
