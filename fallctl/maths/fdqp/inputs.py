"""Inputs of the FDQP: validation (named errors) and the diagnosis of an infeasible eq. 22."""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram

from fallctl.errors import (
    EmptyPolytopeError,
    GravitySupportInfeasibleError,
    ModelError,
    NonFiniteInputError,
)
from fallctl.maths.fdqp.moments import moment_inputs
from fallctl.maths.fdqp.result import FdqpInputs
from fallctl.model.spec import LIMB_NAMES as LIMBS

__all__ = ["check_inputs", "diagnose_gravity_support"]


def check_inputs(per_limb, M, sdot0, g, form: str, moments=(None, None, None)) -> FdqpInputs:
    """Validate and order the inputs (vertices or (G_c, h_c) per limb).

    ``moments`` = (contact points p_c [m] per limb, CoM s [m], L^0 [kg m^2/s]); with
    contact points, the inputs carry eq. 22'-23''s data (`fallctl.maths.fdqp.moments`).
    """
    unknown = set(per_limb) - set(LIMBS)
    if unknown:
        raise ModelError(f"FDQP: unknown limb(s) {sorted(unknown)}; expected among {LIMBS}")
    if not (np.isfinite(M) and M > 0):
        raise ModelError(f"FDQP: total mass M must be finite and > 0 [kg], got {M}")
    sdot0, g = np.asarray(sdot0, float).reshape(3), np.asarray(g, float).reshape(3)
    if not (np.all(np.isfinite(sdot0)) and np.all(np.isfinite(g))):
        raise NonFiniteInputError(f"FDQP: non-finite sdot0 {sdot0} [m/s] or g {g} [m/s^2]")
    limbs = tuple(c for c in LIMBS if c in per_limb)
    if form == "vertex":
        verts = [_check_points(c, per_limb[c], "vertices") for c in limbs]
        inputs = FdqpInputs(limbs, float(M), sdot0, g, vertices=verts, form="vertex")
    else:
        G_c, h_c = [], []
        for c in limbs:
            G, h = per_limb[c]
            G_c.append(_check_points(c, G, "facet normals G_c"))
            h = np.asarray(h, float).reshape(-1)
            if h.shape != (len(G_c[-1]),) or not np.all(np.isfinite(h)):
                raise ModelError(f"FDQP: limb '{c}' h_c must be finite ({len(G_c[-1])},) [N]")
            h_c.append(h)
        inputs = FdqpInputs(limbs, float(M), sdot0, g, G_c=G_c, h_c=h_c)
    points, com, L0 = moments
    if points is not None:
        inputs = dataclasses.replace(inputs, moments=moment_inputs(limbs, points, com, L0))
    return inputs


def _check_points(limb: str, value, what: str) -> np.ndarray:
    """A finite (n, 3) array with n >= 1, or the named error."""
    v = np.asarray(value, float)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ModelError(f"FDQP: limb '{limb}' {what} must be (n, 3), got {v.shape}")
    if len(v) == 0:
        raise EmptyPolytopeError(limb, f"no {what} given to the FDQP")
    if not np.all(np.isfinite(v)):
        raise NonFiniteInputError(f"FDQP: limb '{limb}' has non-finite polytope {what}")
    return v


def diagnose_gravity_support(inputs: FdqpInputs, prog=None, res=None):
    """Least-squares diagnosis of eq. 22: min |sum_c f_g,c + M g|^2 over f_g,c in P_c.

    Returns the :class:`GravitySupportInfeasibleError` describing the closest support, or
    None if eq. 22 is in fact feasible (the residual is below 1e-6 M |g|).
    """
    required, shares = -inputs.M * inputs.g, {}
    if inputs.limbs:
        s = inputs.M * max(np.linalg.norm(inputs.g), 1e-3)
        diag = MathematicalProgram()
        forces = []
        for j, c in enumerate(inputs.limbs):
            x = diag.NewContinuousVariables(3, f"f_{c}")
            if inputs.form == "vertex":
                V = inputs.vertices[j] / s
                a = diag.NewContinuousVariables(len(V), f"alpha_{c}")
                diag.AddLinearEqualityConstraint(
                    np.hstack([np.eye(3), -V.T]), np.zeros(3), np.concatenate([x, a])
                )
                diag.AddLinearConstraint(np.ones((1, len(V))), [-np.inf], [1.0], a)
                diag.AddBoundingBoxConstraint(0.0, np.inf, a)
            else:
                G, h = inputs.G_c[j], inputs.h_c[j] / s
                diag.AddLinearConstraint(G, np.full(len(h), -np.inf), h, x)
            forces.append(x)
        total = diag.NewContinuousVariables(3, "sum_f")
        stacked = np.concatenate([total, *forces])
        A = np.hstack([np.eye(3)] + [-np.eye(3)] * len(forces))
        diag.AddLinearEqualityConstraint(A, np.zeros(3), stacked)
        diag.AddQuadraticErrorCost(np.eye(3), required / s, total)
        result = ClarabelSolver().Solve(diag)
        shares = {c: s * result.GetSolution(x) for c, x in zip(inputs.limbs, forces, strict=True)}
    closest = sum(shares.values(), np.zeros(3))
    err = GravitySupportInfeasibleError(required, closest, shares, prog, res)
    if np.linalg.norm(err.residual) < 1e-6 * np.linalg.norm(required):
        return None
    return err
