"""Recorded states of the paper's wall fall, shared by the planner and WBQP benchmarks.

``record(path)`` simulates the fall under adaptive-mpc and saves the whole-body snapshot at
every MPC period from the launch of the planner to its stop, and the inputs of every
whole-body QP tick.
"""

import copy
import pickle
from pathlib import Path

from fallctl.config import load_scenario
from fallctl.diagrams.stepping import impact_launched, simulate_fall
from fallctl.diagrams.wall_fall import MakeFallDiagram
from fallctl.systems.planner_stages import LmpcSystem

CACHE = Path(__file__).resolve().parent / ".recorded_wall_fall.pkl"


def record(path: Path = CACHE, duration: float = 2.0) -> dict:
    fall = MakeFallDiagram(load_scenario(), "adaptive-mpc")
    wbc = fall.extras["controller"]
    qp_calls = []
    solve = wbc.qp.solve

    def recording_solve(*args, **kwargs):
        qp_calls.append((copy.deepcopy(args), copy.deepcopy(kwargs)))
        return solve(*args, **kwargs)

    wbc.qp.solve = recording_solve
    dynamics = fall.extras["dynamics"]
    snapshots = []

    def record_planner_state(context):
        planner = LmpcSystem.planner_state(fall.extras["lmpc"].GetMyContextFromRoot(context))
        # The states the planner really plans from: launched, not stopped yet.
        if impact_launched(fall, context) and not planner.stopped:
            impact = fall.extras["impact"]
            active = impact.GetOutputPort("contacts.active").Eval(
                impact.GetMyContextFromRoot(context)
            )
            snap = dynamics.GetOutputPort("dynamics.snapshot").Eval(
                dynamics.GetMyContextFromRoot(context)
            )
            snapshots.append((snap, active.copy()))

    simulate_fall(fall, duration, fall.scenario.mpc_period_s, on_step=record_planner_state)
    qp = wbc.qp
    data = {
        "snapshots": snapshots,
        "qp_calls": qp_calls,
        "qp_args": (qp.nv, qp.joint_v_index, qp.tau_max, wbc.compliant, qp.max_points),
        "surfaces": fall.scene.surfaces,
        "mu": fall.scenario.contact.mu,
    }
    with open(path, "wb") as f:
        pickle.dump(data, f)
    return data


def load(path: Path = CACHE, refresh: bool = False) -> dict:
    if refresh or not path.exists():
        return record(path)
    with open(path, "rb") as f:
        return pickle.load(f)
