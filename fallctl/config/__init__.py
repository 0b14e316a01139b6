"""Scenario configuration: dataclasses with the paper's values as defaults, loadable from YAML.

Section VI of the paper: HRP-4 pushed on the back with 300 N for 0.15 s toward a wall
inclined 10 degrees; control loop 5 ms; LMPC with N = 15 steps of T = 15 ms. A YAML file
overrides any subset of the fields, every stage's settings included, for example::

    name: steep_wall
    wall: {angle_deg: 20.0}
    push: {force_N: 450.0}
    lmpc: {w_u: 1.0e-3}
    fdqp: {solver: clarabel}

Unknown keys and wrong types stop with a message naming the dotted key (``push.forse_N``);
:meth:`Scenario.validate` rejects values that cannot be simulated, NaN and infinities in
any number included.
"""

from fallctl.config.loading import load_scenario, merged, scenario_data, typed_value
from fallctl.config.rules import DERIVED_KEYS
from fallctl.config.scenario import (
    ContactConfig,
    PdConfig,
    PlantConfig,
    PushConfig,
    Scenario,
    WallConfig,
)

__all__ = [
    "DERIVED_KEYS",
    "ContactConfig",
    "PdConfig",
    "PlantConfig",
    "PushConfig",
    "Scenario",
    "WallConfig",
    "load_scenario",
    "merged",
    "scenario_data",
    "typed_value",
]
