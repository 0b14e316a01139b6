"""The solve of an LMPC program (eq. 32-36): DAQP reading it, or OSQP through Drake.

One :class:`LmpcSolver` per ``MathematicalProgram`` (a limb's, or the stacked one): the
program stays the one definition of the QP, updated in place by its owner; this module
only picks the solver (``LmpcConfig.solver``) and turns its answer into one record.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from pydrake.solvers import MathematicalProgram, OsqpSolver

from fallctl.maths.dense_qp import DaqpWithFallback, QpMatrices
from fallctl.maths.lmpc.config import LmpcConfig, osqp_options

__all__ = ["LmpcSolver", "SolveOutcome"]


class SolveOutcome(NamedTuple):
    """A solve: forces U (3N,) [N] (NaN when failed), success, status word, iterations."""

    U: np.ndarray
    success: bool
    status: str
    iterations: int


class LmpcSolver:
    """The configured solver of one LMPC program, warm-started from a guess.

    ``"daqp"``: :class:`~fallctl.maths.dense_qp.DaqpWithFallback` with OSQP (the options
    of :func:`~fallctl.maths.lmpc.config.osqp_options`) for the solves DAQP cannot
    finish, counted in :attr:`n_fallbacks`; ``"osqp"``: Drake's ``OsqpSolver``.

    Parameters
    ----------
    prog : MathematicalProgram
        The program; U (3N per limb) must be its only decision variables.
    config : LmpcConfig
        ``solver`` and OSQP's settings.
    write : callable, optional
        Writes the owner's pending coefficients into ``prog`` before a solver reads it
        (an owner that hands DAQP its matrices and writes the program only on demand).
    """

    def __init__(self, prog: MathematicalProgram, config: LmpcConfig, write=None):
        self.name = config.solver
        self._prog = prog
        self._write = write
        # OSQP is the solver of "osqp" and DAQP's fallback (public: benchmarks time it).
        self.osqp, self.osqp_options = OsqpSolver(), osqp_options(config)
        self._daqp = None
        if config.solver == "daqp":
            self._daqp = DaqpWithFallback(prog, self.osqp, self.osqp_options, write=write)

    @property
    def n_fallbacks(self) -> int:
        """DAQP solves redone by OSQP."""
        return 0 if self._daqp is None else self._daqp.n_fallbacks

    def solve(self, guess: np.ndarray | None, matrices: QpMatrices | None = None) -> SolveOutcome:
        """Solve the program as it is now, from ``guess`` (3N,) [N] or cold (None).

        ``matrices``: the program's QP as its owner wrote it (DAQP then skips reading
        the program back; OSQP always solves the program).
        """
        if self._daqp is not None:
            r = self._daqp.solve(guess, matrices)
            U = r.x if r.success else np.full(self._prog.num_vars(), np.nan)
            return SolveOutcome(U, r.success, f"DAQP {r.status}", r.iterations)
        if self._write is not None:
            self._write()
        result = self.osqp.Solve(self._prog, guess, self.osqp_options)
        iterations = int(getattr(result.get_solver_details(), "iter", -1))
        # U is the program's only variable: get_x_val() is it, without a lookup.
        return SolveOutcome(
            result.get_x_val(),
            result.is_success(),
            f"OSQP {result.get_solution_result().name}",
            iterations,
        )
