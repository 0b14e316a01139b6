"""fallctl: post-impact adaptive compliance for humanoid falls, on Drake.

Samy, Caron, Bouyarmane, Kheddar, "Post-Impact Adaptive Compliance for Humanoid Falls
Using Predictive Control of a Reduced Model", Humanoids 2017. The flat API below is
imported lazily, so that ``import fallctl`` stays cheap.
"""

import importlib

__version__ = "0.1.0"

_API = {
    "ControllerConfig": "fallctl.systems.wbc",
    "DynamicsSnapshot": "fallctl.dynamics",
    "FallctlError": "fallctl.errors",
    "FdqpConfig": "fallctl.fdqp",
    "ForceDistributionQP": "fallctl.fdqp",
    "LimbMpcSet": "fallctl.lmpc_multi",
    "LmpcConfig": "fallctl.lmpc",
    "PlannerConfig": "fallctl.planner",
    "PlantDynamics": "fallctl.dynamics",
    "ROBOT": "fallctl.robot",
    "ReducedModelPlanner": "fallctl.planner",
    "Scenario": "fallctl.config",
    "WbqpConfig": "fallctl.wbqp",
    "WholeBodyQP": "fallctl.wbqp",
    "compute_metrics": "fallctl.metrics",
    "inspect_fall": "fallctl.inspection",
    "limb_force_map": "fallctl.force_map",
    "limb_polytope": "fallctl.polytope",
    "load_scenario": "fallctl.config",
    "recombine": "fallctl.recombine",
    "run_comparison": "fallctl.compare",
    "run_fall": "fallctl.simulate",
}

__all__ = sorted(_API)


def __getattr__(name: str):
    if name in _API:
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'fallctl' has no attribute '{name}'")
