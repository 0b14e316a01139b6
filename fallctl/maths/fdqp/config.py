"""Weights, scales, caps and tolerances of the force-distribution QP (eq. 22-28)."""

from __future__ import annotations

from dataclasses import dataclass

from fallctl.errors import ScenarioError
from fallctl.model.spec import LIMB_NAMES as LIMBS

__all__ = ["CAPACITIES", "LP_SOLVERS", "QP_SOLVERS", "FdqpConfig"]

QP_SOLVERS = ("clarabel", "daqp")
LP_SOLVERS = ("clp", "daqp")
CAPACITIES = ("split", "joint")


@dataclass(frozen=True)
class FdqpConfig:
    """Weights, scales, caps and tolerances of the FDQP (eq. 22-28).

    The cost minimised is the scaled eq. 28 plus a regulariser (the alphas are not unique)::

        w_gravity_balance  |f^g_a - f^g_b|^2 / (M |g|)^2          pair (a, b) = gravity_pair
      + w_momentum_balance |f^a_a - f^a_b|^2 / (k_ref M |sdot0|)^2  pair = momentum_pair
      - w_k k / k_ref  +  w_alpha |alpha|^2

    with f^g_c = sum_i alpha^g_c,i v_c,i, f^a_c likewise, and |sdot0| floored at min_speed.
    In the H-form (`fallctl.maths.fdqp.hrep`) the last term is w_alpha sum_c lambda_c^2 +
    mu_c^2, the fractions of each polytope used, plus ``w_force`` |x|^2 on the scaled
    forces, which makes the split unique where eq. 28 leaves it free.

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
        "two_stage" (default): an LP (``lp_solver``) for the largest k, then the balance QP
        (``qp_solver``) with k >= (1 - k_slack) k_lp. "clarabel": the one-stage weighted
        QP. Measured on a wall case with one arm weakened, the one-stage QP gave up 19-40 %
        of the largest k to balance the hands at the default weights, the two-stage at most
        k_slack, for ~0.35 ms more (1.2 vs 0.85 ms, 4 limbs x 8-9 vertices, Clp and
        Clarabel; benchmarks/bench_fdqp.py).
    qp_solver : {"daqp", "clarabel"}
        Solver of the balance QP (eq. 28, stage two). "daqp" (default): the program read
        as dense matrices (`fallctl.maths.dense_qp`) and solved by DAQP (dense dual active
        set), Clarabel redoing a solve it cannot finish (counted in
        ``ForceDistributionQP.n_solver_fallbacks``). "clarabel": ClarabelSolver through
        Drake. With ``w_force`` the H-form's solution is unique and the two agree:
        measured on the 15 recorded states of the paper's wall fall (H-form, quiet 2-core
        machine) DAQP took 0.48 ms median against Clarabel's 1.31 ms (write and solve),
        with k within 2e-8 relative of Clarabel at 1e-10 and every share within 1e-3 N,
        where Clarabel at its default 1e-8 is within 0.56 N.
    lp_solver : {"daqp", "clp"}
        Solver of the max-k LP (stage one). "daqp" (default): DAQP's proximal-point
        iterations on the LP (``eps_prox`` 1e-2, `fallctl.maths.fdqp.distribution`), Clp
        redoing a solve DAQP cannot finish; "clp": Drake's ClpSolver. The same k_lp to the
        printed 1e-4 on those states, every row met to 2e-12; 0.15-0.4 ms against Clp's
        0.2-0.9 ms.
    w_force : float
        [-] Weight of a force regulariser of the H-form's balance QP,
        w_force (|x_g|^2 + |x_a|^2) over the scaled forces x = f / s. Eq. 28 balances only
        the pairs, and where k is capped at k_max it leaves the braking split between
        hands and feet free (a flat face of the optimum): without this term the two
        solvers picked points of that face up to 99 N apart of a 1080 N total (the tie-break
        is then the solver's, not the problem's). With it the split is unique, the one of
        least force norm. fallctl's addition to eq. 28; at 1e-4 k moves by less than 1e-9
        relative and the shares below the cap by less than 0.6 N (Clarabel's own
        looseness). The vertex form's w_alpha already makes its weights unique.
    capacity : {"split", "joint"}
        How a limb's polytope bounds its two shares. "split" (default, the paper's eq. 24):
        f_g,c in lambda_c P_c and f_a,c in mu_c P_c with lambda_c + mu_c <= 1, so each
        share is itself a force the limb could apply. "joint": only the limb's total
        force, f_g,c + f_a,c in P_c (H-form only). The split is sufficient, not
        necessary: a foot on flat ground carrying gravity cannot brake a horizontal CoM
        velocity with it (a horizontal f_a,c is in no scaled friction pyramid), although
        the normal force it carries for gravity gives it the friction to do so; the
        joint form lets it. Measured on the 200 falls of campaigns/wall_mc.yaml
        (adaptive-mpc): 172 at rest without a trunk or head strike either way (one fall
        gained, one lost), 196 against 195 within the torque limits. In sample s0153,
        where the robot rebounds off the wall at 0.14 m/s on one foot, the split form
        finds k = 0 for 2 s and the joint form k = 25-47 1/s; the robot falls all the
        same, sideways: the whole-body QP does not deliver the planned braking.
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
    qp_solver: str = "daqp"
    lp_solver: str = "daqp"
    capacity: str = "split"
    w_force: float = 1e-4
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
            self.w_force,
        )
        if min(weights) < 0 or self.w_alpha <= 0:
            raise ScenarioError(f"FdqpConfig: weights must be >= 0 and w_alpha > 0: {weights}")
        if not 0 < self.k_zero < self.k_max or self.k_ref <= 0:
            raise ScenarioError(
                f"FdqpConfig: need 0 < k_zero ({self.k_zero}) < k_max ({self.k_max}) [1/s] "
                f"and k_ref ({self.k_ref}) > 0 [1/s]"
            )
        for name, allowed in (
            ("solver", ("two_stage", "clarabel")),
            ("qp_solver", QP_SOLVERS),
            ("lp_solver", LP_SOLVERS),
            ("capacity", CAPACITIES),
        ):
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
