"""Tests of the torque zonotope (eq. 10-11), friction pyramid (eq. 12) and eq. 13."""

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from fallctl.errors import EmptyPolytopeError, ModelError, NonFiniteInputError, SingularLimbError
from fallctl.maths.polytope.force_map import LimbInputError
from fallctl.maths.polytope.limb import friction_pyramid, intersect, limb_polytope
from fallctl.maths.polytope.vertices import enumerate_vertices, remove_redundant_rows
from fallctl.maths.polytope.zonotope import (
    PARALLEL_TOL,
    DegenerateZonotopeError,
    merge_parallel_generators,
    torque_zonotope,
    zonotope_edges,
    zonotope_hrep_closed_form,
)
from fallctl.maths.polytope.zonotope_cdd import zonotope_hrep_cdd

MU = 0.7
WALL = np.radians(10.0)


def random_map(rng, n):
    """Limb-sized map: |C_ij| 1-30 1/m, torque limits 12-243 N m, d ~ 300 N."""
    C = rng.choice([-1.0, 1.0], size=(3, n)) * np.exp(rng.uniform(0.0, np.log(30.0), (3, n)))
    lim = np.exp(rng.uniform(np.log(12.0), np.log(243.0), n))
    return C, rng.normal(scale=300.0, size=3), -lim, lim


def random_rotation(rng):
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Q * np.sign(np.linalg.det(Q))


def wall_frame():
    """Contact frame of a wall inclined 10 deg from vertical, normal toward the robot (-x)."""
    n = np.array([-np.cos(WALL), 0.0, np.sin(WALL)])
    t2 = np.array([0.0, 1.0, 0.0])
    return np.column_stack((np.cross(t2, n), t2, n))


def box_images(C, d, lo, hi):
    """The 2^n torque-box vertices mapped through eq. 9."""
    n = C.shape[1]
    bits = (np.arange(2**n)[:, None] >> np.arange(n)) & 1
    return (lo + (hi - lo) * bits) @ C.T + d


def exact_support(w, C, d, lo, hi):
    """Support function of the exact (unmerged) zonotope in direction w."""
    return w @ (d + C @ (lo + hi) / 2) + np.abs(w @ (C * (hi - lo) / 2)).sum()


def lp_support(w, G, h):
    res = linprog(-w, A_ub=G, b_ub=h, bounds=[(None, None)] * 3, method="highs")
    assert res.status == 0
    return -res.fun


def assert_same_polytope(G, h, points, scale, tol=1e-9):
    """``{G x <= h}`` equals conv(points): each row supports the points, each vertex is in."""
    hull = ConvexHull(points)
    assert np.abs((G @ points.T).max(axis=1) - h).max() <= tol * scale
    V = enumerate_vertices(G, h, method="brute_force")[0]
    assert (hull.equations[:, :3] @ V.T + hull.equations[:, 3:]).max() <= tol * scale


def same_rows(G1, h1, G2, h2, scale, tol=1e-7):
    """The two H-representations have the same set of (unit normal, offset) rows."""

    def covered(Ga, ha, Gb, hb):
        return all(
            ((np.abs(Gb - g).max(axis=1) < tol) & (np.abs(hb - o) < tol * scale)).any()
            for g, o in zip(Ga, ha, strict=True)
        )

    return covered(G1, h1, G2, h2) and covered(G2, h2, G1, h1)


@pytest.mark.parametrize("n", [6, 7])
def test_closed_form_equals_convex_hull_of_box_images(n):
    rng = np.random.default_rng(n)
    for _ in range(40):
        C, d, lo, hi = random_map(rng, n)
        zon = zonotope_hrep_closed_form(*torque_zonotope(C, d, lo, hi))
        P = box_images(C, d, lo, hi)
        assert zon.n_merged == 0 and len(zon.h_act) == n * (n - 1)
        assert np.allclose(np.linalg.norm(zon.G_act, axis=1), 1.0)
        # Every facet is touched by a box vertex, every H-rep vertex is in the hull.
        assert_same_polytope(zon.G_act, zon.h_act, P, np.abs(P).max())


