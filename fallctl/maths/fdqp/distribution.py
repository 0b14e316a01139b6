"""Force-distribution QP (FDQP): split gravity and impact momentum among the contacting limbs.

Samy et al. 2017, section IV. Each limb c has a torque-limited friction polytope given by its
vertices v_c,i (forces on the robot, world frame, [N]). The FDQP (eq. 22-28) finds weights
alpha^g_c,i, alpha^a_c,i >= 0 and a gain k >= 0 [1/s] such that

    sum_c sum_i alpha^g_c,i v_c,i = -M g             (eq. 22, gravity support)
    sum_c sum_i alpha^a_c,i v_c,i = -k M sdot0       (eq. 23, braking)
    sum_i alpha^g_c,i + alpha^a_c,i <= 1  per limb   (eq. 24)

and returns the per-limb shares g_c = -(sum_i alpha^g v)/M (eq. 29) and
sdot0_c = -(sum_i alpha^a v)/(k M) (eq. 30), which sum to g and sdot0.

The programs (over x = [alpha^g, alpha^a, k], plus the eq. 28 differences for the QP) are built
once on ``MathematicalProgram`` in matrix form and updated in place; each limb owns a block of
vertex slots, unused slots are zero vertices (the origin, already implied by eq. 24's <=) with
their alphas bounded to 0. OSQP is not offered: it was measured failing on this problem.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from pydrake.solvers import (
    ClarabelSolver,
    ClpSolver,
    MathematicalProgram,
    SolutionResult,
    SolverOptions,
)

from fallctl.errors import (
    EmptyPolytopeError,
    InfeasibleProblemError,
    ModelError,
    NonFiniteInputError,
    ScenarioError,
    SolverError,
)
from fallctl.model.spec import LIMB_NAMES
from fallctl.model.world import GRAVITY_W

__all__ = [
    "LIMBS",
    "FdqpConfig",
    "ForceDistribution",
    "ForceDistributionQP",
    "GravitySupportInfeasibleError",
    "max_absorbable_k",
]

LIMBS = LIMB_NAMES
_INFEASIBLE = (SolutionResult.kInfeasibleConstraints, SolutionResult.kInfeasibleOrUnbounded)


class GravitySupportInfeasibleError(InfeasibleProblemError):
    """Eq. 22 has no solution: -M g is outside the Minkowski sum of the limb polytopes.

    Attributes ``required`` (-M g), ``closest`` (the achievable sum nearest to it, from a
    least-squares QP over eq. 24-25), ``residual`` = required - closest, all (3,) in [N], and
    ``shares``, the limb forces [N] realising ``closest``.
    """

    def __init__(self, required, closest, shares, program=None, result=None):
        self.required, self.closest, self.shares = required, closest, shares
        self.residual = required - closest
        per_limb = ", ".join(f"{c} {_fmt(f)}" for c, f in shares.items())
        super().__init__(
            f"FDQP eq. 22 (gravity support) infeasible: limbs ({per_limb or 'none'}) sum at "
            f"best to {_fmt(closest)} N, required -M g = {_fmt(required)} N; missing "
            f"{_fmt(self.residual)} N per axis (|r| = {np.linalg.norm(self.residual):.4g} N)",
            program,
            result,
        )


@dataclass(frozen=True)
class FdqpConfig:
    """Weights, scales, caps and tolerances of the FDQP (eq. 22-28).

    The cost minimised is the scaled eq. 28 plus a regulariser (the alphas are not unique)::

        w_gravity_balance  |f^g_a - f^g_b|^2 / (M |g|)^2          pair (a, b) = gravity_pair
      + w_momentum_balance |f^a_a - f^a_b|^2 / (k_ref M |sdot0|)^2  pair = momentum_pair
      - w_k k / k_ref  +  w_alpha |alpha|^2

    with f^g_c = sum_i alpha^g_c,i v_c,i, f^a_c likewise, and |sdot0| floored at min_speed.

    Attributes
    ----------
    w_gravity_balance, w_momentum_balance, w_k, w_alpha : float
        Dimensionless weights [-] of the terms above.
    gravity_pair, momentum_pair : tuple of str
        Limbs whose gravity (resp. braking) forces are balanced; a pair with an absent limb
        is skipped.
    k_ref : float
        [1/s] Scale of k, a typical value: makes -k and the N^2 terms commensurate.
    k_max : float
        [1/s] Cap on k; k grows without bound as |sdot0| -> 0, and 1/k below a control
        period is meaningless.
    k_zero : float
        [1/s] A k below it is taken as 0: no limb can brake (eq. 30 undefined, see
        `ForceDistribution`).
    min_speed : float
        [m/s] Below it |sdot0| is "no impact": k is only its cap, the result is flagged.
    solver : {"two_stage", "clarabel"}
        "two_stage" (default): an LP (Clp) for the largest k, then the balance QP (Clarabel)
        with k >= (1 - k_slack) k_lp. "clarabel": the one-stage weighted QP. Measured on a
        wall case with one arm weakened, the one-stage QP gave up 19-40 % of the largest k to
        balance the hands at the default weights, the two-stage at most k_slack, for
        ~0.35 ms more (1.2 vs 0.85 ms, 4 limbs x 8-9 vertices; benchmarks/bench_fdqp.py).
    k_slack : float
        [-] Fraction of the largest k the two-stage QP may give up for balance, in (0, 1).
    eq_tol : float
        [-] Accepted residual of eq. 22/23, relative to max(M |g|, k M |sdot0|).
    alpha_tol : float
        [-] Accepted violation of eq. 24-26 by the solver.
    clarabel_tol : float
        [-] Clarabel's tol_gap_abs, tol_gap_rel and tol_feas (its default, 1e-8). The shares
        are fixed only by the weak w_alpha term along the cost's flat directions, so they
        are loose by ~0.5 N at 1e-8 (1e-5 N at 1e-10); but on the robot's polytopes (4 limbs
        x 31-34 vertices, recorded wall-fall states) 1e-10 took 23 ms per solve against
        3.5 ms, and failed more often. A solve that fails is retried at 1e-6.
    min_capacity : int
        Vertex slots allocated per limb at least; a limb with more vertices than slots gets
        ceil(1.25 n_c) slots (the programs are rebuilt).
    """

    w_gravity_balance: float = 1.0
    w_momentum_balance: float = 1.0
    w_k: float = 1.0
    w_alpha: float = 1e-3
    gravity_pair: tuple[str, str] = ("rf", "lf")
    momentum_pair: tuple[str, str] = ("rh", "lh")
    k_ref: float = 10.0
    k_max: float = 200.0
    k_zero: float = 1e-3
    min_speed: float = 1e-3
    solver: str = "two_stage"
    k_slack: float = 0.05
    eq_tol: float = 1e-6
    alpha_tol: float = 1e-6
    clarabel_tol: float = 1e-8
    min_capacity: int = 8

    def __post_init__(self):
        weights = (self.w_gravity_balance, self.w_momentum_balance, self.w_k, self.w_alpha)
        if min(weights) < 0 or self.w_alpha <= 0:
            raise ScenarioError(f"FdqpConfig: weights must be >= 0 and w_alpha > 0: {weights}")
        if not 0 < self.k_zero < self.k_max or self.k_ref <= 0:
            raise ScenarioError(
                f"FdqpConfig: need 0 < k_zero ({self.k_zero}) < k_max ({self.k_max}) [1/s] "
                f"and k_ref ({self.k_ref}) > 0 [1/s]"
            )
        if self.solver not in ("two_stage", "clarabel"):
            raise ScenarioError(f"FdqpConfig.solver: unknown '{self.solver}'")
        if not 0 < self.k_slack < 1 or self.min_speed <= 0 or self.min_capacity < 1:
            raise ScenarioError(
                f"FdqpConfig: need 0 < k_slack ({self.k_slack}) < 1, min_speed "
                f"({self.min_speed}) > 0 [m/s], min_capacity ({self.min_capacity}) >= 1"
            )
        for pair in (self.gravity_pair, self.momentum_pair):
            if len(pair) != 2 or not set(pair) <= set(LIMBS) or pair[0] == pair[1]:
                raise ScenarioError(f"FdqpConfig: balance pair {pair} is not two limbs of {LIMBS}")


@dataclass(frozen=True)
class ForceDistribution:
    """Result of the FDQP (eq. 29-30), per limb, keyed by limb name.

    Attributes
    ----------
    limbs : tuple of str
        Contacting limbs, in `LIMBS` order.
    k : float
        [1/s] Gain of eq. 19/23 (1/k is the average impact time).
    k_lp : float
        [1/s] Largest feasible k (the LP of stage one; nan for the one-stage solver).
    g_c : dict of (3,) arrays
        [m/s^2] Gravity shares, eq. 29; they sum to g.
    sdot0_c : dict of (3,) arrays
        [m/s] Initial-velocity shares, eq. 30; they sum to sdot0.
    f_g, f_a : dict of (3,) arrays
        [N] Forces -M g_c and -k M sdot0_c (= sum_i alpha v of the limb).
    alpha_g, alpha_a : dict of (n_c,) arrays
        Vertex weights of eq. 22/23, one per input vertex.
    degenerate : bool
        True if k < k_zero (k is then 0, alpha_a and f_a are 0 and, eq. 30 being undefined,
        sdot0 is split evenly: sdot0_c = sdot0 / n_limbs) or |sdot0| < min_speed (k is then
        only its cap k_max). ``degenerate_reason`` says which: "k_zero", "low_speed", both
        joined by "+", or "".
    k_capped : bool
        True if k reached k_max.
    solver, status : str
        Solver option used and the last solver status.
    solve_time : float
        [s] Wall time of the coefficient updates and solves (excludes input checks,
        rebuilds and the result's assembly).
    """

    limbs: tuple[str, ...]
    k: float
    k_lp: float
    g_c: dict
    sdot0_c: dict
    f_g: dict
    f_a: dict
    alpha_g: dict
    alpha_a: dict
    degenerate: bool
    degenerate_reason: str
    k_capped: bool
    solver: str
    status: str
    solve_time: float


class _Program:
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


class ForceDistributionQP:
    """The FDQP of Samy et al. 2017 (eq. 22-30), built once and updated in place.

    Parameters
    ----------
    config : FdqpConfig
        Weights, caps, solver option and tolerances.

    Notes
    -----
    The programs are rebuilt only when the set of limbs changes or a limb has more vertices
    than its slots (``n_builds`` counts the builds). ``program`` is the QP, ``lp_program``
    the max-k LP of the two-stage option.
    """

    def __init__(self, config: FdqpConfig | None = None):
        self.config = config or FdqpConfig()
        self._limbs: tuple[str, ...] = ()
        self._qp: _Program | None = None
        self._lp: _Program | None = None
        self.n_builds = 0
        self._clarabel, self._clp = ClarabelSolver(), ClpSolver()
        self._options = SolverOptions()
        self._options_loose = SolverOptions()
        for name in ("tol_gap_abs", "tol_gap_rel", "tol_feas"):
            self._options.SetOption(ClarabelSolver.id(), name, self.config.clarabel_tol)
            self._options_loose.SetOption(ClarabelSolver.id(), name, 1e-6)

    @property
    def program(self) -> MathematicalProgram | None:
        """The QP's MathematicalProgram (None before the first solve)."""
        return self._qp.prog if self._qp else None

    @property
    def lp_program(self) -> MathematicalProgram | None:
        """The max-k LP's MathematicalProgram (None before the first solve)."""
        return self._lp.prog if self._lp else None

    @property
    def capacity(self) -> dict[str, int]:
        """Vertex slots allocated per limb."""
        return dict(zip(self._limbs, self._qp.caps, strict=True)) if self._qp else {}

    def solve(
        self, vertices: Mapping[str, np.ndarray], M: float, sdot0, g=GRAVITY_W
    ) -> ForceDistribution:
        """Distribute gravity and impact momentum among the limbs (eq. 22-30).

        Parameters
        ----------
        vertices : mapping of str to (n_c, 3) arrays
            [N] Vertices of each contacting limb's polytope (force on the robot, world frame),
            limbs among `LIMBS`.
        M : float
            [kg] Total mass.
        sdot0 : (3,) array_like
            [m/s] CoM velocity at impact.
        g : (3,) array_like
            [m/s^2] Gravity.

        Returns
        -------
        ForceDistribution

        Raises
        ------
        GravitySupportInfeasibleError
            Eq. 22 is infeasible (the limbs cannot hold the weight).
        SolverError
            A solver failed, or its answer violates eq. 22-26 beyond the tolerances.
        """
        cfg = self.config
        limbs, verts, M, sdot0, g = _check_inputs(vertices, M, sdot0, g)
        self._ensure_capacity(limbs, verts)
        qp = self._qp
        V, counts = qp.stack(verts), [len(v) for v in verts]
        speed = float(np.linalg.norm(sdot0))
        s_g = M * max(float(np.linalg.norm(g)), 1e-3)
        s_a = cfg.k_ref * M * max(speed, cfg.min_speed)
        t0, k_lp = time.perf_counter(), math.nan
        k_lb = 0.0
        x_lp = None
        if cfg.solver == "two_stage":
            self._lp.update(V, counts, M, sdot0, g, s_g, s_a, 0.0, cfg.k_max)
            res_lp = self._clp.Solve(self._lp.prog)
            self._raise_if_failed(res_lp, self._lp, verts, limbs, M, g, "max-k LP (Clp)")
            x_lp = res_lp.GetSolution(self._lp.x)
            k_lp = float(x_lp[2 * self._lp.n])
            k_lb = (1.0 - cfg.k_slack) * k_lp
        qp.update(V, counts, M, sdot0, g, s_g, s_a, k_lb, cfg.k_max, self._pairs)
        res = self._clarabel.Solve(qp.prog, None, self._options)
        if not res.is_success():
            # Clarabel can run out of iterations (or progress) on degenerate re-plans of the
            # wall fall (k = 0 steps); a looser tolerance solves most of them.
            res = self._clarabel.Solve(qp.prog, None, self._options_loose)
        solve_time = time.perf_counter() - t0
        status = res.get_solution_result().name
        if not res.is_success() and x_lp is not None:
            # Below ~2 cm/s the balance QP is badly scaled (k near k_max, tiny momentum) and
            # Clarabel can fail at both tolerances; the max-k LP's alphas satisfy eq. 22-27
            # (only the balance of eq. 28 is lost), so they are used instead.
            x, status = x_lp[: 2 * qp.n + 1], "lp_fallback"
            _verify(
                limbs,
                verts,
                {c: x[o : o + m] for c, o, m in zip(limbs, qp.offsets, counts, strict=True)},
                {
                    c: x[qp.n + o : qp.n + o + m]
                    for c, o, m in zip(limbs, qp.offsets, counts, strict=True)
                },
                float(x[2 * qp.n]),
                M,
                sdot0,
                g,
                cfg,
                self._lp.prog,
                res_lp,
            )
        else:
            self._raise_if_failed(res, qp, verts, limbs, M, g, "FDQP (Clarabel)")
            x = res.GetSolution(qp.x)
        k = float(x[2 * qp.n])
        alpha_g = {c: x[o : o + m] for c, o, m in zip(limbs, qp.offsets, counts, strict=True)}
        alpha_a = {
            c: x[qp.n + o : qp.n + o + m] for c, o, m in zip(limbs, qp.offsets, counts, strict=True)
        }
        _verify(limbs, verts, alpha_g, alpha_a, k, M, sdot0, g, cfg, qp.prog, res)
        reasons = ["low_speed"] if speed < cfg.min_speed else []
        if k < cfg.k_zero:
            # Eq. 30 divides by k: no limb brakes, so the velocity is split evenly and the
            # braking forces set to 0, which keeps sum_c sdot0_c = sdot0 and f_a = -k M sdot0_c.
            k = 0.0
            reasons.append("k_zero")
            alpha_a = {c: np.zeros_like(a) for c, a in alpha_a.items()}
        f_g = {c: v.T @ alpha_g[c] for c, v in zip(limbs, verts, strict=True)}
        f_a = {c: v.T @ alpha_a[c] for c, v in zip(limbs, verts, strict=True)}
        if k > 0.0:
            sdot0_c = {c: -f / (k * M) for c, f in f_a.items()}
        else:
            sdot0_c = {c: sdot0 / len(limbs) for c in limbs}
        return ForceDistribution(
            limbs=limbs,
            k=k,
            k_lp=k_lp,
            g_c={c: _frozen(-f / M) for c, f in f_g.items()},
            sdot0_c={c: _frozen(s) for c, s in sdot0_c.items()},
            f_g={c: _frozen(f) for c, f in f_g.items()},
            f_a={c: _frozen(f) for c, f in f_a.items()},
            alpha_g={c: _frozen(a) for c, a in alpha_g.items()},
            alpha_a={c: _frozen(a) for c, a in alpha_a.items()},
            degenerate=bool(reasons),
            degenerate_reason="+".join(reasons),
            k_capped=k >= cfg.k_max * (1.0 - 1e-6),
            solver=cfg.solver,
            status=status,
            solve_time=solve_time,
        )

    def _ensure_capacity(self, limbs, verts):
        caps = self._qp.caps if self._qp else ()
        if limbs == self._limbs and all(len(v) <= c for v, c in zip(verts, caps, strict=True)):
            return
        # Every padded slot costs solver time (~linear: 64 slots/limb is 2x slower than 24),
        # so a limb gets 25 % headroom over its vertex count, not a power of two.
        cfg, old = self.config, self.capacity
        new_caps = [
            max(cfg.min_capacity, old.get(c, 0) if len(v) <= old.get(c, 0) else -(-5 * len(v) // 4))
            for c, v in zip(limbs, verts, strict=True)
        ]
        self._limbs, self.n_builds = limbs, self.n_builds + 1
        weights = (cfg.w_alpha, cfg.w_gravity_balance, cfg.w_momentum_balance, cfg.w_k / cfg.k_ref)
        self._qp = _Program(tuple(new_caps), weights)
        self._lp = _Program(tuple(new_caps), None)
        self._pairs = tuple(
            tuple(limbs.index(c) for c in pair) if set(pair) <= set(limbs) else None
            for pair in (cfg.gravity_pair, cfg.momentum_pair)
        )

    @staticmethod
    def _raise_if_failed(res, program, verts, limbs, M, g, what):
        if res.is_success():
            return
        if res.get_solution_result() in _INFEASIBLE:
            _raise_gravity_infeasible(limbs, verts, M, g, program.prog, res)
        raise SolverError(
            f"{what} failed: status {res.get_solution_result().name}", program.prog, res
        )


def max_absorbable_k(
    vertices: Mapping[str, np.ndarray], M: float, sdot0, g=GRAVITY_W, k_max: float = math.inf
) -> float:
    """Largest k [1/s] for which eq. 22-27 are feasible: the LP max k s.t. eq. 22-27.

    Parameters
    ----------
    vertices : mapping of str to (n_c, 3) arrays
        [N] Polytope vertices per limb (force on the robot, world frame).
    M : float
        [kg] Total mass.
    sdot0 : (3,) array_like
        [m/s] CoM velocity at impact.
    g : (3,) array_like
        [m/s^2] Gravity.
    k_max : float
        [1/s] Cap on k; returned when sdot0 = 0 (k is then unbounded).

    Raises
    ------
    GravitySupportInfeasibleError
        Eq. 22 is infeasible.
    """
    limbs, verts, M, sdot0, g = _check_inputs(vertices, M, sdot0, g)
    counts = tuple(len(v) for v in verts)
    lp = _Program(counts, None)
    s_a = FdqpConfig.k_ref * M * max(float(np.linalg.norm(sdot0)), FdqpConfig.min_speed)
    s_g = M * max(float(np.linalg.norm(g)), 1e-3)
    moving = bool(np.any(sdot0))
    # At sdot0 = 0, k leaves eq. 23 and is unbounded: solve for eq. 22 only (k = 0).
    lp.update(lp.stack(verts), counts, M, sdot0, g, s_g, s_a, 0.0, k_max if moving else 0.0)
    res = ClpSolver().Solve(lp.prog)
    ForceDistributionQP._raise_if_failed(res, lp, verts, limbs, M, g, "max-k LP (Clp)")
    return float(res.GetSolution(lp.x)[2 * lp.n]) if moving else k_max


def _check_inputs(vertices, M, sdot0, g):
    """Validate and order the inputs; returns (limbs, [(n_c, 3) arrays], M, sdot0, g)."""
    unknown = set(vertices) - set(LIMBS)
    if unknown:
        raise ModelError(f"FDQP: unknown limb(s) {sorted(unknown)}; expected among {LIMBS}")
    if not (np.isfinite(M) and M > 0):
        raise ModelError(f"FDQP: total mass M must be finite and > 0 [kg], got {M}")
    sdot0, g = np.asarray(sdot0, float).reshape(3), np.asarray(g, float).reshape(3)
    if not (np.all(np.isfinite(sdot0)) and np.all(np.isfinite(g))):
        raise NonFiniteInputError(f"FDQP: non-finite sdot0 {sdot0} [m/s] or g {g} [m/s^2]")
    limbs = tuple(c for c in LIMBS if c in vertices)
    verts = []
    for c in limbs:
        v = np.asarray(vertices[c], float)
        if v.ndim != 2 or v.shape[1] != 3:
            raise ModelError(f"FDQP: limb '{c}' vertices must be (n, 3) [N], got {v.shape}")
        if len(v) == 0:
            raise EmptyPolytopeError(c, "no vertex given to the FDQP")
        if not np.all(np.isfinite(v)):
            raise NonFiniteInputError(f"FDQP: limb '{c}' has non-finite polytope vertices")
        verts.append(v)
    if not limbs:
        _raise_gravity_infeasible(limbs, verts, M, g, None, None)
    return limbs, verts, float(M), sdot0, g


def _verify(limbs, verts, alpha_g, alpha_a, k, M, sdot0, g, cfg, prog, res):
    """Raise SolverError unless eq. 22-27 hold within cfg.eq_tol / cfg.alpha_tol."""
    F = {c: (v.T @ alpha_g[c], v.T @ alpha_a[c]) for c, v in zip(limbs, verts, strict=True)}
    r22 = sum(f[0] for f in F.values()) + M * g
    r23 = sum(f[1] for f in F.values()) + k * M * sdot0
    tol = cfg.eq_tol * max(M * np.linalg.norm(g), k * M * np.linalg.norm(sdot0), M * 1e-3)
    errors = [
        f"eq. {eq} residual {_fmt(r)} N exceeds {tol:.3g} N"
        for eq, r in ((22, r22), (23, r23))
        if np.max(np.abs(r)) > tol
    ]
    for c in limbs:
        total = alpha_g[c].sum() + alpha_a[c].sum()
        lowest = min(alpha_g[c].min(), alpha_a[c].min())
        if total > 1.0 + cfg.alpha_tol:
            errors.append(f"limb '{c}': eq. 24 sum of alphas {total:.9g} > 1 by {total - 1:.3g}")
        if lowest < -cfg.alpha_tol:
            errors.append(f"limb '{c}': eq. 25-26 alpha = {lowest:.3g} < 0")
    if not -cfg.alpha_tol <= k <= cfg.k_max * (1 + cfg.alpha_tol):
        errors.append(f"eq. 27 k = {k:.6g} 1/s outside [0, k_max = {cfg.k_max:.6g}]")
    if errors:
        raise SolverError(f"FDQP ({cfg.solver}) solution fails: " + "; ".join(errors), prog, res)


def _raise_gravity_infeasible(limbs, verts, M, g, prog, res):
    """Least-squares diagnosis of eq. 22: min |sum alpha v + M g|^2 s.t. eq. 24-25."""
    required, shares = -M * g, {}
    if limbs:
        counts, s = [len(v) for v in verts], M * max(np.linalg.norm(g), 1e-3)
        V = np.hstack([v.T for v in verts]) / s  # rows scaled as in _Program
        n = V.shape[1]
        diag = MathematicalProgram()
        a = diag.NewContinuousVariables(n, "alpha_g")
        diag.AddQuadraticCost(2 * V.T @ V, -2 * V.T @ (required / s), a, is_convex=True)
        A = np.zeros((len(limbs), n), order="F")
        for j, o in enumerate(np.concatenate([[0], np.cumsum(counts)[:-1]])):
            A[j, o : o + counts[j]] = 1.0
        diag.AddLinearConstraint(A, np.full(len(limbs), -np.inf), np.ones(len(limbs)), a)
        diag.AddBoundingBoxConstraint(np.zeros(n), np.full(n, np.inf), a)
        alpha = ClarabelSolver().Solve(diag).GetSolution(a)
        splits = np.split(alpha, np.cumsum(counts)[:-1])
        shares = {c: v.T @ x for c, v, x in zip(limbs, verts, splits, strict=True)}
    closest = sum(shares.values(), np.zeros(3))
    err = GravitySupportInfeasibleError(required, closest, shares, prog, res)
    if np.linalg.norm(err.residual) < 1e-6 * np.linalg.norm(required):
        raise SolverError("FDQP: solver reported infeasible but eq. 22 is feasible", prog, res)
    raise err


def _frozen(a):
    a = np.array(a, float)
    a.flags.writeable = False
    return a


def _fmt(v) -> str:
    return "(" + ", ".join(f"{x + 0.0:.4g}" for x in np.asarray(v, float).ravel()) + ")"
