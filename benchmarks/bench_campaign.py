"""Wall time of a campaign on the embedded Ray cluster against a sequential loop of its runs.

Run: ``python benchmarks/bench_campaign.py [--spec campaigns/wall_mc.yaml] [--samples 10]
[--controllers pd adaptive-mpc] [--jobs N]``

Runs the campaign (``run_campaign``, a fresh folder, Ray started inside the timing), then
the same (sample, controller) runs one after the other in this process (``run_task``,
one BLAS thread as in the workers), and prints both wall times, the throughput, their
ratio, the per-run medians and p99, and the peak RSS of the driver and of the workers.
Timings on a machine shared with other work are noisy: compare the ratio of one run.
"""

import os

for _k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_k, "1")  # before numpy: the sequential loop as the workers run

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import logging  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from fallctl.app.campaign import max_rss_mb, plan_runs, run_campaign, run_task  # noqa: E402
from fallctl.app.campaign_spec import load_campaign_spec  # noqa: E402
from fallctl.app.results import read_rows  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def _stats(values) -> str:
    v = np.asarray(values, float)
    return f"median {np.median(v):.2f} s, p99 {np.percentile(v, 99):.2f} s, n {len(v)}"


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--spec", default=str(ROOT / "campaigns" / "wall_mc.yaml"))
    parser.add_argument("--samples", type=int, default=10)
    parser.add_argument("--controllers", nargs="+", default=["pd", "adaptive-mpc"])
    parser.add_argument("--jobs", type=int)
    parser.add_argument("--skip-sequential", action="store_true")
    args = parser.parse_args()
    logging.disable(logging.WARNING)
    spec = load_campaign_spec(args.spec, samples=args.samples)
    spec = dataclasses.replace(spec, controllers=tuple(args.controllers))
    out = Path(tempfile.mkdtemp(prefix="bench_campaign_"))
    t0 = time.perf_counter()
    done = run_campaign(spec, out, jobs=args.jobs, progress=False)
    campaign_s = time.perf_counter() - t0
    rows = read_rows(out)
    n = len(rows)
    print(f"campaign {spec.name}: {n} runs ({spec.samples} samples x {len(spec.controllers)})")
    print(f"  on Ray: {campaign_s:.1f} s in all (runs {done['wall_s']:.1f} s, the rest: Ray")
    print(f"  start, reading, report), {60 * n / campaign_s:.1f} runs/min")
    print(f"  per run in the workers: {_stats([r['run_wall_s'] for r in rows])}")
    print(f"  peak RSS: driver {done['driver_max_rss_mb']:.0f} MB, workers max ", end="")
    print(f"{max(r.get('worker_max_rss_mb') or 0 for r in rows):.0f} MB")
    if args.skip_sequential:
        return
    _, runs, _ = plan_runs(spec)
    t0 = time.perf_counter()
    walls = [run_task(r)["run_wall_s"] for r in runs]
    sequential_s = time.perf_counter() - t0
    print(f"  sequential loop: {sequential_s:.1f} s, {60 * len(runs) / sequential_s:.1f} runs/min")
    print(f"  per run, sequential: {_stats(walls)}; peak RSS then {max_rss_mb():.0f} MB")
    print(f"  speed-up of the campaign: {sequential_s / campaign_s:.2f}x (Ray start included)")


if __name__ == "__main__":
    main()