@pytest.mark.parametrize("n", [6, 7])
def test_cdd_path_equals_closed_form_or_falls_back(n):
    rng = np.random.default_rng(100 + n)
    methods = []
    for _ in range(40):
        C, d, lo, hi = random_map(rng, n)
        closed = zonotope_hrep_closed_form(*torque_zonotope(C, d, lo, hi))
        cdd_ = zonotope_hrep_cdd(C, d, lo, hi)
        methods.append(cdd_.method)
        scale = np.abs(closed.h_act).max()
        assert same_rows(cdd_.G_act, cdd_.h_act, closed.G_act, closed.h_act, scale)
        assert (cdd_.fallback_reason is None) == (cdd_.method == "cdd")
    assert methods.count("cdd") >= 30  # the reference path is mostly cdd's own output


def test_cdd_check_catches_every_wrong_conversion():
    # Float cdd drops facets on 1-2 % of random maps (measured); whenever the unchecked
    # output is wrong, the checked path must have fallen back.
    rng = np.random.default_rng(1)
    wrong = 0
    for trial in range(120):
        C, d, lo, hi = random_map(rng, 6 + trial % 2)
        closed = zonotope_hrep_closed_form(*torque_zonotope(C, d, lo, hi))
        raw = zonotope_hrep_cdd(C, d, lo, hi, check=False)
        scale = np.abs(closed.h_act).max()
        if not same_rows(raw.G_act, raw.h_act, closed.G_act, closed.h_act, scale):
            wrong += 1
            checked = zonotope_hrep_cdd(C, d, lo, hi)
            assert checked.method == "cdd->closed_form"
            assert checked.fallback_reason
            assert np.array_equal(checked.h_act, closed.h_act)
    assert wrong >= 1  # seed chosen so that float cdd fails at least once


def test_box_torques_map_inside_and_box_vertices_touch_facets():
    rng = np.random.default_rng(7)
    C, d, lo, hi = random_map(rng, 7)
    for zon in (
        zonotope_hrep_closed_form(*torque_zonotope(C, d, lo, hi)),
        zonotope_hrep_cdd(C, d, lo, hi),
    ):
        tau = rng.uniform(lo, hi, size=(2000, 7))
        F = tau @ C.T + d
        scale = np.abs(zon.h_act).max()
        assert (zon.G_act @ F.T - zon.h_act[:, None]).max() <= 1e-9 * scale
        P = box_images(C, d, lo, hi)
        tight = np.abs(zon.G_act @ P.T - zon.h_act[:, None]) <= 1e-9 * scale
        assert tight.sum(axis=1).min() >= 4  # each facet is a parallelogram of box images


def symmetric_leg(rng, eps=1e-6):
    """A 3x6 map whose hip-yaw, hip-roll and ankle-roll columns are parallel to ~eps."""
    C, d, lo, hi = random_map(rng, 6)
    u = C[:, 0] / np.linalg.norm(C[:, 0])
    for k, scale in ((3, -0.6), (5, 1.4)):
        noise = rng.normal(size=3)
        C[:, k] = scale * C[:, 0] + eps * np.linalg.norm(C[:, 0]) * (noise - (noise @ u) * u)
    return C, d, lo, hi


def test_near_parallel_generators_are_merged_and_exact():
    rng = np.random.default_rng(11)
    W = rng.normal(size=(60, 3))
    W /= np.linalg.norm(W, axis=1)[:, None]
    for _ in range(5):
        C, d, lo, hi = symmetric_leg(rng)
        centre, gens = torque_zonotope(C, d, lo, hi)
        zon = zonotope_hrep_closed_form(centre, gens)
        assert zon.n_merged == 2 and zon.generators.shape == (3, 4)
        bound = PARALLEL_TOL * np.abs(gens).sum()
        V = enumerate_vertices(zon.G_act, zon.h_act, method="brute_force")[0]
        for w in W:
            exact = exact_support(w, C, d, lo, hi)
            merged = (V @ w).max()
            assert exact - bound <= merged <= exact + 1e-9 * np.abs(zon.h_act).max()
        # The paper's path must also be right here, whichever way it went.
        ref = zonotope_hrep_cdd(C, d, lo, hi)
        for w in W[:10]:
            assert lp_support(w, ref.G_act, ref.h_act) == pytest.approx(
                exact_support(w, C, d, lo, hi), abs=bound
            )


