"""A campaign spec: a base scenario, the controllers, and the distributions of varied keys.

Loaded from YAML into :class:`CampaignSpec`, every key checked before anything runs::

    name: wall_mc
    base: wall_fall                 # a scenario name (scenarios/) or a YAML file
    controllers: [pd, adaptive-mpc]
    samples: 200
    seed: 1
    sampler: random                 # or sobol / latin
    duration_s: 3.0
    vary:                           # scalar scenario fields, dotted; list items by index
      push.force_N: {uniform: [150, 450]}
      push.direction[1]: {uniform: [-0.27, 0.27]}
      contact.mu: {normal: [0.7, 0.1], min: 0.3}
    variants:                       # optional: each controller once per variant, the
      paper: {}                     # column <controller>@<variant> (fallctl.app.variants)
      L: {planner.angular_momentum: true}

Errors name the key at fault (``vary.push.forse_N``, ``samples``); a varied key is
checked against :class:`fallctl.config.Scenario` with the scenario loader's own schema
checker, so it gets the same message as a typo in a scenario file.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from fallctl.app.scenario_files import resolve_controllers, resolve_scenarios
from fallctl.app.scenario_keys import check_key
from fallctl.app.variants import arm_labels, parse_variants
from fallctl.config import Scenario, load_scenario, typed_value
from fallctl.errors import CampaignError, ModelError, ScenarioError

SAMPLERS = ("random", "sobol", "latin")
KINDS = ("uniform", "normal", "loguniform")


@dataclass(frozen=True)
class Distribution:
    """One varied key's distribution.

    ``uniform: [low, high]`` and ``loguniform: [low, high]`` (0 < low) draw in
    [low, high]; ``normal: [mu, sigma]`` with optional ``min`` / ``max`` is the normal
    *truncated* to [min, max] (mapped through the truncated inverse CDF, so no mass piles up
    on a bound as clipping would). Values are in the unit of the scenario field.
    """

    kind: str
    a: float
    b: float
    min: float | None = None
    max: float | None = None

    @property
    def bounds(self) -> tuple[float, float]:
        """[low, high] every draw lies in (infinite for an unbounded normal side)."""
        if self.kind == "normal":
            lo = -float("inf") if self.min is None else self.min
            return lo, float("inf") if self.max is None else self.max
        return self.a, self.b


@dataclass(frozen=True)
class CampaignSpec:
    """A Monte Carlo campaign: every controller on every sample (paired comparison).

    ``duration_s`` [s] is the simulated time of each run (None: the base scenario's);
    ``max_torque_ratio`` [1] the peak |tau_cmd| / tau_max a successful run stays within;
    ``worst_cases`` the number of worst (sample, controller) runs the report lists, each
    with a replayable scenario file; ``variants`` named scenario overrides
    (:mod:`fallctl.app.variants`), each crossed with every controller; ``robot`` the robot
    of every run (a name of ``models/`` or a robot file; None: the base scenario's), whose
    robot file's scene defaults (wall distance, push point) apply where the base does not
    set them.
    """

    name: str
    base: str
    controllers: tuple[str, ...]
    samples: int
    seed: int = 0
    sampler: str = "random"
    duration_s: float | None = None
    vary: dict[str, Distribution] = field(default_factory=dict)
    max_torque_ratio: float = 1.0
    worst_cases: int = 10
    variants: dict[str, dict] = field(default_factory=dict)
    robot: str | None = None

    def base_scenario(self) -> Scenario:
        """The base scenario, loaded (a name of ``scenarios/`` or a file path) on ``robot``."""
        ((_, path),) = resolve_scenarios([self.base])
        return load_scenario(path, robot=self.robot)

    def as_dict(self) -> dict:
        """Plain data (YAML / JSON), loadable again by :func:`parse_campaign_spec`."""
        data = dataclasses.asdict(self)
        data["controllers"] = list(self.controllers)
        data["vary"] = {k: _dist_dict(d) for k, d in self.vary.items()}
        data["variants"] = {k: dict(v) for k, v in self.variants.items()}
        return data

    @property
    def arms(self) -> list[str]:
        """The results columns: controllers, or ``<controller>@<variant>`` per variant."""
        return arm_labels(self.controllers, self.variants)


def _dist_dict(d: Distribution) -> dict:
    out = {d.kind: [d.a, d.b]}
    out.update({k: v for k, v in (("min", d.min), ("max", d.max)) if v is not None})
    return out


def parse_distribution(key: str, data) -> Distribution:
    """``{uniform: [lo, hi]}``, ``{loguniform: [lo, hi]}`` or ``{normal: [mu, sigma], min, max}``.

    Raises CampaignError naming ``vary.<key>`` for an unknown kind, low > high, a
    loguniform low <= 0, sigma <= 0, or min > max.
    """
    where = f"vary.{key}"
    if not isinstance(data, dict):
        raise CampaignError(f"{where}: expected a mapping like {{uniform: [low, high]}}")
    kinds = [k for k in data if k in KINDS]
    extra = [k for k in data if k not in KINDS + ("min", "max")]
    if len(kinds) != 1 or extra:
        raise CampaignError(
            f"{where}: expected exactly one of {', '.join(KINDS)} (and, for normal, "
            f"min / max), got {', '.join(map(str, data))}"
        )
    kind = kinds[0]
    params = data[kind]
    typed_value(list[float], params, f"{where}.{kind}")
    if len(params) != 2:
        raise CampaignError(f"{where}.{kind}: expected 2 numbers, got {params!r}")
    a, b = (float(v) for v in params)
    bounds = {}
    for side in ("min", "max"):
        if side in data:
            if kind != "normal":
                raise CampaignError(f"{where}.{side}: only a normal takes min / max")
            typed_value(float, data[side], f"{where}.{side}")
            bounds[side] = float(data[side])
    if kind in ("uniform", "loguniform") and not a <= b:
        raise CampaignError(f"{where}.{kind}: low = {a} > high = {b}")
    if kind == "loguniform" and a <= 0:
        raise CampaignError(f"{where}.loguniform: low = {a} must be > 0")
    if kind == "normal" and not b > 0:
        raise CampaignError(f"{where}.normal: sigma = {b} must be > 0")
    if bounds.get("min", -float("inf")) >= bounds.get("max", float("inf")):
        raise CampaignError(f"{where}: min = {bounds['min']} >= max = {bounds['max']}")
    return Distribution(kind, a, b, bounds.get("min"), bounds.get("max"))


_TOP = {
    "name": str,
    "base": str,
    "controllers": list[str],
    "samples": int,
    "seed": int,
    "sampler": str,
    "duration_s": float | None,
    "max_torque_ratio": float,
    "worst_cases": int,
    "robot": str | None,
}


def _check_top(data, origin: str, samples: int | None) -> None:
    """Unknown, missing and mistyped top-level keys."""
    if not isinstance(data, dict):
        raise CampaignError(f"{origin}: expected a mapping, got {type(data).__name__}")
    for key in data:
        if key not in _TOP and key not in ("vary", "variants"):
            raise CampaignError(
                f"{origin}: unknown campaign key '{key}'; valid keys: {', '.join(_TOP)}, "
                "vary, variants"
            )
    for key in ("name", "base", "controllers", "samples"):
        if key not in data and not (key == "samples" and samples is not None):
            raise CampaignError(f"{origin}: missing campaign key '{key}'")
    try:
        for key, hint in _TOP.items():
            if key in data:
                typed_value(hint, data[key], key)
    except ScenarioError as exc:
        message = str(exc).replace("scenario key", "campaign key")
        raise CampaignError(f"{origin}: {message}") from None


def _check_values(fields: dict, origin: str) -> None:
    """Values the types alone do not rule out."""
    if fields["samples"] <= 0:
        raise CampaignError(f"{origin}: samples = {fields['samples']} must be > 0")
    if fields.get("sampler", "random") not in SAMPLERS:
        raise CampaignError(
            f"{origin}: sampler '{fields['sampler']}' is not one of {', '.join(SAMPLERS)}"
        )
    if fields.get("duration_s") is not None and not fields["duration_s"] > 0:
        raise CampaignError(f"{origin}: duration_s = {fields['duration_s']} must be > 0")
    if fields.get("worst_cases", 0) < 0:
        raise CampaignError(f"{origin}: worst_cases = {fields['worst_cases']} must be >= 0")


def parse_campaign_spec(data, origin: str = "<spec>", samples: int | None = None) -> CampaignSpec:
    """A :class:`CampaignSpec` from YAML data, every key and value checked.

    ``samples`` overrides the spec's (``--samples``). Raises CampaignError naming the key.
    """
    _check_top(data, origin, samples)
    fields = {k: v for k, v in data.items() if k not in ("vary", "variants")}
    if samples is not None:
        fields["samples"] = samples
    _check_values(fields, origin)
    try:
        fields["controllers"] = tuple(resolve_controllers(fields["controllers"] or None))
        spec = CampaignSpec(**fields)
        base = spec.base_scenario()
    except (ScenarioError, ModelError) as exc:
        raise CampaignError(f"{origin}: {exc}") from None
    vary = data.get("vary") or {}
    if not isinstance(vary, dict):
        raise CampaignError(f"{origin}: vary: expected a mapping of dotted keys")
    parsed = {}
    for key, dist in vary.items():
        check_key(key, base)
        parsed[key] = parse_distribution(key, dist)
    variants = parse_variants(data.get("variants"), base, f"{origin}: variants")
    return dataclasses.replace(spec, vary=parsed, variants=variants)


def load_campaign_spec(
    path: str | Path | None = None, *, text: str | None = None, samples: int | None = None
) -> CampaignSpec:
    """Load a campaign spec from a YAML file (or a YAML string); see the module docstring."""
    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise CampaignError(f"campaign spec '{path}' does not exist")
        text, origin = path.read_text(), str(path)
    else:
        origin = "<text>"
    try:
        data = yaml.safe_load(text or "")
    except yaml.YAMLError as exc:
        raise CampaignError(f"{origin}: not valid YAML: {exc}") from None
    return parse_campaign_spec(data, origin, samples)


__all__ = [
    "KINDS",
    "SAMPLERS",
    "CampaignSpec",
    "Distribution",
    "load_campaign_spec",
    "parse_campaign_spec",
    "parse_distribution",
]
