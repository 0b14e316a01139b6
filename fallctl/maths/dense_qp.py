r"""A convex QP held in a ``MathematicalProgram``, solved by a dense active-set method (DAQP).

The program stays the one definition of the problem (built once, its costs and
constraints updated in place by their owners); this module reads it as

.. math::

    \min_x \tfrac12 x^T Q x + b^T x \quad \text{s.t.} \quad
    \underline x \le x \le \bar x, \quad \underline r \le A x \le \bar r

and hands the matrices to DAQP (Arnström, Bemporad, Axehill, IEEE TAC 2022), a dual
active-set solver for small dense QPs, warm-started from a primal guess.

**Why not OSQP or Clarabel through Drake.** The whole-body QP (eq. 1, with qddot
eliminated) is a dense 80-variable program whose Hessian spans 8 orders of magnitude
(cond 1.7e8 at a TRACK tick of a randomised wall fall; a diagonal rescaling leaves 1e7).
OSQP, a first-order method, stops at its 1e-3 tolerances with the *objective* within 1e-3
of the optimum but the solution far from it: over the 184 TRACK ticks of that fall the
CoM acceleration of OSQP's answer was 0.82 m/s^2 (median) and 1.7 m/s^2 (max) from the
optimum, against a CoM task asking 2-3 m/s^2 to stop a lateral drift, and the robot fell
sideways off the wall; tightening to 1e-5 cut the error to 0.02 m/s^2 at 13 ms per solve
(p99 280 ms). Clarabel (interior point) is exact but took 6-27 ms per tick on the loaded
2-core machine. DAQP found the same solution as Clarabel (to 4e-4 relative, Clarabel's
own tolerance) in 0.4 ms median, cold. Drake 1.51 has no dense active-set QP solver of
its own, hence this adapter; tests check DAQP against Clarabel on the same program. The
planner's limb MPCs (eq. 32-36) are solved the same way (:class:`DaqpWithFallback`, OSQP
for the solves DAQP misses): Drake's ``OsqpSolver`` rebuilds its workspace at every
``Solve``.
"""

from __future__ import annotations

from dataclasses import dataclass

import daqp
import numpy as np
from pydrake.solvers import MathematicalProgram, SolutionResult, SolverInterface, SolverOptions
from scipy.linalg import blas, lapack

__all__ = [
    "DaqpWithFallback",
    "DenseQpResult",
    "LeastDistanceForm",
    "ProgramReader",
    "QpMatrices",
    "ResultView",
    "daqp_solve",
    "program_matrices",
]

# DAQP treats a bound at or beyond this magnitude as absent.
_DAQP_INF = 1e30
_EQUALITY = 5  # DAQP's sense flag of an equality row
_ACTIVE, _LOWER = 1, 2  # DAQP's sense flags: in the working set, at its lower bound

# DAQP exit flags, named so that callers can match Drake's result words.
_EXIT_NAMES = {
    1: "Optimal",
    2: "SoftOptimal",
    -1: "InfeasibleConstraints",
    -2: "Cycling",
    -3: "Unbounded",
    -4: "IterationLimit",
    -5: "NonConvex",
    -6: "OverdeterminedInitialActiveSet",
}


@dataclass(frozen=True)
class QpMatrices:
    """The QP of a program: cost (Q, b), variable bounds, rows lower <= A x <= upper."""

    Q: np.ndarray
    b: np.ndarray
    x_lower: np.ndarray
    x_upper: np.ndarray
    A: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


@dataclass(frozen=True)
class DenseQpResult:
    """A solve: ``x`` (the warm start when it failed), ``status`` in words, iterations.

    ``working_set``: DAQP's sense flags of the optimum's active bounds and rows (from its
    nonzero duals), for the next solve of a program of the same size to start from
    (None when not solved by DAQP).
    """

    success: bool
    x: np.ndarray
    status: str
    iterations: int
    working_set: np.ndarray | None = None