def test_symmetric_leg_polytope_is_exact_up_to_the_merge():
    # Parallel roll/yaw columns and nearly coplanar pitch columns (1e-6), as in a symmetric
    # stance: eq. 13 must still be a consistent H/V pair, within the merge bound of the exact
    # (unmerged) zonotope intersected with the pyramid.
    rng = np.random.default_rng(16)
    W = rng.normal(size=(10, 3))
    W /= np.linalg.norm(W, axis=1)[:, None]
    built = 0
    for k in range(4):
        C, d, lo, hi = symmetric_leg(rng)
        C[:, 4] = 0.8 * C[:, 1] - 0.4 * C[:, 2] + 1e-6 * np.abs(C).max() * rng.normal(size=3)
        E = random_rotation(rng) if k else np.eye(3)
        try:
            poly = limb_polytope("lf", C, d, lo, hi, MU, E)
        except EmptyPolytopeError:
            continue
        scale = np.abs(poly.h_act).max()
        slack = poly.G_c @ poly.vertices.T - poly.h_c[:, None]
        assert slack.max() <= 1e-9 * scale
        assert ((np.abs(slack) <= 1e-9 * scale).sum(axis=1) >= 3).all()
        gens = C * (hi - lo) / 2
        centre = d + C @ (lo + hi) / 2
        bound = PARALLEL_TOL * np.abs(gens).sum()
        for w in W:
            # Exact support of {z + G s : |s| <= 1, G_f (z + G s) <= 0}: an LP over s.
            res = linprog(
                -(w @ gens),
                A_ub=poly.G_f @ gens,
                b_ub=-poly.G_f @ centre,
                bounds=[(-1.0, 1.0)] * 6,
                method="highs",
            )
            exact = w @ centre - res.fun
            assert exact - bound <= (poly.vertices @ w).max() <= exact + 1e-9 * scale
        built += 1
    assert built >= 3


def test_merge_sums_lengths_along_the_common_direction():
    g = np.array([[10.0, 0.0, 0.0], [-5.0, 3e-7, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 4.0]]).T
    merged = merge_parallel_generators(g)
    assert merged.shape == (3, 3)
    assert np.linalg.norm(merged[:, 0]) == pytest.approx(15.0, rel=1e-12)
    assert np.array_equal(merged[:, 1:], g[:, 2:])


def test_coplanar_triple_gives_one_plane():
    rng = np.random.default_rng(12)
    C, d, lo, hi = random_map(rng, 6)
    C[:, 3] = 0.5 * C[:, 4] - 2.0 * C[:, 5]  # exactly coplanar with columns 4 and 5
    zon = zonotope_hrep_closed_form(*torque_zonotope(C, d, lo, hi))
    assert len(zon.h_act) == 2 * (15 - 2)  # the 3 pairs of the triple share one plane
    P = box_images(C, d, lo, hi)
    assert_same_polytope(zon.G_act, zon.h_act, P, np.abs(P).max())


def test_flat_zonotope_raises():
    rng = np.random.default_rng(13)
    C, d, lo, hi = random_map(rng, 6)
    C[2] = 0.3 * C[0] - C[1]  # all generators in one plane
    with pytest.raises(DegenerateZonotopeError, match="limb 'lf'.*degenerate") as info:
        limb_polytope("lf", C, d, lo, hi, MU, np.eye(3))
    assert isinstance(info.value, SingularLimbError)


def test_zonotope_vertex_and_edge_counts():
    # General position: m^2 - m + 2 vertices, m (m - 1) facets, so 2 m (m - 1) edges.
    rng = np.random.default_rng(14)
    for m in (3, 6, 7):
        C, d, lo, hi = random_map(rng, m)
        centre, gens = torque_zonotope(C, d, lo, hi)
        A, B = zonotope_edges(zonotope_hrep_closed_form(centre, gens))
        assert len(A) == 2 * m * (m - 1)
        assert len(np.unique(np.round(np.vstack((A, B)), 6), axis=0)) == m * m - m + 2
        # Each edge is a generator: its ends differ by 2 g_k.
        diff = (B - A) / 2.0
        match = np.abs(np.abs(diff @ gens) - np.einsum("ij,ij->i", diff, diff)[:, None])
        assert (match.min(axis=1) < 1e-9 * np.abs(gens).max() ** 2).all()


