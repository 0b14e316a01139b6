"""Force-distribution QP (FDQP): split gravity and impact momentum among the contacting limbs.

Samy et al. 2017, section IV, eq. 22-30. Each limb c has a torque-limited friction polytope
P_c (forces on the robot, world frame, [N]). The FDQP finds per-limb forces and a gain
k >= 0 [1/s] such that the gravity forces sum to -M g (eq. 22), the braking forces to
-k M sdot0 (eq. 23), within each limb's polytope (eq. 24-27), and returns the per-limb
shares g_c = -f_g,c / M (eq. 29) and sdot0_c = -f_a,c / (k M) (eq. 30), which sum to g and
sdot0.

Two exact forms of eq. 22-27 are offered, both built once on ``MathematicalProgram`` and
updated in place: :meth:`ForceDistributionQP.solve_hrep` over the facets G_c f <= h_c (the
planning loop's; :mod:`fallctl.maths.fdqp.hrep` shows the equivalence) and
:meth:`ForceDistributionQP.solve` over the vertices, as the paper writes it
(:mod:`fallctl.maths.fdqp.vertex_form`). The default solver has two stages: an LP for the
largest k, then the balance QP at k >= (1 - k_slack) k_lp, both by DAQP (dense dual active
set, the LP by proximal iterations) with Drake's Clp and Clarabel as the fallbacks and the
options (``FdqpConfig.lp_solver``, ``qp_solver``). OSQP is not offered: it was measured
failing on this problem.

A solve raises only on invalid input; an infeasible or failed problem gives a result with
``success=False``, ``status`` and ``reason`` (see :mod:`fallctl.maths.fdqp.result`).

**A velocity along a wall is not braked (k = 0) below unit friction.** Eq. 23 wants the
braking forces' sum along -sdot0, and eq. 24 keeps each braking share inside its own
(scaled) friction pyramid. For a CoM moving along the wall, the sum has no component
normal to the floor or the wall: a floor share (f_x, f_y, f_z) and a wall share
(-n, f_y', f_z') must cancel in x and z, so n = f_x <= mu f_z and f_z = -f_z' <= mu n,
hence f_z <= mu^2 f_z: nothing unless mu^2 >= 1 (the wedge or ladder bound;
``tests/test_fdqp.py`` checks it at mu = 0.4 to 1.5 against an LP). A velocity mostly
along the wall is braked only as far as its normal and vertical parts allow. Measured on
the 16 falls of ``campaigns/wall_mc.yaml`` that end with a trunk strike (adaptive-mpc,
the robot mostly on one foot, sliding along the wall at 0.16-0.76 m/s at the first
plan): k = 0 at 61-85 % of the planning steps of the first 0.5 s after the impact in 10
of them. At one such state
(sample s0038, 0.525 s, all four limbs' polytopes) the max-k LP gives 0 along -sdot0 =
-(0.13, 0.50, -0.11) m/s, 248 1/s along its x part alone and 824 1/s along its z part.
k = 0 is also frequent in falls that hold (7-77 % of those steps in 5 sampled ones), from
a small residual velocity along the wall: it is not what separates the failures.
``FdqpConfig.capacity = "joint"`` (each limb's total force in P_c) lifts the bound, as the
gravity load's normal force then carries friction; on those 16 falls it changed no
outcome.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping

import numpy as np
from pydrake.solvers import ClarabelSolver, ClpSolver, MathematicalProgram, SolverOptions

from fallctl.errors import (
    GravitySupportInfeasibleError,
    ScenarioError,
)
from fallctl.maths.dense_qp import DaqpWithFallback, ResultView
from fallctl.maths.fdqp.assembly import assemble
from fallctl.maths.fdqp.config import FdqpConfig
from fallctl.maths.fdqp.hrep import HrepProgram
from fallctl.maths.fdqp.inputs import check_inputs, diagnose_gravity_support
from fallctl.maths.fdqp.moments import HARD, OFF, SOFT
from fallctl.maths.fdqp.result import FdqpInputs, ForceDistribution
from fallctl.maths.fdqp.vertex_form import VertexProgram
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
_INFEASIBLE = ("kInfeasibleConstraints", "kInfeasibleOrUnbounded")
# DAQP solves the max-k LP by proximal-point iterations, min c x + eps/2 |x - x_j|^2 until
# x_j stops moving. On the 15 recorded planning states of the paper's wall fall 1e-2 and
# 1e-4 both gave Clp's k_lp (to the printed 1e-4, rows met to 2e-12), 1e-2 in fewer
# iterations (12-84 against 14-111).
LP_EPS_PROX = 1e-2


class ForceDistributionQP:
    """The FDQP of Samy et al. 2017 (eq. 22-30), built once and updated in place.

    Parameters
    ----------
    config : FdqpConfig
        Weights, caps, solver option and tolerances.

    Notes
    -----
    Each form keeps an LP and a QP per set of contacting limbs (at most 15), built on the
    set's first solve and rebuilt only when a limb has more vertices (facets) than its
    slots (``n_builds`` counts the builds). On the 16 recorded planning states of the wall
    fall, whose limb sets alternate, rebuilding on every change of set was 30 builds in
    160 steps.
    ``program`` is the last solved form's QP, ``lp_program`` its max-k LP.
    """

    def __init__(self, config: FdqpConfig | None = None):
        self.config = config or FdqpConfig()
        # (form, moments, limbs) -> (limbs, caps, lp, qp, pairs): one pair of programs per
        # set of limbs, kept, so that a hand lifting off and landing again does not rebuild.
        self._forms: dict[tuple, tuple] = {}
        self._last: tuple = ()
        self.n_builds = 0
        self._clarabel, self._clp = ClarabelSolver(), ClpSolver()
        self.n_solver_fallbacks = 0  # solves DAQP missed, redone by Clp (LP) or Clarabel (QP)
        self._options = SolverOptions()
        self._options_loose = SolverOptions()
        for name in ("tol_gap_abs", "tol_gap_rel", "tol_feas"):
            self._options.SetOption(ClarabelSolver.id(), name, self.config.clarabel_tol)
            self._options_loose.SetOption(ClarabelSolver.id(), name, 1e-6)

    @property
    def program(self) -> MathematicalProgram | None:
        """The last solved form's QP (None before the first solve)."""
        return self._forms[self._last][3].prog if self._last else None

    @property
    def lp_program(self) -> MathematicalProgram | None:
        """The last solved form's max-k LP (None before the first solve)."""
        return self._forms[self._last][2].prog if self._last else None

    @property
    def capacity(self) -> dict[str, int]:
        """Slots allocated per limb in the last solved form."""
        if not self._last:
            return {}
        limbs, caps = self._forms[self._last][:2]
        return dict(zip(limbs, caps, strict=True))

    def solve(
        self,
        vertices: Mapping[str, np.ndarray],
        M: float,
        sdot0,
        g=GRAVITY_W,
        *,
        contact_points: Mapping[str, np.ndarray] | None = None,
        com=None,
        L0=None,
    ) -> ForceDistribution:
        """Distribute gravity and impact momentum over vertex weights (eq. 22-30, paper form).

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
        contact_points : mapping of str to (3,) arrays, optional
            [m] Each contacting limb's contact point p_c (world frame). Given, with ``com``
            s [m] and ``L0`` [kg m^2/s], the moments about the CoM enter (eq. 22'-23',
            `fallctl.maths.fdqp.moments`): hard if feasible, else weighted.

        Returns
        -------
        ForceDistribution
            ``success=False`` with ``status`` and ``reason`` when infeasible or failed.

        Raises
        ------
        ModelError, NonFiniteInputError, EmptyPolytopeError
            On invalid input (unknown limb, bad mass, shapes, NaN).
        """
        if self.config.capacity == "joint":
            raise ScenarioError(
                "FdqpConfig.capacity = 'joint' needs the H-form (planner.fdqp_form: hrep): "
                "the vertex form splits each polytope's weights as eq. 24 does"
            )
        inputs = check_inputs(vertices, M, sdot0, g, "vertex", (contact_points, com, L0))
        return self._solve(inputs)

    def solve_hrep(
        self,
        halfspaces: Mapping[str, tuple],
        M: float,
        sdot0,
        g=GRAVITY_W,
        *,
        contact_points: Mapping[str, np.ndarray] | None = None,
        com=None,
        L0=None,
    ) -> ForceDistribution:
        """Distribute gravity and impact momentum over the limbs' facets (eq. 22-30, H-form).

        Parameters
        ----------
        halfspaces : mapping of str to (G_c, h_c)
            Per contacting limb, (m_c, 3) unit facet normals [-] and (m_c,) offsets [N] of
            P_c = {f : G_c f <= h_c} (eq. 13), bounded, with the origin inside.
        M, sdot0, g, contact_points, com, L0
            As in :meth:`solve`.

        Returns
        -------
        ForceDistribution
            As :meth:`solve`; ``alpha_g``/``alpha_a`` are (0,) arrays, ``lambda_c``/``mu_c`` hold
            the fractions of each polytope used.

        Raises
        ------
        ModelError, NonFiniteInputError, EmptyPolytopeError
            On invalid input.
        """
        inputs = check_inputs(halfspaces, M, sdot0, g, "hrep", (contact_points, com, L0))
        return self._solve(inputs)

    def _solve(self, inputs: FdqpInputs) -> ForceDistribution:
        """The two stages (or the one-stage QP), the fallback, verification, assembly."""
        cfg = self.config
        if not inputs.limbs:
            return self._failure(inputs, None, None, "FDQP", time.perf_counter())
        lp, qp, pairs = self._programs(inputs)
        speed = float(np.linalg.norm(inputs.sdot0))
        s_g = inputs.M * max(float(np.linalg.norm(inputs.g)), 1e-3)
        s_a = cfg.k_ref * inputs.M * max(speed, cfg.min_speed)
        t0 = time.perf_counter()
        mode = OFF if inputs.moments is None else HARD
        x_lp, k_lp, res_lp = None, math.nan, None
        if cfg.solver == "two_stage":
            res_lp, mode = self._max_k(lp, inputs, s_g, s_a, mode)
            if not res_lp.is_success():
                return self._failure(inputs, lp, res_lp, f"max-k LP ({cfg.lp_solver})", t0)
            x_lp = res_lp.GetSolution(lp.x)
            k_lp = float(x_lp[lp.k_index])
        k_lb = 0.0 if x_lp is None else (1.0 - cfg.k_slack) * k_lp
        res = self._balance(qp, inputs, (s_g, s_a, k_lb), pairs, mode == HARD)
        if not res.is_success() and mode == HARD and x_lp is None:
            # One-stage solver: no LP told whether eq. 22'-23' are feasible; weigh them.
            mode = SOFT
            res = self._balance(qp, inputs, (s_g, s_a, k_lb), pairs, False)
        status, program, x = res.get_solution_result().name, qp, None
        if res.is_success():
            x = res.GetSolution(qp.x)
        elif x_lp is not None:
            # Below ~2 cm/s the balance QP is badly scaled (k near k_max, tiny momentum) and
            # Clarabel can fail at both tolerances; the max-k LP's solution satisfies
            # eq. 22-27 (only the balance of eq. 28 is lost), so it is used instead.
            x, status, program, res = x_lp, "lp_fallback", lp, res_lp
        else:
            return self._failure(inputs, qp, res, f"FDQP ({cfg.qp_solver})", t0)
        solve_time = time.perf_counter() - t0
        parts = program.unpack(x, inputs, s_g, s_a)
        k = float(x[program.k_index])
        return assemble(inputs, cfg, parts, (k, k_lp, mode), status, solve_time)

    def _max_k(self, lp, inputs, s_g, s_a, mode):
        """Stage one: the max-k LP, with eq. 22'-23' hard, or weighed when that is infeasible.

        Returns (the LP's result, the moment mode: OFF, HARD or SOFT).
        """
        lp.write(inputs, s_g, s_a, 0.0, self.config.k_max, hard=True)
        res = self._solve_lp(lp)
        if not res.is_success() and mode == HARD:
            # No share with zero moment about the CoM fits the polytopes (e.g. a CoM
            # outside the feet's support): the moments become a cost.
            mode = SOFT
            lp.write(inputs, s_g, s_a, 0.0, self.config.k_max, hard=False)
            res = self._solve_lp(lp)
        return res, mode

    def _solve_lp(self, lp):
        """The max-k LP as written, by DAQP's proximal iterations (Clp for a miss) or Clp."""
        if self.config.lp_solver != "daqp":
            return self._clp.Solve(lp.prog)
        return self._daqp(lp, self._clp, None, eps_prox=LP_EPS_PROX)

    def _daqp(self, program, fallback, fallback_options, **settings) -> ResultView:
        """A DAQP solve of ``program`` (its reader made once), its misses counted."""
        if program.daqp is None:  # once per program: its bindings read
            program.daqp = DaqpWithFallback(
                program.prog,
                fallback,
                fallback_options,
                write=program.write_program,
                **settings,
            )
        before = program.daqp.n_fallbacks
        res = ResultView(program.daqp.solve(matrices=program.matrices))
        self.n_solver_fallbacks += program.daqp.n_fallbacks - before
        return res

    def _balance(self, qp, inputs, scales, pairs, hard):
        """Stage two (eq. 28): the balance QP at k >= k_lb, retried at a looser tolerance."""
        s_g, s_a, k_lb = scales
        qp.write(inputs, s_g, s_a, k_lb, self.config.k_max, pairs, hard=hard)
        if self.config.qp_solver == "daqp":
            res = self._daqp(qp, self._clarabel, self._options)
            if res.is_success() or res.infeasible:
                return res
        else:
            res = self._clarabel.Solve(qp.prog, None, self._options)
        if not res.is_success():
            # Clarabel can run out of iterations (or progress) on degenerate re-plans of the
            # wall fall (k = 0 steps); a looser tolerance solves most of them.
            res = self._clarabel.Solve(qp.prog, None, self._options_loose)
        return res

    def _programs(self, inputs: FdqpInputs):
        """(lp, qp, pairs) of the input's form and limbs, built once, rebuilt when a size grows."""
        cfg, form = self.config, inputs.form
        sizes = (
            [len(v) for v in inputs.vertices] if form == "vertex" else [len(h) for h in inputs.h_c]
        )
        key = (form, inputs.moments is not None, inputs.limbs)
        limbs, caps, lp, qp, pairs = self._forms.get(key, ((), (), None, None, None))
        if lp is None or any(n > c for n, c in zip(sizes, caps, strict=True)):
            # Every padded slot costs solver time (~linear: 64 slots/limb is 2x slower than
            # 24), so a limb gets 25 % headroom over its size, not a power of two.
            old = dict(zip(limbs, caps, strict=True))
            caps = tuple(
                max(cfg.min_capacity, old.get(c, 0) if n <= old.get(c, 0) else -(-5 * n // 4))
                for c, n in zip(inputs.limbs, sizes, strict=True)
            )
            pairs = tuple(
                tuple(inputs.limbs.index(c) for c in pair)
                if set(pair) <= set(inputs.limbs)
                else None
                for pair in (cfg.gravity_pair, cfg.momentum_pair)
            )
            weights = (
                cfg.w_alpha,
                cfg.w_gravity_balance,
                cfg.w_momentum_balance,
                cfg.w_k / cfg.k_ref,
            )
            hrep_weights = (*weights, cfg.w_force)
            moments, w_m = key[1], cfg.w_moment
            if form == "vertex":
                lp = VertexProgram(caps, None, moments)
                qp = VertexProgram(caps, weights, moments, w_m)
            else:
                joint = cfg.capacity == "joint"
                lp, qp = (
                    HrepProgram(caps, None, (None, None), moments, joint=joint),
                    HrepProgram(caps, hrep_weights, pairs, moments, w_m, joint=joint),
                )
            self._forms[key] = (inputs.limbs, caps, lp, qp, pairs)
            self.n_builds += 1
        self._last = key
        return lp, qp, pairs

    def _failure(self, inputs, program, res, what, t0) -> ForceDistribution:
        """A failed result; for an infeasible status, the least-squares diagnosis of eq. 22."""
        status = res.get_solution_result().name if res is not None else "no_limb"
        reason, diagnosis = f"{what} failed: status {status}", None
        if status in _INFEASIBLE or res is None:
            diagnosis = diagnose_gravity_support(inputs, program and program.prog, res)
            if diagnosis is not None:
                reason, status = str(diagnosis), "infeasible_gravity"
            else:
                reason = f"{what}: solver reported infeasible but eq. 22 is feasible"
        return ForceDistribution(
            limbs=inputs.limbs,
            success=False,
            status=status,
            reason=reason,
            form=inputs.form,
            solver=self.config.solver,
            solve_time=time.perf_counter() - t0,
            diagnosis=diagnosis,
            program=program.prog if program is not None else None,
            result=res,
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
    SolverError
        The LP failed otherwise.
    """
    inputs = check_inputs(vertices, M, sdot0, g, "vertex")
    lp = VertexProgram(tuple(len(v) for v in inputs.vertices), None)
    s_a = (
        FdqpConfig.k_ref * inputs.M * max(float(np.linalg.norm(inputs.sdot0)), FdqpConfig.min_speed)
    )
    s_g = inputs.M * max(float(np.linalg.norm(inputs.g)), 1e-3)
    moving = bool(np.any(inputs.sdot0))
    # At sdot0 = 0, k leaves eq. 23 and is unbounded: solve for eq. 22 only (k = 0).
    lp.write(inputs, s_g, s_a, 0.0, k_max if moving else 0.0)
    res = ClpSolver().Solve(lp.prog)
    if not res.is_success():
        ForceDistributionQP()._failure(inputs, lp, res, "max-k LP (Clp)", 0.0).raise_for_failure()
    return float(res.GetSolution(lp.x)[lp.k_index]) if moving else k_max
