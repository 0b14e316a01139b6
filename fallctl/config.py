"""Scenario configuration: dataclasses with the paper's values as defaults, loadable from YAML.

Section VI of the paper: HRP-4 pushed on the back with 300 N for 0.15 s toward a wall
inclined 10 degrees; control loop 5 ms; LMPC with N = 15 steps of T = 15 ms. A YAML file
overrides any subset of the fields, for example::

    name: steep_wall
    wall: {angle_deg: 20.0}
    push: {force_N: 450.0}

Unknown keys and wrong types stop with a message naming the dotted key (``push.forse_N``).
"""

import dataclasses
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_load_typed

from fallctl.errors import ScenarioError


@dataclass
class PushConfig:
    """The push that starts the fall.

    A push of ``force_N`` [N] along the world direction
    ``direction`` (normalised), applied for ``duration_s`` [s] from ``start_s`` [s] at
    ``point_m`` [m], a point in the frame of the robot's torso body (default: the middle of
    the back of the torso).
    """

    force_N: float = 300.0
    duration_s: float = 0.15
    start_s: float = 0.1
    direction: list[float] = field(default_factory=lambda: [1.0, 0.0, 0.0])
    point_m: list[float] = field(default_factory=lambda: [-0.1565, 0.0, 0.25])


@dataclass
class WallConfig:
    """A flat wall facing the robot.

    ``distance_m`` [m] is the horizontal distance from the
    robot's initial waist origin to the wall surface at ground level, along ``yaw_deg``
    [deg] (0: in front, +x; 90: to the robot's left). ``angle_deg`` [deg] is the wall's
    inclination from vertical, its top leaning away from the robot, so that the surface
    normal points toward the robot and upward.
    """

    enabled: bool = True
    angle_deg: float = 10.0
    distance_m: float = 0.90
    yaw_deg: float = 0.0
    width_m: float = 2.0
    height_m: float = 2.2
    thickness_m: float = 0.2


@dataclass
class ContactConfig:
    """Contact parameters.

    ``mu`` is the friction coefficient of every robot-environment contact (the scene sets
    both surfaces to it, so Drake's combination returns it). Point contact: the robot's
    geometries have stiffness ``point_stiffness_N_per_m`` [N/m], its palm pads the softer
    ``pad_stiffness_N_per_m`` [N/m] (a padded palm: with a 1 ms step, near-rigid pads turn
    every hand impact into a one-step spike of impulse / time step, whatever the
    controller); the ground and the wall are ``environment_stiffness_N_per_m`` [N/m], stiff
    enough that a contact's combined (series) stiffness is the robot side's.
    ``relaxation_time_s`` [s] is SAP's linear (Kelvin-Voigt) dissipation time constant and
    ``dissipation_s_per_m`` [s/m] the Hunt-Crossley dissipation of the other solvers.
    """

    mu: float = 0.7
    point_stiffness_N_per_m: float = 2.0e5
    pad_stiffness_N_per_m: float = 3.0e4
    environment_stiffness_N_per_m: float = 1.0e8
    relaxation_time_s: float = 0.01
    dissipation_s_per_m: float = 1.0


@dataclass
class PlantConfig:
    """The MultibodyPlant: discrete time step [s] and contact solver."""

    time_step_s: float = 0.001
    discrete_contact_approximation: str = "sap"


@dataclass
class PdConfig:
    """Joint PD gains of the stiff baseline.

    The proportional gain of joint i is
    tau_max_i / ``saturation_error_rad`` (the error at which it saturates) and the
    derivative gain 2 ``damping_ratio`` sqrt(Kp_i H_ii) with H_ii the joint's diagonal
    mass-matrix entry (link + reflected rotor inertia) in the initial pose. H_ii ignores
    the rest of the body, so the whole-body sway over the ankles is far less damped than
    the joint alone: the default ratio 2 keeps that sway's decay under a second.
    ``low_saturation_error_rad``: the ``low-pd`` controller's gains after impact (ref. [7],
    Samy & Kheddar 2015: PD gains dropped at impact to fixed compliant values), the same
    rule with a 10x larger saturation error: K_i = tau_max_i / 1 rad, B_i = 2 zeta
    sqrt(K_i H_ii).
    """

    saturation_error_rad: float = 0.1
    damping_ratio: float = 2.0
    low_saturation_error_rad: float = 1.0


