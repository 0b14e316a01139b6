"""Run every benchmark in turn: ``python benchmarks/run_all.py`` (a few minutes)."""

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
for script in (
    "bench_polytope.py",
    "bench_fdqp.py",
    "bench_lmpc.py",
    "bench_planner.py",
    "bench_wbqp.py",
    "bench_closed_loop.py",
):
    print(f"\n=== {script}", flush=True)
    subprocess.run([sys.executable, str(HERE / script)], check=True, cwd=HERE)