def test_friction_pyramid_horizontal_is_eq12():
    G_f = friction_pyramid(MU, np.eye(3))
    eq12 = np.array([[-1, 0, -MU], [1, 0, -MU], [0, -1, -MU], [0, 1, -MU]], dtype=float)
    assert np.array_equal(G_f, eq12)


def test_friction_pyramid_on_a_10_degree_wall():
    E = wall_frame()
    t1, t2, n = E.T
    assert np.allclose(n, [-np.cos(WALL), 0.0, np.sin(WALL)])
    G_f = friction_pyramid(MU, E)
    expected = np.array([-t1 - MU * n, t1 - MU * n, -t2 - MU * n, t2 - MU * n])
    assert np.allclose(G_f, expected, atol=1e-15)
    rng = np.random.default_rng(15)
    F = rng.normal(scale=100.0, size=(5000, 3))
    in_cone = (np.abs(F @ t1) <= MU * (F @ n)) & (np.abs(F @ t2) <= MU * (F @ n))
    assert np.array_equal((G_f @ F.T <= 0.0).all(axis=0), in_cone)
    assert in_cone.any() and not in_cone.all()
    assert (G_f @ (100.0 * n) < 0.0).all()  # a push off the wall is inside
    assert (G_f @ np.array([0.0, 0.0, 100.0]) > 0.0).any()  # vertical support is not


def random_limb_polytopes(rng, n, count=25):
    """(C, d, lo, hi, E) and the polytope of ``count`` random limbs (walls and random
    contact frames), those with an empty intersection left out."""
    for k in range(count):
        C, d, lo, hi = random_map(rng, n)
        E = wall_frame() if k % 3 == 0 else random_rotation(rng)
        try:
            yield (C, d, lo, hi, E), limb_polytope("rh", C, d, lo, hi, MU, E)
        except EmptyPolytopeError:
            continue


@pytest.mark.parametrize("n", [6, 7])
def test_intersection_h_and_v_representations_agree(n):
    rng = np.random.default_rng(20 + n)
    W = rng.normal(size=(8, 3))
    W /= np.linalg.norm(W, axis=1)[:, None]
    built = checked = fast = 0
    for (C, d, lo, hi, _), poly in random_limb_polytopes(rng, n):
        V, G_c, h_c = poly.vertices, poly.G_c, poly.h_c
        scale = np.abs(poly.h_act).max()
        slack = G_c @ V.T - h_c[:, None]
        assert slack.max() <= 1e-9 * scale
        assert ((np.abs(slack) <= 1e-9 * scale).sum(axis=1) >= 3).all()  # no redundant row
        assert np.allclose(np.linalg.norm(G_c, axis=1), 1.0)
        # Every facet of conv(V) is a row of G_c.
        for eq in ConvexHull(V).equations:
            assert (
                (np.abs(G_c - eq[:3]).max(axis=1) < 1e-7) & (np.abs(h_c + eq[3]) < 1e-7 * scale)
            ).any()
        # conv(V) is the zonotope intersected with the pyramid (LP on all stacked rows).
        G_all = np.vstack((poly.G_act, poly.G_f))
        h_all = np.concatenate((poly.h_act, np.zeros(4)))
        for w in W:
            assert (V @ w).max() == pytest.approx(lp_support(w, G_all, h_all), abs=1e-9 * scale)
        # Torques whose force obeys friction map inside eq. 13.
        F = rng.uniform(lo, hi, size=(3000, n)) @ C.T + d
        F = F[(poly.G_f @ F.T <= 0.0).all(axis=0)]
        assert (G_c @ F.T - h_c[:, None]).max(initial=-np.inf) <= 1e-9 * scale
        checked += len(F)
        built += 1
        fast += poly.vertex_method == "edges"
    assert built >= 15 and checked > 1000
    assert fast == built  # generic maps never need the cdd fallback


