"""Benchmark of one planning step: 4 polytopes + FDQP + 4 LMPCs + recombination, before/after.

Run: ``python benchmarks/bench_planner.py [--refresh] [--pin CORE] [--repeat N]``

States are recorded every 15 ms from the impact of the paper's wall fall (adaptive-mpc,
``benchmarks/recorded.py``); each is planned by programs warm from the previous step, as
in the running diagram. Configurations (one planner each) are interleaved state by state,
so that load from other processes falls on all of them alike:

- ``before``: the FDQP over vertex weights (the paper's form, ~261 variables; the
  default), LMPCs one by one;
- ``after``: the FDQP in H-form (33 variables), LMPCs one by one (``fdqp_form: hrep``);
- ``after+stacked``: the H-form FDQP and the four LMPCs as one stacked OSQP program.

The numpy-only force map (no second OpenBLAS pool, see ``fallctl.maths.polytope.force_map``)
is in every column: the scipy-LAPACK version no longer exists to time. Prints the median,
p99 and max of the whole step (wall and process CPU time: the CPU time leaves out the waits
for a core that other processes cause, not the spinning of BLAS threads) and of each stage,
the ratio of medians to ``before`` and the steps over the 15 ms period. Not a test: timings
on a shared machine are noisy.
"""

import argparse
import os
import time

import numpy as np
from recorded import load

from fallctl.maths.planner import PlannerConfig, ReducedModelPlanner, nearest_surfaces
from fallctl.model.spec import LIMB_NAMES
from fallctl.plant.model_info import load_robot_plant
from fallctl.plant.scene import make_robot_index

CONFIGS = {
    "before": PlannerConfig(fdqp_form="vertex"),
    "after": PlannerConfig(fdqp_form="hrep"),
    "after+stacked": PlannerConfig(fdqp_form="hrep", lmpc_mode="stacked"),
}
STAGES = ("polytopes", "fdqp", "lmpc", "recombine")
PERIOD = 0.015  # [s]


def run(data, robot, repeat):
    """Per configuration: whole-step times, stage times, failures, k at the first state."""
    planners = {name: ReducedModelPlanner(robot, cfg) for name, cfg in CONFIGS.items()}
    out = {
        name: {"total": [], "cpu": [], "fails": 0, **{k: [] for k in STAGES}} for name in CONFIGS
    }
    for _ in range(repeat):
        for snap, active in data["snapshots"]:
            limbs = [c for c, a in zip(LIMB_NAMES, active, strict=True) if a > 0.5]
            surfaces = nearest_surfaces(snap, data["surfaces"], limbs)
            for name, planner in planners.items():
                t0, c0 = time.perf_counter(), time.process_time()
                step = planner.plan(snap, limbs, surfaces, data["mu"])
                rec = out[name]
                rec["total"].append(time.perf_counter() - t0)
                rec["cpu"].append(time.process_time() - c0)
                rec["fails"] += not step.success
                for k in STAGES:
                    rec[k].append(step.timings.get(k, 0.0))
    return out


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--refresh", action="store_true", help="re-record the states")
    parser.add_argument("--pin", type=int, default=None, help="pin to this core")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    if args.pin is not None:
        os.sched_setaffinity(0, {args.pin})
    data = load(refresh=args.refresh)
    robot = make_robot_index(load_robot_plant())
    out = run(data, robot, args.repeat)
    n = len(out["before"]["total"])
    print(
        f"planning step on {len(data['snapshots'])} recorded states x {args.repeat} = {n} "
        f"steps per configuration ({f'core {args.pin}' if args.pin is not None else 'unpinned'}"
        f", load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)"
    )
    print("target: whole step median <= 2 ms, p99 <= 5 ms, never > 15 ms")
    header = f"{'':<14}" + "".join(f"{name:>28}" for name in CONFIGS)
    print(header)
    print(f"{'[ms]':<14}" + f"{'median / p99 / max  (x)':>28}" * len(CONFIGS))
    rows = ("total", "cpu", *STAGES)
    base = {k: np.median(out["before"][k]) for k in rows}
    names = {"total": "whole step", "cpu": "  (CPU time)"}
    for k in rows:
        row = f"{names.get(k, k):<14}"
        for name in CONFIGS:
            v = np.asarray(out[name][k]) * 1e3
            ratio = np.median(v) / (base[k] * 1e3) if base[k] > 0 else float("nan")
            row += (
                f"{np.median(v):8.2f} /{np.percentile(v, 99):6.2f} /{v.max():6.1f} ({ratio:4.2f})"
            )
        print(row)
    print(
        f"{'over 15 ms':<14}"
        + "".join(f"{int(np.sum(np.asarray(out[n]['total']) > PERIOD)):>28}" for n in CONFIGS)
    )
    print(f"{'failed steps':<14}" + "".join(f"{out[n]['fails']:>28}" for n in CONFIGS))


if __name__ == "__main__":
    main()
