"""The friction pyramid's edges and rows (eq. 12) against an independently typed cone.

The cone is typed here from its definition, in the contact frame: |f_x| <= mu f_z and
|f_y| <= mu f_z with f = E_c^T F (E_c's third column the normal toward the robot). A force
is a non-negative combination of the edges (scipy's NNLS residual is zero) exactly when it
lies in that cone; and eq. 12's rows G_f F <= 0 describe the same set.
"""

import numpy as np
import pytest
from scipy.optimize import nnls
from scipy.spatial.transform import Rotation

from fallctl.maths.polytope.friction import friction_pyramid, friction_pyramid_edges, pyramid_mu


def in_typed_cone(F, mu, E_c, margin=0.0):
    """+1 inside by more than margin, -1 outside by more than margin, 0 in between."""
    f = F @ E_c  # rows E_c^T F
    slack = np.minimum(mu * f[:, 2] - np.abs(f[:, 0]), mu * f[:, 2] - np.abs(f[:, 1]))
    scale = margin * np.linalg.norm(F, axis=1)
    return np.where(slack > scale, 1, np.where(slack < -scale, -1, 0))


def spanned_by(edges, F, tol=1e-9):
    """Is each force a non-negative combination of the edge directions? (NNLS)."""
    out = []
    for f in F:
        _, residual = nnls(edges.T, f)
        out.append(residual <= tol * np.linalg.norm(f))
    return np.array(out)


def cone_mismatches(edges, mu, E_c, rng, n=400):
    """Forces (random, away from the boundary) on which the edges and the typed cone differ."""
    F = rng.normal(size=(n, 3)) + (0.8 / mu) * E_c[:, 2]  # both inside and outside
    side = in_typed_cone(F, mu, E_c, margin=1e-3)
    F, side = F[side != 0], side[side != 0]
    assert (side > 0).sum() > 50 and (side < 0).sum() > 50  # both sides are exercised
    return int(np.sum(spanned_by(edges, F) != (side > 0)))


CASES = [
    (0.7, np.eye(3)),  # the floor
    (0.7, Rotation.from_euler("y", -80, degrees=True).as_matrix()),  # a 10-degree wall
    (0.3, Rotation.from_euler("zyx", [30, 50, -20], degrees=True).as_matrix()),
    (1.2, Rotation.from_euler("x", 120, degrees=True).as_matrix()),
]


@pytest.mark.parametrize(("mu", "E_c"), CASES)
def test_edges_span_exactly_the_typed_cone(mu, E_c):
    rng = np.random.default_rng(12)
    edges = friction_pyramid_edges(mu, E_c)
    assert edges.shape == (4, 3) and np.allclose(np.linalg.norm(edges, axis=1), 1.0)
    assert cone_mismatches(edges, mu, E_c, rng) == 0
    # Every edge is on the boundary of the cone: two of eq. 12's rows are tight on it.
    G_f = friction_pyramid(mu, E_c)
    assert np.all(np.sum(np.abs(G_f @ edges.T) < 1e-12, axis=0) == 2)
    assert np.all(G_f @ edges.T <= 1e-12)


@pytest.mark.parametrize(("mu", "E_c"), CASES)
def test_rows_of_eq12_are_the_typed_cone(mu, E_c):
    rng = np.random.default_rng(3)
    F = rng.normal(size=(2000, 3)) + 0.5 * E_c[:, 2]
    side = in_typed_cone(F, mu, E_c, margin=1e-9)
    inside = np.all(friction_pyramid(mu, E_c) @ F.T <= 0.0, axis=0)
    assert np.all(inside[side > 0]) and not np.any(inside[side < 0])


def test_a_planted_defect_fails_the_check():
    """Four copies of one edge (or a wrong mu) span another set: the check must see it."""
    mu, E_c = CASES[1]
    rng = np.random.default_rng(12)
    edges = friction_pyramid_edges(mu, E_c)
    assert cone_mismatches(np.repeat(edges[:1], 4, axis=0), mu, E_c, rng) > 0
    assert cone_mismatches(friction_pyramid_edges(0.5 * mu, E_c), mu, E_c, rng) > 0
    assert cone_mismatches(edges[[0, 1, 2, 2]], mu, E_c, rng) > 0


def coulomb_slack(F, mu, E_c):
    """mu f_n - |f_t| of each force: >= 0 inside Coulomb's (round) cone."""
    f = F @ E_c
    return mu * f[:, 2] - np.hypot(f[:, 0], f[:, 1])


@pytest.mark.parametrize("mu", [0.3, 0.7, 1.2])
def test_inner_pyramid_lies_in_coulombs_cone_and_outer_contains_it(mu):
    """Eq. 12 as printed circumscribes the cone; the inner pyramid is inscribed in it.

    Outer: every diagonal edge has |f_t| / f_n = sqrt(2) mu (41 % beyond Coulomb), and a
    force on the cone's boundary along any tangential direction is inside the pyramid.
    Inner (mu / sqrt 2): every edge lies on the cone, so every non-negative combination of
    the edges (random weights) is a force the plant's friction holds.
    """
    rng = np.random.default_rng(3)
    E_c = Rotation.random(random_state=rng).as_matrix()
    outer = friction_pyramid_edges(pyramid_mu(mu, "outer"), E_c)
    inner = friction_pyramid_edges(pyramid_mu(mu, "inner"), E_c)
    assert np.allclose(coulomb_slack(inner, mu, E_c), 0.0, atol=1e-12)
    f = outer @ E_c
    assert np.allclose(np.hypot(f[:, 0], f[:, 1]) / f[:, 2], np.sqrt(2.0) * mu)
    combos = rng.uniform(0.0, 1.0, size=(500, 4)) @ inner
    assert (coulomb_slack(combos, mu, E_c) >= -1e-12).all()
    angle = rng.uniform(0.0, 2.0 * np.pi, 200)
    boundary = np.column_stack([mu * np.cos(angle), mu * np.sin(angle), np.ones(200)]) @ E_c.T
    rows = friction_pyramid(pyramid_mu(mu, "outer"), E_c)
    assert (boundary @ rows.T <= 1e-12).all()


def test_unknown_pyramid_is_refused_by_name():
    with pytest.raises(ValueError, match="friction pyramid 'round'"):
        pyramid_mu(0.7, "round")
