"""The planner's polytope stage at the paper's point and at the touching one.

Run: ``python benchmarks/bench_contact_point.py [--repeat N]``

On every recorded state of the wall fall (``benchmarks/recorded.py``: the states the
planner plans from, launch to stop), alternately ``ReducedModelPlanner.polytopes`` with
``planner.contact_point: nominal`` and ``touching``. Prints the median, p99 and max [ms]
of the stage for all contacting limbs and the ratio of medians (measured in the same
run, so they share the machine's load), then what the touching planner chose along the
fall: per limb the count of corner / edge / patch points and the median largest normal
force of its polytope [N] at both points; and, from whole planning steps with each
planner, the torque the plan's first limb force (the LMPC's u_0) needs at the touching
point: min over tau of max_i |tau_i| / tau_max,i subject to C_c tau + d_c = u_0 (eq. 9 of
the touching point; an LP), median / max over the fall, for the plan made at the paper's
point and for the one made at the touching point. Not a test: timings on a shared
machine are noisy.
"""

import argparse
import time
from collections import Counter

import numpy as np
from bench_polytope_stage import print_stage_times
from pydrake.solvers import MathematicalProgram, Solve
from recorded import load

from fallctl.maths.planner import PlannerConfig, ReducedModelPlanner, nearest_surfaces
from fallctl.model.spec import LIMB_NAMES
from fallctl.plant.model_info import load_robot_plant
from fallctl.plant.scene import make_robot_index

MODES = ("nominal", "touching")


def torque_ratio_needed(fmap, tau_max: np.ndarray, force: np.ndarray) -> float:
    """min over tau of max_i |tau_i| / tau_max,i with C_c tau + d_c = force [1] (an LP)."""
    prog = MathematicalProgram()
    tau = prog.NewContinuousVariables(len(tau_max), "tau")
    ratio = prog.NewContinuousVariables(1, "s")[0]
    prog.AddLinearEqualityConstraint(fmap.C_c, force - fmap.d_c, tau)
    for i, t in enumerate(tau_max):
        prog.AddLinearConstraint(tau[i] - t * ratio <= 0)
        prog.AddLinearConstraint(-tau[i] - t * ratio <= 0)
    prog.AddLinearCost(ratio)
    result = Solve(prog)
    return float(result.GetSolution(ratio)) if result.is_success() else float("inf")


def plan_torque_ratios(robot, planners, data) -> dict:
    """Per mode and limb, the torque ratio its plan's u_0 needs at the touching point."""
    out = {m: {c: [] for c in LIMB_NAMES} for m in planners}
    for snap, active in data["snapshots"]:
        limbs = [c for c, a in zip(LIMB_NAMES, active, strict=True) if a > 0.5]
        surfaces = nearest_surfaces(snap, data["surfaces"], limbs)
        at_touch = planners["touching"].new_step(snap, limbs)
        planners["touching"].polytopes(snap, limbs, surfaces, data["mu"], at_touch)
        for mode, planner in planners.items():
            step = planner.plan(snap, limbs, surfaces, data["mu"])
            for c, result in step.limb_results.items():
                if c in at_touch.force_maps:
                    tau_max = robot.tau_max[robot.limb_joints[c]]
                    u0 = np.asarray(result.U[0], float)
                    out[mode][c].append(torque_ratio_needed(at_touch.force_maps[c], tau_max, u0))
    return out


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    data = load()
    robot = make_robot_index(load_robot_plant())
    planners = {m: ReducedModelPlanner(robot, PlannerConfig(contact_point=m)) for m in MODES}
    times = {m: [] for m in MODES}
    kinds = {c: Counter() for c in LIMB_NAMES}
    normal = {m: {c: [] for c in LIMB_NAMES} for m in MODES}
    for r in range(args.repeat):
        for snap, active in data["snapshots"]:
            limbs = [c for c, a in zip(LIMB_NAMES, active, strict=True) if a > 0.5]
            surfaces = nearest_surfaces(snap, data["surfaces"], limbs)
            for mode, planner in planners.items():
                step = planner.new_step(snap, limbs)
                t0 = time.perf_counter()
                planner.polytopes(snap, limbs, surfaces, data["mu"], step)
                times[mode].append(time.perf_counter() - t0)
                if r:
                    continue
                for c, poly in step.polytopes.items():
                    normal[mode][c].append(float(np.max(poly.vertices @ surfaces[c].n)))
                    if mode == "touching":
                        kinds[c][step.contact_points[c].kind] += 1
    print_stage_times(times, "touching", "nominal")
    print("touching points chosen along the fall, and the polytopes' largest normal force:")
    for c in LIMB_NAMES:
        if not normal["nominal"][c]:
            continue
        f_n, f_t = (np.median(normal[m][c]) for m in MODES)
        counts = ", ".join(f"{k} {kinds[c][k]}" for k in ("corner", "edge", "patch"))
        print(f"  {c}: {counts}; median max normal force {f_n:.0f} N nominal, {f_t:.0f} N touching")
    ratios = plan_torque_ratios(robot, planners, data)
    print("torque ratio the plan's u_0 needs at the touching point, median / max over the fall:")
    for c in LIMB_NAMES:
        cells = [
            f"{m} plan {np.median(ratios[m][c]):.2f} / {np.max(ratios[m][c]):.2f}"
            for m in MODES
            if ratios[m][c]
        ]
        if cells:
            print(f"  {c}: " + ", ".join(cells))


if __name__ == "__main__":
    main()
