"""Per-limb linear MPC of a virtual CoM (eq. 32-36): settings, problem, result, solver.

Copra's split: dynamics in :mod:`fallctl.preview`, cost and constraint terms in
:mod:`fallctl.lmpc_terms`, settings in :mod:`fallctl.lmpc_config` (re-exported here), and
here :class:`LimbMpc`, which keeps one ``MathematicalProgram`` per limb, updates it in
place each solve and solves it (DAQP reading the program, or OSQP through Drake:
``LmpcConfig.solver``, :mod:`fallctl.maths.lmpc.solve`). The four-limb solvers are in
:mod:`fallctl.lmpc_multi`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.solvers import MathematicalProgram

from fallctl.errors import PreviewShapeError
from fallctl.maths.dense_qp import QpMatrices
from fallctl.maths.lmpc.config import LmpcConfig, osqp_options
from fallctl.maths.lmpc.preview import get_preview_system
from fallctl.maths.lmpc.solve import LmpcSolver, SolveOutcome
from fallctl.maths.lmpc.terms import STATE_COSTS, BlockPattern, control_cost, pad_rows, row_count

__all__ = ["LimbMpc", "LimbProblem", "LimbResult", "LmpcConfig", "osqp_options"]


@dataclass(frozen=True)
class LimbProblem:
    """Inputs of one limb's MPC, from the measured state and the FDQP (eq. 29-30).

    Attributes
    ----------
    limb : str
        Limb name (``"lh"``, ``"rh"``, ``"lf"``, ``"rf"``).
    s0 : numpy.ndarray
        (3,) measured CoM position [m], start of every virtual CoM.
    sdot0_c : numpy.ndarray
        (3,) limb's velocity share [m/s] (sum over limbs = sdot0).
    g_c : numpy.ndarray
        (3,) limb's gravity share [m/s^2] (sum over limbs = g).
    G_c : numpy.ndarray
        (m, 3) normals of the torque-limited friction polytope (eq. 13) [1].
    h_c : numpy.ndarray
        (m,) offsets [N].
    """

    limb: str
    s0: np.ndarray
    sdot0_c: np.ndarray
    g_c: np.ndarray
    G_c: np.ndarray
    h_c: np.ndarray


@dataclass(frozen=True)
class LimbResult:
    """Plan of one limb. ``success=False`` means: keep the previous plan.

    Attributes
    ----------
    limb : str
        Limb name.
    U : numpy.ndarray
        (N, 3) contact forces u^0 .. u^{N-1} [N].
    X : numpy.ndarray
        (N, 6) predicted virtual-CoM states x^1 .. x^N [m, m/s] (eq. 32).
    success : bool
        Solver converged and ``max_violation <= violation_tol``.
    status : str
        The solver's exit (``"DAQP Optimal"``, ``"OSQP kSolutionFound"``, ...), or
        ``"NotSolved"``.
    reason : str
        Empty on success, else what failed, naming the limb and the margin.
    solve_time : float
        Wall time of the update and solve [s] (of the whole QP when stacked).
    iterations : int
        Solver iterations (-1 if not solved).
    max_violation : float
        ``max_k max(G_c u^k - h_c)`` [N], rows of G_c normalised to unit norm.
    """

    limb: str
    U: np.ndarray
    X: np.ndarray
    success: bool
    status: str
    reason: str
    solve_time: float
    iterations: int
    max_violation: float


def check_problem(problem: LimbProblem) -> tuple[LimbProblem, str]:
    """Check a problem: raise on wrong shapes, report non-finite inputs.

    Returns the problem with float arrays and unit-norm polytope rows, and a reason
    ('' if every input is finite).
    """
    arrays = {k: np.asarray(getattr(problem, k), dtype=float) for k in _FIELDS}
    for name in ("s0", "sdot0_c", "g_c"):
        if arrays[name].shape != (3,):
            raise PreviewShapeError(
                f"limb '{problem.limb}': {name} has shape {arrays[name].shape}, expected (3,)"
            )
    G, h = arrays["G_c"], arrays["h_c"]
    if G.ndim != 2 or G.shape[1] != 3 or h.shape != (G.shape[0],) or G.shape[0] < 1:
        raise PreviewShapeError(
            f"limb '{problem.limb}': G_c {G.shape} and h_c {h.shape} must be (m, 3) and (m,)"
        )
    reason = ""
    # One sum screens all five (a NaN or an inf anywhere makes it non-finite; the values,
    # forces of 1e2-1e4 N, cannot overflow); the names only when it fails.
    if not np.isfinite(sum(float(v.sum()) for v in arrays.values())):
        bad = [k for k, v in arrays.items() if not np.isfinite(v).all()]
        reason = f"limb '{problem.limb}': non-finite {', '.join(bad)}"
    # Unit-norm rows: margins then read in N and OSQP needs no equilibration.
    norms = np.linalg.norm(G, axis=1)
    norms[~(norms > 1e-12)] = 1.0
    arrays["G_c"], arrays["h_c"] = G / norms[:, None], h / norms
    return LimbProblem(problem.limb, **arrays), reason


_FIELDS = ("s0", "sdot0_c", "g_c", "G_c", "h_c")


class LimbMpc:
    r"""One limb's MPC, built once on a ``MathematicalProgram`` and updated in place.

    Solves (eq. 32-36, with the polytope eq. 13 at every step)

    .. math::
        \min_U \; U^T Q U + 2 l^T U \quad \text{s.t.} \quad
        \mathrm{blockdiag}(G_c) U \le \mathrm{tile}(h_c),

    Q, l the sum of :func:`trajectory_cost` or :func:`target_cost` (x_t = [s^0; 0], per
    ``config.state_cost``), :func:`control_cost` (u_ref = -M g_c) and
    ``regularisation I``. Q depends only on (T, N, M, weights) and is fixed;
    ``l = L [x^0; g_c]`` is linear (attribute ``L``, (3N, 9)). The objective is scaled to
    a unit mean Hessian diagonal (same minimiser; OSQP's tolerances then read in N). Each
    solve starts from the previous plan shifted by one step (re-plan every T), with the
    solver of ``config.solver`` (DAQP by default, OSQP for the solves it misses). Failures
    are reported in the result, never raised.

    Parameters
    ----------
    M : float
        Total robot mass [kg].
    config : LmpcConfig
        Weights, horizon and solver settings.
    limb : str
        Name used in messages and variable names.
    """

    def __init__(self, M: float, config: LmpcConfig | None = None, limb: str = "limb"):
        self.config = cfg = config or LmpcConfig()
        self.limb, self.M = limb, float(M)
        self.ps = get_preview_system(cfg.T, cfg.N, self.M)
        self._state_cost = STATE_COSTS[cfg.state_cost]
        self._w_x = np.r_[np.full(3, cfg.w_p), np.full(3, cfg.w_v)]
        Q_x, _ = self._state_cost(self.ps, np.zeros(6), np.zeros(3), np.zeros(6), self._w_x)
        self.Q = Q_x + (cfg.w_u + cfg.regularisation) * np.eye(3 * cfg.N)
        self.cost_scale = 1.0 / np.mean(np.diag(self.Q))
        # l is linear in (x0, g_c) with no offset: tabulate it once on the unit vectors.
        self.L = np.column_stack(
            [
                self.linear_term(LimbProblem(limb, e[:3], e[3:6], e[6:], None, None))
                for e in np.eye(9)
            ]
        )
        self._U_prev: np.ndarray | None = None
        self._Q_scaled = 2.0 * self.cost_scale * self.Q
        self._steps = np.arange(cfg.N)
        self._free = (np.full(3 * cfg.N, -np.inf), np.full(3 * cfg.N, np.inf))  # U unboxed
        self._prog = MathematicalProgram()
        self._U = self._prog.NewContinuousVariables(3 * cfg.N, f"U_{limb}")
        self._cost = self._prog.AddQuadraticCost(
            self._Q_scaled, np.zeros(3 * cfg.N), self._U, is_convex=True
        )
        self._patterns: dict[int, BlockPattern] = {}
        A0 = self._pattern(row_count(1, cfg.row_capacity)).A
        ub0 = np.ones(A0.shape[0])
        self._con = self._prog.AddLinearConstraint(A0, -np.inf * ub0, ub0, self._U)
        self._unwritten = None  # the last update's coefficients, until write_program()
        self._solver = LmpcSolver(self._prog, cfg, write=self.write_program)

    @property
    def n_solver_fallbacks(self) -> int:
        """DAQP solves of this limb redone by OSQP (``LmpcConfig.solver = "daqp"``)."""
        return self._solver.n_fallbacks

    @property
    def program(self) -> MathematicalProgram:
        """The limb's ``MathematicalProgram``, with the last update written in (inspection)."""
        return self.write_program()

    def write_program(self) -> MathematicalProgram:
        """Write the last :meth:`update`'s coefficients into the program (idempotent).

        DAQP solves the matrices :meth:`update` returns; the program is written only for
        a solver that reads it (OSQP, DAQP's fallback) or a reader of :attr:`program`.
        """
        if self._unwritten is not None:
            G, lb, ub, b = self._unwritten
            self._con.evaluator().UpdateCoefficients(self._pattern(G.shape[0]).fill([G]), lb, ub)
            # The Hessian is fixed: its scaled copy is made once, only l changes.
            self._cost.evaluator().UpdateCoefficients(self._Q_scaled, b, 0.0, True)
            self._unwritten = None
        return self._prog

    def _pattern(self, m: int) -> BlockPattern:
        if m not in self._patterns:
            self._patterns[m] = BlockPattern(self.config.N, (m,))
        return self._patterns[m]

    def linear_term(self, problem: LimbProblem) -> np.ndarray:
        """Return l (3N,) [1/N] of ``U^T Q U + 2 l^T U`` from the cost functions (eq. 36)."""
        x0 = np.concatenate((problem.s0, problem.sdot0_c))
        x_t = np.concatenate((problem.s0, np.zeros(3)))
        _, l_x = self._state_cost(self.ps, x0, problem.g_c, x_t, self._w_x)
        _, l_u = control_cost(self.config.N, self.config.w_u, -self.M * problem.g_c)
        return l_x + l_u

    def reset(self) -> None:
        """Forget the previous plan (the next solve starts cold)."""
        self._U_prev = None

    def update(self, problem: LimbProblem) -> QpMatrices:
        """The cost and constraint coefficients of a checked ``problem``, as a QP.

        Returns the QP for DAQP to solve as is; :meth:`write_program` puts the same
        coefficients into the program when a solver reads it (the same bits as
        ``dense_qp.program_matrices`` of the program: a test checks). Writing a program
        DAQP does not read cost 0.15 ms of a 3.5 ms planning step (4 limbs, loaded host).
        """
        N = self.config.N
        cap = row_count(len(problem.h_c), self.config.row_capacity)
        G, h = pad_rows(problem.G_c, problem.h_c, cap)
        ub = np.tile(h, N)
        lb = np.full_like(ub, -np.inf)
        lin = self.L @ np.concatenate((problem.s0, problem.sdot0_c, problem.g_c))
        b = 2.0 * self.cost_scale * lin
        self._unwritten = (G, lb, ub, b)
        # blockdiag(G, ..., G), dense: step k's rows and forces are the (k, k) block.
        A = np.zeros((N, len(h), N, 3))
        A[self._steps, :, self._steps, :] = G
        free = self._free
        return QpMatrices(self._Q_scaled, b, free[0], free[1], A.reshape(N * len(h), 3 * N), lb, ub)

    def initial_guess(self) -> np.ndarray | None:
        """Previous plan shifted by one step, its last force repeated (None if cold)."""
        if self._U_prev is None:
            return None
        return np.concatenate((self._U_prev[3:], self._U_prev[-3:]))

    def solve(self, problem: LimbProblem, warm_start: bool = True) -> LimbResult:
        """Update the program with ``problem``, solve it and check the plan.

        Parameters
        ----------
        problem : LimbProblem
            Shares, state and polytope of this limb.
        warm_start : bool
            Start the solver from the shifted previous plan.

        Returns
        -------
        LimbResult
            Plan; ``success=False`` with ``reason`` on any failure (never raises, except
            :class:`~fallctl.preview.PreviewShapeError` on wrong shapes).
        """
        start = time.perf_counter()
        problem, reason = check_problem(problem)
        if reason:
            self.reset()
            return failed_result(problem.limb, self.config.N, "NotSolved", reason, start)
        matrices = self.update(problem)
        guess = self.initial_guess() if warm_start else None
        solved = self._solver.solve(guess, matrices)
        out = finish_result(self.config, self.ps, problem, solved, start)
        self._U_prev = solved.U if out.success else None
        return out


def failed_result(limb: str, N: int, status: str, reason: str, start: float) -> LimbResult:
    """A ``success=False`` result with a NaN plan; ``start`` is a perf_counter time [s]."""
    return LimbResult(
        limb, np.full((N, 3), np.nan), np.full((N, 6), np.nan), False, status, reason,
        time.perf_counter() - start, -1, np.nan,
    )  # fmt: skip


def finish_result(
    config: LmpcConfig, ps, problem: LimbProblem, solved: SolveOutcome, start: float
) -> LimbResult:
    """Check a solver answer (U (3N,) [N]) against ``problem`` and pack it in a result."""
    N, status = config.N, solved.status
    U = np.asarray(solved.U, dtype=float).reshape(N, 3)
    if not np.isfinite(U).all():
        # A failed DAQP solve has no plan (NaN): its exit is the reason.
        what = "NaN plan" if solved.success else status
        return failed_result(problem.limb, N, status, f"limb '{problem.limb}': {what}", start)
    violation = float(np.max(U @ problem.G_c.T - problem.h_c))
    reason = ""
    if not solved.success:
        reason = f"limb '{problem.limb}': {status}"
    elif violation > config.violation_tol:
        reason = (
            f"limb '{problem.limb}': polytope violated by {violation:.3g} N "
            f"(> violation_tol {config.violation_tol:.3g} N)"
        )
    X = ps.predict(np.concatenate((problem.s0, problem.sdot0_c)), U, problem.g_c)
    return LimbResult(
        problem.limb, U, X, not reason, status, reason, time.perf_counter() - start,
        solved.iterations, violation,
    )  # fmt: skip
