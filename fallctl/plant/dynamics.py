"""Whole-body dynamics at one state, computed once and shared by every stage of a tick.

The planner (polytopes, eq. 5-13) and the whole-body QP (eq. 1) need the same quantities
at the same state: the mass matrix H, the bias c (Coriolis and gravity, the paper's c in
eq. 5), contact-point Jacobians and their bias accelerations Jdot qdot, the CoM and its
Jacobian. :class:`PlantDynamics` owns a private plant context and evaluates them in one go;
:class:`fallctl.maths.snapshot.DynamicsSnapshot` holds the result as plain arrays.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable

from fallctl.errors import NonFiniteInputError
from fallctl.maths.snapshot import DynamicsSnapshot
from fallctl.model.index import RobotIndex
from fallctl.model.spec import LIMB_NAMES

_V = JacobianWrtVariable.kV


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
        self._mass = plant.CalcTotalMass(self.context)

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
        c = plant.CalcBiasTerm(ctx) - plant.CalcGravityGeneralizedForces(ctx)
        J_ee, Jd_ee, p_ee, v_ee, J_k, Jd_k, p_k = {}, {}, {}, {}, {}, {}, {}
        for limb, frame in self._frames.items():
            pts = np.column_stack([np.zeros(3), self._corners[limb]])
            J = plant.CalcJacobianTranslationalVelocity(ctx, _V, frame, pts, W, W)
            Jd = plant.CalcBiasTranslationalAcceleration(ctx, _V, frame, pts, W, W)
            X = frame.CalcPoseInWorld(ctx)
            J_ee[limb], Jd_ee[limb] = J[:3], Jd[:, 0].copy()
            J_k[limb], Jd_k[limb] = J[3:], Jd[:, 1:].T.reshape(-1)
            p_ee[limb] = X.translation().copy()
            p_k[limb] = (X.rotation().matrix() @ self._corners[limb]).T + p_ee[limb]
            v_ee[limb] = J_ee[limb] @ v
        J_com = plant.CalcJacobianCenterOfMassTranslationalVelocity(ctx, _V, W, W)
        Jd_com = plant.CalcBiasCenterOfMassTranslationalAcceleration(ctx, _V, W, W)
        com = plant.CalcCenterOfMassPositionInWorld(ctx)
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
            Jdot_v_com=np.asarray(Jd_com).reshape(3),
            mass=self._mass,
        )
