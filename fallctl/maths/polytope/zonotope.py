r"""Torque zonotope of a limb: the forces its joint-torque box can produce (eq. 10-11).

The box ``tau_min <= tau_c <= tau_max`` (eq. 10) maps through ``F_c = C_c tau_c + d_c``
(eq. 9) onto the zonotope

.. math::

    Z_c = \{ z + \textstyle\sum_i s_i g_i : |s_i| \le 1 \}, \quad
    z = d_c + C_c (\tau_{min} + \tau_{max}) / 2, \quad
    g_i = C_c[:, i] (\tau_{max,i} - \tau_{min,i}) / 2.

Two H-representations ``G_act F <= h_act`` (eq. 11) are provided:

* closed form (default, 10-40x faster than cdd): every plane spanned by two generators
  carries two facets with normals ``+-n``, ``n = g_i x g_j / |g_i x g_j|``, and offsets
  ``+-n.z + sum_k |n.g_k|`` (the support function of ``Z_c`` at ``+-n``). Every row is an exact
  supporting plane, so the result can never be too small.
* the paper's path (reference, :mod:`fallctl.zonotope_cdd`): the ``2^n`` mapped box vertices
  converted V -> H by float cdd, checked, with a fallback to the closed form.

Parallel generators. In symmetric poses, hip-yaw, hip-roll and ankle-roll columns of ``C_c``
are parallel to ~1e-6. Generators closer than ``PARALLEL_TOL`` [rad] are merged first into
their sign-aligned vector sum: the merged segment lies inside the Minkowski sum of the
segments it replaces, so the merged zonotope is inside the exact one and within
``PARALLEL_TOL * sum |g_k|`` of it (Hausdorff). Facet normals that coincide (exactly coplanar
generator triples, to ``DUPLICATE_NORMAL_TOL``) are kept once; nearly coplanar triples keep
their thin facets, so that the rows stay the exact facets of the merged zonotope and its
vertices (sign patterns) satisfy them to rounding, which :func:`zonotope_edges` needs.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

from fallctl.errors import DegenerateZonotopeError, ModelError
from fallctl.maths.polytope.force_map import as_limb_array
from fallctl.maths.polytope.vertices import VERTEX_TOL, cross_rows, strict_upper

PARALLEL_TOL = 1e-5
"""Angle [rad] below which two generators are merged as parallel."""

DUPLICATE_NORMAL_TOL = 1e-10
"""Angle [rad] below which two facet normals are one (below ``VERTEX_TOL``)."""

DEGENERATE_TOL = 1e-6
"""Smallest accepted ratio sigma_3 / sigma_1 of the (merged) generator matrix [-]."""


@dataclass(frozen=True)
class ZonotopeHrep:
    """H-representation ``G_act F <= h_act`` of a torque zonotope (eq. 11).

    Attributes
    ----------
    G_act : numpy.ndarray
        (m, 3) unit facet normals [-].
    h_act : numpy.ndarray
        (m,) facet offsets [N].
    method : str
        ``"closed_form"``, ``"cdd"`` or ``"cdd->closed_form"`` (cdd failed or failed its check).
    fallback_reason : str or None
        Why the cdd path fell back to the closed form.
    n_generators : int
        Number of generators (limb joints) before merging.
    n_merged : int
        Generators absorbed into a parallel one or dropped for zero length (closed form).
    centre : numpy.ndarray
        (3,) zonotope centre [N].
    generators : numpy.ndarray
        (3, m) generators after merging [N] (closed form; the raw ones for cdd).
    """

    G_act: np.ndarray
    h_act: np.ndarray
    method: str
    fallback_reason: str | None
    n_generators: int
    n_merged: int
    centre: np.ndarray
    generators: np.ndarray


@cache
def _pairs(m: int) -> tuple[np.ndarray, np.ndarray]:
    return np.triu_indices(m, 1)


@cache
def _box_signs(n: int) -> np.ndarray:
    """(2^n, n) sign patterns of the box vertices."""
    return 1.0 - 2.0 * ((np.arange(2**n)[:, None] >> np.arange(n)) & 1)


def torque_zonotope(C_c, d_c, tau_min, tau_max, *, limb: str = "") -> tuple[np.ndarray, ...]:
    r"""Centre and generators of the image of the torque box (eq. 10) under eq. 9.

    ``z = d_c + C_c (tau_min + tau_max) / 2`` and ``g_i = C_c[:, i] (tau_max_i - tau_min_i)/2``.

    Parameters
    ----------
    C_c : array_like
        (3, n) torque-to-force map [1/m].
    d_c : array_like
        (3,) force at zero torque [N].
    tau_min, tau_max : array_like
        (n,) torque limits [N m], ``tau_max > tau_min``.
    limb : str, optional
        Limb name for error messages.

    Returns
    -------
    centre : numpy.ndarray
        (3,) zonotope centre [N].
    generators : numpy.ndarray
        (3, n) generators [N], one column per joint.

    Raises
    ------
    LimbInputError, NonFiniteInputError
        On wrong shapes or non-finite entries.
    ModelError
        If ``tau_max <= tau_min`` for a joint.
    """
    C_c = as_limb_array(limb, "C_c [1/m]", C_c, (3, -1))
    n = C_c.shape[1]
    d_c = as_limb_array(limb, "d_c [N]", d_c, (3,))
    tau_min = as_limb_array(limb, "tau_min [N m]", tau_min, (n,))
    tau_max = as_limb_array(limb, "tau_max [N m]", tau_max, (n,))
    width = tau_max - tau_min
    if np.any(width <= 0.0):
        i = int(np.argmin(width))
        raise ModelError(
            f"limb '{limb}': torque limits of joint {i} are empty: tau_max - tau_min = "
            f"{width[i]:.3g} N m (must be > 0)"
        )
    return d_c + C_c @ (0.5 * (tau_min + tau_max)), C_c * (0.5 * width)


def merge_parallel_generators(generators, *, tol: float = PARALLEL_TOL) -> np.ndarray:
    """Merge zonotope generators parallel within ``tol`` [rad] into their sign-aligned sum.

    A generator of zero length (below 1e-12 of the longest) is dropped. The merged segment
    ``[-sum s_k g_k, sum s_k g_k]`` lies inside the Minkowski sum of the segments it replaces,
    so the merged zonotope is an inner approximation, within ``tol * sum |g_k|`` (module
    docstring).

    Parameters
    ----------
    generators : numpy.ndarray
        (3, n) generators [N].
    tol : float, optional
        Angle [rad] under which two generators (or a generator and a negated one) merge.

    Returns
    -------
    numpy.ndarray
        (3, m) pairwise non-parallel generators [N], m <= n.
    """
    g = np.asarray(generators, dtype=float).T
    length = np.sqrt(np.einsum("ij,ij->i", g, g))
    g = g[length > 1e-12 * length.max()] if g.size else g
    if len(g) == 0:
        return np.zeros((3, 0))
    u = g / np.sqrt(np.einsum("ij,ij->i", g, g))[:, None]
    cos = u @ u.T
    parallel = cos * cos > 1.0 - tol * tol  # sin^2 < tol^2
    if np.count_nonzero(parallel) == len(g):  # only the diagonal: nothing to merge
        return g.T
    leader = np.argmax(parallel, axis=0)  # first generator parallel to each one
    for _ in range(len(leader)):  # follow chains i ~ j ~ k to a fixed point
        if np.array_equal(leader[leader], leader):
            break
        leader = leader[leader]
    if np.array_equal(leader, np.arange(len(leader))):
        return g.T
    sign = np.sign(cos[leader, np.arange(len(leader))])
    merged = np.zeros_like(g)
    np.add.at(merged, leader, g * sign[:, None])
    return merged[np.unique(leader)].T


def zonotope_hrep_closed_form(
    centre, generators, *, limb: str = "", parallel_tol: float = PARALLEL_TOL
) -> ZonotopeHrep:
    r"""Closed-form H-representation of a 3-D zonotope (eq. 11).

    After merging parallel generators, each pair ``(i, j)`` gives the facets

    .. math::

        \pm n_{ij} \cdot F \le \pm n_{ij} \cdot z + \textstyle\sum_k |n_{ij} \cdot g_k|,
        \qquad n_{ij} = \frac{g_i \times g_j}{\|g_i \times g_j\|},

    with duplicate normals (exactly coplanar generator triples) kept once: ``2 p`` rows for
    ``p`` distinct planes, at most ``m (m - 1)``. Vectorised over pairs.

    Parameters
    ----------
    centre : array_like
        (3,) zonotope centre [N].
    generators : array_like
        (3, n) generators [N].
    limb : str, optional
        Limb name for error messages.
    parallel_tol : float, optional
        Angle [rad] for merging generators.

    Returns
    -------
    ZonotopeHrep
        Unit normals ``G_act`` and offsets ``h_act`` [N], method ``"closed_form"``.

    Raises
    ------
    DegenerateZonotopeError
        If the generators span fewer than 3 dimensions.
    """
    centre = np.asarray(centre, dtype=float)
    n = np.shape(generators)[1]
    G = merge_parallel_generators(generators, tol=parallel_tol)
    m = G.shape[1]
    sv = np.linalg.svd(G, compute_uv=False) if m >= 3 else np.zeros(1)
    ratio = float(sv[-1] / sv[0]) if m >= 3 else 0.0
    if m < 3 or ratio < DEGENERATE_TOL:
        raise DegenerateZonotopeError(limb, ratio, DEGENERATE_TOL)
    g = G.T
    i, j = _pairs(m)
    N = cross_rows(g[i], g[j])
    N /= np.sqrt(np.einsum("ij,ij->i", N, N))[:, None]
    # Screen with cosines, decide with distances (cos(1e-10) rounds to 1).
    a, b = np.nonzero((np.abs(N @ N.T) > 1.0 - 1e-12) & strict_upper(len(N)))
    if len(a):
        D = np.minimum(np.abs(N[a] - N[b]).max(axis=1), np.abs(N[a] + N[b]).max(axis=1))
        N = np.delete(N, np.unique(b[D < DUPLICATE_NORMAL_TOL]), axis=0)
    spread = np.abs(N @ G).sum(axis=1)
    offset = N @ centre
    return ZonotopeHrep(
        G_act=np.concatenate((N, -N)),
        h_act=np.concatenate((offset + spread, spread - offset)),
        method="closed_form",
        fallback_reason=None,
        n_generators=n,
        n_merged=n - m,
        centre=centre,
        generators=G,
    )


def zonotope_edges(zon: ZonotopeHrep, *, tol: float = VERTEX_TOL) -> tuple[np.ndarray, ...]:
    r"""Edges of a closed-form torque zonotope, as segments (used for eq. 13's vertices).

    The vertices of ``Z = {z + G s : |s| <= 1}`` are the points ``z + G sigma``,
    ``sigma in {-1, 1}^m``, that lie on >= 3 facets (an edge point lies on exactly 2); two
    vertices whose sign patterns differ in one entry ``k`` are joined by an edge parallel to
    ``g_k`` (their cells of the arrangement of the planes ``g_k^T w = 0`` are adjacent).

    Parameters
    ----------
    zon : ZonotopeHrep
        Closed-form H-rep, with its merged generators.
    tol : float, optional
        Incidence tolerance [-], relative to ``max |h_act|``.

    Returns
    -------
    A, B : numpy.ndarray
        (e, 3) end points of each edge [N].
    """
    G = zon.generators
    m = G.shape[1]
    S = _box_signs(m)
    X = zon.centre + S @ G.T
    s = float(np.abs(zon.h_act).max()) or 1.0
    vert = ((zon.G_act @ X.T) > (zon.h_act[:, None] - tol * s)).sum(axis=0) >= 3
    S, X = S[vert], X[vert]
    a, b = np.nonzero(((S @ S.T) == m - 2) & strict_upper(len(S)))
    return X[a], X[b]
