"""The rules :meth:`Scenario.validate` applies, one function each, every message naming its key.

YAML types alone let through values that would fail mid-run or silently do nothing: a
``push: {force_N: .nan}`` used to start the simulation and stop it at the first push step.
Each rule below raises :class:`~fallctl.errors.ScenarioError` with the scenario's name
and the dotted key at fault.
"""

from __future__ import annotations

import dataclasses
import math

from fallctl.errors import ScenarioError
from fallctl.maths.polytope.friction import PYRAMIDS
from fallctl.model.spec import LIMB_NAMES

# Stage-config fields that the Scenario fills in from its one source of each value
# (dotted key of the copy -> dotted key of the source). Setting a copy is an error.
DERIVED_KEYS = {
    "lmpc.T": "mpc_period_s",
    "wbqp.servo_dt": "plant.time_step_s",
    "wbqp.control_dt": "control_period_s",
    "planner.v_stop": "stop_speed_mps",
    "planner.v_creep": "creep_speed_mps",
    "planner.creep_time_s": "creep_time_s",
    "planner.fdqp": "fdqp",
    "planner.lmpc": "lmpc",
    "controller.v_stop": "stop_speed_mps",
    "controller.v_creep": "creep_speed_mps",
    "controller.creep_time_s": "creep_time_s",
    "controller.wbqp": "wbqp",
    "controller.angular_momentum": "planner.angular_momentum",
}

# Keys whose value must be > 0 (durations [s], periods [s], speeds [m/s], stiffnesses
# [N/m], the friction coefficient, the wall's size [m], the PD rules' errors [rad], the
# CoM task's slide factor).
POSITIVE_KEYS = (
    "duration_s",
    "control_period_s",
    "mpc_period_s",
    "rest_speed_mps",
    "stop_speed_mps",
    "creep_time_s",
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
    "controller.com_slide_factor",
)
# Keys whose value must be >= 0 (None: not set).
NON_NEGATIVE_KEYS = (
    "push.force_N",
    "push.start_s",
    "contact.dissipation_s_per_m",
    "wbqp.servo_velocity_jump",
    "wbqp.hold_velocity_band",
    "wbqp.landing_jump_per_speed",
    "controller.w_posture_impact",
    "controller.impact_velocity_jump",
    "controller.rest_velocity_band",
    "controller.aim_time_s",
    "controller.aim_max_rad",
)
VECTOR_KEYS = ("push.direction", "push.point_m")
PERIOD_KEYS = ("control_period_s", "mpc_period_s")
CONTACT_APPROXIMATIONS = ("sap", "lagged", "similar", "tamsi")
MAX_WALL_ANGLE_DEG = 45.0


def value_at(obj, key: str):
    """The value of dotted ``key`` (``push.force_N``) in a nested dataclass."""
    for part in key.split("."):
        obj = getattr(obj, part)
    return obj


def non_finite_numbers(value, where: str = "") -> list[tuple[str, float]]:
    """(dotted key, value) of every NaN or infinite float in a dataclass tree.

    Walks dataclass fields, lists and tuples generically, so that a field added to any
    config is covered without a rule of its own; list items are keyed ``key[i]``.
    """
    if dataclasses.is_dataclass(value):
        found = []
        for f in dataclasses.fields(value):
            key = f"{where}.{f.name}" if where else f.name
            found += non_finite_numbers(getattr(value, f.name), key)
        return found
    if isinstance(value, (list, tuple)):
        return [hit for i, v in enumerate(value) for hit in non_finite_numbers(v, f"{where}[{i}]")]
    if isinstance(value, float) and not math.isfinite(value):
        return [(where, value)]
    return []


def _fail(scenario, message: str) -> None:
    raise ScenarioError(f"scenario '{scenario.name}': {message}")


def check_finite(scenario) -> None:
    """Every number of the scenario, at any depth, is finite."""
    bad = non_finite_numbers(scenario)
    if bad:
        _fail(scenario, ", ".join(f"{k} = {v}" for k, v in bad) + " must be finite")


def check_signs(scenario) -> None:
    """The keys of POSITIVE_KEYS are > 0, those of NON_NEGATIVE_KEYS >= 0."""
    for key in POSITIVE_KEYS:
        if not value_at(scenario, key) > 0:
            _fail(scenario, f"{key} = {value_at(scenario, key)} must be > 0")
    for key in NON_NEGATIVE_KEYS:
        value = value_at(scenario, key)
        if value is not None and not value >= 0:
            _fail(scenario, f"{key} = {value} must be >= 0")


