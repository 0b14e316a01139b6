r"""Vertex enumeration (H -> V) and exact redundancy removal for small 3-D polytopes.

Used for the torque-limited friction polytope (eq. 13), whose V-representation (eq. 2)
feeds the force distribution QP. Two methods:

* ``"cdd"``: float cdd (double description), then checked: every vertex satisfies every row,
  lies on >= 3 rows, and Euler's relation ``V - E + F = 2`` holds (a missed or spurious
  vertex breaks it). A failed check falls back to the next method.
* ``"brute_force"``: every pair of non-parallel planes gives a line; clipping the line by all
  rows leaves a segment whose end points are vertices, and every vertex is such an end point
  (an extreme point is never inside a segment of the polytope). ``O(m^3)`` flops vectorised
  over the ``m (m - 1) / 2`` pairs; exact up to the tolerance. :func:`clip_lines` does the
  same for any set of lines known to carry every edge (the torque zonotope's edges, eq. 13).

Redundancy removal is exact once the vertices are known: a row is a facet iff it is tight at
>= 3 vertices (distinct extreme points on one plane are never collinear).

All work is done on unit rows with offsets scaled to O(1); tolerances are relative.
"""

from __future__ import annotations

from functools import cache

import cdd
import numpy as np
from scipy.optimize import linprog

from fallctl.errors import LimbInputError, PolyhedronError
from fallctl.maths.polytope.force_map import as_limb_array

VERTEX_TOL = 1e-9
"""Relative tolerance [-] (of ``max |h|``) on feasibility, incidence and duplicate vertices.

Well above the rounding of the vertex computations (~1e-13, ~1e-10 next to 1e-6-thin facets)
and below the thinnest facets that matter (~1e-6: hip-yaw, hip-roll and ankle-roll
columns of C_c parallel to ~1e-6 in symmetric poses)."""

_I1, _I2 = [1, 2, 0], [2, 0, 1]


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products ``a_i x b_i`` of (k, 3) arrays (``np.cross`` costs ~10 us)."""
    return a[:, _I1] * b[:, _I2] - a[:, _I2] * b[:, _I1]


def normalise_rows(G: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Rows of ``G x <= h`` scaled to unit normals (signed distances [N]), and ``max |h|``."""
    norm = np.sqrt(np.einsum("ij,ij->i", G, G))
    G, h = G / norm[:, None], h / norm
    return G, h, float(np.abs(h).max()) or 1.0


@cache
def strict_upper(m: int) -> np.ndarray:
    """Read-only (m, m) mask ``[i, j] = j > i``, cached (``np.triu`` costs ~5 us a call)."""
    mask = np.triu(np.ones((m, m), dtype=bool), 1)
    mask.flags.writeable = False
    return mask


def _unique_points(X: np.ndarray, tol: float) -> np.ndarray:
    """Points farther than ``tol`` from every earlier point (first of each cluster kept)."""
    # Screen on one coordinate, |x_i - x_j| < tol: a pair within tol passes it (the exact
    # test's sum of squares is never below its first term, in floats too), so it only
    # spares the exact test most pairs. 52 -> 37 us on the robot's ~80 clipped end
    # points (the |x|^2 + |y|^2 - 2 x.y screen it replaces needed a rounding margin).
    x = X[:, 0]
    near = np.abs(x[:, None] - x[None, :]) < tol
    near &= strict_upper(len(X))
    i, j = np.nonzero(near)
    if len(i) == 0:
        return X
    D = X[i] - X[j]
    dup = j[np.einsum("ij,ij->i", D, D) < tol * tol]
    keep = np.ones(len(X), dtype=bool)
    keep[dup] = False
    return X[keep]


