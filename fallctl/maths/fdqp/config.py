"""Weights, scales, caps and tolerances of the force-distribution QP (eq. 22-28)."""

from __future__ import annotations

from dataclasses import dataclass

from fallctl.errors import ScenarioError
from fallctl.model.spec import LIMB_NAMES as LIMBS

__all__ = ["QP_SOLVERS", "FdqpConfig"]

QP_SOLVERS = ("clarabel", "daqp")


@dataclass(frozen=True)
class FdqpConfig:
    """Weights, scales, caps and tolerances of the FDQP (eq. 22-28).

    The cost minimised is the scaled eq. 28 plus a regulariser (the alphas are not unique)::

        w_gravity_balance  |f^g_a - f^g_b|^2 / (M |g|)^2          pair (a, b) = gravity_pair
      + w_momentum_balance |f^a_a - f^a_b|^2 / (k_ref M |sdot0|)^2  pair = momentum_pair
      - w_k k / k_ref  +  w_alpha |alpha|^2

    with f^g_c = sum_i alpha^g_c,i v_c,i, f^a_c likewise, and |sdot0| floored at min_speed.
    In the H-form (`fallctl.maths.fdqp.hrep`) the last term is w_alpha sum_c lambda_c^2 +
    mu_c^2, the fractions of each polytope used: the two forms then differ only along
    eq. 28's flat directions.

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
    qp_solver : {"clarabel", "daqp"}
        Solver of the balance QP (eq. 28, stage two; the max-k LP stays with Clp).
        "clarabel" (default): ClarabelSolver through Drake. "daqp": the program read as
        dense matrices (`fallctl.maths.dense_qp`) and solved by DAQP (dense dual active
        set), Clarabel redoing a solve it cannot finish (counted in
        ``ForceDistributionQP.n_solver_fallbacks``). Measured on the 65 recorded states of
        the paper's wall fall (H-form, loaded 2-core machine): DAQP 0.50 ms median /
        0.77 ms p99 against Clarabel's 1.23 / 1.72 ms (the FDQP stage: 1.20 vs 1.96 ms
        median), the same k (to 5e-8 relative) and gravity shares within 0.9 N (Clarabel's
        own looseness along the flat directions is ~0.5 N, see ``clarabel_tol``); but in
        the 6 states where k is capped at k_max (low speed), eq. 28 leaves the braking
        split between hands and feet free, and the two solvers pick different points of
        that optimal face: braking shares up to 102 N apart of a 1080 N total. There
        Clarabel at 1e-10 and 1e-12 agree (to 5e-4 scaled units, x_a = f_a / s_a): an
        interior-point method tends to the centre of the optimal face; the default 1e-8
        stops up to 1.5 units short of that limit, DAQP (an active-set method, the
        objective within 6e-7 of the limit's) lands 0.08-3.0 units away from it. A
        different tie-break, as between the two forms
        (``PlannerConfig.fdqp_form``), hence not the default.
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
    w_moment : float
        [-] Weight of the moments about the CoM (eq. 22'-23', `fallctl.maths.fdqp.moments`)
        when they cannot hold as constraints: w_moment (|e_g|^2 + |e_a|^2), the residuals
        scaled by s_g ell and s_a ell as eq. 28's by s_g and s_a. 100 puts them two orders
        above the balance terms: Euler's equation before a tie-break.
    min_capacity : int
        Slots allocated per limb at least: vertex slots (vertex form) or facet-row slots
        (H-form); a limb with more than its slots gets ceil(1.25 n_c) (the programs are
        rebuilt).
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
    qp_solver: str = "clarabel"
    k_slack: float = 0.05
    eq_tol: float = 1e-6
    alpha_tol: float = 1e-6
    clarabel_tol: float = 1e-8
    w_moment: float = 100.0
    min_capacity: int = 8

    def __post_init__(self):
        weights = (
            self.w_gravity_balance,
            self.w_momentum_balance,
            self.w_k,
            self.w_alpha,
            self.w_moment,
        )
        if min(weights) < 0 or self.w_alpha <= 0:
            raise ScenarioError(f"FdqpConfig: weights must be >= 0 and w_alpha > 0: {weights}")
        if not 0 < self.k_zero < self.k_max or self.k_ref <= 0:
            raise ScenarioError(
                f"FdqpConfig: need 0 < k_zero ({self.k_zero}) < k_max ({self.k_max}) [1/s] "
                f"and k_ref ({self.k_ref}) > 0 [1/s]"
            )
        for name, allowed in (("solver", ("two_stage", "clarabel")), ("qp_solver", QP_SOLVERS)):
            if getattr(self, name) not in allowed:
                raise ScenarioError(
                    f"FdqpConfig.{name}: unknown {getattr(self, name)!r}, not in {allowed}"
                )
        if not 0 < self.k_slack < 1 or self.min_speed <= 0 or self.min_capacity < 1:
            raise ScenarioError(
                f"FdqpConfig: need 0 < k_slack ({self.k_slack}) < 1, min_speed "
                f"({self.min_speed}) > 0 [m/s], min_capacity ({self.min_capacity}) >= 1"
            )
        for pair in (self.gravity_pair, self.momentum_pair):
            if len(pair) != 2 or not set(pair) <= set(LIMBS) or pair[0] == pair[1]:
                raise ScenarioError(f"FdqpConfig: balance pair {pair} is not two limbs of {LIMBS}")
