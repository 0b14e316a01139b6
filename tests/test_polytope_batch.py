"""The planner's fast polytope path against the per-limb one: stacked force maps (eq. 9)
and cached friction pyramids (eq. 12) give the maps, rows and vertices of the reference."""

import numpy as np
import pytest

from fallctl.errors import (
    EmptyPolytopeError,
    FallctlError,
    ModelError,
    NonFiniteInputError,
    SingularLimbError,
)
from fallctl.maths.planner import ReducedModelPlanner, nearest_surfaces
from fallctl.maths.polytope.batch import limb_force_maps
from fallctl.maths.polytope.force_map import limb_force_map
from fallctl.maths.polytope.friction import (
    PyramidCache,
    friction_pyramid,
    friction_pyramid_edges,
)
from fallctl.maths.polytope.limb import limb_polytope
from fallctl.maths.polytope.limb_batch import limb_polytopes
from fallctl.maths.polytope.zonotope import PARALLEL_TOL
from fallctl.model.spec import LIMB_NAMES


def _terms(wall_impact):
    robot, snap, _ = wall_impact
    return {c: snap.limb_terms(robot, c) for c in LIMB_NAMES}


def test_stacked_force_maps_match_each_limb_alone(wall_impact):
    """Arms (7 joints) and legs (6) in two stacks: the same bits as eq. 9 limb by limb."""
    terms = _terms(wall_impact)
    assert len({t[0].shape[0] for t in terms.values()}) == 2  # two stacks
    stacked = limb_force_maps(terms)
    for c, (H_c, J_c, Jdot_v_c, c_c) in terms.items():
        alone = limb_force_map(c, H_c, J_c, Jdot_v_c, c_c)
        got = stacked[c]
        assert got.C_c.shape == alone.C_c.shape == J_c.shape
        np.testing.assert_array_equal(got.C_c, alone.C_c)
        np.testing.assert_array_equal(got.d_c, alone.d_c)
        np.testing.assert_array_equal(got.Lambda_c, alone.Lambda_c)
        assert got.J_c_condition == alone.J_c_condition
        # Eq. 9's defining identity, independently of either computation: at zero torque
        # and the limb's acceleration from eq. 7, eq. 8 holds.
        F = got.d_c
        qddot = np.linalg.solve(H_c, J_c.T @ F - c_c)
        np.testing.assert_allclose(J_c @ qddot + Jdot_v_c, 0.0, atol=1e-9 * np.abs(F).max())


def test_stacked_force_maps_keep_errors_per_limb(wall_impact):
    terms = _terms(wall_impact)
    H, J, Jd, c = terms["lf"]
    bad = dict(terms)
    bad["lf"] = (-H, J, Jd, c)  # not positive definite
    bad["rh"] = (terms["rh"][0], terms["rh"][1], np.array([np.nan, 0, 0]), terms["rh"][3])
    J_flat = J.copy()
    J_flat[2] = J_flat[1]  # rank 2: singular
    bad["rf"] = (terms["rf"][0], J_flat, terms["rf"][2], terms["rf"][3])
    out = limb_force_maps(bad)
    assert list(out) == list(terms)
    assert isinstance(out["lf"], ModelError) and "'lf'" in str(out["lf"])
    assert isinstance(out["rh"], NonFiniteInputError) and "'rh'" in str(out["rh"])
    assert isinstance(out["rf"], SingularLimbError) and out["rf"].limb == "rf"
    alone = limb_force_map("lh", *terms["lh"])
    np.testing.assert_array_equal(out["lh"].C_c, alone.C_c)


