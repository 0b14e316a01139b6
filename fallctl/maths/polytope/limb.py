r"""Torque-limited friction polytope of a limb (Samy et al. 2017, eq. 10-13).

``G_c F_c <= h_c`` stacks the torque zonotope (eq. 11, :mod:`fallctl.zonotope`) and the
friction pyramid (eq. 12, :mod:`fallctl.friction`); its vertices ``v_c,i`` feed the force
distribution QP (eq. 22-27). ``F_c`` is the world-frame force on the robot [N].

Vertices: every edge of eq. 13 lies on an edge of the zonotope (known from its generators'
sign patterns) or of the pyramid, so clipping those few lines by all rows gives the vertices
(checked by Euler's relation; checked cdd, then brute force, as fallbacks). Zonotope rows
that hold strictly on the pyramid capped at the zonotope's largest normal force cannot
touch eq. 13 and are dropped first. Redundant rows are removed exactly (a facet is tight
at >= 3 vertices). A caller that needs only the H-representation (the H-form FDQP and
the LMPCs) may defer the vertices (``enumerate_vertices=False``): when the origin lies
strictly inside the zonotope, eq. 13 contains the pyramid's apex neighbourhood, so it is
full-dimensional without any enumeration, and the screened rows describe it exactly (the
vertices are then computed on first access). An empty intersection, or one without
interior, raises
:class:`~fallctl.errors.EmptyPolytopeError` naming the limb and the margin: an exception
rather than a flag, so that a caller cannot use such a limb without noticing.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from fallctl.errors import EmptyPolytopeError, LimbInputError
from fallctl.maths.polytope.friction import (
    PyramidCache,
    friction_pyramid,
    friction_pyramid_edges,
)
from fallctl.maths.polytope.intersection import (
    Intersection,
    _intersect,
    intersect,
    screened_rows,
)
from fallctl.maths.polytope.vertices import VERTEX_TOL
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
    "polytope_of_zonotope",
]


_PYRAMIDS = PyramidCache()


class _VertexInputs(NamedTuple):
    """What eq. 13's vertex enumeration needs, kept when a caller defers it."""

    zon: object  # ZonotopeHrep
    rays: np.ndarray
    normal: np.ndarray
    cap: float
    mu: float
    outer: np.ndarray


@dataclass(frozen=True)
class LimbPolytope:
    """Torque-limited friction polytope of one limb (eq. 11-13).

    Attributes
    ----------
    limb : str
        Limb name.
    G_c, h_c : numpy.ndarray
        (m, 3) unit normals [-] and (m,) offsets [N] of eq. 13. Without redundant row when
        the vertices were enumerated (``rows_screened`` False); else the screened rows:
        every facet, and the few zonotope rows the capped-pyramid screen could not drop
        (recorded wall fall, 69 planning states: median 26 rows against 24 facets). Both
        describe the same set.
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
    rows_screened : bool
        Whether the vertex enumeration was deferred (see ``G_c``).

    Properties ``vertices`` ((nv, 3) vertices ``v_c,i`` [N] of eq. 13),
    ``vertex_method`` (``"edges"``: clipped zonotope and pyramid edges, the closed form's
    fast path; ``"cdd"``; or either followed by its fallbacks, e.g. ``"edges->cdd"``) and
    ``vertex_fallback_reason`` (why an enumeration's result was rejected) enumerate the
    vertices on first access when they were deferred.
    """

    limb: str
    G_c: np.ndarray
    h_c: np.ndarray
    G_act: np.ndarray
    h_act: np.ndarray
    G_f: np.ndarray
    method: str
    fallback_reason: str | None
    n_generators: int
    n_merged: int
    origin_in_zonotope: bool
    origin_margin_N: float
    rows_screened: bool = False
    _deferred: _VertexInputs | None = field(default=None, repr=False, compare=False)
    _enumerated: list = field(default_factory=list, repr=False, compare=False)

    def _intersection(self) -> Intersection:
        if not self._enumerated:
            d = self._deferred
            lines = None
            if d.zon.method == "closed_form":
                lines = _edge_lines(d.zon, self.G_f, d.rays, d.normal, d.cap, d.mu)
            self._enumerated.append(
                _intersect(
                    self.G_act,
                    self.h_act,
                    self.G_f,
                    np.zeros(4),
                    self.limb,
                    d.outer,
                    lines,
                    VERTEX_TOL,
                )
            )
        return self._enumerated[0]

    @property
    def vertices(self) -> np.ndarray:
        """(nv, 3) vertices ``v_c,i`` [N] of eq. 13."""
        return self._intersection().vertices

    @property
    def vertex_method(self) -> str:
        """How the vertices were found (see the class docstring)."""
        return self._intersection().vertex_method

    @property
    def vertex_fallback_reason(self) -> str | None:
        """Why a vertex enumeration's result was rejected (None if none was)."""
        return self._intersection().vertex_fallback_reason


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
    enumerate_vertices: bool = True,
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
    enumerate_vertices : bool, optional
        False: when the origin lies strictly inside the zonotope (then eq. 13 is
        full-dimensional and holds the apex), return the screened rows and enumerate the
        vertices only if ``vertices`` is read; else enumerate as with True (default). On
        the recorded wall fall this took the planner's polytope stage from 2.77 to
        1.27 ms for 4 limbs (median, quiet 2-core machine, benchmarks/run_all.py), the
        FDQP and the LMPCs paying 0.5 ms of it back for the screened rows.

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
    return polytope_of_zonotope(limb, zon, centre, gens, G_f, rays, mu, E_c, enumerate_vertices)


def polytope_of_zonotope(
    limb: str, zon, centre, gens, G_f, rays, mu: float, E_c, enumerate_vertices: bool
) -> LimbPolytope:
    """Eq. 13 from the torque zonotope's H-rep ``zon`` (eq. 11) and the pyramid (eq. 12).

    ``centre`` (3,) and ``gens`` (3, n) [N]: the zonotope's centre and generators as
    ``torque_zonotope`` gives them (before any merge); ``G_f``, ``rays``: the pyramid's
    rows and unit edges (``PyramidCache.get``); the other arguments as
    :func:`limb_polytope`'s, which this finishes (and ``polytope.limb_batch`` for its
    stacked zonotopes). Raises EmptyPolytopeError.
    """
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
    # The apex F = 0 strictly inside the zonotope: eq. 13 holds a neighbourhood of it
    # in the pyramid, so it is full-dimensional and the screen's rows are enough.
    interior = margin > VERTEX_TOL * float(np.abs(zon.h_act).max())
    common = dict(
        limb=limb,
        G_act=zon.G_act,
        h_act=zon.h_act,
        G_f=G_f,
        method=zon.method,
        fallback_reason=zon.fallback_reason,
        n_generators=zon.n_generators,
        n_merged=zon.n_merged,
        origin_in_zonotope=margin >= 0.0,
        origin_margin_N=margin,
    )
    if not enumerate_vertices and interior:
        G, h, scale = screened_rows(zon.G_act, zon.h_act, G_f, np.zeros(4), outer, VERTEX_TOL)
        deferred = _VertexInputs(zon, rays, normal, cap, mu, outer)
        return LimbPolytope(G_c=G, h_c=h * scale, rows_screened=True, _deferred=deferred, **common)
    lines = _edge_lines(zon, G_f, rays, normal, cap, mu) if zon.method == "closed_form" else None
    inter = _intersect(zon.G_act, zon.h_act, G_f, np.zeros(4), limb, outer, lines, VERTEX_TOL)
    return LimbPolytope(G_c=inter.G_c, h_c=inter.h_c, _enumerated=[inter], **common)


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