def _facet_rows(T: np.ndarray) -> np.ndarray:
    """Rows of the incidence matrix ``T`` (rows x vertices) that are distinct facets."""
    rows = np.flatnonzero(T.sum(axis=1) >= 3)
    Tf = T[rows].astype(float)
    S = Tf @ Tf.T  # S_ij = |common vertices|; identical rows have S_ij = S_ii = S_jj
    d = np.diag(S)
    dup = (S == d[:, None]) & (S == d[None, :]) & strict_upper(len(rows))
    return rows[~dup.any(axis=0)]


def plane_pair_lines(G: np.ndarray, h: np.ndarray, i, j) -> tuple[np.ndarray, np.ndarray]:
    """Lines where the planes ``G_i x = h_i`` and ``G_j x = h_j`` meet (parallel pairs dropped).

    Parameters
    ----------
    G : numpy.ndarray
        (m, 3) unit normals [-].
    h : numpy.ndarray
        (m,) offsets.
    i, j : numpy.ndarray
        (k,) row indices of the pairs.

    Returns
    -------
    P : numpy.ndarray
        (k', 3) a point of each line (the one closest to the origin).
    U : numpy.ndarray
        (k', 3) unit directions ``G_i x G_j / |G_i x G_j|``.
    """
    U = cross_rows(G[i], G[j])
    u2 = np.einsum("ij,ij->i", U, U)
    ok = u2 > 1e-18  # parallel planes meet in no line
    i, j, U, u2 = i[ok], j[ok], U[ok], u2[ok]
    # (h_i (n_j x u) + h_j (u x n_i)) / |u|^2 lies on both planes.
    P = (h[i, None] * cross_rows(G[j], U) + h[j, None] * cross_rows(U, G[i])) / u2[:, None]
    return P, U / np.sqrt(u2)[:, None]


def clip_lines(G: np.ndarray, h: np.ndarray, P: np.ndarray, U: np.ndarray, tol: float):
    """Distinct end points of the lines ``p + t u`` clipped by ``G x <= h``.

    If every edge of the polytope lies on one of the lines, the end points are its vertices:
    an end point lies on a third, transversal plane, and an extreme point is never inside a
    segment of the polytope.

    Parameters
    ----------
    G : numpy.ndarray
        (m, 3) unit normals [-].
    h : numpy.ndarray
        (m,) offsets, O(1).
    P : numpy.ndarray
        (k, 3) points of the lines, same scale as ``h``.
    U : numpy.ndarray
        (k, 3) unit directions.
    tol : float
        Absolute tolerance on feasibility and duplicates.

    Returns
    -------
    numpy.ndarray
        (nv, 3) feasible, distinct end points on planes of rank 3.

    Raises
    ------
    PolyhedronError
        If a clipped line is a ray (the polyhedron is unbounded).
    """
    a = U @ G.T  # row k along a line: a_k t <= b_k
    b = h[None, :] - P @ G.T
    pos, neg = a > 1e-12, a < -1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        r = b / a  # one division, read where a_k is clearly nonzero
    t_hi = np.where(pos, r, np.inf).min(axis=1)
    t_lo = np.where(neg, r, -np.inf).max(axis=1)
    b[pos | neg] = 0.0  # what is left: rows parallel to the line, which must hold on it
    hit = (b.min(axis=1) >= -tol) & (t_lo <= t_hi + tol)
    t_lo, t_hi = t_lo[hit, None], t_hi[hit, None]
    # One screen for both ends: an inf (a ray) or a NaN anywhere makes the sum non-finite.
    if not np.isfinite(t_lo.sum() + t_hi.sum()):
        raise PolyhedronError("a line meets G x <= h in a ray: the polyhedron is unbounded")
    P, U = P[hit], U[hit]
    X = np.concatenate((P + t_lo * U, P + t_hi * U))
    slack = G @ X.T - h[:, None]
    ok = (slack <= tol).all(axis=0)
    X, T = X[ok], (slack[:, ok] > -tol).astype(float)
    # An extreme point lies on planes of rank 3; an end point whose tight planes have rank 2
    # is a rounding artefact on an edge (next to thin facets). With M = sum n n^T over the
    # tight rows (trace = their count), det(M) / trace^2 bounds lambda_min(M) from below.
    # As T^T (G_i G_j per row): a three-operand einsum took 121 of clip_lines' 166 us on
    # the robot's polytopes (46 rows, 34 lines), this product 2 us.
    outer = (G[:, :, None] * G[:, None, :]).reshape(len(G), 9)
    M = (T.T @ outer).reshape(-1, 3, 3)
    rank3 = np.linalg.det(M) > tol * tol * T.sum(axis=0) ** 2
    return _unique_points(X[rank3], tol)


