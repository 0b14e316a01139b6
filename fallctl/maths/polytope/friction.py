r"""Linearised friction cone of a contact (Samy et al. 2017, eq. 12).

``E_c`` (the paper's ``0E_c``) rotates contact-frame vectors into the world frame; its third
column is the contact normal, pointing toward the robot. A world-frame force on the robot
``F_c`` enters eq. 12 as ``E_c^T F_c``, so the world-frame rows are ``G_f = P E_c^T``.

This module is the one home of the pyramid's rows and edges: the polytope stage takes
them from here, and so does the whole-body QP's contact-force parameterisation
(``WholeBodyQP.generators``, which reorders the four edges to the column order its
generator weights have always had).
``tests/test_friction.py`` checks them against a cone typed from its definition.
"""

from __future__ import annotations

import numpy as np

from fallctl.errors import LimbInputError
from fallctl.maths.polytope.force_map import as_limb_array

_PYRAMID = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 1.0, 0.0]])


def friction_pyramid(mu: float, E_c, *, limb: str = "") -> np.ndarray:
    r"""World-frame rows ``G_f`` of the linearised friction cone, ``G_f F_c <= 0`` (eq. 12).

    .. math::

        G_f = \begin{bmatrix} -1 & 0 & -\mu \\ 1 & 0 & -\mu \\ 0 & -1 & -\mu \\
        0 & 1 & -\mu \end{bmatrix} E_c^T, \qquad h_f = 0.

    Parameters
    ----------
    mu : float
        Friction coefficient [-], > 0 (with mu = 0 the pyramid is a ray: no interior).
    E_c : array_like
        (3, 3) rotation from the contact frame to the world frame; column 3 is the contact
        normal pointing toward the robot.
    limb : str, optional
        Limb name for error messages.

    Returns
    -------
    numpy.ndarray
        (4, 3) rows [-], not normalised (as in eq. 12).

    Raises
    ------
    LimbInputError
        If ``mu <= 0`` or ``E_c`` is not a rotation.
    """
    E_c = as_limb_array(limb, "E_c", E_c, (3, 3))
    mu = float(as_limb_array(limb, "mu", mu, ()))
    if not mu > 0.0:
        raise LimbInputError(f"limb '{limb}': friction coefficient mu = {mu:.3g} must be > 0")
    err = float(np.abs(E_c.T @ E_c - np.eye(3)).max())
    det = float(np.linalg.det(E_c))
    if err > 1e-6 or det < 0.0:
        raise LimbInputError(
            f"limb '{limb}': E_c is not a rotation (max |E^T E - I| = {err:.3g}, "
            f"det = {det:.3g}; tolerance 1e-6, det must be +1)"
        )
    P = _PYRAMID.copy()
    P[:, 2] = -mu
    return P @ E_c.T


def friction_pyramid_edges(mu: float, E_c) -> np.ndarray:
    """Unit world directions of the 4 edges of the friction pyramid (eq. 12), from its apex.

    The edges are ``E_c (+-mu, +-mu, 1) / sqrt(1 + 2 mu^2)``.

    Parameters
    ----------
    mu : float
        Friction coefficient [-].
    E_c : array_like
        (3, 3) contact-to-world rotation.

    Returns
    -------
    numpy.ndarray
        (4, 3) unit directions [-].
    """
    D = np.array([[-mu, -mu, 1.0], [-mu, mu, 1.0], [mu, -mu, 1.0], [mu, mu, 1.0]])
    return D @ np.asarray(E_c, dtype=float).T / np.sqrt(1.0 + 2.0 * mu * mu)
