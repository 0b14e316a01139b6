"""Whole-body dynamics at one state, computed once and shared by every stage of a tick.

The planner (polytopes, eq. 5-13) and the whole-body QP (eq. 1) need the same quantities
at the same state: the mass matrix H, the bias c (Coriolis and gravity, the paper's c in
eq. 5), contact-point Jacobians and their bias accelerations Jdot qdot, the CoM and its
Jacobian, and the centroidal angular momentum L = A_L v. :class:`PlantDynamics` owns a
private plant context and evaluates them in one go;
:class:`fallctl.maths.snapshot.DynamicsSnapshot` holds the result as plain arrays.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable

from fallctl.errors import ModelError, NonFiniteInputError
from fallctl.maths.snapshot import DynamicsSnapshot
from fallctl.model.index import RobotIndex
from fallctl.model.spec import LIMB_NAMES

_V = JacobianWrtVariable.kV


def _skew(a: np.ndarray) -> np.ndarray:
    """[a]x, the matrix of a x . (3, 3)."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def centroidal_angular_rows(
    H_base_w: np.ndarray, J_com: np.ndarray, mass: float, p_base: np.ndarray, com: np.ndarray
) -> np.ndarray:
    """A_L (3, nv), the angular rows of the centroidal momentum matrix: L = A_L v.

    With Drake's quaternion floating base, the base's first three velocities are its
    angular velocity w_WB in the world frame, and every body's velocity depends on them
    through w x (p - p_Bo); the rows of the mass matrix H dual to w_WB (``H_base_w``,
    (3, nv) [kg m^2 | kg m]) are therefore the system's angular momentum about the base
    origin Bo, world frame: L_Bo = H_w v (Orin and Goswami's A_G = X^T H_1, for a base
    expressed in the world). Shifted to the CoM s [m]:
    L = L_Bo + (p_Bo - s) x M J_com v, so A_L = H_w + [p_Bo - s]x M J_com. It costs two
    3 x nv products on terms the snapshot already has; at a random v on the HRP-4-class
    robot A_L v matched ``CalcSpatialMomentumInWorldAboutPoint`` at s to 4e-16 relative.
    ``J_com`` (3, nv) [1 | m], ``mass`` M [kg], ``p_base`` p_Bo [m].
    """
    return H_base_w + _skew(np.asarray(p_base) - np.asarray(com)) @ (mass * J_com)


def centroidal_angular_bias(Cv_base_w, Jdot_v_com, mass, p_base, com) -> np.ndarray:
    """Adot_L v (3,) [N m]: the rate of L at vdot = 0, so that dL/dt = A_L vdot + Adot_L v.

    The base's angular rows of the dynamics, H_w vdot + (C v)_w - tau_g,w = sum (p - p_Bo)
    x F (the moments about Bo of the contact forces), with tau_g,w = (s - p_Bo) x M g;
    Euler about the CoM, dL/dt = sum (p - s) x F, and sum F = M (J_com vdot + Jdot_com v)
    - M g give dL/dt = A_L vdot + (C v)_w - (s - p_Bo) x M Jdot_com v (gravity cancels).
    From terms the snapshot already has: no extra plant query. ``Cv_base_w`` (3,) [N m]
    the bias term C(q, v) v's base angular rows, ``Jdot_v_com`` (3,) [m/s^2], ``mass`` M
    [kg], ``p_base`` p_Bo [m], ``com`` s [m].
    """
    lever = np.asarray(com) - np.asarray(p_base)
    # [a]x b, not np.cross: np.cross's axis handling took 15-20 us of a 160 us snapshot.
    return np.asarray(Cv_base_w) - _skew(lever) @ (mass * np.asarray(Jdot_v_com).reshape(3))


def com_rows_from_base(
    H_base_v: np.ndarray, Cv_base_v: np.ndarray, mass: float
) -> tuple[np.ndarray, np.ndarray]:
    """(J_com, Jdot_com v) from the base's translational rows of H and of C(q, v) v.

    With Drake's quaternion floating base, the base's last three velocities are its
    origin's velocity v_WBo in the world frame and every body's velocity moves with it one
    to one, so the kinetic energy's gradient in v_WBo is the linear momentum:
    H_v v = sum_B m_B v_Bcm = M J_com v for every v, i.e. J_com = H_v / M. The same rows
    of the dynamics, H_v vdot + (C v)_v - tau_g,v = sum F (tau_g,v = M g), against Newton's
    M (J_com vdot + Jdot_com v) = sum F + M g give Jdot_com v = (C v)_v / M. Both from
    terms the snapshot already has. Drake's ``CalcJacobianCenterOfMassTranslationalVelocity``
    and ``CalcBiasCenterOfMassTranslationalAcceleration`` agree to 1e-12
    (tests/test_angular_momentum.py) but took half of the snapshot: 0.42 ms with them,
    0.20 ms without (HRP-4-class robot, median of 2000, one core). ``H_base_v`` (3, nv)
    [kg | kg m], ``Cv_base_v`` (3,) [N], ``mass`` M [kg].
    """
    return H_base_v / mass, np.asarray(Cv_base_v) / mass


