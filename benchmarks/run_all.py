"""Issue 13's table, before and after, in one run: ``python benchmarks/run_all.py``.

Options: ``--before REV`` (git revision of the "before" column, default ``main``),
``--repeat N`` (closed-loop runs per controller and tree, default 3), ``--rounds N`` and
``--planner-repeat N`` (planner rounds per tree, passes over the recorded states per
round), ``--no-components`` (skip the component benchmarks), ``--quick`` (the WBQP and
closed-loop rows only).

The before tree is ``git archive REV`` in a temporary folder, its ``diagrams/`` linked
as ``fallctl/diagrams`` and imported through PYTHONPATH. Each row is measured on both
trees in the same run (this tree's ``bench_planner.py`` on each tree, round by round;
the WBQP ticks alternately; the closed-loop falls alternately), so the ratios share the
machine's load; absolute times on a shared 2-core machine are noisy. The component
benchmarks run after the table (a few minutes).
"""

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
COMPONENTS = ("bench_polytope.py", "bench_fdqp.py", "bench_lmpc.py")
FORMS = ("vertex", "hrep")
# Planner variants measured on this tree only (bench_planner.VARIANTS), each printed
# against the before tree's default H-form.
AFTER_ONLY = ("hrep-fdqp-daqp",)
STAGES = ("polytopes", "fdqp", "lmpc", "recombine")
PERIOD_S = 0.015


def before_tree(rev: str) -> Path:
    """``git archive rev`` extracted in a temporary folder, importable as fallctl."""
    root = Path(tempfile.mkdtemp(prefix="fallctl_before_"))
    archive = subprocess.run(["git", "archive", rev], cwd=ROOT, capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(root)], input=archive.stdout, check=True)
    (root / "fallctl" / "diagrams").symlink_to(root / "diagrams")
    cache = HERE / ".recorded_wall_fall.pkl"
    if cache.exists():  # the same recorded fall for both trees
        shutil.copy(cache, root / "benchmarks" / cache.name)
    return root


def run(script: Path, *args, src: Path | None = None) -> str:
    """A benchmark's printed output (``src``: the tree it imports, default this one)."""
    env = None
    if src is not None:
        import os

        env = dict(os.environ, PYTHONPATH=str(src))
    out = subprocess.run(
        [sys.executable, str(script), *args],
        cwd=script.parent,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return out.stdout


def planner_times(old: Path, rounds: int, repeat: int) -> dict:
    """{tree: {form: {row: [s]}}}: this tree's bench_planner.py on both trees, alternating.

    Each round runs the script once per tree (``--repeat`` passes over the recorded
    states, both FDQP forms interleaved state by state); the rounds alternate the trees so
    that the machine's load falls on both alike.
    """
    out = {"before": {}, "after": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(rounds):
            for tree, src in (("before", old), ("after", None)):
                path = Path(tmp) / f"{tree}{i}.json"
                forms = FORMS + (AFTER_ONLY if src is None else ())
                args = ("--repeat", str(repeat), "--json", str(path), "--forms", *forms)
                run(HERE / "bench_planner.py", *args, src=src)
                for form, rows in json.loads(path.read_text()).items():
                    acc = out[tree].setdefault(form, {})
                    for row, values in rows.items():
                        if isinstance(values, list):
                            acc.setdefault(row, []).extend(values)
    return out


def print_planner(times: dict) -> None:
    """Issue 13's planning rows: before / after median, p99, max [ms] and the ratios.

    Each form against the same form before; each of ``AFTER_ONLY`` against the H-form
    before (the default then and now).
    """
    header = f"{'before median/p99/max':>24}{'after median/p99/max':>24}"
    print(f"{'[ms]':<22}{header}  ratio (median, p99)")
    pairs = [(form, form) for form in FORMS] + [("hrep", v) for v in AFTER_ONLY]
    for old, form in pairs:
        if form not in times["after"]:
            continue
        print(f"-- {form}" + (f" (before: {old})" if old != form else ""))
        for row in ("total", "cpu", *STAGES):
            b = np.asarray(times["before"][old][row]) * 1e3
            a = np.asarray(times["after"][form][row]) * 1e3
            cells = [(np.median(v), np.percentile(v, 99), v.max()) for v in (b, a)]
            # The process CPU time leaves out the waits for a core on a loaded machine.
            name = {"total": "whole step", "cpu": "  (CPU time)"}.get(row, f"  {row}")
            print(
                f"{name:<22}"
                + "".join(f"{m:9.2f} /{p:6.2f} /{x:6.1f}" for m, p, x in cells)
                + f"   {cells[1][0] / cells[0][0]:5.2f} {cells[1][1] / cells[0][1]:5.2f}"
            )
        over = [
            int(np.sum(np.asarray(times[t][f]["total"]) > PERIOD_S))
            for t, f in (("before", old), ("after", form))
        ]
        n = len(times["after"][form]["total"])
        print(f"{'  steps over 15 ms':<22}{over[0]:>24}{over[1]:>24}   of {n}")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--before", default="main")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--no-components", action="store_true")
    parser.add_argument("--rounds", type=int, default=3, help="planner rounds per tree")
    parser.add_argument("--planner-repeat", type=int, default=2, help="passes per round")
    args = parser.parse_args()
    old = before_tree(args.before)
    print(f"before: {args.before} (in {old}); after: {ROOT}\n")
    if not args.quick:
        print(f"=== planning step (bench_planner.py on both trees, {args.rounds} rounds)")
        print_planner(planner_times(old, args.rounds, args.planner_repeat))
        print("\n=== polytope stage, main's per-limb path vs this tree's, one process")
        print(run(HERE / "bench_polytope_stage.py"))
    print("\n=== whole-body QP tick (bench_wbqp.py --before)")
    print(run(HERE / "bench_wbqp.py", "--before", str(old)))
    print("=== closed loop (bench_closed_loop.py --before)")
    print(run(HERE / "bench_closed_loop.py", "--before", str(old), "--repeat", str(args.repeat)))
    if not (args.quick or args.no_components):
        for script in COMPONENTS:
            print(f"\n=== {script} (after)", flush=True)
            print(run(HERE / script))
    shutil.rmtree(old, ignore_errors=True)


if __name__ == "__main__":
    main()
