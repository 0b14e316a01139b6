"""Benchmark of the limb MPCs (eq. 32-36) and the recombination (eq. 37).

Run: ``python benchmarks/bench_lmpc.py [--episodes 6] [--no-pin]``

Problems come from a reduced-model wall fall (39 kg, 1 m/s, tests/test_lmpc.py) re-planned
every 15 ms, with 5-46 polytope rows per limb like the real torque-limited polytopes.
One limb with each solver (``lmpc.solver``: DAQP, the default, and OSQP through Drake,
with OSQP's setup / iteration breakdown), then the four-limb modes with the default
solver. By default the process is pinned to one core; the thread mode is also run on all
cores. Prints medians, p99 and ratios; not a test.
"""

import argparse
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_lmpc import LIMBS, G, M, wall_fall_problems  # noqa: E402

from fallctl.maths.lmpc.limb import LimbMpc, LmpcConfig  # noqa: E402
from fallctl.maths.lmpc.multi import LimbMpcSet  # noqa: E402
from fallctl.maths.lmpc.recombine import recombine  # noqa: E402


def stats(name, samples, ref=None):
    ms = 1e3 * np.asarray(samples)
    med = np.median(ms)
    line = f"{name:<44} median {med:7.3f} ms  p99 {np.percentile(ms, 99):7.3f} ms"
    if ref is not None:
        line += f"  ratio {med / ref:5.2f}"
    print(line)
    return med


def episodes(n, seed=0):
    """Problem sequences: one per fall, re-planned until the CoM stops (at most 30)."""
    rng, config, out = np.random.default_rng(seed), LmpcConfig(), []
    for _ in range(n):
        solvers = LimbMpcSet(M, LIMBS, config)
        s, sdot, seq = np.array([0.0, 0.0, 0.7]), np.array([1.0, 0.0, -0.3]), []
        while len(seq) < 30 and np.linalg.norm(sdot) >= 0.01:
            problems = wall_fall_problems(s, sdot, extra=41, rng=rng)
            seq.append(problems)
            a = sum(r.U[0] for r in solvers.solve(problems)) / M + G
            s, sdot = s + 0.015 * sdot + 0.5 * 0.015**2 * a, sdot + 0.015 * a
        out.append(seq)
    return out


def bench_one_limb(eps, config):
    """Per-limb solve times; programs built once per robot and reset at each fall."""
    cold, warm, setup, solve, iters = [], [], [], [], []
    mpcs = {limb: LimbMpc(M, config, limb) for limb in LIMBS}
    for seq in eps:
        for problems in seq:
            for p in problems:
                t0 = time.perf_counter()
                mpcs[p.limb].solve(p, warm_start=False)
                cold.append(time.perf_counter() - t0)
    for seq in eps:
        for mpc in mpcs.values():
            mpc.reset()
        for problems in seq:
            for p in problems:
                mpc = mpcs[p.limb]
                t0 = time.perf_counter()
                r = mpc.solve(p)
                warm.append(time.perf_counter() - t0)
                iters.append(r.iterations)
                if config.solver != "osqp":
                    continue
                # Breakdown of the same warm solve (OSQP's own clock).
                mpc._U_prev = np.r_[r.U.ravel()[3:], r.U.ravel()[-3:]]  # noqa: SLF001
                mpc.update(p)
                osqp = mpc._solver  # noqa: SLF001
                res = osqp.osqp.Solve(mpc.program, mpc.initial_guess(), osqp.osqp_options)
                d = res.get_solver_details()
                setup.append(d.setup_time)
                solve.append(d.solve_time)
                mpc._U_prev = r.U.ravel()  # noqa: SLF001
    return cold, warm, setup, solve, iters


def bench_modes(eps, config, modes):
    """Per re-plan wall time of each mode; one LimbMpcSet per mode (own warm starts),
    modes interleaved in rotating order so that they share the machine's noise."""
    times = {m: [] for m in modes}
    sets = {m: LimbMpcSet(M, LIMBS, config, mode=m) for m in modes}
    for seq in eps:
        for solvers in sets.values():
            solvers.reset()
        for i, problems in enumerate(seq):
            for j in range(len(modes)):
                mode = modes[(i + j) % len(modes)]
                t0 = time.perf_counter()
                sets[mode].solve(problems)
                times[mode].append(time.perf_counter() - t0)
    for solvers in sets.values():
        solvers.close()
    return times


