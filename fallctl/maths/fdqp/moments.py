r"""Euler's equation in the FDQP: the shares' moments about the CoM (fallctl's extension).

The paper enforces Newton's equation only (eq. 22-23) and leaves Euler's out ("as a first
approximation", sec. V). fallctl adds, with r_c = p_c - s the lever arm of limb c's contact
point p_c about the CoM s [m] and L^0 the centroidal angular momentum at the planning
state [kg m^2/s]:

.. math::

    \sum_c r_c \times f_{g,c} = 0 \quad (22'), \qquad
    \sum_c r_c \times f_{a,c} = -k_L L^0 \quad (23'), \qquad k_L = k.

(22'): the gravity shares hold the robot up with no net moment about the CoM (gravity itself
has none), so that, were the braking shares zero, L would stay constant. (23'): the
braking shares brake L at the rate they brake the linear momentum; eq. 23 says
sum_c f_a,c = -k M sdot^0, so with k_L = k the whole centroidal momentum (M sdot, L)
decays as exp(-k t) under the shares' forces, one time constant 1/k for both. k_L = k
keeps eq. 23' linear in (f_a, k): the max-k LP and the balance QP stay an LP and a QP (a
free k_L would be a second gain to trade against k in the cost; a k_L = k' fixed from an
earlier solve would lag by one planning period).

Both sides are linear in the FDQP's variables: in the H-form the forces are variables, and
in the vertex form f_g,c = sum_i alpha^g_c,i v_c,i, so that r_c x f_g,c = [r_c]x V_c^T
alpha^g_c. The programs carry the six rows with a slack e = (e_g, e_a) [N m, scaled]:

    hard:  e = 0 (box)                         when eq. 22-27 + 22'-23' are feasible,
    soft:  e free, cost w_moment |e|^2          otherwise,

and the result reports which, with the residuals sum_c r_c x f_g,c and
sum_c r_c x f_a,c + k L^0 [N m] computed from the returned forces. Rows are scaled by
s ell, with s the force scale of their block (s_g = M |g|, s_a = k_ref M |sdot0|) and
ell = max_c |r_c| [m] (floored at 0.1 m), so that the slacks are O(1) as the balance
differences of eq. 28.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fallctl.errors import ModelError

__all__ = ["HARD", "OFF", "SOFT", "MomentInputs", "moment_inputs", "moment_residuals", "skew"]

OFF, HARD, SOFT = "off", "hard", "soft"
_MIN_LEVER_M = 0.1


def skew(r) -> np.ndarray:
    """[r]x (3, 3): [r]x f = r x f."""
    x, y, z = np.asarray(r, float).reshape(3)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


@dataclass(frozen=True)
class MomentInputs:
    """The data of eq. 22'-23', in the FDQP's limb order.

    Attributes
    ----------
    lever_arms : list of (3,) arrays
        [m] r_c = p_c - s per limb, world frame.
    L0 : (3,) array
        [kg m^2/s] Centroidal angular momentum at the planning state, world frame.
    ell : float
        [m] Row scale, max_c |r_c| floored at 0.1 m.
    """

    lever_arms: list
    L0: np.ndarray
    ell: float

    def cross_blocks(self) -> list[np.ndarray]:
        """[r_c]x / ell per limb (the rows' blocks, dimensionless after force scaling)."""
        return [skew(r) / self.ell for r in self.lever_arms]


def moment_inputs(limbs, contact_points, com, L0) -> MomentInputs:
    """Validated :class:`MomentInputs` from contact points p_c [m], the CoM s [m] and L^0.

    Raises
    ------
    ModelError
        A contacting limb without a contact point, or a point, s or L^0 not a finite 3-vector.
    """
    s = np.asarray(com, float).reshape(-1)
    L0 = np.asarray(L0, float).reshape(-1)
    if s.shape != (3,) or L0.shape != (3,) or not np.all(np.isfinite(np.r_[s, L0])):
        raise ModelError("FDQP moments: CoM s [m] and L0 [kg m^2/s] must be finite 3-vectors")
    arms = []
    for c in limbs:
        if c not in contact_points:
            raise ModelError(f"FDQP moments: limb '{c}' has no contact point p_c")
        p = np.asarray(contact_points[c], float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ModelError(f"FDQP moments: limb '{c}' contact point p_c must be finite (3,) [m]")
        arms.append(p - s)
    ell = max([_MIN_LEVER_M] + [float(np.linalg.norm(r)) for r in arms])
    return MomentInputs(arms, L0, ell)


def moment_residuals(moments: MomentInputs, limbs, f_g, f_a, k) -> tuple[np.ndarray, np.ndarray]:
    """(sum_c r_c x f_g,c, sum_c r_c x f_a,c + k L^0) [N m]: eq. 22'-23''s residuals."""
    res_g, res_a = np.zeros(3), k * moments.L0
    for c, r in zip(limbs, moments.lever_arms, strict=True):
        res_g = res_g + np.cross(r, f_g[c])
        res_a = res_a + np.cross(r, f_a[c])
    return res_g, res_a
