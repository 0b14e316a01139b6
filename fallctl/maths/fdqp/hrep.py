r"""The FDQP in H-representation: forces in scaled limb polytopes (eq. 22-27, exact).

Samy et al. 2017 write eq. 22-27 over vertex weights alpha^g_c,i, alpha^a_c,i >= 0 with
sum_i alpha^g_c,i + alpha^a_c,i <= 1. With lambda_c = sum_i alpha^g_c,i and
mu_c = sum_i alpha^a_c,i, f_g,c = sum_i alpha^g_c,i v_c,i is lambda_c times a convex
combination of the vertices, and conversely any f in lambda_c P_c is such a sum, so the
same problem reads

.. math::

    \sum_c f_{g,c} = -M g \quad (22), \qquad \sum_c f_{a,c} = -k M \dot s_0 \quad (23),

    G_c f_{g,c} \le \lambda_c h_c, \quad G_c f_{a,c} \le \mu_c h_c, \quad
    \lambda_c + \mu_c \le 1 \quad (24), \quad \lambda_c, \mu_c \ge 0 \quad (25, 26),
    \quad 0 \le k \le k_{max} \quad (27),

since lambda P_c = {f : G_c f <= lambda h_c} for lambda > 0, and for lambda = 0 both sides
are {0} (P_c is bounded, so G_c f <= 0 only at f = 0). The limb's total force then lies in
(lambda_c + mu_c) P_c, which is inside P_c exactly because the origin is in every P_c (the
friction pyramid's apex, inside the torque zonotope when ``origin_in_zonotope``): this is
what eq. 24's <= means in both forms. Eq. 28's costs are already on the forces.

For 4 limbs the program has 33 variables (3 + 3 forces, lambda_c, mu_c per limb, k), against
2 n + 7 = 261 over the ~31-34 vertices per limb of the robot's polytopes. Forces are
scaled, x_g,c = f_g,c / s_g and x_a,c = f_a,c / s_a with s_g = M |g| and
s_a = k_ref M |sdot0| (the vertex form's row scales), so that the solver's tolerances are
relative and eq. 28's terms are |x_g,a - x_g,b|^2 and |x_a,a - x_a,b|^2. Each limb owns
``cap`` facet-row slots per block; unused rows are 0 <= 0.

Departure from the vertex form: the paper's eq. 28 leaves the split unfixed along its flat
directions (which limbs outside a balance pair carry gravity or braking), and fallctl's
tie-break there differs between the forms. The vertex form's w_alpha |alpha|^2 has no
H-form counterpart (it depends on how the vertices spread); here it is
w_alpha (lambda_c^2 + mu_c^2), the same penalty on how much of each polytope is used.
Measured on the 59 planning states of the paper's wall fall: k_lp agrees to 1e-6 and k to
1.2e-4 relative, and at the impact (k = 30.77 1/s, LP max 32.39) every share agrees to
2.5e-4 of k M |sdot0| (feet all vertical gravity, 191.5 N each, hands all the braking);
but in the k = 0 steps after the CoM leaves the wall (t > 0.67 s) the hands' gravity
shares differ by up to 16 % of M g. The closed loop then reaches 1 cm/s later: time to
rest after impact 0.969 s against 0.857 s with the vertex form (impact, peak forces and
torque ratio unchanged). The vertex form itself moves to 0.890 s with w_alpha = 1e-4
instead of 1e-3, and a vertex-moment regulariser in the H-form gave 0.684 s: the time to
rest is sensitive to this tie-break, which the paper does not define.

With ``moments`` (fallctl's extension, :mod:`fallctl.maths.fdqp.moments`) six rows
follow eq. 22-23 in the equality block, over six slacks e appended to x:

.. math::

    \sum_c [r_c]_\times x_{g,c} / \ell - e_g = 0 \quad (22'), \qquad
    \sum_c [r_c]_\times x_{a,c} / \ell + k L^0 / (s_a \ell) - e_a = 0 \quad (23'),

e boxed to 0 (hard) or free with the cost w_moment |e|^2 (soft). They fix part of the
split that eq. 28 leaves free, but not all of it: with 4 limbs the 12 gravity-force
components meet 6 rows (eq. 22, 22'). Measured on the 65 planning states of a recorded
wall fall (61 hard, 4 soft): k agrees between the forms to 1.1e-6 relative (1.2e-4
without the rows), the gravity shares to 3.9 % of M g (9.6 % without) and the braking
shares to 4.6 % of k M |sdot0| (17.7 % without); in closed loop the paper's fall rests
1.012 s after impact with the vertex form and 0.572 s with this one (0.949 and 0.962 s
without the rows, with the current whole-body QP), so the tie-break still matters.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.solvers import MathematicalProgram

from fallctl.maths.dense_qp import QpMatrices

__all__ = ["HrepProgram"]


class HrepProgram:
    """Eq. 22-27 in H-form over x = [x_g (3L), x_a (3L), lambda (L), mu (L), k (, e (6))].

    Parameters
    ----------
    caps : tuple of int
        Facet-row slots per limb (>= its number of facets).
    weights : tuple of float or None
        ``(w_alpha, w_g, w_a, w_k / k_ref, w_force)`` for the balance QP with its pairs,
        None for the max-k LP (cost -k).
    pairs : tuple
        (a, b) limb indices of the gravity and momentum balance terms, None when skipped.
    moments : bool
        With the rows of eq. 22'-23' and their slacks e (module docstring).
    w_moment : float
        [-] Weight of |e|^2 (used in soft mode only: hard mode boxes e to 0).
    joint : bool
        The limb's total force in its polytope, G_c (f_g,c + f_a,c) <= h_c, in place of
        eq. 24's split f_g,c in lambda_c P_c, f_a,c in mu_c P_c (``FdqpConfig.capacity``):
        the first block of facet rows holds it, the second is left 0 <= 0, and lambda, mu
        (then in no facet row) are unused: :meth:`unpack` reports them as NaN.
    """

    def __init__(
        self,
        caps: tuple[int, ...],
        weights=None,
        pairs=(None, None),
        moments=False,
        w_moment=0.0,
        joint=False,
    ):
        self.caps = caps
        self.joint = joint
        n_limbs = self.n_limbs = len(caps)
        self.row_offsets = np.concatenate([[0], np.cumsum(caps)[:-1]]).astype(int)
        self.k_index = 8 * n_limbs
        self.moments = moments
        nx = self.k_index + 1 + (6 if moments else 0)
        self._prog = MathematicalProgram()
        self.daqp = None  # a dense_qp.DaqpWithFallback, made by the first DAQP solve
        self.matrices: QpMatrices | None = None  # the QP as the last write left it
        self._unwritten = None  # the last write's bounds, until write_program()
        self.x = self._prog.NewContinuousVariables(nx, "x")
        n_eq = 12 if moments else 6
        self.A_eq = np.zeros((n_eq, nx), order="F")
        for j in range(n_limbs):
            self.A_eq[:3, 3 * j : 3 * j + 3] = self.A_eq[
                3:6, 3 * (n_limbs + j) : 3 * (n_limbs + j) + 3
            ] = np.eye(3)
        if moments:
            self.A_eq[6:, self.k_index + 1 :] = -np.eye(6)
            self.slack = self._prog.AddBoundingBoxConstraint(
                np.zeros(6), np.zeros(6), self.x[self.k_index + 1 :]
            )
        self.eq = self._prog.AddLinearEqualityConstraint(self.A_eq, np.zeros(n_eq), self.x)
        rows = 2 * int(sum(caps))
        self.A_in = np.zeros((rows, nx), order="F")
        self.facets = self._prog.AddLinearConstraint(
            self.A_in, np.full(rows, -np.inf), np.zeros(rows), self.x
        )
        A24 = np.hstack([np.eye(n_limbs), np.eye(n_limbs)])
        self._prog.AddLinearConstraint(
            A24, np.full(n_limbs, -np.inf), np.ones(n_limbs), self.x[6 * n_limbs : 8 * n_limbs]
        )
        self._A24 = np.zeros((n_limbs, nx))  # over the whole x, for the matrices
        self._A24[:, 6 * n_limbs : 8 * n_limbs] = A24
        self.box = self._prog.AddBoundingBoxConstraint(
            np.zeros(2 * n_limbs + 1),
            np.full(2 * n_limbs + 1, np.inf),
            self.x[6 * n_limbs : self.k_index + 1],
        )
        if weights is None:
            self.Q, self.q = np.zeros((nx, nx)), -np.eye(nx)[self.k_index]
            self._prog.AddLinearCost(self.q, 0.0, self.x)
        else:
            self.Q, self.q = _balance_cost(n_limbs, weights, pairs, nx)
            if moments:
                idx = np.arange(self.k_index + 1, nx)
                self.Q[idx, idx] += 2 * w_moment
            self._prog.AddQuadraticCost(self.Q, self.q, self.x, is_convex=True)

    def write(self, inputs, s_g, s_a, k_lb, k_ub, pairs=None, hard=True) -> None:
        """Write eq. 22-23's right side and k column, the facets of each P_c, k's bounds.

        With moments: eq. 22'-23''s rows from ``inputs.moments``, the slacks boxed to 0
        when ``hard``, free otherwise. Into :attr:`matrices`, which DAQP solves; the
        MathematicalProgram gets them when read (:attr:`prog`): writing programs DAQP
        does not read cost 0.06 ms of a 3.5 ms planning step (loaded host).
        """
        n_limbs, M = self.n_limbs, inputs.M
        self.A_eq[3:6, self.k_index] = M * inputs.sdot0 / s_a
        b = np.zeros(len(self.A_eq))
        b[:3] = -M * inputs.g / s_g
        if self.moments:
            mom = inputs.moments
            for j, block in enumerate(mom.cross_blocks()):
                self.A_eq[6:9, 3 * j : 3 * j + 3] = block
                self.A_eq[9:12, 3 * (n_limbs + j) : 3 * (n_limbs + j) + 3] = block
            self.A_eq[9:12, self.k_index] = mom.L0 / (s_a * mom.ell)
            bound = 0.0 if hard else np.inf
        A = self.A_in
        A[:] = 0.0
        rows = len(A)
        upper = np.zeros(rows)
        for j, (o, G, h) in enumerate(zip(self.row_offsets, inputs.G_c, inputs.h_c, strict=True)):
            m, o_a = len(h), o + sum(self.caps)
            A[o : o + m, 3 * j : 3 * j + 3] = G
            if self.joint:  # G (s_g x_g + s_a x_a) <= h, divided by s_g
                A[o : o + m, 3 * (n_limbs + j) : 3 * (n_limbs + j) + 3] = (s_a / s_g) * G
                upper[o : o + m] = h / s_g
                continue
            A[o : o + m, 6 * n_limbs + j] = -h / s_g
            A[o_a : o_a + m, 3 * (n_limbs + j) : 3 * (n_limbs + j) + 3] = G
            A[o_a : o_a + m, 7 * n_limbs + j] = -h / s_a
        lb = np.zeros(2 * n_limbs + 1)
        ub = np.full(2 * n_limbs + 1, np.inf)
        lb[-1], ub[-1] = k_lb, k_ub
        slack_bound = bound if self.moments else None
        self.matrices = self._matrices(b, upper, lb, ub, slack_bound)
        self._unwritten = (b, upper, lb, ub, slack_bound)

    @property
    def prog(self) -> MathematicalProgram:
        """The MathematicalProgram, with the last :meth:`write` in it."""
        return self.write_program()

    def write_program(self) -> MathematicalProgram:
        """Put the last :meth:`write` into the MathematicalProgram (idempotent)."""
        if self._unwritten is not None:
            b, upper, lb, ub, slack_bound = self._unwritten
            if slack_bound is not None:
                self.slack.evaluator().set_bounds(np.full(6, -slack_bound), np.full(6, slack_bound))
            self.eq.evaluator().UpdateCoefficients(self.A_eq, b)
            rows = len(self.A_in)
            self.facets.evaluator().UpdateCoefficients(self.A_in, np.full(rows, -np.inf), upper)
            self.box.evaluator().set_bounds(lb, ub)
            self._unwritten = None
        return self._prog

    def _matrices(self, b, upper, lb, ub, slack_bound) -> QpMatrices:
        """The program's QP as :meth:`write` left it, in ``dense_qp.ProgramReader``'s order.

        Rows: the facets, eq. 24 (lambda_c + mu_c <= 1), eq. 22-23; DAQP solves these
        without reading the program back (a test checks them against the reader's, bit
        for bit).
        """
        nx, L = len(self.x), self.n_limbs
        x_lower, x_upper = np.full(nx, -np.inf), np.full(nx, np.inf)
        x_lower[6 * L : self.k_index + 1], x_upper[6 * L : self.k_index + 1] = lb, ub
        if slack_bound is not None:
            x_lower[self.k_index + 1 :], x_upper[self.k_index + 1 :] = -slack_bound, slack_bound
        rows = len(self.A_in)
        return QpMatrices(
            self.Q,
            self.q,
            x_lower,
            x_upper,
            np.concatenate((self.A_in, self._A24, self.A_eq)),
            np.concatenate((np.full(rows + L, -np.inf), b)),
            np.concatenate((upper, np.ones(L), b)),
        )

    def unpack(self, x, inputs, s_g: float, s_a: float) -> dict:
        """Forces [N] and capacity fractions of each limb from a solution x."""
        L = self.n_limbs
        out = {"f_g": {}, "f_a": {}, "lambda_c": {}, "mu_c": {}, "alpha_g": {}, "alpha_a": {}}
        for j, c in enumerate(inputs.limbs):
            out["f_g"][c] = s_g * x[3 * j : 3 * j + 3]
            out["f_a"][c] = s_a * x[3 * (L + j) : 3 * (L + j) + 3]
            # The joint form has no split of P_c (no row holds lambda, mu): none reported.
            lam, mu = (math.nan, math.nan) if self.joint else (x[6 * L + j], x[7 * L + j])
            out["lambda_c"][c], out["mu_c"][c] = float(lam), float(mu)
            out["alpha_g"][c] = out["alpha_a"][c] = np.empty(0)  # no vertex weights here
        return out


def _balance_cost(n_limbs: int, weights, pairs, nx: int):
    """Hessian and linear term of eq. 28 (scaled), w_alpha (lambda^2 + mu^2), w_force |x|^2."""
    w_alpha, w_g, w_a, w_k, w_force = weights
    Q = np.zeros((nx, nx))
    forces = np.arange(6 * n_limbs)  # x_g, x_a: the split unique (FdqpConfig.w_force)
    Q[forces, forces] += 2 * w_force
    for w, pair, shift in ((w_g, pairs[0], 0), (w_a, pairs[1], 3 * n_limbs)):
        if pair is None:
            continue
        a, b = (shift + 3 * j for j in pair)
        for i in range(3):  # w |x_a - x_b|^2
            Q[a + i, a + i] += 2 * w
            Q[b + i, b + i] += 2 * w
            Q[a + i, b + i] -= 2 * w
            Q[b + i, a + i] -= 2 * w
    idx = np.arange(6 * n_limbs, 8 * n_limbs)
    Q[idx, idx] += 2 * w_alpha
    q = np.zeros(nx)
    q[8 * n_limbs] = -w_k
    return Q, q