def gil_probe(eps):
    """Rate of a pure-Python counter thread while the main thread is inside one long
    ``OsqpSolver.Solve`` (20000 iterations), relative to its rate during a sleep."""
    config = LmpcConfig(eps_abs=1e-12, eps_rel=1e-12, max_iter=20000, solver="osqp")
    mpc = LimbMpc(M, config, "lh")
    mpc.update(eps[0][0][0])
    count, stop = [0], threading.Event()

    def spin():
        while not stop.is_set():
            count[0] += 1

    def rate(work):
        stop.clear()
        th = threading.Thread(target=spin)
        th.start()
        time.sleep(0.01)
        c0, t0 = count[0], time.perf_counter()
        work()
        c1, t1 = count[0], time.perf_counter()
        stop.set()
        th.join()
        return (c1 - c0) / (t1 - t0), t1 - t0

    osqp = mpc._solver  # noqa: SLF001
    solve_rate, dt = rate(lambda: osqp.osqp.Solve(mpc.program, None, osqp.osqp_options))
    sleep_rate, _ = rate(lambda: time.sleep(dt))
    return solve_rate / sleep_rate, dt


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=6)
    parser.add_argument("--no-pin", action="store_true", help="do not pin to one core")
    args = parser.parse_args()
    all_cores = os.sched_getaffinity(0)
    if not args.no_pin:
        os.sched_setaffinity(0, {min(all_cores)})
    print(f"cores: {sorted(os.sched_getaffinity(0))} of {sorted(all_cores)}")
    eps = episodes(args.episodes)
    n_rows = [len(p.h_c) for seq in eps for problems in seq for p in problems]
    print(f"{sum(len(s) for s in eps)} re-plans, polytope rows {min(n_rows)}-{max(n_rows)}")
    config = LmpcConfig()

    osqp = LmpcConfig(solver="osqp")
    print("\n-- one limb (45 variables, 15 m rows), OSQP through Drake")
    cold, warm_osqp, setup, solve, iters = bench_one_limb(eps, osqp)
    ref = stats("cold (no initial guess)", cold)
    ref_osqp = stats("warm (shifted previous plan)", warm_osqp, ref)
    stats("  of which OSQP setup (workspace, KKT)", setup)
    stats("  of which OSQP ADMM iterations", solve)
    print(f"{'  iterations':<44} median {np.median(iters):.0f}  p99 {np.percentile(iters, 99):.0f}")
    padded = bench_one_limb(eps, LmpcConfig(row_capacity=48, solver="osqp"))[1]
    stats("warm, rows padded to 48 (row_capacity=48)", padded, ref_osqp)
    print("\n-- one limb, DAQP reading the program (default), ratios to OSQP warm")
    cold, warm, _, _, iters = bench_one_limb(eps, config)
    stats("cold (no initial guess)", cold, ref_osqp)
    stats("warm (shifted previous plan)", warm, ref_osqp)
    print(f"{'  iterations':<44} median {np.median(iters):.0f}  p99 {np.percentile(iters, 99):.0f}")

    print(f"\n-- four limbs (lmpc.solver {config.solver})")
    times = bench_modes(eps, config, ("sequential", "threads", "stacked"))
    ref = stats("sequential", times["sequential"])
    stats("threads (2 workers)", times["threads"], ref)
    stats("stacked (one QP, 180 variables)", times["stacked"], ref)
    if not args.no_pin:
        os.sched_setaffinity(0, all_cores)
        both = bench_modes(eps, config, ("sequential", "threads"))
        ref2 = stats(f"sequential, {len(all_cores)} cores", both["sequential"])
        stats(f"threads (2 workers), {len(all_cores)} cores", both["threads"], ref2)
        kept, dt = gil_probe(eps)
        print(f"GIL: a Python thread keeps {kept:.0%} of its rate during a {dt * 1e3:.0f} ms Solve")
        os.sched_setaffinity(0, {min(all_cores)})

    print("\n-- recombination (eq. 37) of 4 plans + 3 samples at the 5 ms period")
    plans = [np.full((config.N, 3), 10.0 * i) for i in range(4)]
    rec = []
    for _ in range(2000):
        t0 = time.perf_counter()
        traj = recombine(np.zeros(3), np.ones(3), plans, M, config.T)
        for t in (0.0, 0.005, 0.010):
            traj.sample(t)
        rec.append(time.perf_counter() - t0)
    stats("recombine + 3 samples", rec)


if __name__ == "__main__":
    main()