@pytest.mark.parametrize("n", [6, 7])
def test_deferred_vertices_keep_every_facet_and_only_redundant_extra_rows(n):
    """enumerate_vertices=False: the screened rows hold every facet of the eager polytope
    (same unit normal, same offset), each extra row holds on every vertex (redundant),
    the vertices read later are the eager ones, bit for bit; with the origin outside the
    zonotope the vertices are enumerated at once (the emptiness check needs them)."""
    rng = np.random.default_rng(40 + n)
    deferred = extra = 0
    for (C, d, lo, hi, E), eager in random_limb_polytopes(rng, n):
        lazy = limb_polytope("rh", C, d, lo, hi, MU, E, enumerate_vertices=False)
        scale = np.abs(eager.h_act).max()
        assert lazy.rows_screened == (eager.origin_margin_N > 1e-9 * scale)
        if not lazy.rows_screened:
            np.testing.assert_array_equal(lazy.G_c, eager.G_c)
            continue
        deferred += 1
        for g, o in zip(eager.G_c, eager.h_c, strict=True):
            match = (np.abs(lazy.G_c - g).max(axis=1) < 1e-12) & (np.abs(lazy.h_c - o) < 1e-9)
            assert match.sum() == 1
        slack = lazy.G_c @ eager.vertices.T - lazy.h_c[:, None]
        assert slack.max() <= 1e-9 * scale  # no row cuts the polytope
        extra += len(lazy.h_c) - len(eager.h_c)
        np.testing.assert_array_equal(lazy.vertices, eager.vertices)
        assert lazy.vertex_method == eager.vertex_method
    assert deferred >= 10 and extra > 0  # the screen does leave redundant rows
    outside = limb_polytope("rh", *box_limb([1000.0, 0.0, 0.0]), MU, E_X, enumerate_vertices=False)
    assert not outside.rows_screened and len(outside.h_c) == 6
    with pytest.raises(EmptyPolytopeError, match="limb 'lf'"):
        limb_polytope("lf", *box_limb([0.0, 0.0, -1000.0]), MU, np.eye(3), enumerate_vertices=False)


def test_vertex_enumeration_methods_agree():
    rng = np.random.default_rng(30)
    for _ in range(20):
        C, d, lo, hi = random_map(rng, 7)
        zon = zonotope_hrep_closed_form(*torque_zonotope(C, d, lo, hi))
        G = np.vstack((zon.G_act, friction_pyramid(MU, random_rotation(rng))))
        h = np.concatenate((zon.h_act, np.zeros(4)))
        V_cdd, method, _ = enumerate_vertices(G, h)
        V_bf = enumerate_vertices(G, h, method="brute_force")[0]
        if len(V_bf) == 0:
            assert len(V_cdd) == 0
            continue
        D = np.linalg.norm(V_cdd[:, None] - V_bf[None], axis=2)
        assert len(V_cdd) == len(V_bf)
        assert D.min(axis=1).max() <= 1e-9 * np.abs(h).max()
        norm = np.linalg.norm(G, axis=1)
        G_u, h_u = G / norm[:, None], h / norm
        G_r, h_r = remove_redundant_rows(G_u, h_u, V_bf)
        tight = (np.abs(G_u @ V_bf.T - h_u[:, None]) <= 1e-9 * np.abs(h).max()).sum(axis=1)
        assert len(h_r) == (tight >= 3).sum() < len(h)
        # Dropping the redundant rows leaves the same polytope.
        V_r = enumerate_vertices(G_r, h_r, method="brute_force")[0]
        assert len(V_r) == len(V_bf)
        assert (
            np.linalg.norm(V_r[:, None] - V_bf[None], axis=2).min(axis=1).max()
            <= 1e-9 * np.abs(h).max()
        )


def test_closed_form_and_cdd_paths_give_the_same_polytope():
    rng = np.random.default_rng(31)
    for k in range(10):
        C, d, lo, hi = random_map(rng, 6 + k % 2)
        E = random_rotation(rng)
        try:
            a = limb_polytope("lf", C, d, lo, hi, MU, E)
        except EmptyPolytopeError:
            continue
        b = limb_polytope("lf", C, d, lo, hi, MU, E, method="cdd")
        assert a.method == "closed_form" and b.method in ("cdd", "cdd->closed_form")
        assert len(a.vertices) == len(b.vertices)
        D = np.linalg.norm(a.vertices[:, None] - b.vertices[None], axis=2)
        assert D.min(axis=1).max() <= 1e-8 * np.abs(a.h_act).max()


def box_limb(d):
    """C = I with torque boxes of half-widths 10, 20, 30 N: the zonotope is an axis box."""
    half = np.array([10.0, 20.0, 30.0])
    return np.eye(3), np.asarray(d, dtype=float), -half, half


