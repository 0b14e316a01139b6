r"""Eq. 10-13 for all contacting limbs at once: the planner's polytope stage, stacked.

:func:`~fallctl.maths.polytope.limb.limb_polytope` makes some forty small numpy calls per
limb (the torque zonotope, its closed-form H-representation, the screen against the
capped pyramid); at 4 limbs their fixed cost, not the flops, is the time.
:func:`limb_polytopes` makes each of those calls once per stack of limbs with the same
number of joints (the two arms, the two legs), with the operations whose stacked form
gives the same bits as the 2-D one (``matmul`` over stacks, the same ``einsum``
reductions), and every limb is finished by the per-limb code itself
(:func:`~fallctl.maths.polytope.limb.polytope_of_zonotope`: the capped pyramid, the
screen, the vertices when the origin is not strictly inside the zonotope), so that every
polytope is :func:`limb_polytope`'s to the bit (a test checks it at the wall impact and
under random limits and surfaces). It covers the planner's case, the closed form with the
vertices deferred (``enumerate_vertices=False``); a limb outside it (generators to merge
or of zero length, coplanar triples, a flat zonotope, bad inputs) goes through
:func:`limb_polytope`, which gives the same answer or raises the named error that it
always has. On the recorded wall fall the polytope stage (force maps and polytopes of
all contacting limbs) took 0.77 ms median against 1.02 ms limb by limb, and 0.88 against
1.12 ms with only the force maps stacked (``benchmarks/bench_polytope_stage.py``, two
runs on a loaded 2-core machine).
"""

from __future__ import annotations

import numpy as np

from fallctl.errors import FallctlError
from fallctl.maths.polytope.friction import PyramidCache
from fallctl.maths.polytope.limb import (
    _PYRAMIDS,
    LimbPolytope,
    limb_polytope,
    polytope_of_zonotope,
)
from fallctl.maths.polytope.vertices import cross_rows, strict_upper
from fallctl.maths.polytope.zonotope import (
    DEGENERATE_TOL,
    PARALLEL_TOL,
    ZonotopeHrep,
    _pairs,
)

__all__ = ["limb_polytopes"]


def limb_polytopes(
    requests: dict,
    *,
    method: str = "closed_form",
    enumerate_vertices: bool = False,
    parallel_tol: float = PARALLEL_TOL,
    pyramids: PyramidCache | None = None,
) -> dict[str, LimbPolytope | FallctlError]:
    """Eq. 10-13 of every limb in ``requests``: :func:`limb_polytope` for each, stacked.

    Parameters
    ----------
    requests : dict
        limb -> (C_c (3, n) [1/m], d_c (3,) [N], tau_min (n,), tau_max (n,) [N m],
        mu [-], E_c (3, 3)), :func:`limb_polytope`'s arguments; n may differ between limbs.
    method, enumerate_vertices : optional
        As :func:`limb_polytope`'s; the stacked path serves the defaults (closed form,
        vertices deferred), any other choice runs :func:`limb_polytope` limb by limb.
    parallel_tol : float, optional
        Angle [rad] for merging parallel generators.
    pyramids : PyramidCache, optional
        Eq. 12's rows and edges kept from step to step (default: the module-wide cache).

    Returns
    -------
    dict
        limb -> ``limb_polytope``'s polytope, or the
        :class:`~fallctl.errors.FallctlError` it raises, in the order of ``requests``.
    """
    pyramids = _PYRAMIDS if pyramids is None else pyramids
    out: dict[str, LimbPolytope | FallctlError] = {}
    if method == "closed_form" and not enumerate_vertices:
        groups: dict[int, list[str]] = {}
        for limb, (C_c, *_rest) in requests.items():
            groups.setdefault(np.shape(C_c)[-1], []).append(limb)
        for limbs in groups.values():
            out.update(_stacked(limbs, [requests[c] for c in limbs], parallel_tol, pyramids))
    for limb, args in requests.items():
        if limb not in out:  # off the stacked path: the per-limb function decides
            try:
                out[limb] = limb_polytope(
                    limb,
                    *args,
                    method=method,
                    parallel_tol=parallel_tol,
                    pyramids=pyramids,
                    enumerate_vertices=enumerate_vertices,
                )
            except FallctlError as exc:
                out[limb] = exc
    return {limb: out[limb] for limb in requests}


