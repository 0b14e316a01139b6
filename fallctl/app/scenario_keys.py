"""Dotted scenario keys (``push.direction[1]``): parse, check against the schema, set, write.

A campaign varies scalar number fields of :class:`fallctl.config.Scenario` named as in a
scenario file, dotted, with list items by index. A key is checked with the scenario
loader's own schema checker, so a typo gets the message a scenario file would get
(``unknown scenario key 'push.forse_N'; valid keys here: ...``).
"""

from __future__ import annotations

import copy
import re
import typing

import yaml

from fallctl.config import Scenario, merged, scenario_data
from fallctl.errors import CampaignError, ScenarioError

_KEY = re.compile(r"^([A-Za-z_]\w*)(?:\[(\d+)\])?$")


def parse_key(key: str) -> list[str | int]:
    """``"push.direction[1]"`` -> ``["push", "direction", 1]``; CampaignError if malformed."""
    parts: list[str | int] = []
    for piece in str(key).split("."):
        m = _KEY.match(piece)
        if not m:
            raise CampaignError(f"vary key '{key}': not a dotted scenario field ('{piece}')")
        parts.append(m.group(1))
        if m.group(2) is not None:
            parts.append(int(m.group(2)))
    return parts


def _nest(parts: list[str | int], value: float, base) -> dict:
    """The YAML mapping a scenario file would hold to set ``parts`` to ``value``."""
    head, rest = parts[0], parts[1:]
    current = getattr(base, head, None)  # None: an unknown key, which the schema names
    if rest and isinstance(rest[0], int) and isinstance(current, list):
        items = [float(v) for v in current]
        if rest[0] >= len(items):
            raise ScenarioError(f"'{head}[{rest[0]}]': the list has {len(items)} items")
        items[rest[0]] = value
        return {head: items}
    return {head: _nest(rest, value, current) if rest else value}


def check_key(key: str, base: Scenario) -> list[str | int]:
    """Parse a varied key and check it names a number of the scenario (not a flag or name)."""
    parts = parse_key(key)
    try:
        merged(Scenario(), _nest(parts, 0.0, base))
    except ScenarioError as exc:
        raise CampaignError(f"vary key '{key}': {exc}") from None
    hint = Scenario
    for p in parts:
        if isinstance(p, int):
            (hint,) = typing.get_args(hint)
        else:
            hint = typing.get_type_hints(hint)[p]
    if hint is not float:
        raise CampaignError(f"vary key '{key}': not a number field of the scenario ({hint})")
    return parts


def apply_values(base: Scenario, values: dict[str, float], name: str) -> Scenario:
    """A copy of ``base`` with each dotted key set, renamed ``name``, validated.

    Raises ScenarioError (from :meth:`Scenario.validate`, naming the key) for a sample the
    scenario rules reject, e.g. a wall angle outside [-45, 45] deg.
    """
    scenario = copy.deepcopy(base)
    scenario.name = name
    for key, value in values.items():
        *parents, last = parse_key(key)
        target = scenario
        for p in parents:
            target = target[p] if isinstance(p, int) else getattr(target, p)
        if isinstance(last, int):
            target[last] = float(value)
        else:
            setattr(target, last, float(value))
    scenario.validate()
    return scenario


def scenario_yaml(scenario: Scenario) -> str:
    """The whole scenario as a YAML scenario file, loadable by ``load_scenario``."""
    return yaml.safe_dump(scenario_data(scenario), sort_keys=False, width=88)


__all__ = ["apply_values", "check_key", "parse_key", "scenario_yaml"]
