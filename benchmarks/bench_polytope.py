"""Cost of the torque-limited friction polytopes (eq. 9-13), per piece and for 4 limbs.

Random limb-sized maps: 3x6 legs (floor contact) and 3x7 arms (10 deg wall), |C_ij| 1-30 1/m,
torque limits 12-243 N m, d_c ~ 300 N. Each timing cycles through the same set of maps and
reports the median and p99 [us] over the repetitions.

    python benchmarks/bench_polytope.py [--reps 300] [--maps 20] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from fallctl.errors import EmptyPolytopeError
from fallctl.maths.polytope.force_map import limb_force_map
from fallctl.maths.polytope.limb import (
    friction_pyramid,
    friction_pyramid_edges,
    intersect,
    limb_polytope,
)
from fallctl.maths.polytope.vertices import enumerate_vertices, remove_redundant_rows
from fallctl.maths.polytope.zonotope import (
    torque_zonotope,
    zonotope_edges,
    zonotope_hrep_closed_form,
)
from fallctl.maths.polytope.zonotope_cdd import zonotope_hrep_cdd

MU = 0.7
WALL = np.radians(10.0)


def wall_frame():
    n = np.array([-np.cos(WALL), 0.0, np.sin(WALL)])
    t2 = np.array([0.0, 1.0, 0.0])
    return np.column_stack((np.cross(t2, n), t2, n))


def random_limb(rng, n, E):
    """A map whose polytope is not empty (resampled until it is)."""
    while True:
        C = rng.choice([-1.0, 1.0], (3, n)) * np.exp(rng.uniform(0.0, np.log(30.0), (3, n)))
        lim = np.exp(rng.uniform(np.log(12.0), np.log(243.0), n))
        case = (C, rng.normal(scale=300.0, size=3), -lim, lim, E)
        try:
            limb_polytope("x", *case[:4], MU, E)
            return case
        except EmptyPolytopeError:
            continue


def timed(fn, cases, reps):
    """Median and p99 [us] of fn(case) over reps calls cycling through cases."""
    for case in cases[:3]:
        fn(case)  # warm caches
    t = np.empty(reps)
    for k in range(reps):
        case = cases[k % len(cases)]
        t0 = time.perf_counter()
        fn(case)
        t[k] = time.perf_counter() - t0
    t *= 1e6
    return float(np.median(t)), float(np.percentile(t, 99))


def edge_lines(case):
    """Zonotope H-rep, edge lines and capped pyramid, as limb_polytope builds them."""
    C, d, lo, hi, E = case
    zon = zonotope_hrep_closed_form(*torque_zonotope(C, d, lo, hi))
    A, B = zonotope_edges(zon)
    U = (B - A) / np.linalg.norm(B - A, axis=1)[:, None]
    rays = friction_pyramid_edges(MU, E)
    lines = (np.vstack((A, np.zeros((4, 3)))), np.vstack((U, rays)))
    cap = E[:, 2] @ zon.centre + np.abs(E[:, 2] @ zon.generators).sum()
    outer = np.vstack((np.zeros(3), rays * cap * np.sqrt(1.0 + 2.0 * MU * MU)))
    return zon, lines, outer


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=300)
    parser.add_argument("--maps", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    legs = [random_limb(rng, 6, np.eye(3)) for _ in range(args.maps)]
    arms = [random_limb(rng, 7, wall_frame()) for _ in range(args.maps)]
    rows = []

    def add(name, fn, cases):
        med, p99 = timed(fn, cases, args.reps)
        rows.append((name, med, p99))
        return med, p99

    for label, cases in (("leg 3x6", legs), ("arm 3x7", arms)):
        n = cases[0][0].shape[1]
        A = [np.random.default_rng(k).normal(size=(n, n)) for k in range(len(cases))]
        fm_cases = [
            (a @ a.T + n * np.eye(n), c[0][:, :n] * 0.02, np.ones(3), np.ones(n))
            for a, c in zip(A, cases, strict=True)
        ]
        add(f"{label} force map (eq. 9)", lambda f: limb_force_map("x", *f), fm_cases)
        cf = add(
            f"{label} zonotope closed form",
            lambda c: zonotope_hrep_closed_form(*torque_zonotope(*c[:4])),
            cases,
        )
        raw = add(
            f"{label} zonotope cdd, unchecked",
            lambda c: zonotope_hrep_cdd(*c[:4], check=False),
            cases,
        )
        chk = add(f"{label} zonotope cdd, checked", lambda c: zonotope_hrep_cdd(*c[:4]), cases)
        rows.append(
            (f"{label}   ratio unchecked cdd / closed form", raw[0] / cf[0], raw[1] / cf[1])
        )
        rows.append((f"{label}   ratio checked cdd / closed form", chk[0] / cf[0], chk[1] / cf[1]))
        prepared = [(*edge_lines(c), friction_pyramid(MU, c[4])) for c in cases]
        add(
            f"{label} eq. 13 intersect, edges path",
            lambda p: intersect(p[0].G_act, p[0].h_act, p[3], outer_vertices=p[2], edge_lines=p[1]),
            prepared,
        )
        add(
            f"{label} eq. 13 intersect, cdd path",
            lambda p: intersect(p[0].G_act, p[0].h_act, p[3], outer_vertices=p[2]),
            prepared,
        )
        stacked = [
            (np.vstack((p[0].G_act, p[3])), np.concatenate((p[0].h_act, np.zeros(4))))
            for p in prepared
        ]
        add(f"{label} all rows, vertices: cdd", lambda s: enumerate_vertices(*s), stacked)
        add(
            f"{label} all rows, vertices: brute force",
            lambda s: enumerate_vertices(*s, method="brute_force"),
            stacked,
        )
        reduced = []
        for G, h in stacked:
            norm = np.linalg.norm(G, axis=1)
            G, h = G / norm[:, None], h / norm
            reduced.append((G, h, enumerate_vertices(G, h)[0]))
        add(f"{label} redundancy removal", lambda r: remove_redundant_rows(*r), reduced)
        add(
            f"{label} limb_polytope closed form",
            lambda c: limb_polytope("x", *c[:4], MU, c[4]),
            cases,
        )
        add(
            f"{label} limb_polytope cdd",
            lambda c: limb_polytope("x", *c[:4], MU, c[4], method="cdd"),
            cases,
        )

    batch = [legs[k : k + 2] + arms[k : k + 2] for k in range(0, args.maps - 1, 2)]
    for method in ("closed_form", "cdd"):
        add(
            f"batch of 4 limbs, {method}",
            lambda b, m=method: [limb_polytope("x", *c[:4], MU, c[4], method=m) for c in b],
            batch,
        )
    rows.append(
        ("batch   ratio cdd / closed form", rows[-1][1] / rows[-2][1], rows[-1][2] / rows[-2][2])
    )

    print(f"{args.reps} repetitions over {args.maps} maps per limb type [us]")
    print(f"{'':48s} {'median':>10s} {'p99':>10s}")
    for name, med, p99 in rows:
        if "ratio" in name:
            print(
                f"{name:44s} {med:9.1f}x {p99:9.1f}x" if p99 == p99 else f"{name:44s} {med:9.1f}x"
            )
        else:
            print(f"{name:44s} {med:10.0f} {p99:10.0f}")


if __name__ == "__main__":
    main()
