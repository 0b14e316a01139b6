"""Where the closed loop's time goes: cProfile over one wall fall, by system.

Run: ``python benchmarks/profile_closed_loop.py [--controllers pd adaptive-mpc]
[--duration 3] [--top N]``

Simulates the paper's wall fall (``run_fall`` without outputs) under cProfile and prints,
per controller, the wall time of the run and the share of each system's callbacks: the
Python LeafSystems (by the module that defines them, with the values they pull first),
the Python clones of abstract states (``copy.deepcopy``) and the rest of
``Simulator.AdvanceTo``, which is the plant's step (SAP, geometry), Drake's event and cache
machinery and the C++ loggers. The profiler
inflates small Python calls (the run is 1.2-1.3x slower than unprofiled): read the shares,
not the times. Not a test.
"""

import argparse
import cProfile
import logging
import pstats
import time

from fallctl.app.simulate import run_fall
from fallctl.config import load_scenario

# (label, file suffix) of the Python systems: each row is the time of the callbacks defined
# in that file that the simulator invoked, including the upstream values they pulled
# first through their input ports (e.g. the snapshot, evaluated by whichever system reads
# it first in a tick). The rows are disjoint: cProfile's caller records do not follow a
# port evaluation back into Python, so only entries straight from AdvanceTo are counted.
SYSTEM_ROWS = (
    ("whole-body QP (systems/wbc.py)", "systems/wbc.py"),
    ("planner stages (systems/planner_stages.py)", "systems/planner_stages.py"),
    ("dynamics snapshot + impact detector (systems/snapshot.py)", "systems/snapshot.py"),
    ("contact monitor (systems/monitors.py)", "systems/monitors.py"),
    ("joint servo (systems/servo.py)", "systems/servo.py"),
    ("push (systems/push.py)", "systems/push.py"),
    ("NaN monitor (app/simulate.py)", "app/simulate.py"),
    ("abstract-state clones (copy.deepcopy)", "copy.py"),
)
ADVANCE = "<built-in method pydrake.systems.analysis.AdvanceTo>"


def entry_times(stats: pstats.Stats) -> dict:
    """Time [s] of each row's functions when AdvanceTo called them."""
    out = {label: 0.0 for label, _ in SYSTEM_ROWS}
    for (file, _, _), (_, _, _, _, callers) in stats.stats.items():
        for label, suffix in SYSTEM_ROWS:
            if file.endswith(suffix):
                out[label] += sum(
                    st[3] for (c_file, _, c_name), st in callers.items() if c_name == ADVANCE
                )
    return out


def profile(controller: str, duration: float):
    """(wall time unprofiled [s], AdvanceTo's time profiled [s], stats)."""
    scenario = load_scenario()
    run_fall(scenario, controller, duration=0.05, replay=False, plots=False)  # imports
    t0 = time.perf_counter()
    run_fall(scenario, controller, duration=duration, replay=False, plots=False)
    wall = time.perf_counter() - t0
    prof = cProfile.Profile()
    prof.enable()
    run_fall(scenario, controller, duration=duration, replay=False, plots=False)
    prof.disable()
    stats = pstats.Stats(prof)
    advance = sum(st[3] for (f, _, n), st in stats.stats.items() if n == ADVANCE and f == "~")
    return wall, advance, stats


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--controllers", nargs="+", default=["pd", "adaptive-mpc"])
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--top", type=int, default=0, help="also print the N costliest calls")
    args = parser.parse_args()
    logging.disable(logging.WARNING)
    for controller in args.controllers:
        wall, advance, stats = profile(controller, args.duration)
        rows = entry_times(stats)
        print(
            f"== {controller}: {args.duration:.1f} s simulated in {wall:.2f} s "
            f"(real-time factor {args.duration / wall:.2f}); profiled AdvanceTo {advance:.2f} s"
        )
        for label, t in rows.items():
            print(f"  {label:<58}{100 * t / advance:6.1f} %")
        rest = advance - sum(rows.values())
        label = "plant step, framework, C++ loggers (the rest)"
        print(f"  {label:<58}{100 * rest / advance:6.1f} %")
        if args.top:
            stats.sort_stats("tottime").print_stats(args.top)


if __name__ == "__main__":
    main()