@dataclass
class Scenario:
    """One fall: the scene, the push, the initial pose and the timing.

    ``initial_pose`` names a pose of the robot table. ``duration_s`` [s] is the simulated
    time; ``control_period_s`` [s] the whole-body controller's period (paper: 5 ms);
    ``mpc_period_s`` [s] the planner's period (paper: T = 15 ms); ``rest_speed_mps``
    [m/s] the CoM speed below which the robot is at rest (paper: 1 cm/s).
    """

    name: str = "wall_fall"
    description: str = "The paper's wall fall (section VI): 300 N push for 0.15 s, 10 deg wall."
    initial_pose: str = "pre_impact"
    duration_s: float = 3.0
    control_period_s: float = 0.005
    mpc_period_s: float = 0.015
    rest_speed_mps: float = 0.01
    push: PushConfig = field(default_factory=PushConfig)
    wall: WallConfig = field(default_factory=WallConfig)
    contact: ContactConfig = field(default_factory=ContactConfig)
    plant: PlantConfig = field(default_factory=PlantConfig)
    pd: PdConfig = field(default_factory=PdConfig)

    def validate(self) -> None:
        """Check values that YAML types alone cannot.

        Positive durations and periods, a
        friction coefficient > 0, a unit-able push direction, periods that are multiples
        of the plant step.
        """
        positive = {
            "duration_s": self.duration_s,
            "control_period_s": self.control_period_s,
            "mpc_period_s": self.mpc_period_s,
            "rest_speed_mps": self.rest_speed_mps,
            "plant.time_step_s": self.plant.time_step_s,
            "contact.mu": self.contact.mu,
            "contact.point_stiffness_N_per_m": self.contact.point_stiffness_N_per_m,
            "contact.pad_stiffness_N_per_m": self.contact.pad_stiffness_N_per_m,
            "contact.environment_stiffness_N_per_m": self.contact.environment_stiffness_N_per_m,
            "push.duration_s": self.push.duration_s,
        }
        for key, value in positive.items():
            if not (math.isfinite(value) and value > 0):
                raise ScenarioError(f"scenario '{self.name}': {key} = {value} must be > 0")
        if self.push.force_N < 0 or self.push.start_s < 0:
            raise ScenarioError(
                f"scenario '{self.name}': push.force_N and push.start_s must be >= 0"
            )
        for key, vec in (
            ("push.direction", self.push.direction),
            ("push.point_m", self.push.point_m),
        ):
            if len(vec) != 3 or not all(math.isfinite(v) for v in vec):
                raise ScenarioError(f"scenario '{self.name}': {key} must be 3 finite numbers")
        if math.hypot(*self.push.direction) < 1e-9:
            raise ScenarioError(f"scenario '{self.name}': push.direction is zero")
        if not -45.0 <= self.wall.angle_deg <= 45.0:
            raise ScenarioError(
                f"scenario '{self.name}': wall.angle_deg = "
                f"{self.wall.angle_deg} outside [-45, 45] deg"
            )
        for key, period in (
            ("control_period_s", self.control_period_s),
            ("mpc_period_s", self.mpc_period_s),
        ):
            ratio = period / self.plant.time_step_s
            if abs(ratio - round(ratio)) > 1e-6:
                raise ScenarioError(
                    f"scenario '{self.name}': {key} = {period} is not a "
                    f"multiple of plant.time_step_s = {self.plant.time_step_s}"
                )
        if self.plant.discrete_contact_approximation not in ("sap", "lagged", "similar", "tamsi"):
            raise ScenarioError(
                f"scenario '{self.name}': plant.discrete_contact_approximation "
                f"'{self.plant.discrete_contact_approximation}' is not one of "
                "sap, lagged, similar, tamsi"
            )


def _check_against_schema(schema, data, path: str) -> None:
    """Unknown keys and wrong types, reported with their dotted path."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{path or 'scenario'}: expected a mapping, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(schema)}
    hints = typing.get_type_hints(schema)
    for key, value in data.items():
        where = f"{path}.{key}" if path else str(key)
        if key not in fields:
            raise ScenarioError(
                f"unknown scenario key '{where}'; valid keys here: {', '.join(fields)}"
            )
        _check_type(hints[key], value, where)


def _check_type(hint, value, where: str) -> None:
    origin = typing.get_origin(hint)
    if dataclasses.is_dataclass(hint):
        _check_against_schema(hint, value, where)
    elif origin in (typing.Union, types.UnionType):
        args = typing.get_args(hint)
        if value is None and type(None) in args:
            return
        _check_type(next(a for a in args if a is not type(None)), value, where)
    elif origin is list:
        if not isinstance(value, list):
            raise ScenarioError(f"scenario key '{where}': expected a list, got {value!r}")
        (item,) = typing.get_args(hint)
        for i, v in enumerate(value):
            _check_type(item, v, f"{where}[{i}]")
    elif hint is float:
        if isinstance(value, str):
            # YAML 1.1 reads 1e9 (no dot) as a string; accept what float() reads.
            try:
                float(value)
                return
            except ValueError:
                pass
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            raise ScenarioError(f"scenario key '{where}': expected a number, got {value!r}")
        if isinstance(value, str):
            raise ScenarioError(f"scenario key '{where}': expected a number, got {value!r}")
    elif hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"scenario key '{where}': expected an integer, got {value!r}")
    elif hint is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"scenario key '{where}': expected true/false, got {value!r}")
    elif hint is str:
        if not isinstance(value, str):
            raise ScenarioError(f"scenario key '{where}': expected a string, got {value!r}")


def load_scenario(path: str | Path | None = None, *, text: str | None = None) -> Scenario:
    """The default scenario, overridden by a YAML file and then a YAML string."""
    scenario = Scenario()
    sources = []
    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise ScenarioError(f"scenario file '{path}' does not exist")
        sources.append((str(path), path.read_text()))
    if text is not None:
        sources.append(("<text>", text))
    for origin, content in sources:
        if not content.strip():
            continue
        try:
            data = yaml.safe_load(content) or {}
        except yaml.YAMLError as exc:
            raise ScenarioError(f"{origin}: not valid YAML: {exc}") from exc
        try:
            _check_against_schema(Scenario, data, "")
        except ScenarioError as exc:
            raise ScenarioError(f"{origin}: {exc}") from None
        scenario = yaml_load_typed(schema=Scenario, data=content, defaults=scenario)
    scenario.validate()
    return scenario
