r"""The gain-adaptive whole-body QP (Samy et al. 2017, eq. 1; Samy, Bouyarmane, Kheddar 2017).

Eq. 1 over (qddot, lambda, K, B), with the joint torques tau written out:

.. math::

    \min\; & \sum_k w_k \|E_k\|^2 + w_\lambda \|\lambda\|^2 + w_G (\|k\|^2 + \|b\|^2) \\
    \text{s.t.}\; & H \ddot q + c - (J^T G) \lambda = S^T \tau
        \quad \text{(floating-base rows: no torque)} \\
    & \tau_S = K e_S - B \dot q_S \quad \text{(compliant rows, adaptive mode)} \\
    & \underline\tau \le \tau \le \bar\tau, \quad
      \underline{\ddot q} \le \ddot q_j \le \bar{\ddot q}, \quad
      \lambda \ge 0, \quad 0 \le k, b \le 1

Eq. 1 writes the compliant rows H_S qddot + c_S - (J^T G)_S lambda = K e_S - B edot_S and
bounds K e_S - B edot_S by the torque limits; with tau explicit those are the dynamics
rows, the coupling rows and tau's bounds. Sign: with e = q_ref - q, the PD law that
B >= 0 makes dissipative is tau = K e - B qdot (the paper's edot read as the joint
velocity; q_ref is constant, qdot_ref = 0).

**Elimination of qddot.** H is invertible, so the dynamics rows give
qddot = H^-1 ((J^T G) lambda + S^T tau - c), an affine function of the other variables;
every task on qddot becomes a quadratic in x = [lambda, tau, k, b]. The program keeps
only the coupling rows, the joint-acceleration rows and bounds: with the 40 dynamics rows
as equalities OSQP needed thousands of iterations (5-20 ms) after the impact.

**Scaling.** Variables are O(1) in their effect on the tasks: lambda = lambda_s lambda~
(lambda_s = 10 N), tau = tau_s tau~ with tau_s = H_jj 100 rad/s^2 (a unit of torque
accelerates its joint by 100 rad/s^2; scaling by tau_max instead gave 2000 rad/s^2 per
unit at the ankle roll and a cost Hessian of condition 2e9), and the gains are scaled by
the current errors, K = tau_max / max(|e|, e_min) k and B = tau_max / max(|qdot|, v_min) b,
so that k = 1 (b = 1) is the stiffness (damping) that alone produces the full torque and
tau_S / tau_max = alpha k - beta b has coefficients in [-1, 1]. Raw gains made OSQP take
~1300 iterations (DRAKE_NOTES); gains scaled by their maxima K_max, B_max still left
coefficients up to 5 qdot (25 after the impact) and 20-100 ms solves.

**No equality rows.** In adaptive mode tau_S is substituted by the PD law, so the program
has only inequalities (torque bounds as rows in the gains, joint-acceleration rows, box
bounds); with tau_S and the PD law as 26 equality rows OSQP was 5x slower.

**Sticking contacts** (J_p qddot + Jdot_p qdot = 0 at every touching point p) enter as a
high-weight task w_contact |J_p qddot + Jdot_p qdot + k_v J_p qdot|^2, not as equality
rows: the four corner rows of a foot are mutually inconsistent as soon as the foot rotates
(a rigid body's corner accelerations carry omega x (omega x r), whose symmetric part no
qddot cancels), and a tipping foot or a sliding hand made the hard rows infeasible
(Clarabel: kInfeasibleConstraints; OSQP: iteration limit) in 30 % of the wall-fall ticks.
k_v [1/s] damps the residual contact velocity.

*Standard* mode is the same program with k = b = 0 and the coupling rows released: every
joint is torque controlled. The program is built once; each tick updates its matrices in
place (no symbolic expressions) and warm-starts from the previous solution.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.solvers import MathematicalProgram, OsqpSolver, SolverOptions
from scipy.linalg import lapack

from fallctl.errors import NonFiniteInputError

_INF = np.inf
LAMBDA_SCALE = 10.0  # [N] per unit of the scaled generator weights
TAU_ACCEL_SCALE = 100.0  # [rad/s^2]: a unit of scaled torque accelerates its joint this much


@dataclass(frozen=True)
class WbqpConfig:
    """Weights, task gains, bounds and solver settings of the whole-body QP.

    Task residuals are accelerations: the CoM task's in [m/s^2], the posture task's in
    [rad/s^2], the contact task's in [m/s^2]; ``w_lambda`` is per [N^2]; ``w_gain`` per
    unit of the scaled gains (fractions of K_max, B_max); ``w_qddot`` regularises all
    accelerations [(rad/s^2)^-2]. ``com_kp`` [1/s^2], ``com_kd`` [1/s], ``posture_kp``
    [1/s^2] and ``posture_kd`` [1/s] turn position/velocity errors into desired
    accelerations; ``contact_damping`` [1/s] is k_v. ``stiffness_max_over_tau`` [1/rad] and
    ``damping_max_over_tau`` [s/rad] set K_max = tau_max * stiffness_max_over_tau and
    B_max = tau_max * damping_max_over_tau, B_max also capped at ``servo_damping_cap``
    H_ii / ``servo_dt`` so that the explicit 1 ms servo stays stable. The QP bounds
    K e - B qdot at its 5 ms tick, but the servo applies the law at 1 ms while qdot
    changes: with B_max = 5 tau_max s/rad the commanded torque of the wrists overshot
    their limits 3-17 times between ticks; 1 s/rad (the damping that saturates at
    1 rad/s) kept every wall fall within 1.6 times (scenarios/, 3 s runs); ``qddot_max``
    [rad/s^2] bounds joint accelerations, ``force_max`` [N] each generator weight.
    ``eps_abs``, ``eps_rel``: OSQP tolerances (scaled units). Replaying the 400 ticks of a
    wall fall, 1e-3 left the objective within 1e-5 (median) and 1e-3 (worst) of
    Clarabel's and halved the time of 1e-4 / 1e-5 (adaptive ticks 1.4 vs 2.7 ms median);
    the solution is not unique along the internal-force directions, so the variables
    themselves may differ more. OSQP options: no polishing (it prints on every solve with
    no active row), ``adaptive_rho_interval`` 25 (deterministic, DRAKE_NOTES).
    """

    w_com: float = 10.0
    w_posture: float = 0.1
    w_gain: float = 1.0
    w_lambda: float = 1e-3
    w_qddot: float = 1e-3
    w_tau: float = 1e-6
    w_contact: float = 100.0
    contact_damping: float = 20.0
    com_kp: float = 100.0
    com_kd: float = 20.0
    posture_kp: float = 25.0
    posture_kd: float = 10.0
    stiffness_max_over_tau: float = 50.0
    damping_max_over_tau: float = 1.0
    servo_damping_cap: float = 0.9
    servo_dt: float = 0.001
    qddot_max: float = 500.0
    force_max: float = 5000.0
    eps_abs: float = 1e-3
    eps_rel: float = 1e-3
    max_iter: int = 4000


@dataclass
class ContactPoint:
    """A sticking contact point.

    Its translational Jacobian ``J`` (3, nv) [m], bias acceleration ``Jdot_v`` (3,)
    [m/s^2], contact-to-world rotation ``E`` (z = normal toward the robot), friction
    coefficient ``mu`` and velocity ``velocity`` = J v (3,) [m/s]; ``limb`` names its owner.
    """

    limb: str
    J: np.ndarray
    Jdot_v: np.ndarray
    E: np.ndarray
    mu: float
    velocity: np.ndarray


@dataclass
class Tasks:
    """The tasks of one tick.

    ``com``: (s_ref [m], sdot_ref [m/s], sddot_ref [m/s^2]) or None; ``q_ref`` [rad]: the
    posture reference over the joints or None; weights and posture gains [1/s^2], [1/s]
    override the config's.
    """

    com: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    q_ref: np.ndarray | None = None
    w_com: float | None = None
    w_posture: float | None = None
    w_gain: float | None = None
    posture_kp: float | None = None
    posture_kd: float | None = None
    w_qddot: float | None = None


@dataclass
class WbqpResult:
    """A solve: qddot, contact forces [N] per point (world), torques [N m], gains.

    K [N m/rad] and B [N m s/rad] are over the joints (zero off S); ``lam`` [N] are the
    generator weights; ``contact_residual`` [m/s^2] is the largest |J_p qddot + Jdot_p v|.
    """

    success: bool
    status: str
    qddot: np.ndarray
    forces: list[np.ndarray]
    tau: np.ndarray
    K: np.ndarray
    B: np.ndarray
    lam: np.ndarray
    solve_time_s: float
    adaptive: bool
    contact_residual: float = 0.0
    x: np.ndarray = field(repr=False, default=None)


def pyramid_generators(E: np.ndarray, mu: float) -> np.ndarray:
    """Unit edges (3, 4) of the linearised friction pyramid of eq. 12, world frame.

    The pyramid |f_x| <= mu f_z, |f_y| <= mu f_z (contact frame) has edges
    (+-mu, +-mu, 1); lambda >= 0 on them spans exactly the pyramid of eq. 12.
    """
    edges = np.array([[mu, mu, 1.0], [mu, -mu, 1.0], [-mu, -mu, 1.0], [-mu, mu, 1.0]]).T
    edges /= np.linalg.norm(edges, axis=0)
    return E @ edges


class _Program:
    """One MathematicalProgram of the whole-body QP, over x = [lambda~, tau~_free, k, b].

    ``free`` are the joints whose scaled torque is a variable; the others (the compliant
    joints in adaptive mode) get tau = tau_max (alpha k - beta b) from their gains.
    """

    def __init__(self, n_lam: int, free: np.ndarray, n_gain: int, n_joints: int, cfg):
        self.free = free
        self.nx = nx = n_lam + len(free) + 2 * n_gain
        self.i_lam = np.arange(n_lam)
        self.i_tau = n_lam + np.arange(len(free))
        self.i_k = n_lam + len(free) + np.arange(n_gain)
        self.i_b = n_lam + len(free) + n_gain + np.arange(n_gain)
        prog = self.prog = MathematicalProgram()
        x = self.x = prog.NewContinuousVariables(nx, "x")
        self.accel = prog.AddLinearConstraint(
            np.zeros((n_joints, nx)), np.full(n_joints, -_INF), np.full(n_joints, _INF), x
        )
        self.torque = None
        if n_gain:
            gains = np.concatenate([x[self.i_k], x[self.i_b]])
            self.torque = prog.AddLinearConstraint(
                np.zeros((n_gain, 2 * n_gain)), -np.ones(n_gain), np.ones(n_gain), gains
            )
        self.lb = np.zeros(nx)
        self.ub = np.zeros(nx)
        self.box = prog.AddBoundingBoxConstraint(self.lb, self.ub, x)
        self.cost = prog.AddQuadraticCost(np.eye(nx), np.zeros(nx), x, is_convex=True)
        self.x_prev = np.zeros(nx)


class WholeBodyQP:
    """The programs of eq. 1, built once for a robot and updated in place every tick.

    Two programs share the formulation: *adaptive* (the compliant joints' torques are
    tau_S = K e_S - B qdot_S with K, B variables) and *standard* (every joint torque
    controlled, K = B = 0). In the adaptive one tau_S is substituted, so that no equality
    row is left: OSQP converges far faster with only inequalities.

    Parameters
    ----------
    nv : int
        Number of generalised velocities (6 floating-base + joints).
    joint_v_index : array_like
        (n,) velocity index of each joint (table order).
    tau_max : array_like
        (n,) torque limits [N m].
    compliant : array_like of bool
        (n,) the joints S whose gains are variables.
    H_diag : array_like
        (n,) joint diagonal of the mass matrix [kg m^2] for the servo-damping cap.
    max_points : int
        Capacity of contact points (unused points get lambda = 0).
    config : WbqpConfig
    """

    def __init__(
        self,
        nv,
        joint_v_index,
        tau_max,
        compliant,
        H_diag,
        max_points: int,
        config: WbqpConfig | None = None,
    ):
        self.config = cfg = config or WbqpConfig()
        self.nv = nv
        self.jv = np.asarray(joint_v_index)
        self.n = n = len(self.jv)
        self.tau_max = np.asarray(tau_max, float)
        mask = np.asarray(compliant, bool)
        self.S = np.flatnonzero(mask)
        self.NS = np.flatnonzero(~mask)
        self.nS = nS = len(self.S)
        self.P = P = max_points
        self.K_max = self.tau_max[self.S] * cfg.stiffness_max_over_tau
        self.B_max = np.minimum(
            self.tau_max[self.S] * cfg.damping_max_over_tau,
            cfg.servo_damping_cap * np.asarray(H_diag)[self.S] / cfg.servo_dt,
        )
        # The errors at which K_max and B_max saturate the torque: the gains' scale floors.
        self.e_min = self.tau_max[self.S] / self.K_max
        self.v_min = self.tau_max[self.S] / self.B_max
        self.programs = {
            False: _Program(4 * P, np.arange(n), 0, n, cfg),
            True: _Program(4 * P, self.NS, nS, n, cfg),
        }
        self._generators = {}  # friction-pyramid edges per (surface rotation, mu)
        self._solver = OsqpSolver()
        self._options = SolverOptions()
        for key, value in (
            ("eps_abs", cfg.eps_abs),
            ("eps_rel", cfg.eps_rel),
            ("max_iter", cfg.max_iter),
            ("polishing", 0),
            ("adaptive_rho_interval", 25),
            ("verbose", 0),
        ):
            self._options.SetOption(self._solver.solver_id(), key, value)
        self.n_solves = 0

    def program(self, adaptive: bool) -> MathematicalProgram:
        """The MathematicalProgram of a mode (for inspection and other solvers)."""
        return self.programs[adaptive].prog

    def solve(
        self,
        H,
        c,
        q_joints,
        v_joints,
        points: list[ContactPoint],
        tasks: Tasks,
        *,
        adaptive: bool,
        q_gain_ref=None,
        com=None,
        qddot_bounds=None,
    ) -> WbqpResult:
        """Update the mode's program for this tick and solve it.

        ``H`` (nv, nv), ``c`` (nv,) from the plant; ``q_joints`` [rad], ``v_joints``
        [rad/s] over the joints; ``points`` the sticking contacts (at most ``max_points``);
        ``q_gain_ref`` [rad]: the reference of the PD law tau = K e - B qdot (the posture at
        impact); ``com``: (s, sdot, J_com, Jdot_v_com), needed by a CoM task;
        ``qddot_bounds``: optional (lower, upper) joint acceleration bounds [rad/s^2].
        """
        cfg = self.config
        if len(points) > self.P:
            raise ValueError(f"{len(points)} contact points exceed the capacity {self.P}")
        for name, arr in (("H", H), ("c", c), ("q", q_joints), ("v", v_joints)):
            if not np.all(np.isfinite(arr)):
                raise NonFiniteInputError(f"whole-body QP: non-finite {name}")
        nv, S = self.nv, self.S
        prog = self.programs[adaptive]
        v_joints = np.asarray(v_joints, float)

        # Joint torques tau = T x (n, nx); tau~ scaled by tau_s = H_jj TAU_ACCEL_SCALE.
        tau_s = np.minimum(np.diag(H)[self.jv] * TAU_ACCEL_SCALE, self.tau_max)
        T = np.zeros((self.n, prog.nx))
        T[prog.free, prog.i_tau] = tau_s[prog.free]
        if adaptive:
            # Gains scaled by this tick's errors (module docstring): K = sigma_K k,
            # B = sigma_B b, sigma_K = tau_max / max(|e|, e_min), so that
            # tau_S / tau_max = alpha k - beta b with alpha = e / e^, beta = qdot / v^.
            e = np.zeros(self.n) if q_gain_ref is None else np.asarray(q_gain_ref) - q_joints
            e_S, v_S = e[S], v_joints[S]
            e_hat = np.maximum(np.abs(e_S), self.e_min)
            v_hat = np.maximum(np.abs(v_S), self.v_min)
            sigma_K, sigma_B = self.tau_max[S] / e_hat, self.tau_max[S] / v_hat
            alpha, beta = e_S / e_hat, v_S / v_hat
            T[S, prog.i_k] = self.tau_max[S] * alpha
            T[S, prog.i_b] = -self.tau_max[S] * beta
            prog.torque.evaluator().UpdateCoefficients(
                np.hstack([np.diag(alpha), -np.diag(beta)]), -np.ones(self.nS), np.ones(self.nS)
            )

        # qddot = A x + a0: the dynamics rows H qdd + c = J^T G lambda + S^T tau, eliminated.
        B_in = np.zeros((nv, prog.nx))
        generators = []
        for i, p in enumerate(points):
            key = (p.E.tobytes(), p.mu)
            G = self._generators.get(key)
            if G is None:
                G = self._generators[key] = pyramid_generators(p.E, p.mu)
            generators.append(G)
            B_in[:, 4 * i : 4 * i + 4] = LAMBDA_SCALE * (p.J.T @ G)
        B_in[self.jv] += T
        L, info = lapack.dpotrf(H, lower=1)
        if info != 0:
            raise NonFiniteInputError(
                f"whole-body QP: the mass matrix is not positive definite "
                f"(LAPACK dpotrf info {info})"
            )
        Aa0 = lapack.dpotrs(L, np.column_stack([B_in, -np.asarray(c)]), lower=1)[0]
        A, a0 = Aa0[:, :-1], Aa0[:, -1]

        lo, hi = (-cfg.qddot_max, cfg.qddot_max) if qddot_bounds is None else qddot_bounds
        prog.accel.evaluator().UpdateCoefficients(A[self.jv], lo - a0[self.jv], hi - a0[self.jv])
        lb, ub = prog.lb, prog.ub
        lb[:] = 0.0
        ub[:] = 0.0
        ub[prog.i_lam[: 4 * len(points)]] = cfg.force_max / LAMBDA_SCALE
        bound = self.tau_max[prog.free] / tau_s[prog.free]
        lb[prog.i_tau], ub[prog.i_tau] = -bound, bound
        if adaptive:
            ub[prog.i_k] = self.K_max / sigma_K
            ub[prog.i_b] = self.B_max / sigma_B
        prog.box.evaluator().set_bounds(lb, ub)

        # Cost 0.5 x^T Q x + b^T x from acceleration tasks w_t |J_t qdd - r_t|^2.
        W = (cfg.w_qddot if tasks.w_qddot is None else tasks.w_qddot) * np.eye(nv)
        r = np.zeros(nv)  # sum_t w_t J_t^T r_t
        if tasks.com is not None:
            w = cfg.w_com if tasks.w_com is None else tasks.w_com
            s, sdot, J_com, Jd_com = com
            s_ref, sdot_ref, sddot_ref = tasks.com
            a_des = sddot_ref + cfg.com_kp * (s_ref - s) + cfg.com_kd * (sdot_ref - sdot) - Jd_com
            W += w * J_com.T @ J_com
            r += w * J_com.T @ a_des
        if tasks.q_ref is not None:
            w = cfg.w_posture if tasks.w_posture is None else tasks.w_posture
            kp = cfg.posture_kp if tasks.posture_kp is None else tasks.posture_kp
            kd = cfg.posture_kd if tasks.posture_kd is None else tasks.posture_kd
            a_post = kp * (tasks.q_ref - q_joints) - kd * v_joints
            W[self.jv, self.jv] += w
            r[self.jv] += w * a_post
        for p in points:
            r_p = -(np.asarray(p.Jdot_v).reshape(3) + cfg.contact_damping * p.velocity)
            W += cfg.w_contact * p.J.T @ p.J
            r += cfg.w_contact * p.J.T @ r_p
        Q = 2.0 * A.T @ (W @ A)
        b = 2.0 * (A.T @ (W @ a0 - r))
        # w_tau |tau / tau_max|^2: effort, and strict convexity in every direction.
        Tn = T / self.tau_max[:, None]
        Q += 2 * cfg.w_tau * Tn.T @ Tn
        if adaptive:
            w_gain = cfg.w_gain if tasks.w_gain is None else tasks.w_gain
            # w_G (|K / K_max|^2 + |B / B_max|^2): the paper's gain term, in units of the maxima.
            gk = np.concatenate([prog.i_k, prog.i_b])
            Q[gk, gk] += (
                2 * w_gain * np.concatenate([sigma_K / self.K_max, sigma_B / self.B_max]) ** 2
            )
        Q[prog.i_lam, prog.i_lam] += 2 * cfg.w_lambda * LAMBDA_SCALE**2
        prog.cost.evaluator().UpdateCoefficients(Q, b, 0.0, is_convex=True)

        t0 = time.perf_counter()
        result = self._solver.Solve(prog.prog, prog.x_prev, self._options)
        elapsed = time.perf_counter() - t0
        self.n_solves += 1
        ok = result.is_success()
        xs = result.GetSolution(prog.x) if ok else prog.x_prev
        if ok and not np.all(np.isfinite(xs)):
            ok, xs = False, prog.x_prev
        if ok:
            prog.x_prev = xs
        qddot = A @ xs + a0
        lam = LAMBDA_SCALE * xs[prog.i_lam]
        forces = [generators[i] @ lam[4 * i : 4 * i + 4] for i in range(len(points))]
        tau = T @ xs
        K = np.zeros(self.n)
        B = np.zeros(self.n)
        if adaptive:
            # Gains within their bounds (OSQP meets them to its tolerance), and the torque
            # and accelerations of exactly those gains: what the servos will apply.
            K[S] = np.clip(sigma_K * xs[prog.i_k], 0.0, self.K_max)
            B[S] = np.clip(sigma_B * xs[prog.i_b], 0.0, self.B_max)
            tau[S] = K[S] * e_S - B[S] * v_S
        # Torques within their limits too (the servos and the plant clamp them there).
        tau = np.clip(tau, -self.tau_max, self.tau_max)
        delta = np.zeros(nv)
        delta[self.jv] = tau - T @ xs
        qddot = qddot + lapack.dpotrs(L, delta, lower=1)[0]
        residual = max(
            (float(np.abs(p.J @ qddot + np.asarray(p.Jdot_v).reshape(3)).max()) for p in points),
            default=0.0,
        )
        return WbqpResult(
            success=ok,
            status=str(result.get_solution_result()),
            qddot=qddot,
            forces=forces,
            tau=tau,
            K=K,
            B=B,
            lam=lam,
            solve_time_s=elapsed,
            adaptive=adaptive,
            contact_residual=residual,
            x=xs.copy(),
        )