def robot_left(plant, robot: RobotIndex, context) -> np.ndarray:
    """The robot's left (2,): its root body's y axis in the world, levelled and unit."""
    R = plant.GetBodyByName(robot.spec.root).EvalPoseInWorld(context).rotation().matrix()
    return R[:2, 1] / np.linalg.norm(R[:2, 1])


def _floating_base(plant, root: str):
    """The robot's root body and the index in v of its angular velocity w_WB.

    Raises ModelError unless the root is a free body on a quaternion floating joint (whose
    velocities are [w_WB; v_WBo], both in the world frame: what A_L relies on).
    """
    body = plant.GetBodyByName(root)
    joint_types = {
        plant.get_joint(i).child_body().index(): plant.get_joint(i).type_name()
        for i in plant.GetJointIndices()
    }
    kind = joint_types.get(body.index(), "none")
    if kind != "quaternion_floating":
        raise ModelError(
            f"root body '{root}': the centroidal momentum rows A_L need a quaternion floating "
            f"base, the root is on a '{kind}' joint"
        )
    return body, body.floating_velocities_start_in_v()


class PlantDynamics:
    """Evaluates :class:`DynamicsSnapshot` for a plant holding the robot."""

    def __init__(self, plant, robot: RobotIndex, limbs=LIMB_NAMES):
        self.plant = plant
        self.robot = robot
        self.limbs = tuple(limbs)
        self.context = plant.CreateDefaultContext()
        self._world = plant.world_frame()
        self._frames = {c: plant.GetFrameByName(robot.spec.limb(c).ee_frame) for c in limbs}
        self._corners = {c: robot.spec.limb(c).patch_corners().T.copy() for c in limbs}
        # Each limb's points in its frame: the origin, then the patch corners.
        self._points = {c: np.column_stack([np.zeros(3), self._corners[c]]) for c in limbs}
        self._mass = plant.CalcTotalMass(self.context)
        self._base, w0 = _floating_base(plant, robot.spec.root)
        self._base_w = slice(w0, w0 + 3)
        self._base_v = slice(w0 + 3, w0 + 6)  # v_WBo follows w_WB in Drake's ordering

    def snapshot(self, q: np.ndarray, v: np.ndarray, t: float = 0.0) -> DynamicsSnapshot:
        """All terms at (q, v); raises NonFiniteInputError on a NaN state."""
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise NonFiniteInputError(
                f"t = {t:.4f} s: non-finite plant state given to the dynamics (q or v has NaN/inf)"
            )
        plant, ctx, W = self.plant, self.context, self._world
        plant.SetPositions(ctx, q)
        plant.SetVelocities(ctx, v)
        H = plant.CalcMassMatrix(ctx)
        Cv = plant.CalcBiasTerm(ctx)
        c = Cv - plant.CalcGravityGeneralizedForces(ctx)
        J_ee, Jd_ee, p_ee, v_ee, J_k, Jd_k, p_k = {}, {}, {}, {}, {}, {}, {}
        for limb, frame in self._frames.items():
            pts = self._points[limb]
            J = plant.CalcJacobianTranslationalVelocity(ctx, _V, frame, pts, W, W)
            Jd = plant.CalcBiasTranslationalAcceleration(ctx, _V, frame, pts, W, W)
            X = frame.CalcPoseInWorld(ctx)
            J_ee[limb], Jd_ee[limb] = J[:3], Jd[:, 0].copy()
            J_k[limb], Jd_k[limb] = J[3:], Jd[:, 1:].T.reshape(-1)
            p_ee[limb] = X.translation().copy()
            p_k[limb] = (X.rotation().matrix() @ self._corners[limb]).T + p_ee[limb]
            v_ee[limb] = J_ee[limb] @ v
        J_com, Jd_com = com_rows_from_base(H[self._base_v], Cv[self._base_v], self._mass)
        com = plant.CalcCenterOfMassPositionInWorld(ctx)
        p_base = self._base.EvalPoseInWorld(ctx).translation()
        A_L = centroidal_angular_rows(H[self._base_w], J_com, self._mass, p_base, com)
        return DynamicsSnapshot(
            t=t,
            q=q.copy(),
            v=v.copy(),
            H=H,
            c=c,
            J_ee=J_ee,
            Jdot_v_ee=Jd_ee,
            p_ee=p_ee,
            v_ee=v_ee,
            J_corners=J_k,
            Jdot_v_corners=Jd_k,
            p_corners=p_k,
            com=com,
            com_velocity=J_com @ v,
            J_com=J_com,
            Jdot_v_com=Jd_com,
            mass=self._mass,
            L=A_L @ v,
            A_L=A_L,
            Adot_L_v=centroidal_angular_bias(Cv[self._base_w], Jd_com, self._mass, p_base, com),
        )
