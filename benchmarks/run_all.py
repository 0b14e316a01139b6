"""Issue 13's table, before and after, in one run: ``python benchmarks/run_all.py``.

Options: ``--before REV`` (git revision of the "before" column, default ``main``),
``--repeat N`` (closed-loop runs per controller and tree, default 3), ``--quick`` (skip
the component benchmarks, print the WBQP and closed-loop rows only).

The before tree is ``git archive REV`` in a temporary folder, its ``diagrams/`` linked
as ``fallctl/diagrams`` and imported through PYTHONPATH. Each row is measured on both
trees in the same run (the WBQP ticks alternately, the closed-loop falls alternately),
so the ratios share the machine's load; absolute times on a shared 2-core machine are
noisy. The component benchmarks run after the table, as before (a few minutes).
"""

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
COMPONENTS = ("bench_polytope.py", "bench_fdqp.py", "bench_lmpc.py")
PLANNER_ROW = re.compile(
    r"^(whole step|polytopes|fdqp|lmpc)\s+median\s+([\d.]+) ms\s+p99\s+([\d.]+) ms"
)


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


def planner_rows(text: str) -> dict:
    """{row: (median ms, p99 ms)} from bench_planner.py's output."""
    rows = {}
    for line in text.splitlines():
        m = PLANNER_ROW.match(line.strip())
        if m:
            rows[m.group(1)] = (float(m.group(2)), float(m.group(3)))
    return rows


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--before", default="main")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    old = before_tree(args.before)
    print(f"before: {args.before} (in {old}); after: {ROOT}\n")
    if not args.quick:
        planner = {
            "before": planner_rows(run(old / "benchmarks" / "bench_planner.py", src=old)),
            "after": planner_rows(run(HERE / "bench_planner.py")),
        }
        print("=== planning step (bench_planner.py, each tree its own script)")
        print(f"{'':<12}{'before median / p99':>22}{'after median / p99':>22}{'ratio':>8}")
        for row in ("whole step", "polytopes", "fdqp", "lmpc"):
            b, a = planner["before"].get(row), planner["after"].get(row)
            if b and a:
                print(
                    f"{row:<12}{b[0]:10.2f} /{b[1]:8.2f} ms{a[0]:10.2f} /{a[1]:8.2f} ms"
                    f"{a[0] / b[0]:8.2f}"
                )
    print("\n=== whole-body QP tick (bench_wbqp.py --before)")
    print(run(HERE / "bench_wbqp.py", "--before", str(old)))
    print("=== closed loop (bench_closed_loop.py --before)")
    print(run(HERE / "bench_closed_loop.py", "--before", str(old), "--repeat", str(args.repeat)))
    if not args.quick:
        for script in COMPONENTS:
            print(f"\n=== {script} (after)", flush=True)
            print(run(HERE / script))
    shutil.rmtree(old, ignore_errors=True)


if __name__ == "__main__":
    main()