class ProgramReader:
    """The QP of a built ``prog``, read as often as its coefficients change.

    Which variables each cost and constraint binds is looked up once, here (0.28 ms of
    the 0.7 ms DAQP solve of a whole-body QP tick when done per tick), and kept as a
    slice when they are consecutive (a limb MPC's 45 forces, one binding each: its read
    fell from 50 to 33 us, ``np.ix_`` and fancy indexing being most of the difference);
    :meth:`matrices` then reads the current coefficients (0.10 ms for the whole-body QP),
    so a program updated in place is read in place every tick. The same values are
    written either way (a slice and an index array address the same entries).

    Raises
    ------
    ValueError
        If the program has a cost or constraint that is not linear or quadratic.
    """

    def __init__(self, prog: MathematicalProgram):
        supported = (
            len(prog.quadratic_costs())
            + len(prog.linear_costs())
            + len(prog.linear_constraints())
            + len(prog.linear_equality_constraints())
            + len(prog.bounding_box_constraints())
        )
        if supported != len(prog.GetAllCosts()) + len(prog.GetAllConstraints()):
            raise ValueError("program_matrices: only linear/quadratic costs and linear constraints")
        self.n = prog.num_vars()

        def bound(bindings):
            return [
                (b.evaluator(), _index(prog.FindDecisionVariableIndices(b.variables())))
                for b in bindings
            ]

        self._quadratic = [(e, i, _square_index(i)) for e, i in bound(prog.quadratic_costs())]
        self._linear = bound(prog.linear_costs())
        self._boxes = bound(prog.bounding_box_constraints())
        self._rows = bound(prog.linear_constraints() + prog.linear_equality_constraints())

    def matrices(self) -> QpMatrices:
        """The program's QP with its coefficients as they are now."""
        n = self.n
        Q, b = np.zeros((n, n)), np.zeros(n)
        for e, i, ii in self._quadratic:
            Q[ii] += e.Q()
            b[i] += e.b()
        for e, i in self._linear:
            b[i] += e.a()
        x_lower, x_upper = np.full(n, -np.inf), np.full(n, np.inf)
        for e, i in self._boxes:
            x_lower[i] = np.maximum(x_lower[i], e.lower_bound())
            x_upper[i] = np.minimum(x_upper[i], e.upper_bound())
        rows, lower, upper = [], [], []
        for e, i in self._rows:
            A = np.zeros((e.num_constraints(), n))
            A[:, i] = e.GetDenseA()
            rows.append(A)
            lower.append(e.lower_bound())
            upper.append(e.upper_bound())
        if len(rows) == 1:  # one block of rows (a limb MPC's polytopes): no stacking copy
            A, lo, hi = rows[0], lower[0], upper[0]
        else:
            A = np.vstack(rows) if rows else np.zeros((0, n))
            lo = np.concatenate(lower) if lower else np.zeros(0)
            hi = np.concatenate(upper) if upper else np.zeros(0)
        return QpMatrices(0.5 * (Q + Q.T), b, x_lower, x_upper, A, lo, hi)


def _index(indices) -> slice | np.ndarray:
    """Variable indices as a slice when consecutive (cheaper to read and write through)."""
    i = np.asarray(indices, dtype=np.intp)
    if len(i) and np.array_equal(i, np.arange(i[0], i[0] + len(i))):
        return slice(int(i[0]), int(i[0]) + len(i))
    return i


def _square_index(i: slice | np.ndarray):
    """The (i, i) block of an (n, n) array, as an index made once."""
    return (i, i) if isinstance(i, slice) else np.ix_(i, i)


def program_matrices(prog: MathematicalProgram) -> QpMatrices:
    """The QP of ``prog``: its quadratic and linear costs, linear rows and variable boxes.

    Raises
    ------
    ValueError
        If the program has a cost or constraint that is not linear or quadratic.
    """
    return ProgramReader(prog).matrices()


@dataclass(frozen=True)
class LeastDistanceForm:
    r"""A QP's least-distance form: min 0.5 |u|^2 s.t. the bounds, box first, as rows M u.

    With Q = R^T R (Cholesky) and v = R^{-T} b, u = R x + v gives
    0.5 x^T Q x + b^T x = 0.5 |u|^2 - 0.5 |v|^2, and every bound of x and row a^T x becomes
    a row of M = [R^{-1}; A R^{-1}] with its bounds shifted by M v; x = R^{-1} (u - v).
    This is the transformation DAQP makes itself at setup, in its own loops; made here
    with LAPACK and BLAS, DAQP gets H = I and f = 0, passed as None so that it skips the
    transform altogether (fallctl's numerics: eq. 1's optimum is unchanged). On the 46
    adaptive whole-body QP (eq. 1) ticks of the paper's wall fall with reference offsets
    (102-110 variables, 156 rows; ``benchmarks/bench_wbqp.py``) DAQP's setup was 0.53 ms
    of a 0.7 ms solve; in this form a cold solve took 0.60 ms median against 0.92 (p99
    0.87 against 1.60), with the same iterations and the same cost to 3e-14 relative; in
    the loop's replay (working-set starts, two runs) the adaptive solve took 0.50-0.59 ms
    median against 0.76-0.82. DAQP's simple bounds become general rows, so its duals
    keep their order (box, then rows) and a working set carries over between the two
    forms. Later on the same ticks (``bench_wbqp.py --before``, three alternating runs):
    the Cholesky factor of Q.T (Q's Fortran-ordered view: no copy) and None for H = I,
    f = 0 took the adaptive solve from 0.33-0.38 to 0.29-0.35 ms median (with A R^-1 on
    A's used columns too, since dropped: it changed roundings).
    """

    R_inv: np.ndarray
    v: np.ndarray
    M: np.ndarray
    shift: np.ndarray

    @classmethod
    def of(cls, m: QpMatrices) -> LeastDistanceForm | None:
        """The form of ``m``; None if Q is not positive definite (LAPACK dpotrf fails)."""
        # Q is symmetric: Q.T is Q, Fortran-ordered, which LAPACK takes without a copy.
        R, info = lapack.dpotrf(m.Q.T, lower=0, clean=1)
        if info != 0:
            return None
        R_inv, info = lapack.dtrtri(R, lower=0)
        if info != 0:
            return None
        v = blas.dtrsv(R, m.b, lower=0, trans=1)  # R^T v = b
        n = len(m.b)
        M = np.empty((n + m.A.shape[0], n))
        M[:n] = R_inv
        if len(m.A):
            # A R^-1 over all columns: the same product on A's used columns alone (the
            # gains') gave other roundings, and falls 1e-11 apart.
            M[n:] = blas.dtrmm(1.0, R_inv, m.A, side=1, lower=0)  # A R^-1, triangular
        return cls(R_inv, v, M, M @ v)

    def x_of(self, u) -> np.ndarray:
        """The QP's point of the least-distance point ``u``: R^{-1} (u - v)."""
        return self.R_inv @ (np.asarray(u, float) - self.v)

    def u_of(self, x) -> np.ndarray:
        """The least-distance point of the QP's point ``x``: R x + v (R solved for, not kept)."""
        return np.linalg.solve(self.R_inv, np.asarray(x, float)) + self.v


