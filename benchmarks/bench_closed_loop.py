"""Real-time factor of the closed loop: the 3 s wall fall per controller.

Run: ``python benchmarks/bench_closed_loop.py [--controllers pd adaptive-mpc] [--repeat 3]
[--before SRC]``

Times ``run_fall`` without outputs (no replay, no plots), each run in its own process,
and prints simulated time / wall time per controller (median over the repeats; target
for adaptive-mpc: at least 1, and at least 0.6 of pd's in the same run), then the same
runs' simulated time / process CPU time, steadier when other processes share the cores,
then where the adaptive controllers' wall time goes: the whole-body QP's ticks and the
planning steps (their own timers, ``qp_tick_time_total_s`` and
``planner_step_time_total_s`` of the summary) and the rest of the run (the plant, the 1 ms
systems, Drake's events), with the ratio to pd the run would have if those ticks and steps
cost nothing: the part of the target the controller's code can reach. With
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
t0, c0 = time.perf_counter(), time.process_time()
result = run_fall(load_scenario(), controller, duration=duration, replay=False, plots=False)
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
print(json.dumps({"wall_s": wall, "cpu_s": cpu, "summary": result.summary}, default=str))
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


def measure(controllers, duration, repeat, trees: dict) -> tuple[dict, dict, dict]:
    """{tree: {controller: [real-time factors]}} on wall and on CPU time, and the runs
    themselves (wall and CPU time, summary), the trees alternating run by run."""
    rtf = {name: {c: [] for c in controllers} for name in trees}
    cpu = {name: {c: [] for c in controllers} for name in trees}
    runs = {name: {c: [] for c in controllers} for name in trees}
    for _ in range(repeat):
        for c in controllers:
            for name, src in trees.items():
                run = one_run(c, duration, src)
                rtf[name][c].append(duration / run["wall_s"])
                cpu[name][c].append(duration / run["cpu_s"])
                runs[name][c].append(run)
    return rtf, cpu, runs


def print_budget(runs, controllers):
    """Median wall time [s] of each adaptive controller's run, its QP ticks and planning
    steps, the rest, and pd's real-time factor over that rest's."""
    if "pd" not in controllers:
        return
    pd_wall = statistics.median(r["wall_s"] for r in runs["pd"])
    print(f"where the time goes (wall [s], medians; pd's run {pd_wall:.2f} s)")
    print(f"{'controller':<13}{'run':>8}{'QP ticks':>10}{'planning':>10}{'rest':>8}   free ratio")
    for c in controllers:
        summaries = [r["summary"] for r in runs[c]]
        if "qp_tick_time_total_s" not in summaries[0]:
            continue
        wall = statistics.median(r["wall_s"] for r in runs[c])
        ticks = statistics.median(s["qp_tick_time_total_s"] for s in summaries)
        steps = statistics.median(s.get("planner_step_time_total_s", 0.0) for s in summaries)
        rest = wall - ticks - steps
        print(f"{c:<13}{wall:8.2f}{ticks:10.2f}{steps:10.2f}{rest:8.2f}   {pd_wall / rest:5.2f}")


def print_table(title, factors, controllers, trees):
    """Median factors per controller and tree, their ratio, and adaptive-mpc / pd."""
    print(title)
    print(f"{'controller':<13}" + "".join(f"{name:>13}" for name in trees) + "   ratio")
    med = {n: {c: statistics.median(factors[n][c]) for c in controllers} for n in trees}
    for c in controllers:
        line = f"{c:<13}" + "".join(f"{med[n][c]:13.2f}" for n in trees)
        if "before" in med:
            line += f"   {med['after'][c] / med['before'][c]:5.2f}"
        print(line)
    if "pd" in controllers and "adaptive-mpc" in controllers:
        for n in trees:
            ratio = med[n]["adaptive-mpc"] / med[n]["pd"]
            print(f"{n}: adaptive-mpc / pd {ratio:.2f} (target >= 0.6)")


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
    rtf, cpu, runs = measure(args.controllers, args.duration, args.repeat, trees)
    head = f"closed loop, {args.duration:.1f} s wall fall, median of {args.repeat} runs each"
    print_table(f"{head}: real-time factor (simulated / wall time)", rtf, args.controllers, trees)
    # On a machine shared with other runs the wall time includes waits for a core; the
    # process's CPU time does not, so it compares trees and controllers more steadily.
    print_table("same runs, simulated time / process CPU time", cpu, args.controllers, trees)
    print_budget(runs["after"], args.controllers)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"wall": rtf, "cpu": cpu}, f)


if __name__ == "__main__":
    main()
