"""fallctl: post-impact adaptive compliance for humanoid falls, on Drake.

Samy, Caron, Bouyarmane, Kheddar, "Post-Impact Adaptive Compliance for Humanoid Falls
Using Predictive Control of a Reduced Model", Humanoids 2017. The flat API below is
imported lazily, so that ``import fallctl`` stays cheap.
"""

import importlib

__version__ = "0.1.0"

_API = {
    "ControllerConfig": "fallctl.maths.controller",
    "DynamicsSnapshot": "fallctl.maths.snapshot",
    "FallctlError": "fallctl.errors",
    "FdqpConfig": "fallctl.maths.fdqp.distribution",
    "ForceDistributionQP": "fallctl.maths.fdqp.distribution",
    "LimbMpcSet": "fallctl.maths.lmpc.multi",
    "LmpcConfig": "fallctl.maths.lmpc.limb",
    "PlannerConfig": "fallctl.maths.planner",
    "PlantDynamics": "fallctl.plant.dynamics",
    "RobotDescription": "fallctl.model.description",
    "ROBOT": "fallctl.model.hrp4_class",
    "ReducedModelPlanner": "fallctl.maths.planner",
    "Scenario": "fallctl.config",
    "WbqpConfig": "fallctl.maths.wbqp.qp",
    "WholeBodyQP": "fallctl.maths.wbqp.qp",
    "compute_metrics": "fallctl.app.metrics",
    "inspect_fall": "fallctl.app.inspection",
    "limb_force_map": "fallctl.maths.polytope.force_map",
    "limb_polytope": "fallctl.maths.polytope.limb",
    "load_scenario": "fallctl.config",
    "recombine": "fallctl.maths.lmpc.recombine",
    "run_campaign": "fallctl.app.campaign",
    "load_robot": "fallctl.model.robot_file",
    "run_comparison": "fallctl.app.compare",
    "run_fall": "fallctl.app.simulate",
}

__all__ = sorted(_API)


def __getattr__(name: str):
    if name in _API:
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'fallctl' has no attribute '{name}'")