def daqp_solve(
    prog: MathematicalProgram | ProgramReader | QpMatrices,
    x_start=None,
    working_set: np.ndarray | None = None,
    least_distance: bool = False,
    **settings,
) -> DenseQpResult:
    """Solve the convex QP ``prog`` with DAQP, warm-started at ``x_start``.

    ``prog``: the program, a :class:`ProgramReader` of it kept across solves (a program
    solved every tick), or its matrices. ``working_set``: a previous solve's
    ``DenseQpResult.working_set`` (same size), DAQP's initial active set in place of the
    one it infers from ``x_start``: a dual active-set method gains little from a primal
    point whose active rows have moved with the new coefficients (DAQP's author says as
    much), and on the whole-body QP ticks of a fall with reference offsets the iterations
    fell from 24 to 3 (median), to the same optimum (5e-8 relative at most).
    ``least_distance``: hand DAQP the :class:`LeastDistanceForm` (for a large dense
    Hessian; a Q that is not positive definite is solved as given). ``settings``
    go to DAQP (e.g. ``primal_tol``, ``iter_limit``). A failed solve is a result
    (``success`` False, ``status`` the exit's name), never an exception.
    """
    if isinstance(prog, QpMatrices):
        m = prog
    else:
        m = (prog if isinstance(prog, ProgramReader) else ProgramReader(prog)).matrices()
    # np.clip's wrapper costs ~10 us a call: clip in place with the two ufuncs.
    upper = np.concatenate([m.x_upper, m.upper])
    lower = np.concatenate([m.x_lower, m.lower])
    for bounds in (upper, lower):
        np.minimum(bounds, _DAQP_INF, out=bounds)
        np.maximum(bounds, -_DAQP_INF, out=bounds)
    sense = (lower == upper).astype(np.intc)
    sense *= _EQUALITY
    start = None if x_start is None else np.asarray(x_start, float)
    if start is not None and (start.shape != m.b.shape or not np.isfinite(start).all()):
        start = None
    primal = start
    if working_set is not None and working_set.shape == sense.shape:
        sense |= working_set
        primal = None  # the working set is the warm start
    form = LeastDistanceForm.of(m) if least_distance else None
    if form is None:
        x, _, exitflag, info = daqp.solve(
            m.Q, m.b, m.A, upper, lower, sense, primal_start=primal, **settings
        )
    else:
        for bounds in (upper, lower):  # shifted, then clipped again (inf stays inf)
            bounds += form.shift
            np.minimum(bounds, _DAQP_INF, out=bounds)
            np.maximum(bounds, -_DAQP_INF, out=bounds)
        # H = I and f = 0 passed as None: DAQP then skips its own transform to the
        # least-distance form (0.03 of 0.15 ms on the adaptive whole-body QP's ticks).
        u, _, exitflag, info = daqp.solve(
            None,
            None,
            form.M,
            upper,
            lower,
            sense,
            primal_start=None if primal is None else form.u_of(primal),
            **settings,
        )
        x = form.x_of(u)
    x = np.asarray(x, float)
    ok = exitflag in (1, 2) and bool(np.isfinite(x).all())
    fallback = start if start is not None else np.zeros_like(m.b)
    active = None
    if ok:
        lam = np.asarray(info["lam"], float)
        active = np.where(lam > 0.0, _ACTIVE, np.where(lam < 0.0, _ACTIVE | _LOWER, 0))
        active = active.astype(np.intc)
    return DenseQpResult(
        ok,
        x if ok else fallback,
        _EXIT_NAMES.get(int(exitflag), f"exitflag {exitflag}"),
        int(info.get("iterations", -1)),
        active,
    )


