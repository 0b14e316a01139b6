r"""Linearised friction cone of a contact (Samy et al. 2017, eq. 12).

``E_c`` (the paper's ``0E_c``) rotates contact-frame vectors into the world frame; its third
column is the contact normal, pointing toward the robot. A world-frame force on the robot
``F_c`` enters eq. 12 as ``E_c^T F_c``, so the world-frame rows are ``G_f = P E_c^T``.

This module is the one home of the pyramid's rows and edges: the polytope stage takes
them from here, and so does the whole-body QP's contact-force parameterisation
(``WholeBodyQP.generators``, which reorders the four edges to the column order its
generator weights have always had).
``tests/test_friction.py`` checks them against a cone typed from its definition.

Eq. 12 as printed bounds each tangential axis, |f_x|, |f_y| <= mu f_z: the pyramid
*contains* Coulomb's cone, and along its diagonals it admits a tangential force of
sqrt(2) mu f_z, 41 % more than the plant's isotropic friction gives. :func:`pyramid_mu`
is the one home of the pyramid's coefficient: ``outer`` (the paper's) or ``inner`` (mu /
sqrt(2), the pyramid inscribed in the cone: every force it admits is one the plant can
hold, for 29 % less friction along its axes).
"""

from __future__ import annotations

import numpy as np

from fallctl.errors import LimbInputError
from fallctl.maths.polytope.force_map import as_limb_array

PYRAMIDS = ("outer", "inner")


def pyramid_mu(mu: float, pyramid: str) -> float:
    """The coefficient of eq. 12's pyramid for Coulomb friction ``mu``.

    ``pyramid``: ``outer``, mu itself (eq. 12 as printed, circumscribing the cone), or
    ``inner``, mu / sqrt(2) (inscribed: its diagonal edges lie on the cone).
    """
    if pyramid == "outer":
        return float(mu)
    if pyramid == "inner":
        return float(mu) / np.sqrt(2.0)
    raise ValueError(f"friction pyramid '{pyramid}' is not one of {', '.join(PYRAMIDS)}")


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


class PyramidCache:
    """Eq. 12's rows ``G_f`` and unit edges of each (mu, E_c) met, validated once.

    A planning step builds four polytopes on the same two surfaces (wall, ground) every
    15 ms; rebuilding and re-checking their pyramids cost ~50 us a limb of the ~1 ms
    polytope (measured on the recorded wall fall, loaded 2-core machine). The arrays
    returned are read-only: callers share them.
    """

    def __init__(self, max_entries: int = 64):
        self._entries: dict[tuple[float, bytes], tuple[np.ndarray, np.ndarray]] = {}
        self._max_entries = max_entries

    def get(self, mu: float, E_c, *, limb: str = "") -> tuple[np.ndarray, np.ndarray]:
        """(G_f (4, 3) [-], edges (4, 3) [-]) of :func:`friction_pyramid` and its edges.

        Raises the same errors as :func:`friction_pyramid` (naming ``limb``).
        """
        E_c = np.asarray(E_c, dtype=float)
        if np.ndim(mu) != 0 or E_c.shape != (3, 3):
            return friction_pyramid(mu, E_c, limb=limb), friction_pyramid_edges(mu, E_c)
        key = (float(mu), E_c.tobytes())
        entry = self._entries.get(key)
        if entry is None:
            G_f = friction_pyramid(mu, E_c, limb=limb)
            edges = friction_pyramid_edges(float(mu), E_c)
            G_f.flags.writeable = edges.flags.writeable = False
            if len(self._entries) >= self._max_entries:  # surfaces rarely change: reset
                self._entries.clear()
            entry = self._entries[key] = (G_f, edges)
        return entry
