"""The whole-body QP's MathematicalProgram: built once per layout, updated in place."""

from __future__ import annotations

import numpy as np
from pydrake.solvers import MathematicalProgram

from fallctl.maths.wbqp.terms import VariableLayout

_INF = np.inf


class WbqpProgram:
    """One MathematicalProgram of the whole-body QP over x (``VariableLayout``).

    Rows: in adaptive mode the compliant torques (|alpha k - beta b| <= 1), the variables'
    box, and with ``accel_rows`` the joint accelerations (A_x x + a_0 within bounds).
    """

    def __init__(self, layout: VariableLayout, n_joints: int, accel_rows: bool):
        self.layout = layout
        nx = layout.nx
        prog = self.prog = MathematicalProgram()
        x = self.x = prog.NewContinuousVariables(nx, "x")
        self.accel = None
        if accel_rows:
            self.accel = prog.AddLinearConstraint(
                np.zeros((n_joints, nx)), np.full(n_joints, -_INF), np.full(n_joints, _INF), x
            )
        self.torque = None
        if layout.n_gain:
            n_gain = layout.n_gain
            gains = np.concatenate([x[layout.i_k], x[layout.i_b]])
            self.torque = prog.AddLinearConstraint(
                np.zeros((n_gain, 2 * n_gain)), -np.ones(n_gain), np.ones(n_gain), gains
            )
        self.lb = np.zeros(nx)
        self.ub = np.zeros(nx)
        self.box = prog.AddBoundingBoxConstraint(self.lb, self.ub, x)
        self.cost = prog.AddQuadraticCost(np.eye(nx), np.zeros(nx), x, is_convex=True)


def failure_reason(status: str) -> str:
    """A failed solve's reason in words, from the solver's result code."""
    if "Infeasible" in status:
        return (
            "no torques, gains and contact forces meet the torque limits, the acceleration "
            f"bounds and the friction pyramids together ({status})"
        )
    if "IterationLimit" in status:
        return f"OSQP stopped at its iteration limit before reaching its tolerances ({status})"
    if "Unbounded" in status:
        return f"the cost is unbounded below ({status})"
    return f"the solver failed ({status})"


__all__ = ["WbqpProgram", "failure_reason"]
