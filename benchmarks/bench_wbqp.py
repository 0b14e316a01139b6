"""Benchmark of the whole-body QP tick (eq. 1) on the recorded ticks of the wall fall.

Run: ``python benchmarks/bench_wbqp.py [--refresh] [--no-pin] [--before SRC] [--repeat N]
[--solvers daqp osqp clarabel] [--offsets RAD]``

Replays every 5 ms tick of the paper's wall fall (adaptive-mpc, ``benchmarks/recorded.py``)
through a fresh WholeBodyQP, warm-started from tick to tick as in the diagram, one OpenBLAS
thread as in the diagram. Prints the median and p99 of the solve (OSQP through Drake) and
of the whole tick (matrix updates + solve + result), standard and adaptive modes apart.
With ``--before SRC`` (a fallctl source tree, e.g. ``git archive`` of main) the old
``WholeBodyQP`` replays the same ticks in the same run, tick by tick alternately, and the
ratios new / old are printed, with the largest differences of the answers; not a test.
With ``--solvers`` one QP per ``wbqp.solver`` replays the same ticks, alternately, and each
solver's answers are compared with the first's (CoM acceleration J_com qddot + Jdot v).
``--offsets RAD`` sets ``wbqp.reference_offset_rad`` of this tree's QPs (0: eq. 1's fixed
reference, the law a tree before the moving references solves, for a same-law ratio).
"""

import argparse
import dataclasses
import importlib.util
import os
import sys
import time
from pathlib import Path

import numpy as np
from recorded import load

from fallctl.diagrams.threads import limit_blas_threads
from fallctl.maths.wbqp.qp import WbqpConfig, WholeBodyQP


def load_old_qp(src: str):
    """The WholeBodyQP class of the fallctl tree at ``src``, with that tree's own maths.

    ``fallctl.maths`` is imported again from ``src`` (its modules swapped out of
    ``sys.modules`` while it loads, then put back), so the old QP runs with the helpers of
    its own tree (steps, servo bound, dense QP reader) even where their signatures have
    changed since; the rest of fallctl (errors) is this tree's.
    """
    import fallctl.maths as maths

    prefix = "fallctl.maths."
    saved_path = list(maths.__path__)
    saved = {k: v for k, v in sys.modules.items() if k.startswith(prefix)}
    for name in saved:
        del sys.modules[name]
    maths.__path__[:] = [str(Path(src) / "fallctl" / "maths")]
    try:
        module = importlib.import_module("fallctl.maths.wbqp.qp")
    finally:
        for name in [k for k in sys.modules if k.startswith(prefix)]:
            del sys.modules[name]
        sys.modules.update(saved)
        maths.__path__[:] = saved_path
        for name, mod in saved.items():
            if name.count(".") == 2:
                setattr(maths, name.rsplit(".", 1)[1], mod)
    return module.WholeBodyQP


def _stats(ms: np.ndarray) -> str:
    return f"median {np.median(ms):6.3f} ms p99 {np.percentile(ms, 99):6.3f} ms"