def _stacked(limbs, args, parallel_tol, pyramids) -> dict:
    """Polytope or error of each limb (equal n) on the fast path; the others absent."""
    try:
        C = np.array([a[0] for a in args], dtype=float)  # (L, 3, n)
        d = np.array([a[1] for a in args], dtype=float).reshape(len(args), 3)
        lo = np.array([a[2] for a in args], dtype=float)
        hi = np.array([a[3] for a in args], dtype=float)
        E = np.array([a[5] for a in args], dtype=float)
    except ValueError:  # ragged or mis-shaped inputs: each limb names its own
        return {}
    n = C.shape[2]
    if (
        C.shape[1] != 3
        or lo.shape != (len(args), n)
        or hi.shape != lo.shape
        or E.shape[1:] != (3, 3)
        or not np.isfinite(C.sum() + d.sum() + lo.sum() + hi.sum() + E.sum())
        or np.any(hi - lo <= 0.0)
        or n < 3
    ):
        return {}
    # Eq. 10 through eq. 9: the torque zonotope's centre and generators (torque_zonotope).
    centre = d + (C @ (0.5 * (lo + hi))[:, :, None])[:, :, 0]
    gens = C * (0.5 * (hi - lo))[:, None, :]
    # merge_parallel_generators' test, kept only where it finds nothing to merge or drop.
    g = np.swapaxes(gens, 1, 2)  # (L, n, 3)
    # A zero-length or parallel generator makes NaNs below: its limb leaves the fast path.
    with np.errstate(divide="ignore", invalid="ignore"):
        length = np.sqrt(np.einsum("lij,lij->li", g, g))
        u = g / length[:, :, None]
        cos = u @ np.swapaxes(u, 1, 2)
        plain = (length > 1e-12 * length.max(axis=1, keepdims=True)).all(axis=1)
        plain &= np.count_nonzero(cos * cos > 1.0 - parallel_tol**2, axis=(1, 2)) == n
        sv = np.linalg.svd(gens, compute_uv=False)
        plain &= sv[:, -1] / sv[:, 0] >= DEGENERATE_TOL
        # Eq. 11 in closed form: a facet pair per generator pair (zonotope_hrep_closed_form).
        i, j = _pairs(n)
        N = cross_rows(g[:, i].reshape(-1, 3), g[:, j].reshape(-1, 3)).reshape(len(args), -1, 3)
        N /= np.sqrt(np.einsum("lij,lij->li", N, N))[:, :, None]
        coplanar = (np.abs(N @ np.swapaxes(N, 1, 2)) > 1.0 - 1e-12) & strict_upper(N.shape[1])
    plain &= ~coplanar.any(axis=(1, 2))
    spread = np.abs(N @ gens).sum(axis=2)
    offset = (N @ centre[:, :, None])[:, :, 0]
    G_act = np.concatenate((N, -N), axis=1)
    h_act = np.concatenate((offset + spread, spread - offset), axis=1)
    out = {}
    for k, limb in enumerate(limbs):
        if not plain[k]:
            continue
        mu = args[k][4]
        if np.ndim(mu) != 0 or not mu > 0.0:  # the per-limb path names the error
            continue
        try:
            out[limb] = _finished(limb, mu, E[k], centre[k], gens[k], G_act[k], h_act[k], pyramids)
        except FallctlError as exc:  # what limb_polytope raises on the same rows
            out[limb] = exc
    return out


def _finished(limb, mu, E_c, centre, gens, G_act, h_act, pyramids) -> LimbPolytope:
    """limb_polytope's last steps (``polytope_of_zonotope``) on one limb's stacked rows."""
    n = gens.shape[1]
    zon = ZonotopeHrep(G_act, h_act, "closed_form", None, n, 0, centre, gens)
    G_f, rays = pyramids.get(mu, E_c, limb=limb)
    return polytope_of_zonotope(limb, zon, centre, gens, G_f, rays, mu, E_c, False)