E_X = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # contact normal +x


def test_origin_outside_the_zonotope_is_reported():
    poly = limb_polytope("rh", *box_limb([1000.0, 0.0, 0.0]), MU, E_X)
    assert not poly.origin_in_zonotope
    assert poly.origin_margin_N == pytest.approx(-990.0)
    # The box lies inside the pyramid: eq. 13 is the box itself, the pyramid rows are redundant.
    assert len(poly.h_c) == 6 and len(poly.vertices) == 8
    assert np.allclose(np.sort(poly.vertices[:, 0]), [990.0] * 4 + [1010.0] * 4)


def test_origin_inside_the_zonotope_is_reported():
    poly = limb_polytope("rh", *box_limb([5.0, 0.0, 0.0]), MU, E_X)
    assert poly.origin_in_zonotope
    assert poly.origin_margin_N == pytest.approx(5.0)
    # x <= 15 caps the pyramid |y|, |z| <= mu x: the apex and four corners at mu 15 = 10.5.
    expected = np.array(
        [[0.0, 0.0, 0.0]] + [[15.0, sy * 10.5, sz * 10.5] for sy in (-1, 1) for sz in (-1, 1)]
    )
    assert len(poly.vertices) == 5
    assert np.allclose(np.sort(poly.vertices, axis=0), np.sort(expected, axis=0), atol=1e-9)
    assert len(poly.h_c) == 5  # the cap x <= 15 and the four pyramid faces


def test_empty_intersections_raise_per_limb():
    with pytest.raises(EmptyPolytopeError, match="limb 'lf'.*normal force"):
        limb_polytope("lf", *box_limb([0.0, 0.0, -1000.0]), MU, np.eye(3))
    with pytest.raises(EmptyPolytopeError, match="limb 'lf'.*violates one by") as info:
        limb_polytope("lf", *box_limb([1000.0, 0.0, 50.0]), MU, np.eye(3))
    assert info.value.limb == "lf"
    # The margin is the Chebyshev distance: x = 990 needs z >= 990 / mu, far from z <= 80.
    with pytest.raises(EmptyPolytopeError):
        intersect(*_box_rows([1000.0, 0.0, 50.0]), friction_pyramid(MU, np.eye(3)), limb="lf")


def _box_rows(d):
    zon = zonotope_hrep_closed_form(*torque_zonotope(*box_limb(d)))
    return zon.G_act, zon.h_act


@pytest.mark.parametrize(
    ("change", "error", "pattern"),
    [
        (dict(tau_max=np.r_[10.0, 20.0, -30.0]), ModelError, "joint 2.*tau_max - tau_min"),
        (dict(C_c=np.full((3, 3), np.nan)), NonFiniteInputError, "C_c"),
        (dict(C_c=np.eye(3)[:2]), LimbInputError, "C_c .* expected \\(3xn\\)"),
        (dict(d_c=np.zeros(4)), LimbInputError, "d_c"),
        (dict(tau_min=np.zeros(2)), LimbInputError, "tau_min"),
        (dict(tau_min=np.r_[-10.0, np.inf, -30.0]), NonFiniteInputError, "tau_min"),
        (dict(mu=-0.1), LimbInputError, "mu = -0.1 must be > 0"),
        (dict(mu=0.0), LimbInputError, "mu = 0 must be > 0"),
        (dict(E_c=np.diag([1.0, 1.0, -1.0])), LimbInputError, "E_c is not a rotation"),
        (dict(E_c=1.1 * np.eye(3)), LimbInputError, "E_c is not a rotation"),
        (dict(E_c=np.eye(2)), LimbInputError, "E_c"),
        (dict(method="qhull"), LimbInputError, "unknown zonotope method"),
    ],
)
def test_bad_inputs_name_the_limb_and_quantity(change, error, pattern):
    C, d, lo, hi = box_limb([5.0, 0.0, 100.0])
    args = dict(C_c=C, d_c=d, tau_min=lo, tau_max=hi, mu=MU, E_c=np.eye(3))
    args.update(change)
    method = args.pop("method", "closed_form")
    with pytest.raises(error, match="limb 'lh'.*" + pattern):
        limb_polytope("lh", method=method, **args)
