r"""Eq. 9 for all contacting limbs at once: one stacked numpy call per factorisation.

:func:`limb_force_map` makes about ten small LAPACK and numpy calls per limb; at 4 limbs
and 7x7 blocks their fixed cost, not the flops, is the time (190 us median a limb on the
recorded wall fall, loaded 2-core machine). :func:`limb_force_maps` stacks the limbs with
the same number of joints (the two arms, the two legs) and makes each factorisation once
per stack: numpy's stacked LAPACK calls run the same routine on each matrix, so the maps
are the same bits as :func:`limb_force_map`'s (a test checks it on the wall impact).
Padding the legs to the arms' 7 joints with decoupled unit joints (one stack of 4) was
exact in theory but not in bits (1e-15 relative), and OSQP's warm starts carried that to
a 3 ms later time to rest on the paper's fall: it was dropped.

Errors stay per limb: a limb whose inputs are bad, whose H_c is not positive definite or
whose J_c is too ill-conditioned gets its :class:`~fallctl.errors.FallctlError` (the one
:func:`limb_force_map` raises) in place of a map, and the others are unaffected.
"""

from __future__ import annotations

import numpy as np

from fallctl.errors import FallctlError, SingularLimbError
from fallctl.maths.polytope.force_map import (
    DEFAULT_MAX_CONDITION,
    LimbForceMap,
    checked_limb_terms,
    limb_force_map,
)


def limb_force_maps(
    terms: dict, *, max_condition: float = DEFAULT_MAX_CONDITION
) -> dict[str, LimbForceMap | FallctlError]:
    """Eq. 9 of every limb in ``terms``, the factorisations stacked over the limbs.

    Parameters
    ----------
    terms : dict
        limb -> (H_c (n, n) [kg m^2], J_c (3, n) [m], Jdot_v_c (3,) [m/s^2], c_c (n,)
        [N m]), as for :func:`limb_force_map`; n may differ between limbs.
    max_condition : float, optional
        Largest accepted condition number of J_c [-].

    Returns
    -------
    dict
        limb -> its :class:`LimbForceMap`, or the :class:`FallctlError` that
        :func:`limb_force_map` raises for it, in the order of ``terms``.
    """
    out: dict[str, LimbForceMap | FallctlError] = {}
    checked = {}
    for limb, (H_c, J_c, Jdot_v_c, c_c) in terms.items():
        try:
            checked[limb] = checked_limb_terms(limb, H_c, J_c, Jdot_v_c, c_c)
        except FallctlError as exc:
            out[limb] = exc
    if checked:
        out.update(_stacked_maps(checked, max_condition))
    return {limb: out[limb] for limb in terms}


def _stacked_maps(checked: dict, max_condition: float) -> dict:
    """The maps of validated limb terms, limbs of one joint count stacked; errors as values."""
    groups: dict[int, list[str]] = {}
    for c, args in checked.items():
        groups.setdefault(args[0].shape[0], []).append(c)
    out = {}
    for limbs in groups.values():
        out.update(_same_size_maps(limbs, [checked[c] for c in limbs], max_condition))
    return out


def _same_size_maps(limbs: list[str], terms: list, max_condition: float) -> dict:
    """:func:`limb_force_map`'s steps, each one stacked call over limbs of equal n."""
    H = np.stack([0.5 * (H_c + H_c.T) for H_c, _, _, _ in terms])
    try:
        L = np.linalg.cholesky(H)
    except np.linalg.LinAlgError:  # a limb's H_c is not positive definite: name it
        return _one_by_one(dict(zip(limbs, terms, strict=True)), max_condition)
    J = np.stack([J_c for _, J_c, _, _ in terms])
    sv = np.linalg.svd(J, compute_uv=False)
    Y = np.linalg.solve(L, np.stack([np.column_stack((t[1].T, t[3])) for t in terms]))
    Y_J = Y[:, :, :3]
    R = np.linalg.qr(Y_J, mode="r")
    JHinv = np.swapaxes(np.linalg.solve(np.swapaxes(L, 1, 2), Y_J), 1, 2)  # J H^-1
    out = {}
    n = H.shape[1]
    for i, c in enumerate(limbs):
        condition = float(sv[i, 0] / sv[i, -1]) if sv[i, -1] > 0.0 else float("inf")
        if not condition <= max_condition:
            out[c] = SingularLimbError(c, condition, max_condition)
            continue
        # The last steps per limb: 3x3 solves, and the same products as limb_force_map's.
        rhs = np.column_stack((np.eye(3), -JHinv[i], Y_J[i].T @ Y[i, :, 3] - terms[i][2]))
        sol = np.linalg.solve(R[i], np.linalg.solve(R[i].T, rhs))  # Lambda rhs
        out[c] = LimbForceMap(
            limb=c,
            Lambda_c=0.5 * (sol[:, :3] + sol[:, :3].T),
            C_c=sol[:, 3 : 3 + n],
            d_c=sol[:, 3 + n],
            J_c_condition=condition,
        )
    return out


def _one_by_one(checked: dict, max_condition: float) -> dict:
    out = {}
    for c, args in checked.items():
        try:
            out[c] = limb_force_map(c, *args, max_condition=max_condition)
        except FallctlError as exc:
            out[c] = exc
    return out
