"""Real-time factor of the closed loop: the 3 s wall fall per controller.

Run: ``python benchmarks/bench_closed_loop.py [--controllers pd adaptive-mpc] [--repeat 3]
[--before SRC]``

Times ``run_fall`` without outputs (no replay, no plots), each run in its own process,
and prints simulated time / wall time per controller (median over the repeats; target
for adaptive-mpc: at least 1, and at least 0.6 of pd's in the same run). With
``--before SRC`` (a fallctl source tree, e.g. ``git archive`` of main, with
``fallctl/diagrams`` linked to its ``diagrams``) the old code runs the same falls in the
same run, alternating with the new, and the ratios are printed; not a test.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys

CONTROLLERS = ("pd", "low-pd", "adaptive-qp", "adaptive-mpc")

ONE_RUN = """
import json, logging, sys, time
logging.disable(logging.WARNING)
from fallctl.app.simulate import run_fall
from fallctl.config import load_scenario
controller, duration = sys.argv[1], float(sys.argv[2])
t0 = time.perf_counter()
result = run_fall(load_scenario(), controller, duration=duration, replay=False, plots=False)
wall = time.perf_counter() - t0
print(json.dumps({"wall_s": wall, "summary": result.summary}, default=str))
"""


def one_run(controller: str, duration: float, src: str | None) -> dict:
    """Wall time and summary of one fall, in a fresh process (``src``: tree to import)."""
    env = dict(os.environ)
    if src:
        env["PYTHONPATH"] = src
    out = subprocess.run(
        [sys.executable, "-c", ONE_RUN, controller, str(duration)],
        env=env,
        cwd="/tmp",
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def measure(controllers, duration, repeat, trees: dict) -> dict:
    """{tree: {controller: [real-time factors]}}, the trees alternating run by run."""
    rtf = {name: {c: [] for c in controllers} for name in trees}
    for _ in range(repeat):
        for c in controllers:
            for name, src in trees.items():
                rtf[name][c].append(duration / one_run(c, duration, src)["wall_s"])
    return rtf


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--controllers", nargs="+", default=list(CONTROLLERS))
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--before", default=None, help="fallctl source tree to compare with")
    parser.add_argument("--json", default=None, help="write the factors there")
    args = parser.parse_args()
    trees = {"after": None}
    if args.before:
        trees["before"] = args.before
    rtf = measure(args.controllers, args.duration, args.repeat, trees)
    print(f"closed loop, {args.duration:.1f} s wall fall, median of {args.repeat} runs each")
    print(f"{'controller':<13}" + "".join(f"{name + ' RTF':>13}" for name in trees) + "   ratio")
    for c in args.controllers:
        med = {name: statistics.median(rtf[name][c]) for name in trees}
        line = f"{c:<13}" + "".join(f"{med[name]:13.2f}" for name in trees)
        if "before" in med:
            line += f"   {med['after'] / med['before']:5.2f}"
        print(line)
    if "pd" in args.controllers and "adaptive-mpc" in args.controllers:
        for name in trees:
            ratio = statistics.median(rtf[name]["adaptive-mpc"]) / statistics.median(
                rtf[name]["pd"]
            )
            print(f"{name}: adaptive-mpc / pd real-time factor {ratio:.2f} (target >= 0.6)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rtf, f)


if __name__ == "__main__":
    main()
