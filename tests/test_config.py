"""Scenario dataclasses, their YAML loading, the derived stage settings and every rule."""

import dataclasses
import math

import pytest

from fallctl.config import DERIVED_KEYS, PushConfig, Scenario, load_scenario
from fallctl.config.rules import non_finite_numbers
from fallctl.errors import ScenarioError
from fallctl.maths.controller import ControllerConfig
from fallctl.maths.fdqp.distribution import FdqpConfig
from fallctl.maths.lmpc.config import LmpcConfig


def test_defaults_are_the_papers():
    s = Scenario()
    assert s.push.force_N == 300.0 and s.push.duration_s == 0.15
    assert s.wall.angle_deg == 10.0 and s.contact.mu == 0.7
    assert s.control_period_s == 0.005 and s.mpc_period_s == 0.015
    assert s.plant.time_step_s == 0.001 and s.plant.discrete_contact_approximation == "sap"
    assert s.rest_speed_mps == 0.01
    assert s.stop_speed_mps == 0.03  # fallctl's stop, not the paper's 1 cm/s
    assert s.lmpc_config().N == 15 and s.lmpc_config().T == 0.015


def test_yaml_overrides_keep_other_defaults(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("name: steep\nwall: {angle_deg: 20}\npush: {force_N: 4.5e2}\n")
    s = load_scenario(path)
    assert s.name == "steep" and s.wall.angle_deg == 20.0 and s.push.force_N == 450.0
    assert s.wall.distance_m == Scenario().wall.distance_m
    assert s.push.duration_s == 0.15
    s2 = load_scenario(path, text="contact: {mu: 1e0}")
    assert s2.contact.mu == 1.0 and s2.wall.angle_deg == 20.0


def test_every_stage_is_set_from_yaml():
    s = load_scenario(
        text=(
            "fdqp: {solver: clarabel, k_ref: 5, gravity_pair: [lf, rf]}\n"
            "lmpc: {N: 10, w_u: 1e-3}\n"
            "wbqp: {w_com: 3, max_iter: 100}\n"
            "planner: {polytope_method: cdd, lmpc_mode: threads}\n"
            "controller: {w_posture_rest: 20}\n"
        )
    )
    planner, controller = s.planner_config(), s.controller_config()
    assert planner.fdqp == FdqpConfig(solver="clarabel", k_ref=5.0, gravity_pair=("lf", "rf"))
    assert isinstance(planner.fdqp.k_ref, float) and planner.fdqp.gravity_pair == ("lf", "rf")
    assert planner.lmpc.N == 10 and planner.lmpc.w_u == 1e-3 and planner.lmpc.w_p == 1e2
    assert planner.polytope_method == "cdd" and planner.lmpc_mode == "threads"
    assert controller.wbqp.w_com == 3.0 and controller.wbqp.max_iter == 100
    assert controller.w_posture_rest == 20.0 and controller.w_com == ControllerConfig().w_com
    # Untouched fields keep their defaults.
    assert s.wbqp.w_gain == 1.0 and s.fdqp.momentum_pair == ("rh", "lh")


def test_periods_and_stop_speed_have_one_source():
    s = load_scenario(
        text="mpc_period_s: 0.03\nstop_speed_mps: 0.02\nplant: {time_step_s: 0.0005}\n"
        "control_period_s: 0.004\nrest_speed_mps: 0.005\n"
    )
    assert s.lmpc_config().T == 0.03 and s.planner_config().lmpc.T == 0.03
    assert s.wbqp_config().servo_dt == 0.0005
    assert s.wbqp_config().control_dt == 0.004 == s.controller_config().wbqp.control_dt
    assert s.controller_config().wbqp.servo_dt == 0.0005
    assert s.planner_config().v_stop == 0.02 and s.controller_config().v_stop == 0.02
    creep = load_scenario(text="creep_speed_mps: 0.08\ncreep_time_s: 0.5\n")
    for config in (creep.planner_config(), creep.controller_config()):
        assert config.v_creep == 0.08 and config.creep_time_s == 0.5
    # The stored copies are never read: they stay at their defaults.
    assert s.lmpc.T == LmpcConfig().T


def test_the_diagram_passes_the_scenario_values_down():
    from fallctl.diagrams.wall_fall import MakeFallDiagram

    s = load_scenario(text="mpc_period_s: 0.03\nstop_speed_mps: 0.02\nlmpc: {N: 12}\n")
    fall = MakeFallDiagram(s, "adaptive-mpc")
    planner, wbc = fall.extras["planner"], fall.extras["controller"]
    assert planner.config.lmpc.T == 0.03 and planner.config.lmpc.N == 12
    assert planner.config.v_stop == 0.02 and wbc.config.v_stop == 0.02
    assert wbc.qp.config.servo_dt == s.plant.time_step_s


@pytest.mark.parametrize("key", sorted(DERIVED_KEYS))
def test_derived_keys_are_refused_in_yaml(key):
    section, name = key.split(".")
    with pytest.raises(ScenarioError, match=rf"'{key}' is derived from '{DERIVED_KEYS[key]}'"):
        load_scenario(text=f"{section}: {{{name}: 1}}")


def test_derived_copies_set_in_python_are_refused():
    s = dataclasses.replace(Scenario(), lmpc=LmpcConfig(T=0.03))
    with pytest.raises(ScenarioError, match=r"lmpc.T is derived from mpc_period_s"):
        s.validate()
    s = Scenario()
    s.planner = dataclasses.replace(s.planner, fdqp=FdqpConfig(k_ref=3.0))
    with pytest.raises(ScenarioError, match=r"planner.fdqp is derived from fdqp"):
        s.validate()


# Typed here, independently of fallctl.config.rules, so that a key dropped from a rule
# breaks a case.
POSITIVE = [
    "duration_s",
    "control_period_s",
    "mpc_period_s",
    "rest_speed_mps",
    "stop_speed_mps",
    "plant.time_step_s",
    "contact.mu",
    "contact.point_stiffness_N_per_m",
    "contact.pad_stiffness_N_per_m",
    "contact.environment_stiffness_N_per_m",
    "contact.relaxation_time_s",
    "push.duration_s",
    "wall.width_m",
    "wall.height_m",
    "wall.thickness_m",
    "pd.saturation_error_rad",
    "pd.damping_ratio",
    "pd.low_saturation_error_rad",
]
NON_NEGATIVE = [
    "push.force_N",
    "push.start_s",
    "contact.dissipation_s_per_m",
    "wbqp.servo_velocity_jump",
    "wbqp.hold_velocity_band",
    "wbqp.landing_jump_per_speed",
    "controller.w_posture_impact",
    "controller.impact_velocity_jump",
    "controller.rest_velocity_band",
]


def _yaml(key: str, value: str) -> str:
    *sections, name = key.split(".")
    text = f"{name}: {value}"
    for section in reversed(sections):
        text = f"{section}: {{{text}}}"
    return text


@pytest.mark.parametrize("key", POSITIVE)
def test_positive_keys(key):
    with pytest.raises(ScenarioError, match=rf"{key} = 0.0 must be > 0"):
        load_scenario(text=_yaml(key, "0"))


@pytest.mark.parametrize("key", NON_NEGATIVE)
def test_non_negative_keys(key):
    with pytest.raises(ScenarioError, match=rf"{key} = -1.0 must be >= 0"):
        load_scenario(text=_yaml(key, "-1"))
    load_scenario(text=_yaml(key, "0"))  # zero is allowed


@pytest.mark.parametrize(
    "key, value",
    [
        ("push.force_N", ".nan"),
        ("duration_s", ".inf"),
        ("wall.angle_deg", "-.inf"),
        ("contact.mu", "nan"),
        ("push.duration_s", "1e999"),
        ("fdqp.k_ref", ".nan"),
        ("lmpc.w_u", ".inf"),
        ("wbqp.com_kp", ".nan"),
        ("planner.max_condition", ".inf"),
        ("controller.w_com", ".nan"),
    ],
)
def test_non_finite_numbers_are_named(key, value):
    with pytest.raises(ScenarioError, match=rf"{key} = -?(nan|inf) must be finite"):
        load_scenario(text=_yaml(key, value))


def test_non_finite_list_items_are_named():
    with pytest.raises(ScenarioError, match=r"push.point_m\[1\] = nan must be finite"):
        load_scenario(text="push: {point_m: [0.0, .nan, 0.2]}")
    # The walk is generic: a Scenario built in Python is checked the same way.
    s = Scenario(push=PushConfig(direction=[1.0, 0.0, math.inf]))
    with pytest.raises(ScenarioError, match=r"push.direction\[2\] = inf must be finite"):
        s.validate()


def test_non_finite_walk_covers_nesting():
    found = non_finite_numbers(Scenario(push=PushConfig(force_N=math.nan, point_m=[0, math.inf])))
    assert [k for k, _ in found] == ["push.force_N", "push.point_m[1]"]
    assert non_finite_numbers(Scenario()) == []


@pytest.mark.parametrize(
    "text, match",
    [
        ("push: {forse_N: 3}", r"unknown scenario key 'push.forse_N'.*force_N"),
        ("walls: {angle_deg: 3}", r"unknown scenario key 'walls'"),
        ("lmpc: {horizon: 3}", r"unknown scenario key 'lmpc.horizon'.*w_p"),
        ("push: {force_N: strong}", r"'push.force_N': expected a number, got 'strong'"),
        ("wall: {enabled: 1}", r"'wall.enabled': expected true/false"),
        ("name: 3", r"'name': expected a string"),
        ("lmpc: {N: 1.5}", r"'lmpc.N': expected an integer"),
        ("push: {direction: 1}", r"'push.direction': expected a list"),
        ("fdqp: {gravity_pair: [lf]}", r"'fdqp.gravity_pair': expected 2 items"),
        ("fdqp: {gravity_pair: [lf, xx]}", r"scenario key 'fdqp': FdqpConfig: balance pair"),
        ("lmpc: {w_p: -1}", r"scenario key 'lmpc': LmpcConfig.w_p = -1.0 must be > 0"),
        ("push: {direction: [1, 0]}", r"push.direction must be 3 finite numbers"),
        ("push: {point_m: [1, 0, 0, 0]}", r"push.point_m must be 3 finite numbers"),
        ("push: {direction: [0, 0, 0]}", r"push.direction = \[0.0, 0.0, 0.0\] is zero"),
        ("push: {direction: [1, x, 0]}", r"'push.direction\[1\]': expected a number"),
        ("duration_s: -1", r"duration_s = -1.0 must be > 0"),
        ("wall: {angle_deg: 50}", r"wall.angle_deg = 50.0 outside \[-45, 45\] deg"),
        ("wall: {angle_deg: -46}", r"wall.angle_deg = -46.0 outside"),
        ("control_period_s: 0.0042", r"control_period_s = 0.0042 is not a multiple"),
        ("mpc_period_s: 0.0155", r"mpc_period_s = 0.0155 is not a multiple"),
        ("plant: {discrete_contact_approximation: fast}", r"'fast' is not one of"),
        ("contact: {friction_pyramid: round}", r"contact.friction_pyramid 'round' is not one"),
        ("controller: {compliant_limbs: [lf, xf]}", r"compliant_limbs: unknown limb 'xf'"),
        ("controller: {compliant_limbs: [lf, lf]}", r"compliant_limbs = \['lf', 'lf'\] names"),
        ("controller: {reach_limbs: [lf, xf]}", r"reach_limbs: unknown limb 'xf'"),
        ("wbqp: {reference_offset_rad: -0.1}", r"WbqpConfig.reference_offset_rad = -0.1 must"),
        ("wbqp: {daqp_miss: wait}", r"WbqpConfig.daqp_miss: unknown 'wait'"),
        ("creep_speed_mps: 0.02", r"creep_speed_mps = 0.02 must be above stop_speed_mps"),
        ("wbqp: {w_reach: -1}", r"WbqpConfig.w_reach = -1.0 must be >= 0"),
        ("wbqp: {reach_kd: 0}", r"WbqpConfig.reach_kd = 0.0 must be > 0"),
        ("wbqp: {reach_min_speed_mps: 0.9}", r"reach_min_speed_mps = 0.9 must be <= reach_speed"),
        ("creep_speed_mps: 0.06\ncreep_time_s: 0", r"creep_time_s = 0.0 must be > 0"),
        (
            "planner: {fdqp_form: vertex}\nfdqp: {capacity: joint}",
            r"fdqp.capacity = 'joint' needs planner.fdqp_form: hrep",
        ),
        ("push: 3", r"push: expected a mapping"),
        ("[1, 2]", r"expected a mapping"),
        ("push: {force_N: [1}", r"not valid YAML"),
    ],
)
def test_bad_scenarios_named(text, match):
    with pytest.raises(ScenarioError, match=match):
        load_scenario(text=text)


def test_limits_are_inclusive():
    s = load_scenario(text="wall: {angle_deg: -45}\npush: {force_N: 0, start_s: 0}")
    assert s.wall.angle_deg == -45.0 and s.push.force_N == 0.0


def test_missing_scenario_file(tmp_path):
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(tmp_path / "nope.yaml")


def test_every_scenario_file_loads():
    from fallctl.app.scenario_files import available_scenarios

    for name, path in available_scenarios().items():
        assert load_scenario(path).name == name


def test_one_controller_registry_behind_every_name_check():
    from fallctl.app.scenario_files import resolve_controllers
    from fallctl.diagrams.controllers import CONTROLLERS, check_controller
    from fallctl.diagrams.wall_fall import MakeFallDiagram

    assert list(CONTROLLERS) == ["pd", "low-pd", "adaptive-qp", "adaptive-mpc"]
    assert resolve_controllers() == list(CONTROLLERS) and check_controller("pd") == "pd"
    listed = r"unknown controller 'mpc'; valid controllers: pd, low-pd, adaptive-qp, adaptive-mpc"
    for call in (
        lambda: check_controller("mpc"),
        lambda: resolve_controllers(["pd", "mpc"]),
        lambda: MakeFallDiagram(Scenario(), "mpc"),
    ):
        with pytest.raises(ScenarioError, match=listed):
            call()


def test_scenario_data_round_trips_through_yaml():
    # Every field but the derived copies is written, and reading it back gives the same
    # scenario, stage settings included.
    import yaml

    from fallctl.config import DERIVED_KEYS, scenario_data

    s = load_scenario(text="push: {force_N: 410.5}\nlmpc: {w_u: 0.002}\nmpc_period_s: 0.03\n")
    data = scenario_data(s)
    assert "T" not in data["lmpc"] and "v_stop" not in data["planner"]
    assert all(k.split(".")[1] not in data[k.split(".")[0]] for k in DERIVED_KEYS)
    assert load_scenario(text=yaml.safe_dump(data)) == s
