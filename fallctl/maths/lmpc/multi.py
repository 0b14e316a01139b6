"""The four limb MPCs solved together: sequentially, in threads, or as one stacked QP.

The limb problems (eq. 32-36) are independent: the paper solves them in parallel. All three
modes return the same plans (within the solver's tolerance) behind :meth:`LimbMpcSet.solve`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace

import numpy as np
from pydrake.solvers import MathematicalProgram

from fallctl.errors import ScenarioError
from fallctl.maths.lmpc.limb import (
    LimbMpc,
    LimbProblem,
    LimbResult,
    LmpcConfig,
    check_problem,
    failed_result,
    finish_result,
)
from fallctl.maths.lmpc.solve import LmpcSolver
from fallctl.maths.lmpc.terms import BlockPattern, pad_rows, row_count
from fallctl.model.spec import LIMB_NAMES

__all__ = ["MODES", "LimbMpcSet", "StackedLmpc"]

MODES = ("sequential", "threads", "stacked")


class StackedLmpc:
    r"""All limbs' MPCs as one QP with block-diagonal cost and constraints (eq. 32-36).

    ``min sum_c U_c^T Q U_c + 2 l_c^T U_c`` s.t. ``blockdiag(G_c) U_c <= tile(h_c)`` for
    every limb c, variables ``[U_1; ...; U_L]``. Separable, so its minimiser is the
    per-limb minimisers; one solve replaces L (one OSQP workspace build, one Python round
    trip) at the price of a shared termination test and a shared failure.

    Parameters
    ----------
    M : float
        Total robot mass [kg].
    limbs : sequence of str
        Limb names, in the order of the problems given to :meth:`solve`.
    config : LmpcConfig
        Weights, horizon and solver settings (as :class:`~fallctl.lmpc.LimbMpc`).
    """

    def __init__(self, M: float, limbs: Sequence[str], config: LmpcConfig | None = None):
        self.config = config or LmpcConfig()
        self.limbs = tuple(limbs)
        # One LimbMpc per limb provides Q, l, the preview system and nothing else.
        self._parts = [LimbMpc(M, self.config, limb) for limb in self.limbs]
        self.ps = self._parts[0].ps
        part = self._parts[0]
        self._Q = np.kron(np.eye(len(self.limbs)), 2.0 * part.cost_scale * part.Q)
        self._U_prev: np.ndarray | None = None
        self._patterns: dict[tuple[int, ...], BlockPattern] = {}
        A0 = self._pattern((row_count(1, self.config.row_capacity),) * len(self.limbs)).A
        ub0, n = np.ones(A0.shape[0]), self._Q.shape[0]
        self._prog = MathematicalProgram()
        self._U = self._prog.NewContinuousVariables(n, "U_stacked")
        self._cost = self._prog.AddQuadraticCost(self._Q, np.zeros(n), self._U, is_convex=True)
        self._con = self._prog.AddLinearConstraint(A0, -np.inf * ub0, ub0, self._U)
        self._solver = LmpcSolver(self._prog, self.config)

    @property
    def n_solver_fallbacks(self) -> int:
        """DAQP solves of the stacked program redone by OSQP."""
        return self._solver.n_fallbacks

    def _pattern(self, rows: tuple[int, ...]) -> BlockPattern:
        if rows not in self._patterns:
            if len(self._patterns) >= 64:  # row-count combinations are many; keep few
                self._patterns.clear()
            self._patterns[rows] = BlockPattern(self.config.N, rows)
        return self._patterns[rows]

    def reset(self) -> None:
        """Forget the previous plans (the next solve starts cold)."""
        self._U_prev = None

    def solve(self, problems: Sequence[LimbProblem], warm_start: bool = True) -> list[LimbResult]:
        """Solve all limbs in one QP; every result carries the shared status and time.

        Parameters
        ----------
        problems : sequence of LimbProblem
            One per limb, in the order of ``limbs``.
        warm_start : bool
            Start from the previous plans shifted by one step.
        """
        start = time.perf_counter()
        if [p.limb for p in problems] != list(self.limbs):
            raise ScenarioError(
                f"stacked LMPC: problems for {[p.limb for p in problems]}, "
                f"built for {list(self.limbs)}"
            )
        N, n = self.config.N, 3 * self.config.N
        checked = [check_problem(p) for p in problems]
        problems = [p for p, _ in checked]
        if any(r for _, r in checked):
            self.reset()
            reason = "; ".join(r for _, r in checked if r)
            return [failed_result(p.limb, N, "NotSolved", reason, start) for p in problems]
        cap = self.config.row_capacity
        pads = [pad_rows(p.G_c, p.h_c, row_count(len(p.h_c), cap)) for p in problems]
        ub = np.concatenate([np.tile(h, N) for _, h in pads])
        A = self._pattern(tuple(len(h) for _, h in pads)).fill([G for G, _ in pads])
        self._con.evaluator().UpdateCoefficients(A, np.full_like(ub, -np.inf), ub)
        scale = 2.0 * self._parts[0].cost_scale
        b = np.concatenate(
            [
                part.L @ np.concatenate((p.s0, p.sdot0_c, p.g_c))
                for part, p in zip(self._parts, problems, strict=True)
            ]
        )
        self._cost.evaluator().UpdateCoefficients(self._Q, scale * b, 0.0, True)
        guess = None
        if warm_start and self._U_prev is not None:
            guess = np.concatenate(
                [np.concatenate((U[3:], U[-3:])) for U in np.split(self._U_prev, len(problems))]
            )
        solved = self._solver.solve(guess)
        U_all = solved.U
        out = [
            finish_result(
                self.config, self.ps, p, solved._replace(U=U_all[i * n : (i + 1) * n]), start
            )
            for i, p in enumerate(problems)
        ]
        elapsed = time.perf_counter() - start
        out = [replace(r, solve_time=elapsed) for r in out]
        ok = all(r.success for r in out)
        self._U_prev = U_all if ok else None
        return out


class LimbMpcSet:
    """The limb MPCs of a robot behind one ``solve(problems, mode)`` (paper sec. V-VI).

    Modes: ``"sequential"`` (one :class:`~fallctl.lmpc.LimbMpc` per limb, in turn),
    ``"threads"`` (the same objects in a thread pool) and ``"stacked"`` (one
    :class:`StackedLmpc`). Default ``"sequential"``: on the 2-core target
    (benchmarks/bench_lmpc.py) with OSQP it and ``"stacked"`` tied on the median (1.7 ms
    for four limbs) but stacked had a worse p99 (6 ms vs 4 ms: the hardest limb sets the
    iteration count of the whole QP); with DAQP (the default ``LmpcConfig.solver``)
    stacked is 2.6x slower (one dense 180-variable QP with ~1500 rows instead of four
    45-variable ones; measured under load, 20 re-plans); threads are 1.1-1.3x slower
    because the solves hold the GIL. ``"sequential"`` and ``"threads"`` share the per-limb
    programs and warm starts; ``"stacked"`` keeps its own.

    Parameters
    ----------
    M : float
        Total robot mass [kg].
    limbs : sequence of str
        Limb names.
    config : LmpcConfig
        Shared settings.
    mode : str
        Default mode, one of :data:`MODES`.
    max_workers : int
        Threads of the ``"threads"`` mode.
    """

    def __init__(
        self,
        M: float,
        limbs: Sequence[str] = LIMB_NAMES,
        config: LmpcConfig | None = None,
        mode: str = "sequential",
        max_workers: int = 2,
    ):
        self.config = config or LmpcConfig()
        self.limbs = tuple(limbs)
        self.mode = _check_mode(mode)
        self._mpcs = {limb: LimbMpc(M, self.config, limb) for limb in self.limbs}
        self._stacked: dict[tuple[str, ...], StackedLmpc] = {}  # one per set of limbs
        self._pool: ThreadPoolExecutor | None = None
        self._M, self._max_workers = float(M), int(max_workers)

    @property
    def n_solver_fallbacks(self) -> int:
        """DAQP solves redone by OSQP, over every limb's and stacked program."""
        return sum(m.n_solver_fallbacks for m in self._mpcs.values()) + sum(
            s.n_solver_fallbacks for s in self._stacked.values()
        )

    def mpc(self, limb: str) -> LimbMpc:
        """Return the per-limb MPC of ``limb``."""
        return self._mpcs[limb]

    def reset(self) -> None:
        """Forget all previous plans."""
        for mpc in self._mpcs.values():
            mpc.reset()
        for stacked in self._stacked.values():
            stacked.reset()

    def close(self) -> None:
        """Shut the thread pool down."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def solve(
        self, problems: Sequence[LimbProblem], mode: str | None = None, warm_start: bool = True
    ) -> list[LimbResult]:
        """Solve every limb's MPC; results in the order of ``problems``.

        Parameters
        ----------
        problems : sequence of LimbProblem
            One per limb (names among ``limbs``; ``"stacked"`` keeps one program per set).
        mode : str, optional
            Overrides the default mode.
        warm_start : bool
            Start from the shifted previous plans.
        """
        mode = _check_mode(mode or self.mode)
        names = [p.limb for p in problems]
        if mode == "stacked":
            key = tuple(names)
            if key not in self._stacked:
                self._stacked[key] = StackedLmpc(self._M, key, self.config)
            return self._stacked[key].solve(problems, warm_start)
        if len(set(names)) != len(names) or not set(names) <= set(self._mpcs):
            raise ScenarioError(f"LMPC set: limbs {names} must be distinct, among {self.limbs}")
        if mode == "sequential":
            return [self._mpcs[p.limb].solve(p, warm_start) for p in problems]
        if self._pool is None:
            self._pool = ThreadPoolExecutor(self._max_workers, thread_name_prefix="lmpc")
        futures = [self._pool.submit(self._mpcs[p.limb].solve, p, warm_start) for p in problems]
        return [f.result() for f in futures]


def _check_mode(mode: str) -> str:
    if mode not in MODES:
        raise ScenarioError(f"LMPC set: mode '{mode}' is not one of {MODES}")
    return mode
