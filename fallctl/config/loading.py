"""Loading a :class:`~fallctl.config.Scenario` from YAML: typed, keyed merges of partial overrides.

Drake's ``yaml_load_typed`` cannot set the stage configs: it assigns fields one by one,
which a frozen dataclass (``FdqpConfig``, ``LmpcConfig``, ...) refuses
(``FrozenInstanceError``), and it rejects tuple fields (``FdqpConfig.gravity_pair``).
The merge here checks each key against the dataclass's type hints, converts the value
(YAML lists to tuples, integers to floats) and builds every dataclass anew with
``dataclasses.replace``, so that a frozen config's ``__post_init__`` checks run on the
merged values and their error is reported under the section's key.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from pathlib import Path

import yaml

from fallctl.config.rules import DERIVED_KEYS
from fallctl.config.scenario import Scenario
from fallctl.errors import ScenarioError

__all__ = ["load_scenario", "merged"]


def _number(value, where: str) -> float:
    # PyYAML (YAML 1.1) reads 1e9 (no dot) as a string: accept what float() reads.
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            pass
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"scenario key '{where}': expected a number, got {value!r}")
    return float(value)


def _integer(value, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(f"scenario key '{where}': expected an integer, got {value!r}")
    return value


def _boolean(value, where: str) -> bool:
    if not isinstance(value, bool):
        raise ScenarioError(f"scenario key '{where}': expected true/false, got {value!r}")
    return value


def _string(value, where: str) -> str:
    if not isinstance(value, str):
        raise ScenarioError(f"scenario key '{where}': expected a string, got {value!r}")
    return value


_SCALARS = {float: _number, int: _integer, bool: _boolean, str: _string}


def _sequence(hint, value, where: str):
    """A YAML list as the hint's list or tuple, each item typed."""
    if not isinstance(value, list):
        raise ScenarioError(f"scenario key '{where}': expected a list, got {value!r}")
    args = typing.get_args(hint)
    if typing.get_origin(hint) is list or (len(args) == 2 and args[1] is Ellipsis):
        items = [_typed(args[0], v, f"{where}[{i}]", None) for i, v in enumerate(value)]
    elif len(value) != len(args):
        raise ScenarioError(f"scenario key '{where}': expected {len(args)} items, got {value!r}")
    else:
        items = [
            _typed(a, v, f"{where}[{i}]", None)
            for i, (a, v) in enumerate(zip(args, value, strict=True))
        ]
    return items if typing.get_origin(hint) is list else tuple(items)


def _typed(hint, value, where: str, current):
    """``value`` read from YAML as type ``hint``; ``current`` is the value it overrides."""
    origin = typing.get_origin(hint)
    if dataclasses.is_dataclass(hint):
        return merged(current if current is not None else hint(), value, where)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(hint)
        if value is None and type(None) in args:
            return None
        return _typed(next(a for a in args if a is not type(None)), value, where, current)
    if origin in (list, tuple):
        return _sequence(hint, value, where)
    if hint in _SCALARS:
        return _SCALARS[hint](value, where)
    raise ScenarioError(f"scenario key '{where}': type {hint} cannot be read from YAML")


def scenario_data(scenario: Scenario) -> dict:
    """The scenario as plain YAML data that :func:`load_scenario` reads back to it.

    Every field but the derived copies of ``DERIVED_KEYS`` (loading refuses them), tuples
    as lists.
    """

    def plain(value, where: str):
        if dataclasses.is_dataclass(value):
            return {
                f.name: plain(getattr(value, f.name), f"{where}{f.name}")
                for f in dataclasses.fields(value)
                if f"{where}{f.name}" not in DERIVED_KEYS
            }
        if isinstance(value, (list, tuple)):
            return [plain(v, where) for v in value]
        return value

    return {
        f.name: plain(getattr(scenario, f.name), f"{f.name}.")
        if dataclasses.is_dataclass(getattr(scenario, f.name))
        else getattr(scenario, f.name)
        for f in dataclasses.fields(scenario)
    }


def typed_value(hint, value, where: str):
    """``value`` read from YAML as type ``hint`` (ScenarioError naming ``where`` if not)."""
    return _typed(hint, value, where, None)


def merged(current, data, where: str = ""):
    """A copy of dataclass ``current`` with the YAML mapping ``data`` applied, typed.

    Raises ScenarioError for a non-mapping, an unknown key (listing the valid ones), a
    derived key (naming its source), a wrong type, or a value the dataclass refuses.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"{where or 'scenario'}: expected a mapping, got {type(data).__name__}")
    hints = typing.get_type_hints(type(current))
    names = [f.name for f in dataclasses.fields(current)]
    changes = {}
    for key, value in data.items():
        path = f"{where}.{key}" if where else str(key)
        if key not in names:
            raise ScenarioError(
                f"unknown scenario key '{path}'; valid keys here: {', '.join(names)}"
            )
        if path in DERIVED_KEYS:
            raise ScenarioError(
                f"scenario key '{path}' is derived from '{DERIVED_KEYS[path]}': set that instead"
            )
        changes[key] = _typed(hints[key], value, path, getattr(current, key))
    try:
        return dataclasses.replace(current, **changes)
    except ScenarioError as exc:
        raise ScenarioError(f"scenario key '{where}': {exc}") from None


def _sources(path, text) -> list[tuple[str, str]]:
    sources = []
    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise ScenarioError(f"scenario file '{path}' does not exist")
        sources.append((str(path), path.read_text()))
    if text is not None:
        sources.append(("<text>", text))
    return sources


def load_scenario(
    path: str | Path | None = None, *, text: str | None = None, robot: str | None = None
) -> Scenario:
    """The default scenario, overridden by a YAML file, a YAML string, then ``robot``.

    The robot's scene defaults (wall distance, push point) fill the keys no source set;
    the result is validated.
    """
    scenario = Scenario()
    set_keys: set[str] = set()
    for origin, content in _sources(path, text):
        if not content.strip():
            continue
        try:
            data = yaml.safe_load(content)
        except yaml.YAMLError as exc:
            raise ScenarioError(f"{origin}: not valid YAML: {exc}") from exc
        try:
            scenario = merged(scenario, {} if data is None else data)
        except ScenarioError as exc:
            raise ScenarioError(f"{origin}: {exc}") from None
        if isinstance(data, dict):
            set_keys |= {f"{k}.{s}" for k, v in data.items() if isinstance(v, dict) for s in v}
    if robot:
        scenario = dataclasses.replace(scenario, robot=str(robot))
    scenario = _with_robot_scene(scenario, set_keys)
    scenario.validate()
    return scenario


def _with_robot_scene(scenario: Scenario, set_keys: set[str]) -> Scenario:
    """The wall distance and push point the scenario left unset, from its robot file."""
    from fallctl.errors import FallctlError
    from fallctl.model.robot_file import load_robot

    try:
        robot = load_robot(scenario.robot or None)
    except FallctlError as exc:
        raise ScenarioError(f"scenario '{scenario.name}': robot: {exc}") from None
    wall, push = scenario.wall, scenario.push
    if "wall.distance_m" not in set_keys and robot.wall_distance_m is not None:
        wall = dataclasses.replace(wall, distance_m=robot.wall_distance_m)
    if "push.point_m" not in set_keys and robot.push_point_m is not None:
        push = dataclasses.replace(push, point_m=list(robot.push_point_m))
    return dataclasses.replace(scenario, wall=wall, push=push)
