"""Settings of the limb MPC (eq. 31-36) and of its solve (DAQP, or OSQP through Drake)."""

from dataclasses import dataclass

from pydrake.solvers import OsqpSolver, SolverOptions

from fallctl.errors import ScenarioError
from fallctl.maths.lmpc.terms import STATE_COSTS

__all__ = ["LMPC_SOLVERS", "LmpcConfig", "osqp_options"]

LMPC_SOLVERS = ("daqp", "osqp")


@dataclass(frozen=True)
class LmpcConfig:
    r"""Settings of the limb MPC (eq. 31-36) and of its solve.

    The cost (eq. 36) is ``sum_k w_p |s^k - s^0|^2 + w_v |sdot^k|^2`` over k = 1..N
    (``state_cost="trajectory"``) or k = N only (``"terminal"``), plus
    ``w_u sum_k |u^k + M g_c|^2``; dimensionless. The paper orders
    ``W_x(vel) >> W_x(pos) > W_U``; with a tiny effort weight the hands over-braked, their
    virtual CoM drifted off the wall and the CoM stalled at 2 cm/s (measured). The
    balanced defaults (1e3, 1e2, 5e-4) stop a 39 kg wall fall from 1 m/s in 0.15 s (CoM
    travel 4 cm) with the trajectory cost, as measured (0.12-0.2 s for w_u in
    3e-4 .. 1e-3, 0.6 s for 1e-2: reproduced only with the trajectory cost). With the
    terminal cost a receding-horizon plan brakes on a time constant ~ N T: 1.2 s and 27 cm
    at the same weights (tests/test_lmpc.py).

    Attributes
    ----------
    T : float
        MPC sampling period [s] (paper: 0.015). Re-plan every T for the shifted warm start.
        In a scenario it is ``Scenario.mpc_period_s`` (``Scenario.lmpc_config()``), the
        planner's period: the one source of both.
    N : int
        Horizon length [steps] (paper: 15).
    w_p : float
        Weight of the position error s^k - s^0 [1/m^2] (target: stay, eq. 36).
    w_v : float
        Weight of the velocity sdot^k [1/(m/s)^2] (target: 0, eq. 36).
    w_u : float
        Effort weight on the deviation ``u - (-M g_c)`` from the gravity share [1/N^2].
    state_cost : str
        ``"trajectory"`` (every predicted state, default) or ``"terminal"`` (x^N only).
    regularisation : float
        Added to the Hessian diagonal [1/N^2] (Copra adds 1e-6 I); strict convexity if
        ``w_u = 0``.
    row_capacity : int
        0 (default): the constraint is resized to the polytope's m rows per step at each
        solve (``UpdateCoefficients`` allows it, and Drake rebuilds the OSQP workspace
        anyway). > 0: allocate this many rows per step, pad unused ones with ``0 u <= 1``,
        double when exceeded. Padding to 48 rows made a 5-row solve 4x slower and the
        5-46-row wall-fall benchmark 1.3x slower (measured).
    eps_abs, eps_rel : float
        OSQP tolerances. The objective is normalised to a unit mean Hessian diagonal
        [1/N^2], so ``eps_abs`` reads in N; OSQP's primal test allows
        ``eps_abs + eps_rel |G u|``: eps_rel = 1e-4 let 300 N hand forces exceed their
        polytope by 0.02 N. At (1e-4, 1e-6) plans agree with Clarabel at 1e-12 to 5e-3 N
        (measured over wall falls), at about the cost of (1e-4, 1e-5).
    max_iter : int
        OSQP iteration limit.
    check_termination : int
        OSQP checks convergence every this many iterations.
    adaptive_rho_interval : int
        OSQP rho update interval [iterations]; a multiple of ``check_termination``, and
        nonzero so that the result is deterministic (0 would use timings). Every 10
        iterations, rho oscillated and some solves hit 4000 iterations; 50 kept the
        worst case of the wall-fall tests at ~600 (measured).
    scaling : int
        OSQP Ruiz equilibration passes. 0: the problem is scaled by construction (unit
        mean Hessian diagonal, unit-norm polytope rows); measured 25 % faster than
        OSQP's default 10 (cheaper setup, fewer iterations), p99 halved.
    solver : str
        ``"daqp"`` (default): the limb's ``MathematicalProgram`` read as dense matrices
        (`fallctl.maths.dense_qp`) and solved by DAQP, a dense dual active-set method
        (exact), given the shifted previous plan as its start (which changes neither the
        plan, to the bit, nor the time: four limbs 1.16 ms warm vs 1.08 ms cold on the
        recorded states); a solve DAQP cannot finish is redone by OSQP through Drake and
        counted (``LimbMpc.n_solver_fallbacks``).
        ``"osqp"``: Drake's ``OsqpSolver`` with the options below. Measured on the 65
        recorded states of the paper's wall fall (249 limb solves, loaded 2-core
        machine): DAQP 0.16 ms median / 0.43 ms p99 a limb (reading the program
        included) against OSQP's 0.50 / 1.19 ms (Drake rebuilds OSQP's workspace and its
        KKT factorisation at every ``Solve``), and the plans agree to 4e-5 N median,
        2.7e-4 N max (OSQP stops at eps_abs = 1e-4).
    violation_tol : float
        Largest accepted ``max(G_c u^k - h_c)`` over unit-norm rows [N] of a returned plan
        (forces are 1e2-1e3 N).
    """

    T: float = 0.015
    N: int = 15
    w_p: float = 1e2
    w_v: float = 1e3
    w_u: float = 5e-4
    state_cost: str = "trajectory"
    regularisation: float = 1e-8
    row_capacity: int = 0
    eps_abs: float = 1e-4
    eps_rel: float = 1e-6
    max_iter: int = 4000
    check_termination: int = 5
    adaptive_rho_interval: int = 50
    scaling: int = 0
    violation_tol: float = 1e-2
    solver: str = "daqp"

    def __post_init__(self):
        positive = ("T", "w_p", "w_v", "eps_abs", "eps_rel", "violation_tol")
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise ScenarioError(f"LmpcConfig.{name} = {getattr(self, name)!r} must be > 0")
        for name in ("w_u", "regularisation"):
            if not getattr(self, name) >= 0.0:
                raise ScenarioError(f"LmpcConfig.{name} = {getattr(self, name)!r} must be >= 0")
        if self.w_u + self.regularisation <= 0.0:
            raise ScenarioError("LmpcConfig: w_u + regularisation must be > 0 (strict convexity)")
        for names, least in (
            (("row_capacity", "scaling"), 0),
            (("N", "max_iter", "check_termination"), 1),
        ):
            for name in names:
                value = getattr(self, name)
                if int(value) != value or value < least:
                    raise ScenarioError(f"LmpcConfig.{name} = {value!r} must be >= {least}")
        for name, allowed in (("solver", LMPC_SOLVERS), ("state_cost", tuple(STATE_COSTS))):
            if getattr(self, name) not in allowed:
                raise ScenarioError(
                    f"LmpcConfig.{name} = {getattr(self, name)!r} not in {sorted(allowed)}"
                )
        if self.adaptive_rho_interval % self.check_termination:
            raise ScenarioError(
                f"LmpcConfig.adaptive_rho_interval = {self.adaptive_rho_interval} must be a "
                f"multiple of check_termination = {self.check_termination}"
            )


def osqp_options(config: LmpcConfig) -> SolverOptions:
    """Return the OSQP options of the limb MPC (see :class:`LmpcConfig`).

    Polishing is off: OSQP prints a line on every solve with no active row (even with
    ``verbose=0``) and the ADMM answer is already within ~5e-3 N of an accurate solve.
    ``check_termination=5`` lets warm-started solves stop after 5-10 iterations; a fixed
    ``adaptive_rho_interval`` keeps results deterministic. Drake rebuilds the OSQP
    workspace (and its KKT factorisation) on every ``Solve`` and warms the primal only,
    so the setup (~0.2 ms) is paid on every solve.
    """
    options, sid = SolverOptions(), OsqpSolver.id()
    for key, value in (
        ("eps_abs", config.eps_abs),
        ("eps_rel", config.eps_rel),
        ("max_iter", config.max_iter),
        ("polishing", 0),
        ("verbose", 0),
        ("check_termination", config.check_termination),
        ("adaptive_rho_interval", config.adaptive_rho_interval),
        ("scaling", config.scaling),
    ):
        options.SetOption(sid, key, value)
    return options
