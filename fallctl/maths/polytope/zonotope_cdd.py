r"""The paper's path to the torque zonotope's H-representation: V -> H with cdd (eq. 11).

The ``2^n`` vertices of the torque box (eq. 10) are mapped through eq. 9 and converted to
``G_act F <= h_act`` by the double-description method, as in the paper. Float cdd is known to
drop facets or fail on near-degenerate input (cddlib issues 34/44/67, pycddlib 86; measured
wrong on 1-2 % of random 3x6 / 3x7 limb maps, a dropped facet making the polytope too
large by up to 22 N, and on generators parallel to ~1e-6 in symmetric poses, where it
dropped 1-4 kN of foot support), so
the points are centred and scaled to O(1), rows normalised and near-duplicates removed, and
the result is checked; on failure the closed form of :mod:`fallctl.zonotope` is returned and
the reason recorded. This is the reference, not the hot path: the check solves LPs.
"""

from __future__ import annotations

from dataclasses import replace

import cdd
import numpy as np
from scipy.optimize import linprog

from fallctl.errors import PolyhedronError
from fallctl.maths.polytope.vertices import enumerate_vertices
from fallctl.maths.polytope.zonotope import (
    ZonotopeHrep,
    _box_signs,
    torque_zonotope,
    zonotope_hrep_closed_form,
)


def _cdd_points_to_hrep(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Float cdd V -> H of O(1) points: unit rows ``A x <= b``, near-duplicates removed."""
    X = np.unique(np.round(X, 12), axis=0)
    arr = np.column_stack((np.ones(len(X)), X)).tolist()  # lists convert ~4x faster
    mat = cdd.matrix_from_array(arr, rep_type=cdd.RepType.GENERATOR)
    out = cdd.copy_inequalities(cdd.polyhedron_from_matrix(mat))
    if out.lin_set:
        raise PolyhedronError(f"cdd found {len(out.lin_set)} equalities (flat point set)")
    arr = np.array(out.array, dtype=float).reshape(-1, 4)
    A, b = -arr[:, 1:], arr[:, 0]  # cdd rows: b + a.x >= 0
    norm = np.linalg.norm(A, axis=1)
    if np.any(norm < 1e-12):
        raise PolyhedronError("cdd returned a row with a zero normal")
    A, b = A / norm[:, None], b / norm
    same = (A @ A.T > 1.0 - 1e-12) & (np.abs(b[:, None] - b[None, :]) < 1e-9)
    keep = ~np.triu(same, 1).any(axis=0)
    return A[keep], b[keep]


def _check_cdd_hrep(A, b, X, C_s, d_s, tau_min, tau_max, tol: float) -> str | None:
    """Return why the scaled H-rep ``A x <= b`` is not ``conv(X)``, or None if it is.

    ``X`` are the scaled mapped box vertices ``(C tau + d - z) / s``; ``C_s = C / s`` and
    ``d_s = (d - z) / s`` map a torque to the same scaled coordinates.
    """
    slack = A @ X.T - b[:, None]
    if slack.max() > tol:
        return f"a mapped box vertex violates a cdd facet by {slack.max():.3g} (scaled)"
    touched = (slack > -tol).sum(axis=1)
    if touched.min() < 3:
        return f"a cdd row touches {touched.min()} mapped box vertices (< 3: not a facet)"
    # A polyhedron is unbounded iff some d != 0 has A d <= 0; then max +-e_i . x is
    # unbounded for an i with d_i != 0, so these 6 LPs decide it. Float cdd was seen
    # returning 12 rows of a 20-facet hand zonotope that left it open (half-sitting pose).
    for u in np.vstack((np.eye(3), -np.eye(3))):
        res = linprog(-u, A_ub=A, b_ub=b, bounds=[(None, None)] * 3, method="highs")
        if res.status == 3:
            return "the cdd H-rep is unbounded (facets dropped)"
    V = enumerate_vertices(A, b, method="brute_force", tol=tol)[0]
    dist = np.sqrt(((V[:, None, :] - X[None, :, :]) ** 2).sum(axis=2)).min(axis=1)
    n = C_s.shape[1]
    A_eq = np.hstack((C_s, np.eye(3), -np.eye(3)))
    bounds = list(zip(tau_min, tau_max, strict=True)) + [(0.0, None)] * 6
    cost = np.concatenate((np.zeros(n), np.ones(6)))
    for v in V[dist > 10 * tol]:
        res = linprog(cost, A_eq=A_eq, b_eq=v - d_s, bounds=bounds, method="highs")
        if res.status != 0 or res.fun > 10 * tol:
            miss = res.fun if res.status == 0 else float("nan")
            return f"a cdd vertex is {miss:.3g} (scaled, L1) outside the torque box image"
    return None


def zonotope_hrep_cdd(
    C_c, d_c, tau_min, tau_max, *, limb: str = "", check: bool = True, tol: float = 1e-7
) -> ZonotopeHrep:
    """H-representation of the torque zonotope by the paper's path: V -> H with cdd (eq. 11).

    The ``2^n`` box vertices are mapped through eq. 9, centred and scaled to O(1), and
    converted by float cdd; rows are normalised and near-duplicates removed. With ``check``
    the result is verified: every mapped vertex satisfies every row, every row touches >= 3
    mapped vertices, the rows bound a polytope (6 LPs), and every vertex of the H-rep
    (found by the brute force, independently of cdd) is a mapped vertex or reachable by a
    torque in the box (an L1 LP). On a cdd error or a failed check the closed form is
    returned with ``method = "cdd->closed_form"`` and the reason.

    Parameters
    ----------
    C_c : array_like
        (3, n) torque-to-force map [1/m].
    d_c : array_like
        (3,) force at zero torque [N].
    tau_min, tau_max : array_like
        (n,) torque limits [N m].
    limb : str, optional
        Limb name for error messages.
    check : bool, optional
        Verify cdd's output (default True; the verification costs more than cdd itself).
    tol : float, optional
        Tolerance in scaled (O(1)) coordinates [-].

    Returns
    -------
    ZonotopeHrep
        Unit normals [-], offsets [N], ``method`` and ``fallback_reason``.
    """
    centre, gens = torque_zonotope(C_c, d_c, tau_min, tau_max, limb=limb)
    n = gens.shape[1]
    P = _box_signs(n) @ gens.T  # mapped box vertices minus the centre
    scale = float(np.abs(P).max()) or 1.0
    X = P / scale
    try:
        A, b = _cdd_points_to_hrep(X)
        reason = None
        if check:
            C_s = np.asarray(C_c, dtype=float) / scale
            d_s = (np.asarray(d_c, dtype=float).ravel() - centre) / scale
            t_lo = np.asarray(tau_min, dtype=float).ravel()
            t_hi = np.asarray(tau_max, dtype=float).ravel()
            reason = _check_cdd_hrep(A, b, X, C_s, d_s, t_lo, t_hi, tol)
    except Exception as exc:  # noqa: BLE001 - cdd raises RuntimeError/ValueError
        reason = f"cdd failed: {type(exc).__name__}: {exc}"
    if reason is None:
        return ZonotopeHrep(A, b * scale + A @ centre, "cdd", None, n, 0, centre, gens)
    closed = zonotope_hrep_closed_form(centre, gens, limb=limb)
    return replace(closed, method="cdd->closed_form", fallback_reason=reason)
