"""Benchmark of one planning step: 4 polytopes + FDQP + 4 LMPCs + recombination.

Run: ``python benchmarks/bench_planner.py [--refresh] [--no-pin]``

States are recorded every 15 ms from the impact of the paper's wall fall (adaptive-mpc,
``benchmarks/recorded.py``); each is planned from scratch programs warm from the previous
step, as in the running diagram. Single core (pinned) by default. Prints the median and
p99 of the whole step and of each stage; not a test.
"""

import argparse
import os
import time

import numpy as np
from recorded import load

from fallctl.maths.planner import ReducedModelPlanner, nearest_surfaces
from fallctl.model.spec import LIMB_NAMES
from fallctl.plant.model_info import load_robot_plant
from fallctl.plant.scene import make_robot_index


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--refresh", action="store_true", help="re-record the states")
    parser.add_argument("--no-pin", action="store_true", help="do not pin to one core")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    if not args.no_pin:
        os.sched_setaffinity(0, {0})
    data = load(refresh=args.refresh)
    robot = make_robot_index(load_robot_plant())
    planner = ReducedModelPlanner(robot)
    stages = {k: [] for k in ("polytopes", "fdqp", "lmpc", "recombine")}
    total, fails = [], 0
    for _ in range(args.repeat):
        for snap, active in data["snapshots"]:
            limbs = [c for c, a in zip(LIMB_NAMES, active, strict=True) if a > 0.5]
            t0 = time.perf_counter()
            step = planner.plan(
                snap, limbs, nearest_surfaces(snap, data["surfaces"], limbs), data["mu"]
            )
            total.append(time.perf_counter() - t0)
            fails += not step.success
            for k in stages:
                stages[k].append(step.timings.get(k, 0.0))
    n = len(total)
    print(
        f"planning step on {len(data['snapshots'])} recorded states x {args.repeat} "
        f"({'1 core' if not args.no_pin else 'all cores'}), {fails} failed steps"
    )
    med = np.median(total) * 1e3
    print(
        f"{'whole step':<12} median {med:7.2f} ms  p99 {np.percentile(total, 99) * 1e3:7.2f} ms"
        f"  (target: median < 2 ms, p99 < 5 ms; paper: up to 15 ms on 4 cores)"
    )
    for k, v in stages.items():
        m = np.median(v) * 1e3
        print(
            f"{k:<12} median {m:7.2f} ms  p99 {np.percentile(v, 99) * 1e3:7.2f} ms  "
            f"share {m / med:5.1%}"
        )
    assert n == len(stages["lmpc"])


if __name__ == "__main__":
    main()