def _vertices_brute_force(G: np.ndarray, h: np.ndarray, tol: float) -> np.ndarray:
    """Clip the line of every pair of planes (every edge lies on one); raise if unbounded."""
    P, U = plane_pair_lines(G, h, *np.triu_indices(len(h), 1))
    return clip_lines(G, h, P, U, tol)


def _vertices_cdd(G: np.ndarray, h: np.ndarray, tol: float) -> np.ndarray:
    # A nested list converts ~4x faster than a numpy array in pycddlib 3.
    arr = np.column_stack((h, -G)).tolist()  # cdd rows: b + a.x >= 0
    mat = cdd.matrix_from_array(arr, rep_type=cdd.RepType.INEQUALITY)
    gen = cdd.copy_generators(cdd.polyhedron_from_matrix(mat))
    out = np.array(gen.array, dtype=float).reshape(-1, 4)
    if gen.lin_set or np.any(out[:, 0] < 0.5):
        raise PolyhedronError("cdd found rays or lines: the polyhedron is unbounded")
    return _unique_points(out[:, 1:], tol)


def check_vertices(G: np.ndarray, h: np.ndarray, V: np.ndarray, tol: float) -> str | None:
    """Return why ``V`` cannot be the vertex set of the 3-D polytope ``G x <= h``, or None.

    Necessary conditions: at least 4 vertices, all feasible, each on >= 3 rows, and Euler's
    relation ``V - E + F = 2`` with ``F`` the distinct rows tight at >= 3 vertices and ``E``
    the vertex pairs sharing two of them.

    Parameters
    ----------
    G : numpy.ndarray
        (m, 3) unit normals [-].
    h : numpy.ndarray
        (m,) offsets, same scale as ``V`` and ``tol``.
    V : numpy.ndarray
        (nv, 3) candidate vertices.
    tol : float
        Absolute tolerance on feasibility and incidence.

    Returns
    -------
    str or None
        The first failed condition, or None.
    """
    return _check_vertices(G, h, V, tol)[0]


def _check_vertices(G, h, V, tol) -> tuple[str | None, np.ndarray]:
    """:func:`check_vertices` and the facet rows (valid when the check passes)."""
    if len(V) < 4:
        return f"{len(V)} vertices (a 3-D polytope has >= 4)", np.zeros(0, dtype=np.intp)
    slack = G @ V.T - h[:, None]
    T = slack > -tol
    rows = _facet_rows(T)
    if slack.max() > tol:
        return f"a vertex violates a row by {slack.max():.3g} (scaled)", rows
    if T.sum(axis=0).min() < 3:
        return "a vertex lies on fewer than 3 rows", rows
    Tf = T[rows].astype(float)
    n_edges = int(((Tf.T @ Tf) >= 2).sum() - len(V)) // 2
    euler = len(V) - n_edges + len(Tf)
    if euler != 2:
        return (
            f"Euler's relation fails: V - E + F = {len(V)} - {n_edges} + {len(Tf)} = {euler}",
            rows,
        )
    return None, rows


