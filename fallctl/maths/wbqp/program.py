"""The whole-body QP's MathematicalProgram: built once per layout, updated in place."""

from __future__ import annotations

import numpy as np
from pydrake.solvers import MathematicalProgram

from fallctl.maths.dense_qp import QpMatrices
from fallctl.maths.wbqp.terms import VariableLayout

_INF = np.inf


class WbqpProgram:
    """One MathematicalProgram of the whole-body QP over x (``VariableLayout``).

    Rows: in adaptive mode the compliant torques over the servo interval (4 rows per
    joint, A [k; b] <= 1: ``servo_bound``; with reference offsets A [k; b; p~] <= 1 and
    two rows per joint bounding the offset, ``steps.gain_rows``), the variables' box, and
    with ``accel_rows`` the joint accelerations (A_x x + a_0 within bounds).
    """

    def __init__(self, layout: VariableLayout, n_joints: int, accel_rows: bool):
        self.layout = layout
        nx = layout.nx
        prog = self._prog = MathematicalProgram()
        x = self.x = prog.NewContinuousVariables(nx, "x")
        self.accel = None
        if accel_rows:
            self.accel = prog.AddLinearConstraint(
                np.zeros((n_joints, nx)), np.full(n_joints, -_INF), np.full(n_joints, _INF), x
            )
        self.torque = None
        if layout.n_gain:
            n_gain, n_p = layout.n_gain, layout.n_offset
            self._gain_index = np.concatenate([layout.i_k, layout.i_b, layout.i_p])
            gains = x[self._gain_index]
            # 4 torque rows per joint (<= 1), and with offsets 2 rows |p~| <= c k (<= 0).
            self.torque_upper = np.concatenate([np.ones(4 * n_gain), np.zeros(2 * n_p)])
            rows = len(self.torque_upper)
            self.torque = prog.AddLinearConstraint(
                np.zeros((rows, 2 * n_gain + n_p)),
                np.full(rows, -_INF),
                self.torque_upper,
                gains,
            )
        self.lb = np.zeros(nx)
        self.ub = np.zeros(nx)
        self.box = prog.AddBoundingBoxConstraint(self.lb, self.ub, x)
        self.cost = prog.AddQuadraticCost(np.eye(nx), np.zeros(nx), x, is_convex=True)
        self.daqp = None  # a dense_qp.DaqpWithFallback, made by the first DAQP solve
        self.matrices: QpMatrices | None = None  # the QP of the last update
        self._unwritten = None  # the last update's rows, until write_program()

    def update(self, joint_v_index, tick, qddot_lo_hi, tau_bound, gain_ub, lambda_max):
        """Make one tick's cost, rows and box (no new constraint is ever added).

        ``tick``: the tick's terms (``steps.TickTerms``); ``qddot_lo_hi``: joint
        acceleration bounds [rad/s^2]; ``tau_bound``: |tau~| bound of the torque joints;
        ``gain_ub``: the upper bounds of (k, b, |p~|) (adaptive mode) or None;
        ``lambda_max``: bound of each scaled generator weight of the tick's points.

        Returns the program's QP, in ``dense_qp.ProgramReader``'s order, for DAQP to solve
        as is. The MathematicalProgram itself is written by :meth:`write_program` when a
        solver or a reader of :attr:`prog` needs it (a test checks the two to the bit):
        writing a program DAQP would not read cost 0.05 ms of a 1.4 ms adaptive tick.
        """
        layout = self.layout
        A, lower, upper = [], [], []
        accel = None
        if self.accel is not None:
            lo, hi = qddot_lo_hi
            bias = tick.qddot_bias[joint_v_index]
            accel = (tick.qddot_of_x[joint_v_index], lo - bias, hi - bias)
            A.append(accel[0])
            lower.append(accel[1])
            upper.append(accel[2])
        if tick.scaling is not None:
            u = self.torque_upper
            rows = np.zeros((len(u), layout.nx))
            rows[:, self._gain_index] = tick.torque_rows
            A.append(rows)
            lower.append(np.full(len(u), -_INF))
            upper.append(u)
        self._write_box(tick, tau_bound, gain_ub, lambda_max)
        self.matrices = QpMatrices(
            0.5 * (tick.Q + tick.Q.T),
            tick.b,
            self.lb.copy(),
            self.ub.copy(),
            np.concatenate(A) if A else np.zeros((0, layout.nx)),
            np.concatenate(lower) if lower else np.zeros(0),
            np.concatenate(upper) if upper else np.zeros(0),
        )
        self._unwritten = (accel, tick.torque_rows)
        return self.matrices

    @property
    def prog(self) -> MathematicalProgram:
        """The MathematicalProgram, with the last :meth:`update` in it."""
        return self.write_program()

    def write_program(self) -> MathematicalProgram:
        """Put the last :meth:`update`'s QP into the MathematicalProgram (idempotent)."""
        if self._unwritten is None:
            return self._prog
        accel, torque_rows = self._unwritten
        m = self.matrices
        if accel is not None:
            self.accel.evaluator().UpdateCoefficients(*accel)
        if torque_rows is not None:
            u = self.torque_upper
            self.torque.evaluator().UpdateCoefficients(torque_rows, np.full(len(u), -_INF), u)
        self.box.evaluator().set_bounds(m.x_lower, m.x_upper)
        self.cost.evaluator().UpdateCoefficients(m.Q, m.b, 0.0, is_convex=True)
        self._unwritten = None
        return self._prog

    def _write_box(self, tick, tau_bound, gain_ub, lambda_max):
        layout = self.layout
        lb, ub = self.lb, self.ub
        lb[:] = 0.0
        ub[:] = 0.0
        ub[layout.i_lambda] = lambda_max
        lb[layout.i_tau], ub[layout.i_tau] = -tau_bound, tau_bound
        if gain_ub is not None:
            ub[layout.i_k], ub[layout.i_b] = gain_ub[:2]
            if layout.n_offset:  # |p~| <= c k <= c k_max: the rows bind first
                lb[layout.i_p], ub[layout.i_p] = -gain_ub[2], gain_ub[2]


def failure_reason(status: str) -> str:
    """A failed solve's reason in words, from the solver's result code."""
    if "Infeasible" in status:
        return (
            "no torques, gains and contact forces meet the torque limits, the acceleration "
            f"bounds and the friction pyramids together ({status})"
        )
    if "IterationLimit" in status:
        return f"the solver stopped at its iteration limit ({status})"
    if "Unbounded" in status:
        return f"the cost is unbounded below ({status})"
    return f"the solver failed ({status})"


__all__ = ["WbqpProgram", "failure_reason"]