def test_cached_pyramid_is_eq_12_and_still_checks_its_inputs():
    E = np.linalg.qr(np.random.default_rng(3).normal(size=(3, 3)))[0]
    E *= np.sign(np.linalg.det(E))
    cache = PyramidCache()
    G_f, edges = cache.get(0.7, E, limb="lh")
    assert cache.get(0.7, E.copy(), limb="rh")[0] is G_f  # same values: same entry
    np.testing.assert_array_equal(G_f, friction_pyramid(0.7, E))
    np.testing.assert_array_equal(edges, friction_pyramid_edges(0.7, E))
    assert np.all(np.abs(G_f @ edges.T).max(axis=1) > 0)
    # Each edge lies on two of the pyramid's planes and inside the other two.
    assert np.all((np.abs(G_f @ edges.T) < 1e-12).sum(axis=1) == 2)
    with pytest.raises(ValueError):
        G_f[0, 0] = 1.0  # shared: read-only
    with pytest.raises(Exception, match="'lf'.*mu"):
        cache.get(-0.1, E, limb="lf")
    with pytest.raises(Exception, match="'lf'.*rotation"):
        cache.get(0.7, 2.0 * E, limb="lf")


def test_planner_polytopes_match_the_per_limb_reference(wall_impact):
    """The planner's stage (stacked maps, cached pyramids, vertices deferred) against the
    per-limb path (limb_polytope with its own map and a fresh pyramid): the same bits;
    and against cdd's zonotope (the paper's path): each inside the other's facets, to the
    merge of parallel generators (Hausdorff <= PARALLEL_TOL sum |g_k|)."""
    robot, snap, surfaces = wall_impact
    planner = ReducedModelPlanner(robot)
    near = nearest_surfaces(snap, surfaces)
    step = planner.new_step(snap, LIMB_NAMES)
    planner.polytopes(snap, LIMB_NAMES, near, 0.7, step)
    assert set(step.polytopes) == set(LIMB_NAMES), step.limb_errors
    for c in LIMB_NAMES:
        fmap = limb_force_map(c, *snap.limb_terms(robot, c))
        tau = robot.tau_max[robot.limb_joints[c]]
        args = (c, fmap.C_c, fmap.d_c, -tau, tau, 0.7, near[c].E)
        ref = limb_polytope(*args, pyramids=PyramidCache(), enumerate_vertices=False)
        got = step.polytopes[c]
        assert got.rows_screened
        scale = np.abs(ref.h_c).max()
        assert got.vertices.shape == ref.vertices.shape and got.G_c.shape == ref.G_c.shape
        np.testing.assert_array_equal(got.vertices, ref.vertices)
        np.testing.assert_array_equal(got.G_c, ref.G_c)
        np.testing.assert_array_equal(got.h_c, ref.h_c)
        cdd = limb_polytope(*args, method="cdd", pyramids=PyramidCache())
        merge = PARALLEL_TOL * np.abs(fmap.C_c * tau).sum() + 1e-9 * scale
        assert (cdd.G_c @ got.vertices.T - cdd.h_c[:, None]).max() < merge
        assert (got.G_c @ cdd.vertices.T - got.h_c[:, None]).max() < merge


def _polytope_requests(wall_impact, mu=0.7):
    """limb -> limb_polytope's inputs at the wall impact (the planner's own)."""
    robot, snap, surfaces = wall_impact
    maps = limb_force_maps(_terms(wall_impact))
    out = {}
    for c in LIMB_NAMES:
        tau_max = robot.tau_max[robot.limb_joints[c]]
        surface = surfaces[robot.spec.limb(c).surface]
        out[c] = (maps[c].C_c, maps[c].d_c, -tau_max, tau_max, mu, surface.E)
    return out


def _assert_same_polytope(got, ref):
    for field in ("G_c", "h_c", "G_act", "h_act", "G_f", "origin_margin_N"):
        np.testing.assert_array_equal(getattr(got, field), getattr(ref, field), err_msg=field)
    for field in ("method", "n_generators", "n_merged", "rows_screened", "origin_in_zonotope"):
        assert getattr(got, field) == getattr(ref, field), field
    np.testing.assert_array_equal(got.vertices, ref.vertices)  # deferred, then enumerated


