"""Variants: named scenario overrides crossed with the controllers, in compare and campaigns.

A variant is a name and a mapping of dotted scenario keys to values, as a scenario file
would set them (``{planner.angular_momentum: true}``). With variants, every controller
runs once per variant (there is no unmodified arm: a variant ``{}`` is one) and its
results column is labelled ``<controller>@<variant>``: the column every table, paired
comparison and plot already groups by, so that ``adaptive-mpc@paper`` and
``adaptive-mpc@L`` compare like two controllers on the same falls. Rows carry the
variant's name in a ``variant`` column too. Keys and values are checked with the scenario
loader's own schema checker: an error names the variant and the key.
"""

from __future__ import annotations

import yaml

from fallctl.config import Scenario, merged
from fallctl.errors import CampaignError, ScenarioError

SEPARATOR = "@"

__all__ = [
    "SEPARATOR",
    "apply_variant",
    "arm_labels",
    "nested_overrides",
    "parse_variant_args",
    "parse_variants",
    "split_label",
]


def nested_overrides(overrides: dict) -> dict:
    """``{"planner.angular_momentum": True}`` -> ``{"planner": {"angular_momentum": True}}``."""
    out: dict = {}
    for key, value in overrides.items():
        *parents, last = str(key).split(".")
        target = out
        for p in parents:
            target = target.setdefault(p, {})
        target[last] = value
    return out


def apply_variant(scenario: Scenario, overrides: dict, where: str = "variant") -> Scenario:
    """``scenario`` with the variant's dotted overrides set and validated.

    Raises
    ------
    ScenarioError
        An unknown key, a wrong type or a value the scenario refuses, named.
    """
    if not overrides:
        return scenario
    try:
        result = merged(scenario, nested_overrides(overrides))
        result.validate()
    except ScenarioError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    return result


def parse_variants(data, base: Scenario, where: str = "variants") -> dict[str, dict]:
    """Validated ``{name: {dotted key: value}}`` from YAML data.

    Raises CampaignError naming ``variants.<name>`` and the key at fault.
    """
    if data is None or data == {}:
        return {}
    if not isinstance(data, dict):
        raise CampaignError(f"{where}: expected a mapping of names to {{dotted.key: value}}")
    out = {}
    for name, overrides in data.items():
        label = f"{where}.{name}"
        if not isinstance(name, str) or not name or SEPARATOR in name or "/" in name:
            raise CampaignError(f"{label}: a variant's name is a non-empty word without @ or /")
        overrides = {} if overrides is None else overrides
        if not isinstance(overrides, dict):
            raise CampaignError(f"{label}: expected a mapping of dotted scenario keys to values")
        try:
            apply_variant(base, overrides, label)
        except ScenarioError as exc:
            raise CampaignError(str(exc)) from None
        out[name] = dict(overrides)
    return out


def parse_variant_args(items: list[str] | None, base: Scenario) -> dict[str, dict]:
    """``NAME=YAML`` command-line items (``L={planner.angular_momentum: true}``) as variants.

    Raises CampaignError naming the item.
    """
    if not items:
        return {}
    data = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep:
            raise CampaignError(f"--variants '{item}': expected NAME=YAML, e.g. L={{a.b: 1}}")
        try:
            data[name] = yaml.safe_load(text) if text.strip() else {}
        except yaml.YAMLError as exc:
            raise CampaignError(f"--variants '{item}': not valid YAML: {exc}") from None
    return parse_variants(data, base, "--variants")


def arm_labels(controllers, variants: dict) -> list[str]:
    """The results columns: the controllers, or ``<controller>@<variant>`` for each variant."""
    if not variants:
        return list(controllers)
    return [f"{c}{SEPARATOR}{v}" for c in controllers for v in variants]


def split_label(label: str) -> tuple[str, str]:
    """``"adaptive-mpc@L"`` -> ``("adaptive-mpc", "L")``; a plain controller -> (it, "")."""
    controller, _, variant = label.partition(SEPARATOR)
    return controller, variant
