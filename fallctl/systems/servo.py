"""The joint servos: a PD law with saturation, evaluated at the plant's rate.

A position-controlled robot applies tau = K (q_ref - q) + B (v_ref - v) + tau_ff at its
servo rate, with gains and references set by a slower controller. Every fallctl controller
(stiff PD, low PD, adaptive QP) therefore writes a :class:`ServoCommand` at its own period
and this system turns it into torques, saturated at the model's limits, at every plant step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from fallctl.errors import NonFiniteInputError
from fallctl.model.index import RobotIndex


@dataclass
class ServoCommand:
    """The command of the joint servos.

    References q_ref [rad], v_ref [rad/s], stiffness K [N m/rad], damping B [N m s/rad]
    and feed-forward torque tau_ff [N m], each over the table's joints.
    """

    q_ref: np.ndarray
    v_ref: np.ndarray
    K: np.ndarray
    B: np.ndarray
    tau_ff: np.ndarray

    def to_vector(self) -> np.ndarray:
        """Pack as [q_ref, v_ref, K, B, tau_ff]."""
        return np.concatenate([self.q_ref, self.v_ref, self.K, self.B, self.tau_ff])

    @staticmethod
    def from_vector(x: np.ndarray) -> ServoCommand:
        """Unpack a vector made by :meth:`to_vector`."""
        return ServoCommand(*np.split(np.asarray(x), 5))

    @staticmethod
    def size(n_joints: int) -> int:
        """Length of the packed vector."""
        return 5 * n_joints


class JointServo(LeafSystem):
    """tau = clip(K (q_ref - q) + B (v_ref - v) + tau_ff, -tau_max, tau_max).

    Input ports: ``robot.state`` (plant state [q; v]), ``servo.command`` (packed
    :class:`ServoCommand`). Output ports: ``robot.actuation`` (saturated, in the plant's
    actuation order), ``robot.tau_commanded`` (before saturation, table order) and
    ``robot.tau_applied`` (saturated, table order).
    """

    def __init__(self, robot: RobotIndex, n_q: int, n_v: int):
        super().__init__()
        self._robot = robot
        n = len(robot.joint_names)
        self._state = self.DeclareVectorInputPort("robot.state", n_q + n_v)
        self._command = self.DeclareVectorInputPort("servo.command", ServoCommand.size(n))
        self._nq = n_q
        # The three outputs share one evaluation of the law per plant step.
        self._tau = self.DeclareCacheEntry(
            "tau_commanded",
            ValueProducer(lambda: AbstractValue.Make(np.zeros(n)), self._calc_tau),
            prerequisites_of_calc={self._state.ticket(), self._command.ticket()},
        )
        deps = {self._tau.ticket()}
        self.DeclareVectorOutputPort(
            "robot.actuation", BasicVector(n), self._calc_actuation, prerequisites_of_calc=deps
        )
        self.DeclareVectorOutputPort(
            "robot.tau_commanded", BasicVector(n), self._calc_commanded, prerequisites_of_calc=deps
        )
        self.DeclareVectorOutputPort(
            "robot.tau_applied", BasicVector(n), self._calc_applied, prerequisites_of_calc=deps
        )

    def _calc_tau(self, context, value):
        value.set_value(self._law(context))

    def _commanded(self, context) -> np.ndarray:
        return self._tau.Eval(context)

    def _law(self, context) -> np.ndarray:
        x = self._state.Eval(context)
        c = self._command.Eval(context)
        n = len(self._robot.joint_names)
        q = x[self._robot.q_index]
        v = x[self._nq + self._robot.v_index]
        q_ref, v_ref, K, B, tau_ff = (
            c[:n],
            c[n : 2 * n],
            c[2 * n : 3 * n],
            c[3 * n : 4 * n],
            c[4 * n :],
        )
        tau = K * (q_ref - q) + B * (v_ref - v) + tau_ff
        if not np.all(np.isfinite(tau)):
            # Stop here with a clear message rather than let the plant's solver fail on
            # NaN actuation a step later.
            bad = [self._robot.joint_names[i] for i in np.flatnonzero(~np.isfinite(tau))]
            source = "plant state" if not np.all(np.isfinite(x)) else "servo command"
            raise NonFiniteInputError(
                f"t = {context.get_time():.4f} s: non-finite torque on {', '.join(bad[:5])}"
                f"{' ...' if len(bad) > 5 else ''} (non-finite {source})"
            )
        return tau

    def _calc_commanded(self, context, output):
        output.SetFromVector(self._commanded(context))

    def _calc_applied(self, context, output):
        tau_max = self._robot.tau_max
        output.SetFromVector(np.clip(self._commanded(context), -tau_max, tau_max))

    def _calc_actuation(self, context, output):
        tau_max = self._robot.tau_max
        tau = np.clip(self._commanded(context), -tau_max, tau_max)
        output.SetFromVector(self._robot.to_actuation(tau))
