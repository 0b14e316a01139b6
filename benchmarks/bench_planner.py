"""Benchmark of one planning step: 4 polytopes + FDQP + 4 LMPCs + recombination.

Run: ``python benchmarks/bench_planner.py [--refresh] [--pin CORE] [--repeat N]
[--forms vertex hrep hrep-fdqp-daqp hrep-lmpc-osqp] [--lmpc-mode sequential] [--json PATH]``

States are recorded every 15 ms from the impact of the paper's wall fall (adaptive-mpc,
``benchmarks/recorded.py``); each is planned by programs warm from the previous step, as
in the running diagram. One planner per variant (``--forms``, :data:`VARIANTS`: ``hrep``
the default configuration, ``vertex`` the paper's vertex weights, ``hrep-fdqp-daqp``
the FDQP's balance QP by DAQP, ``hrep-lmpc-osqp`` the LMPC by Drake's OSQP as before
issue 13), interleaved state by state, so that load from other processes falls on all
alike. The script uses only the planner's public API, so ``benchmarks/run_all.py`` runs
it on an older tree too (``PYTHONPATH``) for the "before" column; a variant the older
tree cannot configure is skipped with a note. Prints the median, p99 and max of the whole
step (wall and process CPU time: the CPU time leaves out the waits for a core that other
processes cause) and of each stage, and the steps over the 15 ms period; ``--json``
writes every time [s]. Not a test: timings on a shared machine are noisy.
"""

import argparse
import json
import os
import time

import numpy as np
from recorded import load

from fallctl.maths.fdqp.distribution import FdqpConfig
from fallctl.maths.lmpc.limb import LmpcConfig
from fallctl.maths.planner import PlannerConfig, ReducedModelPlanner, nearest_surfaces
from fallctl.model.spec import LIMB_NAMES
from fallctl.plant.model_info import load_robot_plant
from fallctl.plant.scene import make_robot_index

STAGES = ("polytopes", "fdqp", "lmpc", "recombine")
ROWS = ("total", "cpu", *STAGES)
ROW_NAMES = {"total": "whole step", "cpu": "  (CPU time)"}
PERIOD = 0.015  # [s]
# Variant name -> the settings it changes (callables: the classes may lack the field).
VARIANTS = {
    "hrep": lambda: {"fdqp_form": "hrep"},
    "vertex": lambda: {"fdqp_form": "vertex"},
    "hrep-fdqp-daqp": lambda: {"fdqp_form": "hrep", "fdqp": FdqpConfig(qp_solver="daqp")},
    "hrep-lmpc-osqp": lambda: {"fdqp_form": "hrep", "lmpc": LmpcConfig(solver="osqp")},
}


def variant_configs(names, lmpc_mode: str) -> dict:
    """{name: PlannerConfig} of the variants this tree can configure (others noted)."""
    out = {}
    for name in names:
        try:
            out[name] = PlannerConfig(lmpc_mode=lmpc_mode, **VARIANTS[name]())
        except TypeError as exc:  # an older tree without the option
            print(f"variant {name} skipped on this tree: {exc}")
    return out


def run(data, robot, configs: dict, repeat: int) -> dict:
    """Per configuration: {row: [s]} and the number of failed steps."""
    planners = {name: ReducedModelPlanner(robot, cfg) for name, cfg in configs.items()}
    out = {name: {"fails": 0, **{k: [] for k in ROWS}} for name in configs}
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


def stats_ms(times_s) -> tuple[float, float, float]:
    """(median, p99, max) [ms] of times [s]."""
    v = np.asarray(times_s) * 1e3
    return float(np.median(v)), float(np.percentile(v, 99)), float(v.max())


def print_table(out: dict) -> None:
    """One column per configuration: median / p99 / max [ms] of each row."""
    names = list(out)
    print(f"{'[ms]':<14}" + "".join(f"{n:>26}" for n in names))
    print(f"{'':<14}" + "".join(f"{'median / p99 / max':>26}" for n in names))
    for k in ROWS:
        cells = "".join("{:10.2f} /{:6.2f} /{:6.1f}".format(*stats_ms(out[n][k])) for n in names)
        print(f"{ROW_NAMES.get(k, k):<14}{cells}")
    over = "".join(f"{int(np.sum(np.asarray(out[n]['total']) > PERIOD)):>26}" for n in names)
    print(f"{'over 15 ms':<14}{over}")
    print(f"{'failed steps':<14}" + "".join(f"{out[n]['fails']:>26}" for n in names))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--refresh", action="store_true", help="re-record the states")
    parser.add_argument("--pin", type=int, default=None, help="pin to this core")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--forms", nargs="+", default=["vertex", "hrep"], choices=list(VARIANTS))
    parser.add_argument("--lmpc-mode", default="sequential")
    parser.add_argument("--json", default=None, help="write every time [s] there")
    args = parser.parse_args()
    if args.pin is not None:
        os.sched_setaffinity(0, {args.pin})
    data = load(refresh=args.refresh)
    robot = make_robot_index(load_robot_plant())
    configs = variant_configs(args.forms, args.lmpc_mode)
    out = run(data, robot, configs, args.repeat)
    n = len(next(iter(out.values()))["total"])
    print(
        f"planning step on {len(data['snapshots'])} recorded states x {args.repeat} = {n} "
        f"steps per variant, LMPC {args.lmpc_mode} "
        f"({f'core {args.pin}' if args.pin is not None else 'unpinned'}, load average "
        f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)"
    )
    print("target: whole step median <= 2 ms, p99 <= 5 ms, never > 15 ms")
    print_table(out)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f)


if __name__ == "__main__":
    main()
