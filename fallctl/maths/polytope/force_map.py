r"""Affine map from a limb's joint torques to its contact force (Samy et al. 2017, eq. 7-9).

Convention
----------
``F_c`` [N] is the force the environment applies **on the robot** at the end effector of limb
``c``, in the world frame. Each limb is treated as decoupled from the rest of the body (the
paper's assumption, end of section IV): ``H_c`` is the limb's diagonal block of the mass
matrix and ``c_c`` the limb's rows of the whole-body bias (Coriolis + gravity), both taken at
the same state as ``Jdot_c qdot``, so that the velocity terms are consistent (measured on a
39 kg humanoid at a wall impact: mixing a root-fixed ``Jdot_c qdot`` with the whole-body
``c_c`` shifted ``d_c`` by ~3.5 kN and emptied all four polytopes).

Derivation
----------
Limb dynamics (eq. 7) and the no-slip contact constraint (eq. 8):

.. math::

    H_c \ddot q_c + c_c = J_c^T F_c + \tau_c, \qquad J_c \ddot q_c + \dot J_c \dot q = 0.

Eliminating :math:`\ddot q_c = H_c^{-1} (J_c^T F_c + \tau_c - c_c)` gives (eq. 9)

.. math::

    \Lambda_c^{-1} F_c = -J_c H_c^{-1} \tau_c + J_c H_c^{-1} c_c - \dot J_c \dot q, \qquad
    \Lambda_c = (J_c H_c^{-1} J_c^T)^{-1},

    F_c = C_c \tau_c + d_c, \qquad C_c = -\Lambda_c J_c H_c^{-1}, \qquad
    d_c = \Lambda_c (J_c H_c^{-1} c_c - \dot J_c \dot q).

Numerics: with ``H_c = L L^T`` (Cholesky) and ``Y = L^{-1} J_c^T``, a QR factorisation
``Y = Q R`` gives ``Lambda_c^{-1} = R^T R`` without squaring the condition number of ``Y``;
every product with ``H_c^{-1}`` or ``Lambda_c`` is a triangular solve, no inverse is formed.

Singular poses
--------------
``J_c`` loses rank when a limb is stretched straight (knee or elbow locked): the force the
limb can resist along the weak direction grows like ``1 / sigma_min(J_c)``, so the polytope
becomes a needle that models a locked joint rather than a torque limit. The default
``max_condition = 1e3`` rejects such poses: beyond it, the force capacity along the weak
direction exceeds the strong one by ~1000x (for a 0.5 m leg with 100 N m joints, > 100 kN,
hundreds of body weights), and ``Lambda_c`` (condition ~ ``cond(J_c)^2 cond(H_c)``) is no
longer trustworthy to more than a few digits. A nominal bent-knee stance is at 5-50.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fallctl.errors import LimbInputError, ModelError, NonFiniteInputError, SingularLimbError

DEFAULT_MAX_CONDITION = 1e3
"""Largest accepted condition number ``sigma_max / sigma_min`` of ``J_c`` (module docstring)."""

_SYMMETRY_RTOL = 1e-8  # Drake's mass matrix is symmetric to ~1e-15 relative.


def as_limb_array(limb: str, name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    """Return ``value`` as a finite float array of ``shape``, or raise naming limb and quantity.

    A trailing singleton axis is dropped when ``shape`` is one-dimensional, because Drake
    returns bias accelerations as (3, 1) arrays. ``-1`` in ``shape`` matches any length.

    Parameters
    ----------
    limb : str
        Limb name used in error messages.
    name : str
        Name of the quantity (with its unit) used in error messages.
    value : array_like
        The input.
    shape : tuple of int
        Expected shape; ``-1`` is a wildcard.

    Returns
    -------
    numpy.ndarray
        Float64 array of the expected shape.

    Raises
    ------
    LimbInputError
        If the shape is wrong.
    NonFiniteInputError
        If an entry is NaN or infinite.
    """
    a = np.asarray(value, dtype=float)
    if len(shape) == 1 and a.ndim == 2 and a.shape[1] == 1:
        a = a[:, 0]
    ok = a.ndim == len(shape)
    for want, got in zip(shape, a.shape, strict=False):
        ok = ok and want in (-1, got)
    if not ok:
        want = "x".join("n" if s == -1 else str(s) for s in shape)
        raise LimbInputError(f"limb '{limb}': {name} has shape {a.shape}, expected ({want})")
    if not np.isfinite(a).all():
        bad = np.flatnonzero(~np.isfinite(a.ravel()))
        raise NonFiniteInputError(
            f"limb '{limb}': {name} has {bad.size} non-finite entries (first at flat index "
            f"{bad[0]})"
        )
    return a


@dataclass(frozen=True)
class LimbForceMap:
    """Affine torque-to-force map of one limb, ``F_c = C_c tau_c + d_c`` (eq. 9).

    Attributes
    ----------
    limb : str
        Limb name ("lh", "rh", "lf", "rf", ...).
    Lambda_c : numpy.ndarray
        (3, 3) operational-space inertia ``(J_c H_c^-1 J_c^T)^-1`` [kg], symmetric positive
        definite.
    C_c : numpy.ndarray
        (3, n) torque-to-force matrix ``-Lambda_c J_c H_c^-1`` [1/m].
    d_c : numpy.ndarray
        (3,) contact force at zero torque ``Lambda_c (J_c H_c^-1 c_c - Jdot_c qdot)`` [N].
    J_c_condition : float
        Condition number ``sigma_max / sigma_min`` of ``J_c`` [-].
    """

    limb: str
    Lambda_c: np.ndarray
    C_c: np.ndarray
    d_c: np.ndarray
    J_c_condition: float


def limb_force_map(
    limb: str,
    H_c,
    J_c,
    Jdot_v_c,
    c_c,
    *,
    max_condition: float = DEFAULT_MAX_CONDITION,
) -> LimbForceMap:
    r"""Compute the operational-space inertia and the affine map of eq. 9 for one limb.

    .. math::

        \Lambda_c = (J_c H_c^{-1} J_c^T)^{-1}, \quad C_c = -\Lambda_c J_c H_c^{-1}, \quad
        d_c = \Lambda_c (J_c H_c^{-1} c_c - \dot J_c \dot q),

    from eq. 7 (``H_c qddot_c + c_c = J_c^T F_c + tau_c``) and eq. 8
    (``J_c qddot_c + Jdot_c qdot = 0``); ``F_c`` is the force on the robot (module docstring).

    Parameters
    ----------
    limb : str
        Limb name, used in error messages.
    H_c : array_like
        (n, n) limb block of the mass matrix [kg m^2 for revolute joints], symmetric positive
        definite.
    J_c : array_like
        (3, n) translational Jacobian of the contact point w.r.t. the limb's joints [m].
    Jdot_v_c : array_like
        (3,) or (3, 1) bias acceleration ``Jdot_c qdot`` of the contact point [m/s^2].
    c_c : array_like
        (n,) limb rows of the whole-body bias term (Coriolis + gravity) [N m].
    max_condition : float, optional
        Largest accepted condition number of ``J_c`` [-] (default 1e3, module docstring).

    Returns
    -------
    LimbForceMap
        ``Lambda_c`` [kg], ``C_c`` [1/m], ``d_c`` [N] and the condition number of ``J_c``.

    Raises
    ------
    LimbInputError
        If the shapes disagree or a limb has fewer than 3 joints.
    NonFiniteInputError
        If an input has a NaN or infinite entry.
    ModelError
        If ``H_c`` is not symmetric positive definite.
    SingularLimbError
        If ``cond(J_c) > max_condition``.
    """
    H_c, J_c, Jdot_v_c, c_c = checked_limb_terms(limb, H_c, J_c, Jdot_v_c, c_c)
    n = H_c.shape[0]
    # numpy's LAPACK only: scipy.linalg.lapack links a second OpenBLAS whose idle threads
    # spin against numpy's; alternating the two made this 7x7 map take 0.16 ms median and
    # 35 ms at p90 inside the planning loop on the loaded 2-core machine (measured).
    try:
        L = np.linalg.cholesky(0.5 * (H_c + H_c.T))
    except np.linalg.LinAlgError:
        lam_min = float(np.linalg.eigvalsh(H_c)[0])
        raise ModelError(
            f"limb '{limb}': H_c is not positive definite (smallest eigenvalue "
            f"{lam_min:.3g} kg m^2)"
        ) from None

    sv = np.linalg.svd(J_c, compute_uv=False)
    condition = float(sv[0] / sv[-1]) if sv[-1] > 0.0 else float("inf")
    if not condition <= max_condition:
        raise SingularLimbError(limb, condition, max_condition)

    # Y = L^-1 [J^T, c]: J H^-1 J^T = Y_J^T Y_J and J H^-1 c = Y_J^T Y_c.
    Y = np.linalg.solve(L, np.column_stack((J_c.T, c_c)))
    Y_J = Y[:, :3]
    # Lambda^-1 = R^T R with cond(R) = cond(Y_J).
    R = np.linalg.qr(Y_J, mode="r")
    JHinv = np.linalg.solve(L.T, Y_J).T  # J H^-1
    rhs = np.column_stack((np.eye(3), -JHinv, Y_J.T @ Y[:, 3] - Jdot_v_c))
    sol = np.linalg.solve(R, np.linalg.solve(R.T, rhs))  # Lambda rhs
    Lambda_c = 0.5 * (sol[:, :3] + sol[:, :3].T)
    return LimbForceMap(
        limb=limb,
        Lambda_c=Lambda_c,
        C_c=sol[:, 3 : 3 + n],
        d_c=sol[:, 3 + n],
        J_c_condition=condition,
    )


def checked_limb_terms(limb: str, H_c, J_c, Jdot_v_c, c_c) -> tuple[np.ndarray, ...]:
    """The inputs of :func:`limb_force_map` as checked float arrays (H_c, J_c, Jdot_v_c, c_c).

    Raises
    ------
    LimbInputError
        If the shapes disagree or a limb has fewer than 3 joints.
    NonFiniteInputError
        If an input has a NaN or infinite entry.
    ModelError
        If ``H_c`` is not symmetric.
    """
    H_c = as_limb_array(limb, "H_c [kg m^2]", H_c, (-1, -1))
    n = H_c.shape[0]
    if H_c.shape != (n, n) or n < 3:
        raise LimbInputError(
            f"limb '{limb}': H_c [kg m^2] has shape {H_c.shape}, expected (n, n) with n >= 3"
        )
    J_c = as_limb_array(limb, "J_c [m]", J_c, (3, n))
    Jdot_v_c = as_limb_array(limb, "Jdot_v_c [m/s^2]", Jdot_v_c, (3,))
    c_c = as_limb_array(limb, "c_c [N m]", c_c, (n,))
    asym = float(np.max(np.abs(H_c - H_c.T)))
    scale = float(np.max(np.abs(H_c)))
    if asym > _SYMMETRY_RTOL * scale:
        raise ModelError(
            f"limb '{limb}': H_c is not symmetric (max |H - H^T| = {asym:.3g}, "
            f"tolerance {_SYMMETRY_RTOL * scale:.3g})"
        )
    return H_c, J_c, Jdot_v_c, c_c
