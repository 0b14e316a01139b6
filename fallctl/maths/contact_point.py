r"""The point each limb plans with: the corner, edge or patch it touches (eq. 7-13's J_c).

The paper plans every limb with one contact point, its end effector, and the feet flat
(sec. III-IV: eq. 8's J_c and the polytope of eq. 10-13 are those of that one point).
The robot does not always touch that way. On the paper's wall fall (HRP-4 class), from
the predicted impact on, the soles pivot on their toe edge (heels 78-100 mm up, the sole
centre 41 mm above the floor at the impact) until the planner stops, and the palms land
corner first (the next corner 9 mm further from the wall), roll to an edge and lie flat
about 0.6 s after the impact. The point the paper plans with is then in the air: at the
predicted impact a foot's largest normal force is 2035 N at its toe-edge midpoint, not the
2715 N of the sole centre (-25 %), and over the fall the nominal plan's first hand force
(the LMPC's u_0) needs up to 1.25x the torque limits at the touching corner, the touching
plan's at most 0.57x (``benchmarks/bench_contact_point.py``).

Here each limb's point follows the geometry it has: the corners of its contact patch
(the robot file's ``patch_m``) and the surface it touches or is about to touch. A corner
touches when its gap to the surface is within ``band_m`` of the closest corner's; the
limb plans at

- the touching corner (1 corner),
- the midpoint of the touching edge (2 adjacent corners),
- the patch centre, the paper's point (2 opposite corners, 3 or 4: flat).

Its Jacobian and bias acceleration come from the corners' (the snapshot has them): all
are points of one rigid body, whose translational Jacobian and Jdot v are affine in the
point's position on the body, so the average of two corners' is exactly the edge
midpoint's. The force map (eq. 9), the polytope (eq. 10-13) and the moment arm of the
contact (eq. 22'-23' and the recombined plan's L) then follow from that point; the
friction pyramid stays the surface's (eq. 12).

Why the corner gaps and not the plant's contact results: the gaps come from kinematics
alone (the body pose the snapshot already has, 4 dot products per limb), so they live in
the maths layer; they exist before the contact does (the hands are planned from the
predicted impact on, about 15 ms before they touch: at the predicted impact of the
paper's fall the nearest palm corner is 20.4 mm from the wall and the next 9.1 mm
further); and they carry no contact-solver noise. The plant's results are poorer for
this: a palm pad is one box, and Drake's point contact of a box with a half space reports
one point, the deepest corner's, flipping between two corners that are within 1 mm of
the wall, so they cannot tell an edge from a corner; a foot's corner spheres do report
per corner, and the gaps pick the same corners (tested).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fallctl.errors import LimbInputError
from fallctl.maths.snapshot import DynamicsSnapshot
from fallctl.maths.surfaces import Surface
from fallctl.model.index import RobotIndex

CONTACT_POINT_MODES = ("nominal", "touching")
"""``nominal``: the paper's point (the patch centre, always); ``touching``: this module's."""

DEFAULT_CONTACT_BAND_M = 0.002
"""[m] Gap above the closest corner's within which a corner counts as touching.

