"""The joint servos: a PD law with saturation, evaluated at the plant's rate.

A position-controlled robot applies tau = K (q_ref - q) + B (v_ref - v) + tau_ff at its
servo rate, with gains and references set by a slower controller. Every fallctl controller
(stiff PD, low PD, adaptive QP) therefore writes a :class:`ServoCommand` at its own period
and this system turns it into torques, saturated at the model's limits, at every plant step.

**Cost.** The servo is the one Python system the plant calls at every 1 ms step, and a
Python output evaluated inside the plant step costs 50-130 us, most of it the call itself.
So the plant pulls a single output (``robot.actuation``), the command is unpacked and
checked once per command (a cache entry on the command input only, recomputed when the
controller writes a new one, every 5 ms), and nothing is logged from here at 1 ms: the
logged commanded torque is :func:`servo_law` applied after the run to the logged state and
the logged command, the same function of the same samples (``fallctl.diagrams.wall_fall``).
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


def servo_law(q, v, command) -> np.ndarray:
    """The commanded torque before saturation, K (q_ref - q) + B (v_ref - v) + tau_ff [N m].

    ``q`` [rad] and ``v`` [rad/s]: joint positions and rates, table order, shape (n,) or
    (T, n); ``command``: packed :class:`ServoCommand` vectors, (5n,) or (T, 5n). The one
    expression of the law, used in the loop and on the logs, so both give the same bits.
    """
    command = np.asarray(command, float)
    n = command.shape[-1] // 5
    q_ref, v_ref = command[..., :n], command[..., n : 2 * n]
    K, B, tau_ff = command[..., 2 * n : 3 * n], command[..., 3 * n : 4 * n], command[..., 4 * n :]
    return K * (q_ref - q) + B * (v_ref - v) + tau_ff


class JointServo(LeafSystem):
    """tau = clip(K (q_ref - q) + B (v_ref - v) + tau_ff, -tau_max, tau_max).

    Input ports: ``robot.state`` (plant state [q; v]), ``servo.command`` (packed
    :class:`ServoCommand`). Output ports: ``robot.actuation`` (saturated, in the plant's
    actuation order), ``robot.tau_commanded`` (before saturation, table order) and
    ``robot.tau_applied`` (saturated, table order); the last two are for inspection and
    tests, the diagram logs none of them.

    Raises
    ------
    NonFiniteInputError
        When the command or the plant state holds a NaN or an infinity, naming the joints.
    """

    def __init__(self, robot: RobotIndex, n_q: int, n_v: int):
        super().__init__()
        self._robot = robot
        n = len(robot.joint_names)
        self._state = self.DeclareVectorInputPort("robot.state", n_q + n_v)
        self._command = self.DeclareVectorInputPort("servo.command", ServoCommand.size(n))
        self._v_index = n_q + np.asarray(robot.v_index)
        self._q_index = np.asarray(robot.q_index)
        self._tau_max = np.asarray(robot.tau_max, float)
        self._checked = self.DeclareCacheEntry(
            "checked_command",
            ValueProducer(lambda: AbstractValue.Make(np.zeros(5 * n)), self._calc_checked),
            prerequisites_of_calc={self._command.ticket()},
        )
        deps = {self._state.ticket(), self._checked.ticket()}
        self.DeclareVectorOutputPort(
            "robot.actuation", BasicVector(n), self._calc_actuation, prerequisites_of_calc=deps
        )
        self.DeclareVectorOutputPort(
            "robot.tau_commanded", BasicVector(n), self._calc_commanded, prerequisites_of_calc=deps
        )
        self.DeclareVectorOutputPort(
            "robot.tau_applied", BasicVector(n), self._calc_applied, prerequisites_of_calc=deps
        )

    def _calc_checked(self, context, value):
        command = np.array(self._command.Eval(context), float)
        if not np.all(np.isfinite(command)):
            self._raise_non_finite(context, np.isfinite(command).reshape(5, -1).all(axis=0))
        value.set_value(command)

    def _raise_non_finite(self, context, finite_per_joint, source="servo command"):
        bad = [self._robot.joint_names[i] for i in np.flatnonzero(~finite_per_joint)]
        # Stop here with a clear message rather than let the plant's solver fail on
        # NaN actuation a step later.
        raise NonFiniteInputError(
            f"t = {context.get_time():.4f} s: non-finite torque on {', '.join(bad[:5])}"
            f"{' ...' if len(bad) > 5 else ''} (non-finite {source})"
        )

    def _law(self, context) -> np.ndarray:
        command = self._checked.Eval(context)
        x = self._state.Eval(context)
        tau = servo_law(x[self._q_index], x[self._v_index], command)
        if not np.isfinite(tau).all():
            self._raise_non_finite(context, np.isfinite(tau), "plant state")
        return tau

    def _calc_commanded(self, context, output):
        output.SetFromVector(self._law(context))

    def _calc_applied(self, context, output):
        output.SetFromVector(np.clip(self._law(context), -self._tau_max, self._tau_max))

    def _calc_actuation(self, context, output):
        tau = np.clip(self._law(context), -self._tau_max, self._tau_max)
        output.SetFromVector(self._robot.to_actuation(tau))
