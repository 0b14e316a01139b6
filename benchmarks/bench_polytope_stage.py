"""The planner's polytope stage, per-limb path vs stacked maps and cached pyramids.

Run: ``python benchmarks/bench_polytope_stage.py [--repeat N]``

On every recorded state of the wall fall (``benchmarks/recorded.py``), alternately:

- ``per limb``: limb by limb ``limb_force_map`` (eq. 9) then ``limb_polytope`` with its
  friction pyramid (eq. 12) built and checked anew, vertices deferred as the planner's;
- ``stacked``: ``ReducedModelPlanner.polytopes``, the force maps and the polytopes
  stacked by joint count (``polytope.batch``, ``polytope.limb_batch``) and the pyramids
  cached per (mu, E_c).

Both give the same bits, rows and (read after the timing) vertices (checked here on every
state, and in the tests); prints the
median, p99 and max [ms] of the stage for all contacting limbs, and the ratio of medians.
Not a test: timings on a shared machine are noisy.
"""

import argparse
import time

import numpy as np
from recorded import load

from fallctl.maths.planner import ReducedModelPlanner, nearest_surfaces
from fallctl.maths.polytope.force_map import limb_force_map
from fallctl.maths.polytope.friction import PyramidCache
from fallctl.maths.polytope.limb import limb_polytope
from fallctl.model.spec import LIMB_NAMES
from fallctl.plant.model_info import load_robot_plant
from fallctl.plant.scene import make_robot_index


def per_limb(robot, snap, limbs, surfaces, mu):
    """The per-limb stage: one limb after the other, nothing kept between calls."""
    out = {}
    for c in limbs:
        fmap = limb_force_map(c, *snap.limb_terms(robot, c))
        tau = robot.tau_max[robot.limb_joints[c]]
        out[c] = limb_polytope(
            c,
            fmap.C_c,
            fmap.d_c,
            -tau,
            tau,
            mu,
            surfaces[c].E,
            pyramids=PyramidCache(),
            enumerate_vertices=False,  # as the planner's H-form path
        )
    return out


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    data = load()
    robot = make_robot_index(load_robot_plant())
    planner = ReducedModelPlanner(robot)
    times = {"per limb": [], "stacked": []}
    for _ in range(args.repeat):
        for snap, active in data["snapshots"]:
            limbs = [c for c, a in zip(LIMB_NAMES, active, strict=True) if a > 0.5]
            surfaces = nearest_surfaces(snap, data["surfaces"], limbs)
            t0 = time.perf_counter()
            ref = per_limb(robot, snap, limbs, surfaces, data["mu"])
            t1 = time.perf_counter()
            step = planner.new_step(snap, limbs)
            planner.polytopes(snap, limbs, surfaces, data["mu"], step)
            t2 = time.perf_counter()
            times["per limb"].append(t1 - t0)
            times["stacked"].append(t2 - t1)
            for c, p in ref.items():
                assert np.array_equal(p.vertices, step.polytopes[c].vertices), c
                assert np.array_equal(p.h_c, step.polytopes[c].h_c), c
    print_stage_times(times, "stacked", "per limb", "same bits both ways")


def print_stage_times(times: dict, new: str, old: str, note: str = "") -> None:
    """The polytope stage's median / p99 / max [ms] per variant and the ratio new / old."""
    n = len(times[new])
    print(
        f"polytope stage on {n} recorded states (all contacting limbs)"
        + (f", {note}" if note else "")
    )
    for name, v in times.items():
        ms = np.asarray(v) * 1e3
        print(
            f"{name:<10} median {np.median(ms):6.3f} ms  p99 {np.percentile(ms, 99):6.3f} ms  "
            f"max {ms.max():6.2f} ms"
        )
    ratio = np.median(times[new]) / np.median(times[old])
    print(f"ratio of medians {new} / {old}: {ratio:.2f}")


if __name__ == "__main__":
    main()
