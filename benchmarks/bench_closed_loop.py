"""Real-time factor of the closed loop: the 3 s wall fall per controller.

Run: ``python benchmarks/bench_closed_loop.py [--controllers pd adaptive-mpc] [--repeat 2]``

Times ``run_fall`` without outputs (no replay, no plots) and prints simulated time /
wall time (target for adaptive-mpc: at least 1); not a test.
"""

import argparse
import logging
import time

from fallctl.app.simulate import run_fall
from fallctl.config import load_scenario
from fallctl.diagrams.controllers import CONTROLLERS


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--controllers", nargs="+", default=list(CONTROLLERS))
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--duration", type=float, default=3.0)
    args = parser.parse_args()
    logging.disable(logging.WARNING)
    for c in args.controllers:
        walls = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            run_fall(load_scenario(), c, duration=args.duration, replay=False, plots=False)
            walls.append(time.perf_counter() - t0)
        best = min(walls)
        print(
            f"{c:<13} {args.duration:.1f} s simulated in {best:5.2f} s (best of {args.repeat})"
            f"  real-time factor {args.duration / best:5.2f}"
        )


if __name__ == "__main__":
    main()