def check_creep(scenario) -> None:
    """``creep_speed_mps`` is None or above ``stop_speed_mps`` (below it the rule is idle)."""
    v_creep = scenario.creep_speed_mps
    if v_creep is not None and not v_creep > scenario.stop_speed_mps:
        _fail(
            scenario,
            f"creep_speed_mps = {v_creep} must be above stop_speed_mps = "
            f"{scenario.stop_speed_mps} [m/s] (or null: no creep rule)",
        )


def check_push_vectors(scenario) -> None:
    """The push's direction and point are 3 numbers, the direction not zero."""
    for key in VECTOR_KEYS:
        if len(value_at(scenario, key)) != 3:
            _fail(scenario, f"{key} must be 3 finite numbers, got {value_at(scenario, key)}")
    if math.hypot(*scenario.push.direction) < 1e-9:
        _fail(scenario, f"push.direction = {scenario.push.direction} is zero")


def check_wall(scenario) -> None:
    """The wall's inclination from vertical is within +-45 deg."""
    if abs(scenario.wall.angle_deg) > MAX_WALL_ANGLE_DEG:
        _fail(
            scenario,
            f"wall.angle_deg = {scenario.wall.angle_deg} outside "
            f"[-{MAX_WALL_ANGLE_DEG:g}, {MAX_WALL_ANGLE_DEG:g}] deg",
        )


def check_periods(scenario) -> None:
    """The control and planning periods are whole numbers of plant steps."""
    step = scenario.plant.time_step_s
    for key in PERIOD_KEYS:
        ratio = value_at(scenario, key) / step
        if abs(ratio - round(ratio)) > 1e-6:
            _fail(
                scenario,
                f"{key} = {value_at(scenario, key)} is not a multiple of "
                f"plant.time_step_s = {step}",
            )


def check_plant(scenario) -> None:
    """The discrete contact solver is one MultibodyPlant knows."""
    approximation = scenario.plant.discrete_contact_approximation
    if approximation not in CONTACT_APPROXIMATIONS:
        _fail(
            scenario,
            f"plant.discrete_contact_approximation '{approximation}' is not one of "
            + ", ".join(CONTACT_APPROXIMATIONS),
        )


def check_friction_pyramid(scenario) -> None:
    """The planner's and the QP's friction pyramid is one fallctl knows."""
    pyramid = scenario.contact.friction_pyramid
    if pyramid not in PYRAMIDS:
        _fail(
            scenario,
            f"contact.friction_pyramid '{pyramid}' is not one of " + ", ".join(PYRAMIDS),
        )


def check_derived_untouched(scenario) -> None:
    """No derived copy (DERIVED_KEYS) differs from its default: it would not be read."""
    for key, source in DERIVED_KEYS.items():
        section, name = key.split(".")
        default = getattr(type(getattr(scenario, section))(), name)
        if getattr(getattr(scenario, section), name) != default:
            _fail(scenario, f"{key} is derived from {source}: set {source} instead")


def check_compliant_limbs(scenario) -> None:
    """``controller.compliant_limbs`` and ``controller.reach_limbs`` name limbs, each once."""
    for key in ("compliant_limbs", "reach_limbs"):
        limbs = getattr(scenario.controller, key)
        for limb in limbs:
            if limb not in LIMB_NAMES:
                _fail(
                    scenario,
                    f"controller.{key}: unknown limb {limb!r} (one of "
                    + ", ".join(LIMB_NAMES)
                    + ")",
                )
        if len(set(limbs)) != len(limbs):
            _fail(scenario, f"controller.{key} = {list(limbs)} names a limb twice")


def check_fdqp_capacity(scenario) -> None:
    """``fdqp.capacity: joint`` is an H-form program (the vertex form splits as eq. 24)."""
    if scenario.fdqp.capacity == "joint" and scenario.planner.fdqp_form != "hrep":
        _fail(
            scenario,
            "fdqp.capacity = 'joint' needs planner.fdqp_form: hrep (the vertex form "
            "splits each polytope's weights as eq. 24 does)",
        )


RULES = (
    check_finite,
    check_signs,
    check_push_vectors,
    check_wall,
    check_periods,
    check_creep,
    check_plant,
    check_friction_pyramid,
    check_derived_untouched,
    check_compliant_limbs,
    check_fdqp_capacity,
)


def check_scenario(scenario) -> None:
    """Apply every rule of RULES, in order (finite numbers first)."""
    for rule in RULES:
        rule(scenario)
