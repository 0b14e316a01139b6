"""Intersection of eq. 11's zonotope rows with eq. 12's pyramid rows: eq. 13's two forms.

Rows are normalised and screened (a zonotope row that holds strictly on a bounded set
containing eq. 13 cannot touch it), the vertices found by clipping the lines that carry
every edge (checked; cdd, then brute force, as fallbacks) and the rows that are not
facets removed (a facet is tight at >= 3 vertices).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from fallctl.errors import EmptyPolytopeError, LimbInputError, PolyhedronError
from fallctl.maths.polytope.force_map import as_limb_array
from fallctl.maths.polytope.vertices import (
    VERTEX_TOL,
    _check_vertices,
    _enumerate,
    _facet_rows,
    chebyshev_margin,
    clip_lines,
    normalise_rows,
)

__all__ = ["Intersection", "intersect", "screened_rows"]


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


def screened_rows(G_act, h_act, G_f, h_f, outer_vertices, tol):
    """(G, h, s): eq. 13's rows normalised, those that cannot touch it dropped.

    Rows are scaled to unit normals, offsets divided by the scale ``s`` [N] (O(1) from
    here on); a zonotope row that holds strictly on every vertex of ``outer_vertices``
    (a bounded set containing eq. 13) is redundant and dropped. The friction rows are
    kept: they carry the apex and the pyramid's edges.
    """
    G, h, s = normalise_rows(np.concatenate((G_act, G_f)), np.concatenate((h_act, h_f)))
    h = h / s
    keep = np.ones(len(h), dtype=bool)
    if outer_vertices is not None:
        keep = (G @ (outer_vertices / s).T).max(axis=1) > h - tol
    keep[len(h_act) :] = True
    return G[keep], h[keep], s


def _intersect(G_act, h_act, G_f, h_f, limb, outer_vertices, edge_lines, tol) -> Intersection:
    """:func:`intersect` on validated arrays."""
    G, h, s = screened_rows(G_act, h_act, G_f, h_f, outer_vertices, tol)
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
