r"""Eq. 9 for all contacting limbs at once: one stacked numpy call per factorisation.

:func:`limb_force_map` makes about ten small LAPACK and numpy calls per limb; at 4 limbs
and 7x7 blocks their fixed cost, not the flops, is the time (190 us median a limb on the
recorded wall fall, loaded 2-core machine). :func:`limb_force_maps` makes each call once
for the stacked limbs: limbs with fewer joints are padded to the largest count with
decoupled unit joints (an identity block of H_c, zero columns of J_c and zero rows of
c_c). A padded joint's column of ``Y = L^{-1} [J_c^T, c_c]`` is zero, so ``Lambda_c``,
``d_c`` and the real columns of ``C_c`` are those of eq. 9 for the limb alone (to
rounding: the padded QR sums the same terms with one zero more), and the padded columns
of C_c are zero and dropped. A test checks the stacked maps against the per-limb
:func:`limb_force_map`.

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
    """The maps of validated limb terms; per-limb errors as values."""
    limbs = list(checked)
    sizes = [checked[c][0].shape[0] for c in limbs]
    n = max(sizes)
    b = len(limbs)
    H = np.tile(np.eye(n), (b, 1, 1))
    JT_c = np.zeros((b, n, 4))  # [J_c^T, c_c] per limb, padded rows zero
    Jdot_v = np.empty((b, 3))
    for i, c in enumerate(limbs):
        H_c, J_c, Jdot_v_c, c_c = checked[c]
        m = sizes[i]
        H[i, :m, :m] = 0.5 * (H_c + H_c.T)
        JT_c[i, :m, :3], JT_c[i, :m, 3] = J_c.T, c_c
        Jdot_v[i] = Jdot_v_c
    try:
        L = np.linalg.cholesky(H)
    except np.linalg.LinAlgError:  # one limb's H_c is not positive definite: name it
        return _one_by_one(checked, max_condition)
    sv = np.linalg.svd(JT_c[:, :, :3], compute_uv=False)
    condition = np.full(b, np.inf)
    full_rank = sv[:, -1] > 0.0
    condition[full_rank] = sv[full_rank, 0] / sv[full_rank, -1]
    Y = np.linalg.solve(L, JT_c)
    Y_J = Y[:, :, :3]
    R = np.linalg.qr(Y_J, mode="r")
    JHinv = np.linalg.solve(np.swapaxes(L, 1, 2), Y_J)  # (J H^-1)^T
    bias = np.einsum("bij,bi->bj", Y_J, Y[:, :, 3]) - Jdot_v
    rhs = np.concatenate(
        (np.tile(np.eye(3), (b, 1, 1)), -np.swapaxes(JHinv, 1, 2), bias[:, :, None]), axis=2
    )
    R_T = np.swapaxes(R, 1, 2)
    sol = np.linalg.solve(R, np.linalg.solve(R_T, rhs))  # Lambda rhs
    out = {}
    for i, c in enumerate(limbs):
        cond = float(condition[i])
        if not cond <= max_condition:
            out[c] = SingularLimbError(c, cond, max_condition)
            continue
        m, s = sizes[i], sol[i]
        out[c] = LimbForceMap(
            limb=c,
            Lambda_c=0.5 * (s[:, :3] + s[:, :3].T),
            C_c=s[:, 3 : 3 + m].copy(),
            d_c=s[:, 3 + n].copy(),
            J_c_condition=cond,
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
