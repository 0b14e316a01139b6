"""Benchmark of the whole-body QP tick (eq. 1) on the recorded ticks of the wall fall.

Run: ``python benchmarks/bench_wbqp.py [--refresh] [--no-pin]``

Replays every 5 ms tick of the paper's wall fall (adaptive-mpc, ``benchmarks/recorded.py``)
through a fresh WholeBodyQP, warm-started from tick to tick as in the diagram. Prints the
median and p99 of the solve (OSQP through Drake) and of the whole tick (matrix updates +
solve), standard and adaptive modes apart; not a test.
"""

import argparse
import os
import time

import numpy as np
from recorded import load

from fallctl.maths.wbqp.qp import WholeBodyQP


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--refresh", action="store_true")
    parser.add_argument("--no-pin", action="store_true")
    args = parser.parse_args()
    if not args.no_pin:
        os.sched_setaffinity(0, {0})
    data = load(refresh=args.refresh)
    nv, jv, tau_max, compliant, P = data["qp_args"]
    H0 = data["qp_calls"][0][0][0]
    qp = WholeBodyQP(nv, jv, tau_max, compliant, np.diag(H0)[jv], P)
    solve = {False: [], True: []}
    tick = {False: [], True: []}
    fails = 0
    for a, k in data["qp_calls"]:
        t0 = time.perf_counter()
        r = qp.solve(*a, **k)
        tick[k["adaptive"]].append(time.perf_counter() - t0)
        solve[k["adaptive"]].append(r.solve_time_s)
        fails += not r.success
    print(f"whole-body QP: {len(data['qp_calls'])} recorded ticks, {fails} failures")
    for mode in (False, True):
        s, t = np.array(solve[mode]) * 1e3, np.array(tick[mode]) * 1e3
        print(
            f"{'adaptive' if mode else 'standard':<9} {len(s):4d} ticks: solve median "
            f"{np.median(s):6.3f} ms p99 {np.percentile(s, 99):6.3f} ms | tick median "
            f"{np.median(t):6.3f} ms p99 {np.percentile(t, 99):6.3f} ms"
        )
    allt = np.array(tick[False] + tick[True]) * 1e3
    print(
        f"all ticks: median {np.median(allt):.3f} ms, p99 {np.percentile(allt, 99):.3f} ms "
        f"(target: median < 1 ms)"
    )


if __name__ == "__main__":
    main()
