"""The FDQP over vertex weights, as the paper writes it (eq. 22-27).

Variables x = [alpha^g (n), alpha^a (n), k] (the LP), plus the eq. 28 differences d (6)
for the QP; each limb owns a block of vertex slots, unused slots are zero vertices (the
origin, already implied by eq. 24's <=) with their alphas bounded to 0. Kept for
``inspect``, the plots and the tests that check the H-form
(:mod:`fallctl.maths.fdqp.hrep`) against it; the planning loop solves the H-form.

With ``moments`` (fallctl's extension, :mod:`fallctl.maths.fdqp.moments`), six rows and six
slacks e follow: sum_c [r_c]x V_c^T alpha^g_c / (s_g ell) - e_g = 0 (22') and
sum_c [r_c]x V_c^T alpha^a_c / (s_a ell) + k L^0 / (s_a ell) - e_a = 0 (23'), linear in
the weights through the vertices; e is boxed to 0 (hard) or free with the cost
w_moment |e|^2 (soft), as in the H-form.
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

    def __init__(
        self, caps: tuple[int, ...], weights: tuple[float, ...] | None, moments=False, w_moment=0.0
    ):
        self.caps = caps
        self.offsets = np.concatenate([[0], np.cumsum(caps)[:-1]]).astype(int)
        n = self.n = int(sum(caps))
        self.rows, nx = (6, 2 * n + 1) if weights is None else (12, 2 * n + 7)
        self.moments = moments
        self.e_index = nx
        if moments:
            self.rows, nx = self.rows + 6, nx + 6
        rows = self.rows
        self.prog = MathematicalProgram()
        self.daqp = None  # a dense_qp.DaqpWithFallback, made by the first DAQP solve
        self.matrices = None  # not kept: DAQP reads this program back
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
        if moments:
            self.slack = self.prog.AddBoundingBoxConstraint(
                np.zeros(6), np.zeros(6), self.x[self.e_index :]
            )
        if weights is None:  # max k
            self.prog.AddLinearCost(-np.eye(nx)[2 * n], 0.0, self.x)
        else:
            w_alpha, w_g, w_a, w_k = weights
            q = np.concatenate([np.full(2 * n, w_alpha), [0.0], np.full(3, w_g), np.full(3, w_a)])
            q = np.concatenate([q, np.full(nx - len(q), w_moment)])
            b = np.zeros(nx)
            b[2 * n] = -w_k
            self.prog.AddQuadraticCost(np.diag(2.0 * q), b, self.x, is_convex=True)

    def stack(self, verts: list[np.ndarray]) -> np.ndarray:
        """(3, n) matrix of padded vertices, limb blocks in order."""
        V = np.zeros((3, self.n))
        for o, v in zip(self.offsets, verts, strict=True):
            V[:, o : o + len(v)] = v.T
        return V

    def update(
        self,
        V,
        counts,
        M,
        sdot0,
        g,
        s_g,
        s_a,
        k_lb,
        k_ub,
        pairs=(None, None),
        moments=None,
        hard=True,
    ):
        """Write eq. 22-23 (and balance) coefficients and the bounds of eq. 25-27.

        ``pairs`` are the (a, b) limb indices of the gravity and momentum balance terms of
        eq. 28, None for a skipped term. Unused vertex slots are bounded to 0. ``moments``
        (:class:`~fallctl.maths.fdqp.moments.MomentInputs`): eq. 22'-23''s rows, the slacks
        boxed to 0 when ``hard``.
        """
        n, rows, nx = self.n, self.rows, len(self.x)
        A = np.zeros((rows, nx), order="F")
        A[:3, :n] = V / s_g
        A[3:6, n : 2 * n] = V / s_a
        A[3:6, 2 * n] = M * sdot0 / s_a
        if self.e_index > 2 * n + 1:
            A[6:12, 2 * n + 1 : 2 * n + 7] = -np.eye(6)
            for r, pair, shift, s in ((6, pairs[0], 0, s_g), (9, pairs[1], n, s_a)):
                for sign, j in zip((1.0, -1.0), pair, strict=True) if pair else ():
                    o, cap = self.offsets[j], self.caps[j]
                    A[r : r + 3, shift + o : shift + o + cap] = sign * V[:, o : o + cap] / s
        if moments is not None:
            self._moment_rows(A, V, moments, s_g, s_a, hard)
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

    def _moment_rows(self, A, V, moments, s_g, s_a, hard) -> None:
        """Eq. 22'-23' into the last six rows of A (in place), and the slacks' box."""
        n, r = self.n, self.rows - 6
        for o, cap, block in zip(self.offsets, self.caps, moments.cross_blocks(), strict=True):
            arm_V = block @ V[:, o : o + cap]
            A[r : r + 3, o : o + cap] = arm_V / s_g
            A[r + 3 : r + 6, n + o : n + o + cap] = arm_V / s_a
        A[r + 3 : r + 6, 2 * n] = moments.L0 / (s_a * moments.ell)
        A[r:, self.e_index :] = -np.eye(6)
        bound = 0.0 if hard else np.inf
        self.slack.evaluator().set_bounds(np.full(6, -bound), np.full(6, bound))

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

    def write(self, inputs, s_g, s_a, k_lb, k_ub, pairs=(None, None), hard=True) -> None:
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
            inputs.moments if self.moments else None,
            hard,
        )

    def write_program(self) -> MathematicalProgram:
        """The MathematicalProgram, already written by :meth:`update`.

        The vertex form writes it eagerly; the H-form's ``HrepProgram.write_program``
        defers to the first reader.
        """
        return self.prog

    @property
    def k_index(self) -> int:
        """Index of k in x."""
        return 2 * self.n
