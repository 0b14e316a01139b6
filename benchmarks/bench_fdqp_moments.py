"""Benchmark of the FDQP's moment rows (eq. 22'-23', fallctl.maths.fdqp.moments).

Run: python benchmarks/bench_fdqp_moments.py [--repeat 5]

On the recorded planning states of the paper's wall fall (``recorded.py``: the snapshot at
every MPC period from the planner's launch to its stop), the planner's polytopes are built
once per state and the FDQP is solved in both forms (vertex weights, facets) with and
without the moment rows, each form and setting on its own ForceDistributionQP (built once,
updated in place). Prints the median and p99 wall time of a solve call, the ratio to the
vertex form without moments measured in the same run, and how often the rows were hard
or soft (a soft state solves the max-k LP twice).
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import recorded  # noqa: E402

from fallctl.config import load_scenario  # noqa: E402
from fallctl.diagrams.wall_fall import MakeFallDiagram  # noqa: E402
from fallctl.maths.fdqp.distribution import ForceDistributionQP  # noqa: E402
from fallctl.maths.planner import PlannerConfig, ReducedModelPlanner, nearest_surfaces  # noqa: E402
from fallctl.model.spec import LIMB_NAMES  # noqa: E402
from fallctl.model.world import GRAVITY_W  # noqa: E402


def planning_cases(data):
    robot = MakeFallDiagram(load_scenario(), "adaptive-mpc").scene.robot
    planner = ReducedModelPlanner(robot, PlannerConfig())
    cases = []
    for snap, active in data["snapshots"]:
        limbs = [c for c, a in zip(LIMB_NAMES, active, strict=True) if a > 0.5]
        step = planner.new_step(snap, limbs)
        planner.polytopes(snap, limbs, nearest_surfaces(snap, data["surfaces"]), data["mu"], step)
        if step.polytopes:
            cases.append((snap, step.polytopes))
    return planner.mass, cases


def solve(qp, form, moments, snap, polytopes, mass):
    kw = {}
    if moments:
        points = {c: snap.p_ee[c] for c in polytopes}
        kw = {"contact_points": points, "com": snap.com, "L0": snap.L}
    if form == "vertex":
        data = {c: p.vertices for c, p in polytopes.items()}
        return qp.solve(data, mass, snap.com_velocity, GRAVITY_W, **kw)
    data = {c: (p.G_c, p.h_c) for c, p in polytopes.items()}
    return qp.solve_hrep(data, mass, snap.com_velocity, GRAVITY_W, **kw)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    mass, cases = planning_cases(recorded.load())
    keys = [(f, m) for f in ("vertex", "hrep") for m in (False, True)]
    qps = {k: ForceDistributionQP() for k in keys}
    times = {k: [] for k in keys}
    modes = {k: {} for k in keys}
    for _ in range(args.repeat):
        for snap, polytopes in cases:
            for key in keys:  # interleaved, so that the machine's load hits every setting
                t0 = time.perf_counter()
                d = solve(qps[key], *key, snap, polytopes, mass)
                times[key].append(time.perf_counter() - t0)
                modes[key][d.moments] = modes[key].get(d.moments, 0) + 1
    print(f"{len(cases)} recorded states x {args.repeat} repetitions")
    base = np.median(times[("vertex", False)])
    for (form, moments), t in times.items():
        t = np.asarray(t)
        print(
            f"{form:6s} moments {'on ' if moments else 'off'}: median {np.median(t) * 1e3:6.2f} ms,"
            f" p99 {np.percentile(t, 99) * 1e3:6.2f} ms, median / vertex-off "
            f"{np.median(t) / base:.2f}; {modes[(form, moments)]}"
        )


if __name__ == "__main__":
    main()
