"""The FDQP's result (eq. 29-30) and its verification against eq. 22-27.

A solve never raises on an infeasible or failed problem: it returns a
:class:`ForceDistribution` with ``success=False``, a ``status`` and a ``reason`` (as the LMPC
and the whole-body QP do), and :meth:`ForceDistribution.raise_for_failure` turns it into the
typed error when a caller wants one. :func:`verify_distribution` is the one check of a
solution, for both forms of the problem.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fallctl.errors import GravitySupportInfeasibleError, SolverError
from fallctl.maths.fdqp.moments import HARD, OFF, MomentInputs, moment_residuals

__all__ = ["FdqpInputs", "ForceDistribution", "verify_distribution"]


@dataclass(frozen=True)
class FdqpInputs:
    """Validated inputs of one FDQP solve, in `LIMBS` order.

    Attributes
    ----------
    limbs : tuple of str
        Contacting limbs.
    M : float
        [kg] Total mass.
    sdot0, g : (3,) arrays
        [m/s] CoM velocity at impact, [m/s^2] gravity.
    vertices : list of (n_c, 3) arrays or None
        [N] Polytope vertices (vertex form).
    G_c, h_c : list of (m_c, 3) and (m_c,) arrays or None
        [-], [N] Polytope facets G_c f <= h_c (H-form, eq. 13).
    form : {"hrep", "vertex"}
        Which form the data are for.
    moments : MomentInputs or None
        Lever arms and L^0 of eq. 22'-23' (`fallctl.maths.fdqp.moments`); None: Newton's
        equation only, as the paper.
    """

    limbs: tuple[str, ...]
    M: float
    sdot0: np.ndarray
    g: np.ndarray
    vertices: list | None = None
    G_c: list | None = None
    h_c: list | None = None
    form: str = "hrep"
    moments: MomentInputs | None = None


@dataclass(frozen=True)
class ForceDistribution:
    """Result of the FDQP (eq. 29-30), per limb, keyed by limb name.

    Attributes
    ----------
    limbs : tuple of str
        Contacting limbs, in `LIMBS` order.
    success : bool
        False if a solver failed or eq. 22-27 do not hold: the shares are then empty and a
        caller keeps its previous plan.
    status : str
        The last solver status (``"lp_fallback"`` when the LP's solution was used,
        ``"infeasible_gravity"`` when eq. 22 has no solution).
    reason : str
        Empty on success, else what failed, naming the equation and the residual [N].
    form : {"hrep", "vertex"}
        Which form of eq. 22-27 was solved (see `fallctl.maths.fdqp.hrep`).
    k : float
        [1/s] Gain of eq. 19/23 (1/k is the average impact time).
    k_lp : float
        [1/s] Largest feasible k (the LP of stage one; nan for the one-stage solver).
    g_c : dict of (3,) arrays
        [m/s^2] Gravity shares, eq. 29; they sum to g.
    sdot0_c : dict of (3,) arrays
        [m/s] Initial-velocity shares, eq. 30; they sum to sdot0.
    f_g, f_a : dict of (3,) arrays
        [N] World-frame forces on the robot -M g_c and -k M sdot0_c.
    lambda_c, mu_c : dict of float
        [-] Fractions of the limb polytope P_c used by gravity (f_g,c in lambda_c P_c) and
        braking (f_a,c in mu_c P_c), lambda_c + mu_c <= 1; in the vertex form the sums
        of alpha^g_c,i and alpha^a_c,i.
    alpha_g, alpha_a : dict of (n_c,) arrays
        Vertex weights of eq. 22/23 (vertex form; (0,) arrays from the H-form).
    degenerate : bool
        True if k < k_zero (k is then 0, f_a is 0 and, eq. 30 being undefined, sdot0 is
        split evenly: sdot0_c = sdot0 / n_limbs) or |sdot0| < min_speed (k is then only its
        cap k_max). ``degenerate_reason`` says which: "k_zero", "low_speed", both joined by
        "+", or "".
    k_capped : bool
        True if k reached k_max.
    solver : str
        Solver option used (`FdqpConfig.solver`).
    solve_time : float
        [s] Wall time of the coefficient updates and solves.
    diagnosis : GravitySupportInfeasibleError or None
        When eq. 22 is infeasible: the least-squares closest gravity support.
    moments : {"off", "hard", "soft"}
        How eq. 22'-23' (the moments about the CoM, `fallctl.maths.fdqp.moments`) were
        imposed: not at all (the paper), as constraints, or as the weighted cost
        w_moment |e|^2 because the constraints were infeasible.
    moment_residual_g, moment_residual_a : (3,) arrays
        [N m] sum_c r_c x f_g,c and sum_c r_c x f_a,c + k L^0 from the returned forces (0
        in hard mode to the tolerances; nan with moments off).
    """

    limbs: tuple[str, ...]
    success: bool
    status: str
    reason: str = ""
    form: str = "hrep"
    k: float = float("nan")
    k_lp: float = float("nan")
    g_c: dict = field(default_factory=dict)
    sdot0_c: dict = field(default_factory=dict)
    f_g: dict = field(default_factory=dict)
    f_a: dict = field(default_factory=dict)
    lambda_c: dict = field(default_factory=dict)
    mu_c: dict = field(default_factory=dict)
    alpha_g: dict = field(default_factory=dict)
    alpha_a: dict = field(default_factory=dict)
    degenerate: bool = False
    degenerate_reason: str = ""
    k_capped: bool = False
    solver: str = ""
    solve_time: float = 0.0
    diagnosis: GravitySupportInfeasibleError | None = None
    program: object = None
    result: object = None
    moments: str = OFF
    moment_residual_g: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    moment_residual_a: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))

    def raise_for_failure(self) -> ForceDistribution:
        """Return self on success, else raise the typed error.

        Raises
        ------
        GravitySupportInfeasibleError
            Eq. 22 is infeasible.
        SolverError
            A solver failed, or its answer violates eq. 22-27 beyond the tolerances.
        """
        if self.success:
            return self
        if self.diagnosis is not None:
            raise self.diagnosis
        raise SolverError(self.reason, self.program, self.result)


def verify_distribution(dist: ForceDistribution, inputs: FdqpInputs, cfg) -> str:
    """Check eq. 22-27 on a solved distribution; return "" or what fails.

    Eq. 22/23 on the sums of ``f_g`` and ``f_a`` (tolerance ``cfg.eq_tol`` relative to
    max(M |g|, k M |sdot0|)); eq. 24-27 on lambda_c, mu_c and k (``cfg.alpha_tol``); the
    membership f_g,c in lambda_c P_c, f_a,c in mu_c P_c on the facets (H-form:
    G_c f <= lambda h_c + tol) or on the weights (vertex form: f = sum_i alpha_i v_c,i with
    alpha >= 0); in hard moment mode, eq. 22'-23' at the eq. 22/23 tolerance times ell [m].
    """
    M, g, sdot0, k = inputs.M, inputs.g, inputs.sdot0, dist.k
    r22 = sum(dist.f_g.values(), np.zeros(3)) + M * g
    r23 = sum(dist.f_a.values(), np.zeros(3)) + k * M * sdot0
    tol = cfg.eq_tol * max(M * np.linalg.norm(g), k * M * np.linalg.norm(sdot0), M * 1e-3)
    errors = [
        f"eq. {eq} residual {_fmt(r)} N exceeds {tol:.3g} N"
        for eq, r in ((22, r22), (23, r23))
        if np.max(np.abs(r)) > tol
    ]
    for j, c in enumerate(inputs.limbs):
        if cfg.capacity == "joint":
            errors += _joint_membership_errors(dist, inputs, j, c, cfg)
            continue
        lam, mu = dist.lambda_c[c], dist.mu_c[c]
        if lam + mu > 1.0 + cfg.alpha_tol:
            errors.append(f"limb '{c}': eq. 24 lambda + mu = {lam + mu:.9g} > 1")
        if min(lam, mu) < -cfg.alpha_tol:
            errors.append(f"limb '{c}': eq. 25-26 lambda or mu = {min(lam, mu):.3g} < 0")
        errors += _membership_errors(dist, inputs, j, c, cfg)
    if dist.moments == HARD:
        errors += _moment_errors(dist, inputs, tol)
    if not -cfg.alpha_tol <= k <= cfg.k_max * (1 + cfg.alpha_tol):
        errors.append(f"eq. 27 k = {k:.6g} 1/s outside [0, k_max = {cfg.k_max:.6g}]")
    return "; ".join(errors)


def _moment_errors(dist, inputs, tol) -> list[str]:
    """Eq. 22'-23' on the forces (hard mode), at tol [N] times the lever scale ell [m]."""
    res_g, res_a = moment_residuals(inputs.moments, inputs.limbs, dist.f_g, dist.f_a, dist.k)
    tol_m = tol * inputs.moments.ell
    return [
        f"eq. {eq} (moments about the CoM) residual {_fmt(r)} N m exceeds {tol_m:.3g} N m"
        for eq, r in (("22'", res_g), ("23'", res_a))
        if np.max(np.abs(r)) > tol_m
    ]


def _membership_errors(dist, inputs, j, c, cfg) -> list[str]:
    """f_g,c in lambda_c P_c and f_a,c in mu_c P_c, checked on the limb's own data."""
    if inputs.form == "vertex":
        V, a_g, a_a = inputs.vertices[j], dist.alpha_g[c], dist.alpha_a[c]
        out = []
        if min(a_g.min(), a_a.min()) < -cfg.alpha_tol:
            out.append(f"limb '{c}': eq. 25-26 alpha = {min(a_g.min(), a_a.min()):.3g} < 0")
        scale = cfg.eq_tol * max(1.0, float(np.abs(V).max()))
        for name, f, a in (("f_g", dist.f_g[c], a_g), ("f_a", dist.f_a[c], a_a)):
            if np.max(np.abs(V.T @ a - f)) > scale:
                out.append(f"limb '{c}': {name} is not sum_i alpha_i v_i")
        return out
    G, h = inputs.G_c[j], inputs.h_c[j]
    tol = cfg.alpha_tol * max(1.0, float(np.abs(h).max()))
    out = []
    for name, f, share in (
        ("f_g", dist.f_g[c], dist.lambda_c[c]),
        ("f_a", dist.f_a[c], dist.mu_c[c]),
    ):
        excess = float(np.max(G @ f - share * h))
        if excess > tol:
            out.append(f"limb '{c}': {name} outside its share of P_c by {excess:.3g} N")
    return out


def _joint_membership_errors(dist, inputs, j, c, cfg) -> list[str]:
    """The limb's total force f_g,c + f_a,c in P_c (``FdqpConfig.capacity = 'joint'``)."""
    G, h = inputs.G_c[j], inputs.h_c[j]
    tol = cfg.alpha_tol * max(1.0, float(np.abs(h).max()))
    excess = float(np.max(G @ (dist.f_g[c] + dist.f_a[c]) - h))
    return [f"limb '{c}': f_g + f_a outside P_c by {excess:.3g} N"] if excess > tol else []


def _fmt(v) -> str:
    return "(" + ", ".join(f"{x + 0.0:.4g}" for x in np.asarray(v, float).ravel()) + ")"
