"""Whole-body dynamics at one state as plain arrays, shared by every stage of a tick.

The planner (polytopes, eq. 5-13) and the whole-body QP (eq. 1) need the same quantities
at the same state: the mass matrix H, the bias c (Coriolis and gravity, the paper's c in
eq. 5), contact-point Jacobians and their bias accelerations Jdot qdot, the CoM and its
Jacobian, and the centroidal angular momentum L with its matrix A_L (L = A_L v), which
the paper leaves out (it ignores Euler's equation, sec. V) and fallctl measures.
:class:`fallctl.plant.dynamics.PlantDynamics` evaluates them from a plant.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fallctl.model.index import RobotIndex


@dataclass(frozen=True)
class DynamicsSnapshot:
    """The whole-body terms at (q, v), all in the world frame, derivatives w.r.t. v.

    ``H`` (nv, nv) [kg m^2 | kg m | kg]; ``c`` (nv,) = C(q, v) v - tau_g(q), so that
    H vdot + c = tau + J^T F (eq. 5); ``J_ee[c]`` (3, nv) [m] and ``Jdot_v_ee[c]`` (3,)
    [m/s^2]: translational Jacobian and bias acceleration of limb c's contact frame origin;
    ``J_corners[c]`` (3k, nv) and ``Jdot_v_corners[c]`` (3k,): the same for the k corners of
    the limb's contact patch (stacked x, y, z per corner); ``p_corners[c]`` (k, 3) [m] their
    positions; ``com`` [m], ``com_velocity`` [m/s], ``J_com`` (3, nv), ``Jdot_v_com`` (3,);
    ``L`` (3,) [kg m^2/s]: the centroidal angular momentum, the robot's angular momentum
    about its CoM s in the world frame, sum_B (p_Bcm - s) x m_B v_Bcm + I_B w_B;
    ``A_L`` (3, nv) [kg m^2 | kg m]: the angular rows of the centroidal momentum matrix, so
    that L = A_L v (a task on L in a QP is linear in v, or in vdot up to Adot_L v);
    ``Adot_L_v`` (3,) [N m]: that bias, dL/dt = A_L vdot + Adot_L v (None in snapshots
    recorded before it existed).
    """

    t: float
    q: np.ndarray
    v: np.ndarray
    H: np.ndarray
    c: np.ndarray
    J_ee: dict[str, np.ndarray]
    Jdot_v_ee: dict[str, np.ndarray]
    p_ee: dict[str, np.ndarray]
    v_ee: dict[str, np.ndarray]
    J_corners: dict[str, np.ndarray]
    Jdot_v_corners: dict[str, np.ndarray]
    p_corners: dict[str, np.ndarray]
    com: np.ndarray
    com_velocity: np.ndarray
    J_com: np.ndarray
    Jdot_v_com: np.ndarray
    mass: float
    L: np.ndarray
    A_L: np.ndarray
    Adot_L_v: np.ndarray | None = None

    def limb_terms(self, robot: RobotIndex, limb: str):
        """The limb's blocks for eq. 7-9: (H_c, J_c, Jdot_c qdot, c_c).

        H_c is the limb's diagonal block of H (the limb decoupled, as the paper's
        discussion assumes) and J_c the contact Jacobian's columns of the limb's joints;
        Jdot_c qdot and c_c are whole-body terms, so that both velocity terms come from the
        same state (mixing a root-fixed Jdot qdot with the whole-body c moved d_c by
        ~3.5 kN at a wall impact and emptied every polytope).
        """
        idx = robot.limb_v_index[limb]
        return (
            self.H[np.ix_(idx, idx)],
            self.J_ee[limb][:, idx],
            self.Jdot_v_ee[limb],
            self.c[idx],
        )