def enumerate_vertices(
    G, h, *, limb: str = "", method: str = "cdd", tol: float = VERTEX_TOL
) -> tuple[np.ndarray, str, str | None]:
    """Vertices of the bounded polyhedron ``G x <= h`` (vertex enumeration, H -> V, eq. 2-3).

    Parameters
    ----------
    G : array_like
        (m, 3) row normals [-] (any scale, none zero).
    h : array_like
        (m,) offsets [N] (same scale as ``G``).
    limb : str, optional
        Limb name for error messages.
    method : str, optional
        ``"cdd"`` (default: checked, falls back to the brute force) or ``"brute_force"``.
    tol : float, optional
        Tolerance [-] on feasibility, incidence and duplicates, relative to ``max |h|``.

    Returns
    -------
    vertices : numpy.ndarray
        (nv, 3) distinct vertices [N]; empty if the polyhedron is empty.
    method : str
        ``"cdd"``, ``"cdd->brute_force"`` or ``"brute_force"``.
    fallback_reason : str or None
        Why cdd's output was rejected.

    Raises
    ------
    LimbInputError
        If the polyhedron is unbounded, or on a wrong shape or method.
    """
    G = as_limb_array(limb, "G", G, (-1, 3))
    h = as_limb_array(limb, "h [N]", h, (len(G),))
    if method not in ("cdd", "brute_force"):
        raise LimbInputError(f"limb '{limb}': unknown vertex enumeration method {method!r}")
    G, h, s = normalise_rows(G, h)
    try:
        V, method, reason = _enumerate(G, h / s, method, tol)
    except PolyhedronError as exc:
        raise LimbInputError(f"limb '{limb}': {exc}") from None
    return V * s, method, reason


def _enumerate(G: np.ndarray, h: np.ndarray, method: str, tol: float) -> tuple:
    """:func:`enumerate_vertices` on unit rows with O(1) offsets; raise if unbounded."""
    if method == "cdd":
        try:
            V = _vertices_cdd(G, h, tol)
            reason = _check_vertices(G, h, V, tol)[0]
        except Exception as exc:  # noqa: BLE001 - cdd raises RuntimeError/ValueError
            reason = f"cdd failed: {type(exc).__name__}: {exc}"
        if reason is None:
            return V, "cdd", None
        return _vertices_brute_force(G, h, tol), "cdd->brute_force", reason
    return _vertices_brute_force(G, h, tol), "brute_force", None


def remove_redundant_rows(G, h, vertices, *, tol: float = VERTEX_TOL) -> tuple[np.ndarray, ...]:
    """Keep the rows of ``G x <= h`` that are facets of the polytope with these vertices.

    A row is a facet iff it is tight at >= 3 vertices; of rows tight at the same vertex set
    (duplicates) the first is kept.

    Parameters
    ----------
    G : numpy.ndarray
        (m, 3) unit row normals [-].
    h : numpy.ndarray
        (m,) offsets [N].
    vertices : numpy.ndarray
        (nv, 3) vertices [N] of ``G x <= h``.
    tol : float, optional
        Incidence tolerance [-], relative to ``max |h|``.

    Returns
    -------
    G : numpy.ndarray
        (f, 3) facet normals [-].
    h : numpy.ndarray
        (f,) facet offsets [N].
    """
    s = float(np.abs(h).max()) or 1.0
    rows = _facet_rows(np.abs(G @ vertices.T - h[:, None]) <= tol * s)
    return G[rows], h[rows]


def chebyshev_margin(G: np.ndarray, h: np.ndarray) -> float:
    """Largest ``min_i (h_i - G_i x)`` over x [N] for unit rows (an LP; < 0 means empty).

    Parameters
    ----------
    G : numpy.ndarray
        (m, 3) unit normals [-].
    h : numpy.ndarray
        (m,) offsets [N].

    Returns
    -------
    float
        The margin [N], capped at ``max |h|``; NaN if the LP fails.
    """
    cap = float(np.abs(h).max()) or 1.0
    res = linprog(
        np.array([0.0, 0.0, 0.0, -1.0]),
        A_ub=np.column_stack((G, np.ones(len(h)))),
        b_ub=h,
        bounds=[(None, None)] * 3 + [(None, cap)],
        method="highs",
    )
    return float(res.x[3]) if res.status == 0 else float("nan")