class DaqpWithFallback:
    """DAQP on a program solved again and again, with a Drake solver for the solves it misses.

    The program's bindings are read once (a :class:`ProgramReader`, made at the first
    solve, so the program may still be edited after construction); each :meth:`solve`
    reads its current coefficients and runs DAQP from the last optimum's working set (a
    program of the same size), else from ``x_start``; a solve that fails from the working
    set is retried from ``x_start`` alone before it counts as a miss. A DAQP exit other than
    optimal or infeasible (iteration limit, cycling) is redone by ``fallback`` (e.g.
    Drake's ``OsqpSolver`` or ``ClarabelSolver``) on the same program, for that solve
    only, and counted in ``n_fallbacks``: the caller's previous solver stays the safety
    net. An infeasible program is reported as DAQP found it (the fallback would not do
    better).

    Parameters
    ----------
    prog : MathematicalProgram
        A convex QP (or LP with ``settings`` eps_prox > 0: DAQP's proximal iterations).
    fallback : pydrake.solvers.SolverInterface or None
        The solver of the missed solves; None: a missed solve is returned as failed
        (still counted in ``n_fallbacks``), for a caller that holds its last answer
        rather than wait for a slower solver.
    fallback_options : SolverOptions, optional
        Its options.
    write : callable, optional
        Called before the fallback reads ``prog``, for an owner that hands DAQP its
        matrices and writes the program only when a solver reads it; returns nothing.
    **settings
        DAQP settings (``daqp_solve``).
    """

    def __init__(
        self,
        prog: MathematicalProgram,
        fallback: SolverInterface,
        fallback_options: SolverOptions | None = None,
        write=None,
        **settings,
    ):
        self.prog, self.fallback = prog, fallback
        self.write = write
        self.fallback_options = fallback_options or SolverOptions()
        self.settings = settings
        self.reader: ProgramReader | None = None
        self._working_set: np.ndarray | None = None  # the last optimum's, for the next
        self.n_solves = 0
        self.n_fallbacks = 0

    def solve(self, x_start=None, matrices: QpMatrices | None = None) -> DenseQpResult:
        """Solve the program as it is now; ``status`` names DAQP's exit, and the fallback's.

        ``matrices``: the program's QP as its owner has just written it, which DAQP then
        solves without reading the program back (the owner's tests check that they are
        :func:`program_matrices`' to the bit); None reads the program.
        """
        self.n_solves += 1
        if matrices is None:
            if self.reader is None:
                self.reader = ProgramReader(self.prog)
            matrices = self.reader.matrices()
        r = daqp_solve(matrices, x_start, self._working_set, **self.settings)
        if not r.success and self._working_set is not None and "Infeasible" not in r.status:
            r = daqp_solve(matrices, x_start, None, **self.settings)  # from x_start alone
        self._working_set = r.working_set
        if r.success or "Infeasible" in r.status:
            return r
        self.n_fallbacks += 1
        if self.fallback is None:
            return r
        if self.write is not None:
            self.write()
        result = self.fallback.Solve(self.prog, x_start, self.fallback_options)
        ok = result.is_success()
        status = f"DAQP {r.status}, then {result.get_solution_result().name}"
        x = result.get_x_val() if ok else r.x
        return DenseQpResult(ok, np.asarray(x, float), status, r.iterations)


class ResultView:
    """A :class:`DenseQpResult` seen through a few ``MathematicalProgramResult`` methods.

    For code written against Drake's results (the FDQP's stages). ``GetSolution`` returns
    the whole solution, so it serves a program with one decision vector (read whole);
    ``get_solution_result`` maps DAQP's exit onto Drake's words. (Drake's own result
    cannot be filled from Python: ``set_x_val`` needs the program's variable index.)
    """

    def __init__(self, r: DenseQpResult):
        self._r = r
        self.infeasible = "Infeasible" in r.status

    def is_success(self) -> bool:
        """Whether DAQP (or its fallback) solved the program."""
        return self._r.success

    def GetSolution(self, _variables) -> np.ndarray:  # noqa: N802 (Drake's name)
        """The solution x (the program's whole decision vector, in its order)."""
        return self._r.x

    def get_solution_result(self) -> SolutionResult:
        """Drake's word for the exit."""
        if self._r.success:
            return SolutionResult.kSolutionFound
        if self.infeasible:
            return SolutionResult.kInfeasibleConstraints
        return SolutionResult.kIterationLimit