@pytest.fixture
def per_limb_calls(monkeypatch):
    """The limbs limb_polytopes hands to limb_polytope (off its stacked path)."""
    import fallctl.maths.polytope.limb_batch as limb_batch

    calls = []

    def counted(limb, *args, **kwargs):
        calls.append(limb)
        return limb_polytope(limb, *args, **kwargs)

    monkeypatch.setattr(limb_batch, "limb_polytope", counted)
    return calls


def test_stacked_polytopes_match_each_limb_alone(wall_impact, per_limb_calls):
    """Eq. 10-13 for arms and legs stacked: limb_polytope's rows, offsets and (deferred)
    vertices to the bit, at the wall impact and under random torque limits and surfaces."""
    requests = _polytope_requests(wall_impact)
    got = limb_polytopes(requests)
    assert per_limb_calls == []  # all four on the stacked path
    for c, args in requests.items():
        _assert_same_polytope(got[c], limb_polytope(c, *args, enumerate_vertices=False))
    rng = np.random.default_rng(5)
    for _ in range(5):
        varied = {}
        for c, (C, d, lo, hi, _mu, _E) in requests.items():
            lo = lo * rng.uniform(0.5, 1.5, len(lo))  # asymmetric limits: a moved centre
            hi = hi * rng.uniform(0.5, 1.5, len(hi))
            Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
            varied[c] = (C, d, lo, hi, rng.uniform(0.3, 1.2), Q * np.sign(np.linalg.det(Q)))
        got = limb_polytopes(varied)
        assert per_limb_calls == []
        for c, args in varied.items():
            try:
                ref = limb_polytope(c, *args, enumerate_vertices=False)
            except FallctlError as exc:
                assert type(got[c]) is type(exc) and str(got[c]) == str(exc)
                continue
            _assert_same_polytope(got[c], ref)


def test_stacked_polytopes_hand_the_unusual_limbs_to_the_per_limb_path(wall_impact, per_limb_calls):
    """Parallel generators (merged), a zero-length one, the origin outside the zonotope
    (vertices enumerated), a bad friction coefficient and a NaN: each limb gets exactly
    what limb_polytope gives it, result or named error, and the others are unaffected."""
    requests = _polytope_requests(wall_impact)
    C, d, lo, hi, mu, E = requests["lh"]
    parallel = C.copy()
    parallel[:, 1] = 2.0 * parallel[:, 0]
    zero = C.copy()
    zero[:, 2] = 0.0
    C_r, d_r, lo_r, hi_r, mu_r, E_r = requests["rh"]
    far = d_r - 1e6 * E_r[:, 2]  # pulled off the surface: the origin outside
    Cf, df, lof, hif, muf, Ef = requests["lf"]
    nan = Cf.copy()
    nan[0, 0] = np.nan
    cases = {
        "lh": (parallel, d, lo, hi, mu, E),
        "rh": (C_r, far, lo_r, hi_r, mu_r, E_r),
        "lf": (nan, df, lof, hif, muf, Ef),
        "rf": (*requests["rf"][:4], -0.5, requests["rf"][5]),
    }
    for extra in ({}, {"lh": (zero, d, lo, hi, mu, E)}):
        per_limb_calls.clear()
        got = limb_polytopes({**cases, **extra})
        # The NaN takes its whole stack (lf, rf) off the fast path, lh its generators;
        # rh's pull-only zonotope stays on it and gets the same error.
        assert sorted(per_limb_calls) == ["lf", "lh", "rf"]
        for c, args in {**cases, **extra}.items():
            try:
                ref = limb_polytope(c, *args, enumerate_vertices=False)
            except FallctlError as exc:
                assert type(got[c]) is type(exc) and str(got[c]) == str(exc), c
                continue
            _assert_same_polytope(got[c], ref)
    assert isinstance(got["lf"], NonFiniteInputError) and isinstance(got["rf"], FallctlError)
    assert isinstance(got["rh"], EmptyPolytopeError)
