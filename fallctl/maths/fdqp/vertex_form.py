"""The FDQP over vertex weights, as the paper writes it (eq. 22-27).

Variables x = [alpha^g (n), alpha^a (n), k] (the LP), plus the eq. 28 differences d (6)
for the QP; each limb owns a block of vertex slots, unused slots are zero vertices (the
origin, already implied by eq. 24's <=) with their alphas bounded to 0. Kept for
``inspect``, the plots and the tests that check the H-form
(:mod:`fallctl.maths.fdqp.hrep`) against it; the planning loop solves the H-form.
"""

from __future__ import annotations

import numpy as np
from pydrake.solvers import MathematicalProgram

__all__ = ["VertexProgram"]


class VertexProgram:
    """Eq. 22-27 over x = [alpha^g (n), alpha^a (n), k, d (6)] on one MathematicalProgram.

    Eq. 22-23 are one equality block, rows scaled by s_g = M |g| and s_a = k_ref M |sdot0| so
    that the solver's tolerances are relative; eq. 24 is a constant block of ones. With
    ``weights`` (the QP), d = (D_g alpha^g / s_g, D_a alpha^a / s_a) holds the two eq. 28
    balance differences as 6 more equality rows, so that the Hessian is diagonal and constant
    (a dense D'D block would fill Clarabel's KKT matrix); without (the LP), the cost is -k.
    """

    def __init__(self, caps: tuple[int, ...], weights: tuple[float, ...] | None):
        self.caps = caps
        self.offsets = np.concatenate([[0], np.cumsum(caps)[:-1]]).astype(int)
        n = self.n = int(sum(caps))
        self.rows, nx = (6, 2 * n + 1) if weights is None else (12, 2 * n + 7)
        rows = self.rows
        self.prog = MathematicalProgram()
        self.x = self.prog.NewContinuousVariables(nx, "x")
        self.eq = self.prog.AddLinearEqualityConstraint(
            np.zeros((rows, nx), order="F"), np.zeros(rows), self.x
        )
        A24 = np.zeros((len(caps), 2 * n), order="F")
        for j, (o, cap) in enumerate(zip(self.offsets, caps, strict=True)):
            A24[j, o : o + cap] = A24[j, n + o : n + o + cap] = 1.0
        ones = np.ones(len(caps))
        self.prog.AddLinearConstraint(A24, -np.inf * ones, ones, self.x[: 2 * n])
        self.box = self.prog.AddBoundingBoxConstraint(
            np.zeros(2 * n + 1), np.full(2 * n + 1, np.inf), self.x[: 2 * n + 1]
        )
        if weights is None:  # max k
            self.prog.AddLinearCost(-np.eye(nx)[-1], 0.0, self.x)
        else:
            w_alpha, w_g, w_a, w_k = weights
            q = np.concatenate([np.full(2 * n, w_alpha), [0.0], np.full(3, w_g), np.full(3, w_a)])
            b = np.zeros(nx)
            b[2 * n] = -w_k
            self.prog.AddQuadraticCost(np.diag(2.0 * q), b, self.x, is_convex=True)

    def stack(self, verts: list[np.ndarray]) -> np.ndarray:
        """(3, n) matrix of padded vertices, limb blocks in order."""
        V = np.zeros((3, self.n))
        for o, v in zip(self.offsets, verts, strict=True):
            V[:, o : o + len(v)] = v.T
        return V

    def update(self, V, counts, M, sdot0, g, s_g, s_a, k_lb, k_ub, pairs=(None, None)):
        """Write eq. 22-23 (and balance) coefficients and the bounds of eq. 25-27.

        ``pairs`` are the (a, b) limb indices of the gravity and momentum balance terms of
        eq. 28, None for a skipped term. Unused vertex slots are bounded to 0.
        """
        n, rows, nx = self.n, self.rows, len(self.x)
        A = np.zeros((rows, nx), order="F")
        A[:3, :n] = V / s_g
        A[3:6, n : 2 * n] = V / s_a
        A[3:6, 2 * n] = M * sdot0 / s_a
        if rows > 6:
            A[6:, 2 * n + 1 :] = -np.eye(6)
            for r, pair, shift, s in ((6, pairs[0], 0, s_g), (9, pairs[1], n, s_a)):
                for sign, j in zip((1.0, -1.0), pair, strict=True) if pair else ():
                    o, cap = self.offsets[j], self.caps[j]
                    A[r : r + 3, shift + o : shift + o + cap] = sign * V[:, o : o + cap] / s
        b = np.zeros(rows)
        b[:3] = -M * g / s_g
        self.eq.evaluator().UpdateCoefficients(A, b)
        ub = np.zeros(2 * n + 1)
        for o, m in zip(self.offsets, counts, strict=True):
            ub[o : o + m] = ub[n + o : n + o + m] = np.inf
        ub[-1] = k_ub
        lb = np.zeros(2 * n + 1)
        lb[-1] = k_lb
        self.box.evaluator().set_bounds(lb, ub)

    def unpack(self, x, inputs, s_g: float, s_a: float) -> dict:
        """Forces [N], capacity fractions and weights of each limb from a solution x."""
        n, out = self.n, {"f_g": {}, "f_a": {}, "lambda_c": {}, "mu_c": {}}
        out["alpha_g"], out["alpha_a"] = {}, {}
        for c, o, v in zip(inputs.limbs, self.offsets, inputs.vertices, strict=True):
            a_g, a_a = x[o : o + len(v)], x[n + o : n + o + len(v)]
            out["alpha_g"][c], out["alpha_a"][c] = a_g, a_a
            out["f_g"][c], out["f_a"][c] = v.T @ a_g, v.T @ a_a
            out["lambda_c"][c], out["mu_c"][c] = float(a_g.sum()), float(a_a.sum())
        return out

    def write(self, inputs, s_g, s_a, k_lb, k_ub, pairs=(None, None)) -> None:
        """:meth:`update` from validated inputs."""
        verts = inputs.vertices
        self.update(
            self.stack(verts),
            [len(v) for v in verts],
            inputs.M,
            inputs.sdot0,
            inputs.g,
            s_g,
            s_a,
            k_lb,
            k_ub,
            pairs,
        )

    @property
    def k_index(self) -> int:
        """Index of k in x."""
        return 2 * self.n
