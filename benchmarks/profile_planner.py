"""Where a planning step's time goes: cProfile over the recorded wall-fall states.

Run: ``python benchmarks/profile_planner.py [--fdqp-form vertex|hrep] [--repeat N]
[--top N] [--sort tottime|cumulative]``

Plans every recorded state (``benchmarks/recorded.py``) ``repeat`` times with one planner
(warm programs, as in the diagram) under cProfile, prints each stage's share of the step
(and the solvers' calls: Drake's ``Solve``, DAQP), then the functions with the most time.
The profiler's overhead inflates small Python calls: read the shares, not the times.
"""

import argparse
import cProfile
import pstats

from recorded import load

from fallctl.maths.planner import PlannerConfig, ReducedModelPlanner, nearest_surfaces
from fallctl.model.spec import LIMB_NAMES
from fallctl.plant.model_info import load_robot_plant
from fallctl.plant.scene import make_robot_index


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--fdqp-form", default="hrep", choices=("vertex", "hrep"))
    parser.add_argument("--lmpc-mode", default="sequential")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--top", type=int, default=30)
    parser.add_argument("--sort", default="tottime")
    args = parser.parse_args()
    data = load()
    robot = make_robot_index(load_robot_plant())
    cfg = PlannerConfig(fdqp_form=args.fdqp_form, lmpc_mode=args.lmpc_mode)
    planner = ReducedModelPlanner(robot, cfg)
    cases = []
    for snap, active in data["snapshots"]:
        limbs = [c for c, a in zip(LIMB_NAMES, active, strict=True) if a > 0.5]
        cases.append((snap, limbs, nearest_surfaces(snap, data["surfaces"], limbs)))
    for snap, limbs, surfaces in cases:  # warm-up: programs built
        planner.plan(snap, limbs, surfaces, data["mu"])
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(args.repeat):
        for snap, limbs, surfaces in cases:
            planner.plan(snap, limbs, surfaces, data["mu"])
    prof.disable()
    n = args.repeat * len(cases)
    print(f"{n} planning steps (fdqp_form={args.fdqp_form}, lmpc_mode={args.lmpc_mode})")
    stats = pstats.Stats(prof)
    print_shares(stats)
    stats.sort_stats(args.sort).print_stats(args.top)


# (label, file suffix, function name) of the rows of the share table.
SHARE_ROWS = (
    ("whole step", "maths/planner.py", "plan"),
    ("  polytopes (force maps + eq. 10-13)", "maths/planner.py", "polytopes"),
    ("    force maps, 4 limbs stacked", "polytope/batch.py", "limb_force_maps"),
    ("    limb polytopes, stacked", "polytope/limb_batch.py", "limb_polytopes"),
    ("  FDQP (eq. 22-30)", "maths/planner.py", "distribute"),
    ("  LMPCs + recombination (eq. 31-37)", "maths/planner.py", "brake"),
    ("solver calls: Drake Solve", "~", "<built-in method pydrake.solvers.Solve>"),
    ("solver calls: DAQP (read + solve)", "maths/dense_qp.py", "daqp_solve"),
)


def print_shares(stats: pstats.Stats) -> None:
    """Cumulative time of each row's function as a share of the whole step."""
    cum = {}
    for (file, _, name), (_, _, _, ct, _) in stats.stats.items():
        for label, suffix, fn in SHARE_ROWS:
            if name == fn and file.endswith(suffix):
                cum[label] = cum.get(label, 0.0) + ct
    total = cum.get("whole step", 0.0) or 1.0
    for label, _, _ in SHARE_ROWS:
        print(f"{label:<40}{100 * cum.get(label, 0.0) / total:6.1f} %")


if __name__ == "__main__":
    main()
