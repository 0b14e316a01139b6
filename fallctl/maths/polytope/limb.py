r"""Torque-limited friction polytope of a limb (Samy et al. 2017, eq. 10-13).

``G_c F_c <= h_c`` stacks the torque zonotope (eq. 11, :mod:`fallctl.zonotope`) and the
friction pyramid (eq. 12, :mod:`fallctl.friction`); its vertices ``v_c,i`` feed the force
distribution QP (eq. 22-27). ``F_c`` is the world-frame force on the robot [N].

Vertices: every edge of eq. 13 lies on an edge of the zonotope (known from its generators'
sign patterns) or of the pyramid, so clipping those few lines by all rows gives the vertices
(checked by Euler's relation; checked cdd, then brute force, as fallbacks). Zonotope rows
that hold strictly on the pyramid capped at the zonotope's largest normal force cannot
touch eq. 13 and are dropped first. Redundant rows are removed exactly (a facet is tight
at >= 3 vertices). An empty intersection, or one without interior, raises
:class:`~fallctl.errors.EmptyPolytopeError` naming the limb and the margin: an exception
rather than a flag, so that a caller cannot use such a limb without noticing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from fallctl.errors import EmptyPolytopeError, LimbInputError, PolyhedronError
from fallctl.maths.polytope.force_map import as_limb_array
from fallctl.maths.polytope.friction import (
    PyramidCache,
    friction_pyramid,
    friction_pyramid_edges,
)
from fallctl.maths.polytope.vertices import (
    VERTEX_TOL,
    _check_vertices,
    _enumerate,
    _facet_rows,
    chebyshev_margin,
    clip_lines,
    normalise_rows,
)
from fallctl.maths.polytope.zonotope import (
    PARALLEL_TOL,
    torque_zonotope,
    zonotope_edges,
    zonotope_hrep_closed_form,
)
from fallctl.maths.polytope.zonotope_cdd import zonotope_hrep_cdd

__all__ = [
    "Intersection",
    "LimbPolytope",
    "friction_pyramid",
    "friction_pyramid_edges",
    "intersect",
    "limb_polytope",
]


class Intersection(NamedTuple):
    """Result of :func:`intersect`: eq. 13 in H- and V-representation."""

    G_c: np.ndarray
    h_c: np.ndarray
    vertices: np.ndarray
    vertex_method: str
    vertex_fallback_reason: str | None


def intersect(
    G_act,
    h_act,
    G_f,
    h_f=None,
    *,
    limb: str = "",
    outer_vertices=None,
    edge_lines=None,
    tol: float = VERTEX_TOL,
) -> Intersection:
    """Intersect the torque zonotope (eq. 11) with the friction pyramid (eq. 12): eq. 13.

    Rows are stacked and normalised; zonotope rows that hold strictly on ``outer_vertices``
    are dropped, the vertices found and the rows that are not facets (tight at < 3 vertices)
    removed. With ``edge_lines`` the vertices are the end points of those lines clipped by
    all rows (every edge of eq. 13 lies on an edge of the zonotope or of the pyramid);
    without, or if that result fails its check, checked cdd with a brute-force fallback
    (:mod:`fallctl.vertex_enumeration`).

    Parameters
    ----------
    G_act : array_like
        (m, 3) zonotope rows [-].
    h_act : array_like
        (m,) zonotope offsets [N].
    G_f : array_like
        (k, 3) friction rows [-].
    h_f : array_like, optional
        (k,) friction offsets [N] (default zero).
    limb : str, optional
        Limb name for error messages.
    outer_vertices : array_like, optional
        (q, 3) vertices [N] of a bounded set that contains the intersection, e.g. the pyramid
        capped at the zonotope's largest normal force; only a speed-up (fewer rows for cdd).
    edge_lines : tuple of numpy.ndarray, optional
        ``(P, U)``: (e, 3) points [N] and (e, 3) unit directions of lines carrying every edge
        of the zonotope (:func:`~fallctl.zonotope.zonotope_edges`) and of the friction
        pyramid (:func:`friction_pyramid_edges`); the fast path.
    tol : float, optional
        Tolerance [-], relative to ``max |h|``.

    Returns
    -------
    Intersection
        ``G_c`` (f, 3) unit facet normals, ``h_c`` (f,) [N], ``vertices`` (nv, 3) [N], and how
        the vertices were found.

    Raises
    ------
    EmptyPolytopeError
        If the intersection is empty or has no interior (the margin is in the message).
    LimbInputError
        On wrong shapes, or if the rows do not bound a polytope.
    """
    G_f = as_limb_array(limb, "G_f", G_f, (-1, 3))
    h_f = np.zeros(len(G_f)) if h_f is None else as_limb_array(limb, "h_f", h_f, (len(G_f),))
    G_act = as_limb_array(limb, "G_act", G_act, (-1, 3))
    h_act = as_limb_array(limb, "h_act [N]", h_act, (len(G_act),))
    if outer_vertices is not None:
        outer_vertices = as_limb_array(limb, "outer_vertices [N]", outer_vertices, (-1, 3))
    return _intersect(G_act, h_act, G_f, h_f, limb, outer_vertices, edge_lines, tol)


def _intersect(G_act, h_act, G_f, h_f, limb, outer_vertices, edge_lines, tol) -> Intersection:
    """:func:`intersect` on validated arrays."""
    G, h, s = normalise_rows(np.concatenate((G_act, G_f)), np.concatenate((h_act, h_f)))
    h = h / s  # O(1) offsets from here on
    keep = np.ones(len(h), dtype=bool)
    if outer_vertices is not None:
        keep = (G @ (outer_vertices / s).T).max(axis=1) > h - tol
    keep[len(h_act) :] = True  # friction rows carry the apex and the pyramid's edges
    G, h = G[keep], h[keep]
    try:
        V, vertex_method, reason, rows = None, "edges", None, None
        if edge_lines is not None:
            P = np.asarray(edge_lines[0], dtype=float) / s
            V = clip_lines(G, h, P, np.asarray(edge_lines[1], dtype=float), tol)
            reason, rows = _check_vertices(G, h, V, tol)
        if reason is not None or V is None:
            tried = V is not None
            V, vertex_method, cdd_reason = _enumerate(G, h, "cdd", tol)
            vertex_method = "edges->" + vertex_method if tried else vertex_method
            reason = "; ".join(r for r in (reason, cdd_reason) if r) or None
            rows = None
    except PolyhedronError as exc:
        raise LimbInputError(f"limb '{limb}': eq. 13 rows: {exc}") from None
    if len(V) == 0:
        margin = chebyshev_margin(G, h * s)
        raise EmptyPolytopeError(
            limb, f"no force satisfies all {len(h)} rows; the best violates one by {-margin:.3g} N"
        )
    if reason is not None or vertex_method == "brute_force":  # checked output is 3-D
        sv = np.linalg.svd(V - V.mean(axis=0), compute_uv=False)
        if len(V) < 4 or sv[2] <= 1e-6 * sv[0]:
            raise EmptyPolytopeError(
                limb,
                f"the intersection has no interior ({len(V)} vertices, thickness "
                f"{s * sv[-1] if len(sv) == 3 else 0.0:.3g} N; margin "
                f"{chebyshev_margin(G, h * s):.3g} N)",
            )
    if rows is None:
        rows = _facet_rows(G @ V.T > h[:, None] - tol)
    return Intersection(G[rows], h[rows] * s, V * s, vertex_method, reason)


_PYRAMIDS = PyramidCache()


@dataclass(frozen=True)
class LimbPolytope:
    """Torque-limited friction polytope of one limb (eq. 11-13).

    Attributes
    ----------
    limb : str
        Limb name.
    G_c, h_c : numpy.ndarray
        (m, 3) unit facet normals [-] and (m,) offsets [N] of eq. 13, no redundant row.
    vertices : numpy.ndarray
        (nv, 3) vertices ``v_c,i`` [N] of eq. 13.
    G_act, h_act : numpy.ndarray
        Torque zonotope rows [-] and offsets [N] (eq. 11).
    G_f : numpy.ndarray
        (4, 3) friction rows [-] (eq. 12, ``h_f = 0``).
    method : str
        How the zonotope H-rep was obtained (``ZonotopeHrep.method``).
    fallback_reason : str or None
        Why the cdd zonotope path fell back to the closed form.
    n_generators, n_merged : int
        Zonotope generators before merging, and how many were merged away.
    origin_in_zonotope : bool
        Whether ``F = 0`` is in the torque zonotope, i.e. whether eq. 24's ``sum alpha <= 1``
        describes the polytope exactly.
    origin_margin_N : float
        ``min_i h_act,i`` [N]: distance of the origin inside the nearest facet plane (< 0:
        outside, by that much).
    vertex_method : str
        ``"edges"`` (clipped zonotope and pyramid edges, the closed form's fast path),
        ``"cdd"`` (the cdd path), or either followed by its fallbacks, e.g.
        ``"edges->cdd"``, ``"cdd->brute_force"``.
    vertex_fallback_reason : str or None
        Why a vertex enumeration's result was rejected.
    """

    limb: str
    G_c: np.ndarray
    h_c: np.ndarray
    vertices: np.ndarray
    G_act: np.ndarray
    h_act: np.ndarray
    G_f: np.ndarray
    method: str
    fallback_reason: str | None
    n_generators: int
    n_merged: int
    origin_in_zonotope: bool
    origin_margin_N: float
    vertex_method: str
    vertex_fallback_reason: str | None


def limb_polytope(
    limb: str,
    C_c,
    d_c,
    tau_min,
    tau_max,
    mu: float,
    E_c,
    *,
    method: str = "closed_form",
    parallel_tol: float = PARALLEL_TOL,
    pyramids: PyramidCache | None = None,
) -> LimbPolytope:
    """Torque-limited friction polytope ``G_c F_c <= h_c`` and its vertices (eq. 10-13).

    Parameters
    ----------
    limb : str
        Limb name.
    C_c : array_like
        (3, n) torque-to-force map [1/m] (eq. 9).
    d_c : array_like
        (3,) force at zero torque [N] (eq. 9).
    tau_min, tau_max : array_like
        (n,) joint torque limits [N m] (eq. 10).
    mu : float
        Friction coefficient [-], > 0.
    E_c : array_like
        (3, 3) contact-to-world rotation, column 3 the normal toward the robot (eq. 12).
    method : str, optional
        Zonotope H-rep: ``"closed_form"`` (default) or ``"cdd"`` (the paper's path, checked,
        with closed-form fallback).
    parallel_tol : float, optional
        Angle [rad] for merging parallel generators (closed form).
    pyramids : PyramidCache, optional
        Where eq. 12's rows and edges are kept from step to step; default a module-wide
        cache (keyed on the values of mu and E_c, so sharing it changes no result).

    Returns
    -------
    LimbPolytope

    Raises
    ------
    LimbInputError, NonFiniteInputError, ModelError
        On bad inputs (shape, value, torque limits), naming the limb and the quantity.
    DegenerateZonotopeError
        If the torque zonotope is flat.
    EmptyPolytopeError
        If the zonotope and the pyramid do not intersect in a full-dimensional set.
    """
    if method not in ("closed_form", "cdd"):
        raise LimbInputError(f"limb '{limb}': unknown zonotope method {method!r}")
    centre, gens = torque_zonotope(C_c, d_c, tau_min, tau_max, limb=limb)
    pyramids = _PYRAMIDS if pyramids is None else pyramids
    G_f, rays = pyramids.get(mu, E_c, limb=limb)
    if method == "closed_form":
        zon = zonotope_hrep_closed_form(centre, gens, limb=limb, parallel_tol=parallel_tol)
    else:
        zon = zonotope_hrep_cdd(C_c, d_c, tau_min, tau_max, limb=limb)
    margin = float(zon.h_act.min())
    # The pyramid capped at the zonotope's largest normal force contains eq. 13.
    E_c = np.asarray(E_c, dtype=float)
    normal = E_c[:, 2]
    cap = float(normal @ centre + np.abs(normal @ gens).sum())
    if cap <= 0.0:
        raise EmptyPolytopeError(
            limb, f"the torque zonotope's largest normal force is {cap:.3g} N <= 0 (pull only)"
        )
    outer = np.concatenate((np.zeros((1, 3)), rays * (cap * np.sqrt(1.0 + 2.0 * mu * mu))))
    lines = _edge_lines(zon, G_f, rays, normal, cap, mu) if zon.method == "closed_form" else None
    inter = _intersect(zon.G_act, zon.h_act, G_f, np.zeros(4), limb, outer, lines, VERTEX_TOL)
    return LimbPolytope(
        limb=limb,
        G_c=inter.G_c,
        h_c=inter.h_c,
        vertices=inter.vertices,
        G_act=zon.G_act,
        h_act=zon.h_act,
        G_f=G_f,
        method=zon.method,
        fallback_reason=zon.fallback_reason,
        n_generators=zon.n_generators,
        n_merged=zon.n_merged,
        origin_in_zonotope=margin >= 0.0,
        origin_margin_N=margin,
        vertex_method=inter.vertex_method,
        vertex_fallback_reason=inter.vertex_fallback_reason,
    )


def _edge_lines(zon, G_f, rays, normal, cap: float, mu: float):
    """Lines (points [N], unit directions) carrying every edge of eq. 13.

    The zonotope's edges that can meet the pyramid capped at ``cap`` [N], and the
    pyramid's 4 edges from its apex.
    """
    A, B = zonotope_edges(zon)
    # An edge with both ends beyond one plane of the capped pyramid cannot meet eq. 13.
    Q = np.concatenate((G_f / np.sqrt(1.0 + mu * mu), normal[None]))
    q = np.array([0.0, 0.0, 0.0, 0.0, cap]) + VERTEX_TOL * float(np.abs(zon.h_act).max())
    away = ((A @ Q.T > q) & (B @ Q.T > q)).any(axis=1)
    A, B = A[~away], B[~away]
    U = B - A
    U /= np.sqrt(np.einsum("ij,ij->i", U, U))[:, None]
    return np.concatenate((A, np.zeros((4, 3)))), np.concatenate((U, rays))