On the paper's fall the toe corners of a tipping foot are within 0.2 mm of each other
and its heel corners 78-100 mm above them; a palm's corners on a touching edge are within
1 mm, the next corner of a landing palm 5-25 mm above (HRP-4 class) and 1-8 mm (G1).
2 mm separates the two with the feet's and the edges' scatter well inside it.
"""


@dataclass(frozen=True)
class ContactPoint:
    """The point one limb plans with, and the gaps that chose it.

    Attributes
    ----------
    limb : str
        Limb name.
    kind : str
        ``"corner"``, ``"edge"`` or ``"patch"`` (the patch centre: flat, or nominal).
    corners : tuple of int
        The touching corners (indices in the patch-corner order of the robot file's
        ``patch_m``), all of them for ``"patch"``.
    gaps_m : numpy.ndarray
        (k,) [m] Signed distance of each patch corner to the surface (> 0: off it).
    p : numpy.ndarray
        (3,) [m] The point, world frame.
    J : numpy.ndarray
        (3, nv) [m | -] Its translational Jacobian, world frame (w.r.t. v).
    Jdot_v : numpy.ndarray
        (3,) [m/s^2] Its bias acceleration Jdot v, world frame.
    """

    limb: str
    kind: str
    corners: tuple[int, ...]
    gaps_m: np.ndarray
    p: np.ndarray
    J: np.ndarray
    Jdot_v: np.ndarray


def touching_corners(gaps_m, band_m: float = DEFAULT_CONTACT_BAND_M) -> tuple[int, ...]:
    """The corners whose gap is within ``band_m`` [m] of the smallest one.

    Relative to the closest corner, so that the same corners are found before contact
    (all gaps > 0), in contact and under a compliant contact's penetration (gaps < 0).

    Parameters
    ----------
    gaps_m : array_like
        (k,) [m] Signed distances of the patch corners to the surface.
    band_m : float
        [m] Band above the smallest gap, > 0.

    Returns
    -------
    tuple of int
        Indices of the touching corners, increasing; never empty for k >= 1.
    """
    gaps = np.asarray(gaps_m, dtype=float).reshape(-1)
    if gaps.size == 0:
        return ()
    return tuple(int(i) for i in np.flatnonzero(gaps <= gaps.min() + band_m))


def _point_kind(corners: tuple[int, ...], n_corners: int) -> str:
    """``corner``, ``edge`` (adjacent corners of the cyclic patch order) or ``patch``."""
    if len(corners) == 1:
        return "corner"
    if len(corners) == 2 and (corners[1] - corners[0]) % n_corners in (1, n_corners - 1):
        return "edge"
    return "patch"


def nominal_contact_point(
    snapshot: DynamicsSnapshot, limb: str, surface: Surface | None = None
) -> ContactPoint:
    """The paper's point: the limb's contact frame origin, the patch centre.

    Parameters
    ----------
    snapshot : DynamicsSnapshot
        The whole-body state.
    limb : str
        Limb name.
    surface : Surface, optional
        For the corners' gaps (NaN without).
    """
    corners = snapshot.p_corners[limb]
    gaps = np.full(len(corners), np.nan) if surface is None else surface.signed_distance(corners)
    return ContactPoint(
        limb,
        "patch",
        tuple(range(len(corners))),
        np.asarray(gaps, dtype=float),
        snapshot.p_ee[limb],
        snapshot.J_ee[limb],
        snapshot.Jdot_v_ee[limb],
    )


def touching_contact_point(
    snapshot: DynamicsSnapshot,
    limb: str,
    surface: Surface,
    band_m: float = DEFAULT_CONTACT_BAND_M,
) -> ContactPoint:
    """The corner, edge midpoint or patch centre of ``limb`` that touches ``surface``.

    Parameters
    ----------
    snapshot : DynamicsSnapshot
        The whole-body state (its patch corners' positions, Jacobians and Jdot v).
    limb : str
        Limb name.
    surface : Surface
        The surface the limb touches or is about to touch.
    band_m : float
        [m] See :func:`touching_corners`.

    Returns
    -------
    ContactPoint
        The patch centre (the snapshot's own arrays, as :func:`nominal_contact_point`)
        when 3-4 corners or two opposite ones touch.

    Raises
    ------
    LimbInputError
        If the limb's corner arrays do not match (k positions, 3k Jacobian rows).
    """
    p_k = np.asarray(snapshot.p_corners[limb], dtype=float)
    n = len(p_k)
    J_k, Jd_k = snapshot.J_corners[limb], snapshot.Jdot_v_corners[limb]
    if n == 0 or J_k.shape[0] != 3 * n or np.size(Jd_k) != 3 * n:
        raise LimbInputError(
            f"limb '{limb}': {n} patch corners but J_corners {J_k.shape} and "
            f"Jdot_v_corners {np.shape(Jd_k)} (expected 3k rows)"
        )
    gaps = surface.signed_distance(p_k)
    corners = touching_corners(gaps, band_m)
    kind = _point_kind(corners, n)
    if kind == "patch":
        nominal = nominal_contact_point(snapshot, limb)
        return ContactPoint(limb, "patch", corners, gaps, nominal.p, nominal.J, nominal.Jdot_v)
    idx = list(corners)
    J = J_k.reshape(n, 3, -1)[idx].mean(axis=0)
    Jdot_v = np.asarray(Jd_k).reshape(n, 3)[idx].mean(axis=0)
    return ContactPoint(limb, kind, corners, gaps, p_k[idx].mean(axis=0), J, Jdot_v)


def contact_limb_terms(
    snapshot: DynamicsSnapshot, robot: RobotIndex, limb: str, point: ContactPoint
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The limb's blocks for eq. 7-9 at ``point``: (H_c, J_c, Jdot_c qdot, c_c).

    As :meth:`DynamicsSnapshot.limb_terms` (the limb decoupled: its diagonal block of H,
    its rows of the whole-body bias), with J_c and Jdot_c qdot those of ``point``; the
    same arrays as ``limb_terms`` at the patch centre.
    """
    idx = robot.limb_v_index[limb]
    return snapshot.H[np.ix_(idx, idx)], point.J[:, idx], point.Jdot_v, snapshot.c[idx]