def replay(qps: dict, calls, repeat: int):
    """Per QP name: {'solve'|'tick': {adaptive: [s]}}, and the results of the last pass."""
    times = {k: {"solve": {False: [], True: []}, "tick": {False: [], True: []}} for k in qps}
    results = {k: [] for k in qps}
    for rep in range(repeat):
        for args, kwargs in calls:
            for name, qp in qps.items():
                t0 = time.perf_counter()
                r = qp.solve(*args, **kwargs)
                times[name]["tick"][kwargs["adaptive"]].append(time.perf_counter() - t0)
                times[name]["solve"][kwargs["adaptive"]].append(r.solve_time_s)
                if rep == repeat - 1:
                    results[name].append(r)
    return times, results


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--refresh", action="store_true")
    parser.add_argument("--no-pin", action="store_true")
    parser.add_argument("--before", default=None, help="fallctl source tree to compare with")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--solvers", nargs="+", default=None, help="wbqp.solver values")
    parser.add_argument("--offsets", type=float, default=None, help="wbqp.reference_offset_rad")
    args = parser.parse_args()
    if not args.no_pin:
        os.sched_setaffinity(0, {0})
    limit_blas_threads(1)
    data = load(refresh=args.refresh)
    nv, joint_v_index, tau_max, compliant, max_points = data["qp_args"]
    H_diag = np.diag(data["qp_calls"][0][0][0])[joint_v_index]
    qp_args = (nv, joint_v_index, tau_max, compliant, H_diag, max_points)
    base = WbqpConfig() if args.offsets is None else WbqpConfig(reference_offset_rad=args.offsets)
    qps = {"after": WholeBodyQP(*qp_args, config=base)}
    if args.solvers:
        qps = {
            name: WholeBodyQP(*qp_args, config=dataclasses.replace(base, solver=name))
            for name in args.solvers
        }
    if args.before:
        qps["before"] = load_old_qp(args.before)(*qp_args)
    times, results = replay(qps, data["qp_calls"], args.repeat)
    n = len(data["qp_calls"])
    print(f"whole-body QP: {n} recorded ticks x {args.repeat}, one core, one BLAS thread")
    for name, t in times.items():
        fails = sum(not r.success for r in results[name])
        print(f"-- {name}: {fails} failures")
        for mode in (False, True):
            solve, tick = np.array(t["solve"][mode]) * 1e3, np.array(t["tick"][mode]) * 1e3
            print(
                f"{'adaptive' if mode else 'standard':<9} {len(solve):4d} ticks: solve "
                f"{_stats(solve)} | tick {_stats(tick)}"
            )
        ticks = np.array(t["tick"][False] + t["tick"][True]) * 1e3
        print(f"all ticks: {_stats(ticks)} (target: median <= 0.7 ms, p99 <= 1.5 ms)")
    if "before" in qps:
        _compare(times, results)
    if args.solvers:
        _compare_solvers(times, results, data["qp_calls"], args.solvers)
    first = next(iter(qps.values()))
    print(f"acceleration rows needed: {first.n_accel_row_solves} of {n} ticks")


def _compare(times, results):
    for what in ("solve", "tick"):
        new = np.array(times["after"][what][False] + times["after"][what][True])
        old = np.array(times["before"][what][False] + times["before"][what][True])
        print(
            f"{what:<5} ratio after / before: median {np.median(new) / np.median(old):.2f}, "
            f"p99 {np.percentile(new, 99) / np.percentile(old, 99):.2f}"
        )
    pairs = list(zip(results["after"], results["before"], strict=True))
    d_tau = max(np.abs(a.tau - b.tau).max() for a, b in pairs)
    d_qdd = max(np.abs(a.qddot - b.qddot).max() for a, b in pairs)
    d_f = max(
        max((np.abs(fa - fb).max() for fa, fb in zip(a.forces, b.forces, strict=True)), default=0)
        for a, b in pairs
    )
    print(
        f"answers, largest difference over the ticks: tau {d_tau:.2e} N m, qddot "
        f"{d_qdd:.2e} rad/s^2, contact force {d_f:.2e} N"
    )


def _compare_solvers(times, results, calls, names):
    ref = names[0]
    t_ref = np.array(times[ref]["solve"][False] + times[ref]["solve"][True])
    for name in names[1:]:
        t = np.array(times[name]["solve"][False] + times[name]["solve"][True])
        d_com = [
            np.linalg.norm(kw["com"][2] @ (a.qddot - b.qddot))
            for (_, kw), a, b in zip(calls, results[name], results[ref], strict=True)
        ]
        print(
            f"{name} vs {ref}: solve time ratio median {np.median(t) / np.median(t_ref):.2f}, "
            f"p99 {np.percentile(t, 99) / np.percentile(t_ref, 99):.2f}; CoM acceleration "
            f"apart median {np.median(d_com):.3f}, max {np.max(d_com):.3f} m/s^2"
        )


if __name__ == "__main__":
    main()
