"""Benchmark of the FDQP (fallctl.fdqp): solve time per solver option, fresh build vs update.

Run: python benchmarks/bench_fdqp.py [--n 300]

Four-contact wall-like case (39 kg, sdot0 = (1, 0, -0.3) m/s): feet are friction pyramids
truncated by a box, hands box needles along the arm; vertices are jittered by 1 % at every
call, as the polytopes of a falling robot change from tick to tick. A second case trims the
foot polytopes with random halfspaces and adds points to the hand needles to reach ~20 points
per limb, the vertex count of the real torque-limited polytopes (the FDQP accepts any point
set; interior points only add variables). Each case is solved over the vertices
(``solve``, the paper's form) and over the facets of their convex hull (``solve_hrep``, the
planner's form: 8 variables per limb instead of 2 per vertex, but 2 rows per facet; the
robot's polytopes have 29-40 vertices and 22-31 facets, these synthetic cuts many more
facets per vertex). "in solvers" is ForceDistribution.solve_time (coefficient updates +
Solve calls); "update+solve" the whole call.
"""

import argparse
import sys
import time
from pathlib import Path

import cdd
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_fdqp import frame, halfspaces, needle  # noqa: E402  (the tests' polytope fixtures)

from fallctl.maths.fdqp.distribution import FdqpConfig, ForceDistributionQP, max_absorbable_k  # noqa: E402

M, SDOT0 = 39.0, np.array([1.0, 0.0, -0.3])


def h_to_v(A, b):
    mat = cdd.matrix_from_array(np.hstack([b[:, None], -A]), rep_type=cdd.RepType.INEQUALITY)
    return np.array(cdd.copy_generators(cdd.polyhedron_from_matrix(mat)).array)[:, 1:]


def limb_halfspaces(normal, mu, fn_max, ft_max):
    n, t1, t2 = frame(normal)
    A = np.array([t1 - mu * n, -t1 - mu * n, t2 - mu * n, -t2 - mu * n, n, t1, -t1, t2, -t2])
    return A, np.array([0, 0, 0, 0, fn_max] + [ft_max] * 4, float)


def wall_case(extra_cuts=0, seed=0):
    rng = np.random.default_rng(seed)
    A, b = limb_halfspaces((0, 0, 1), 0.7, 3100.0, 150.0)
    out = {
        "lh": needle((-1.0, 0.0, 0.35), 757.0, 245.0),
        "rh": needle((-1.0, 0.0, 0.35), 757.0, 245.0),
    }
    for c in ("lf", "rf"):
        if extra_cuts:
            # Cuts trimming the top corners of the foot polytope add vertices.
            th = rng.uniform(0, 2 * np.pi, extra_cuts)
            d = np.column_stack([np.cos(th), np.sin(th), np.full(extra_cuts, 0.05)])
            d /= np.linalg.norm(d, axis=1)[:, None]
            h = 0.9 * (d @ h_to_v(A, b).T).max(axis=1)
            out[c] = h_to_v(np.vstack([A, d]), np.concatenate([b, h]))
        else:
            out[c] = h_to_v(A, b)
    if extra_cuts:
        # Hands: the needle cut by a few halfspaces through its far end.
        a = frame((-1.0, 0.0, 0.35))[0]
        for c in ("lh", "rh"):
            hull = np.vstack([out[c], out[c][4:] * 0.9 + rng.normal(scale=20.0, size=(4, 3))])
            out[c] = np.vstack([hull, 600.0 * a + rng.normal(scale=30.0, size=(8, 3))])
    return out


def stats(ts):
    ts = np.asarray(ts) * 1e3
    return np.median(ts), np.percentile(ts, 99)


def run(case, n, rng):
    jitter = [
        {c: v * (1 + 0.01 * rng.standard_normal(v.shape)) for c, v in case.items()}
        for _ in range(n)
    ]
    facets = [halfspaces(V) for V in jitter]
    rows = {}
    for solver in ("two_stage", "clarabel"):
        cfg = FdqpConfig(solver=solver)
        for form in ("vertex", "hrep"):
            cases = jitter if form == "vertex" else facets

            def solve(qp, data, form=form):
                return (
                    qp.solve(data, M, SDOT0) if form == "vertex" else qp.solve_hrep(data, M, SDOT0)
                )

            qp = ForceDistributionQP(cfg)
            solve(qp, cases[0])  # build and warm caches
            upd, inner, ks = [], [], []
            for data in cases:
                t = time.perf_counter()
                r = solve(qp, data)
                upd.append(time.perf_counter() - t)
                inner.append(r.solve_time)
                ks.append(r.k)
            fresh = []
            for data in cases[: max(n // 3, 10)]:
                t = time.perf_counter()
                solve(ForceDistributionQP(cfg), data)
                fresh.append(time.perf_counter() - t)
            rows[f"{solver}/{form}"] = (stats(upd), stats(inner), stats(fresh), np.median(ks))
    lp = []
    for V in jitter[: max(n // 3, 10)]:
        t = time.perf_counter()
        max_absorbable_k(V, M, SDOT0)
        lp.append(time.perf_counter() - t)
    return rows, stats(lp)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int, default=300, help="solves per configuration")
    args = parser.parse_args()
    rng = np.random.default_rng(1)
    for name, case in (
        ("wall, 8-9 vertices/limb", wall_case()),
        ("wall, ~20 vertices/limb", wall_case(6)),
    ):
        counts = {c: len(v) for c, v in case.items()}
        facets = {c: len(h) for c, (_, h) in halfspaces(case).items()}
        rows, lp = run(case, args.n, rng)
        print(f"\n{name} {counts}, facets {facets}, n = {args.n}; times in ms (median / p99)")
        print(
            f"{'solver/form':<18} {'update+solve':>16} {'in solvers':>16} {'fresh build':>16} "
            f"{'fresh/upd':>9}  k [1/s]"
        )
        for solver, (upd, inner, fresh, k) in rows.items():
            print(
                f"{solver:<18} {upd[0]:7.3f} / {upd[1]:6.3f} {inner[0]:7.3f} / {inner[1]:6.3f} "
                f"{fresh[0]:7.3f} / {fresh[1]:6.3f} {fresh[0] / upd[0]:9.2f}  {k:.3f}"
            )
        for solver in ("two_stage", "clarabel"):
            ratio = rows[f"{solver}/hrep"][0][0] / rows[f"{solver}/vertex"][0][0]
            print(f"{solver}: H-form / vertex form (median update+solve): {ratio:.2f}")
        print(f"max_absorbable_k (fresh LP, Clp): {lp[0]:.3f} / {lp[1]:.3f}")


if __name__ == "__main__":
    main()
