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
~1300 iterations (12 ms) and return inaccurate answers; gains scaled by their maxima
K_max, B_max still left coefficients up to 5 qdot (25 after the impact) and 20-100 ms
solves.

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

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver, SolverOptions

from fallctl.errors import NonFiniteInputError, WbqpInputError
from fallctl.maths.dense_qp import DaqpWithFallback
from fallctl.maths.polytope.friction import friction_pyramid_edges
from fallctl.maths.wbqp.config import WbqpConfig
from fallctl.maths.wbqp.program import WbqpProgram, failure_reason
from fallctl.maths.wbqp.steps import (
    LAMBDA_SCALE,
    TAU_ACCEL_SCALE,
    GainScaling,
    TickTerms,
    acceleration_tasks,
    add_regularisation,
    clipped_solution,
    damp_hessian,
    eliminate_dynamics,
    gain_rows,
    gain_scaling,
    generalized_force_map,
    offset_cap,
    quadratic_cost,
    torque_map,
    torque_scale,
)
from fallctl.maths.wbqp.terms import ContactPoint, Tasks, VariableLayout, WbqpResult

# friction_pyramid_edges' rows (-,-), (-,+), (+,-), (+,+) in lambda's order (generators()).
_EDGE_ORDER = [3, 2, 0, 1]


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
        self.joint_v_index = np.asarray(joint_v_index)
        self.n = len(self.joint_v_index)
        self.tau_max = np.asarray(tau_max, float)
        mask = np.asarray(compliant, bool)
        self.compliant_joints = S = np.flatnonzero(mask)
        self.torque_joints = np.flatnonzero(~mask)
        self.max_points = max_points
        self.K_max = self.tau_max[S] * cfg.stiffness_max_over_tau
        self.B_max = np.minimum(
            self.tau_max[S] * cfg.damping_max_over_tau,
            cfg.servo_damping_cap * np.asarray(H_diag)[S] / cfg.servo_dt,
        )
        # The errors at which K_max and B_max saturate the torque: the gains' scale floors.
        self.e_min = self.tau_max[S] / self.K_max
        self.v_min = self.tau_max[S] / self.B_max
        self._programs = {}  # (adaptive, n_points, accel_rows) -> _Program, built once
        # The last solution of each mode with the generator weights of all max_points
        # points (zero for the points a tick did not have): every program of the mode
        # warm-starts from it, whatever its number of points.
        self._x_last = {}
        self._generators = {}  # friction-pyramid edges (3, 4) per (surface rotation, mu)
        self._solver = ClarabelSolver() if cfg.solver == "clarabel" else OsqpSolver()
        self._options = SolverOptions()
        for key, value in (
            ("eps_abs", cfg.eps_abs),
            ("eps_rel", cfg.eps_rel),
            ("max_iter", cfg.max_iter),
            ("polishing", 0),
            ("adaptive_rho_interval", 25),
            ("verbose", 0),
        ):
            if cfg.solver == "osqp":
                self._options.SetOption(self._solver.solver_id(), key, value)
        self.n_solves = 0
        self._fallback = ClarabelSolver()  # DAQP's, for the solves it cannot finish
        self.n_accel_row_solves = 0  # ticks whose bounds needed the acceleration rows

    def _program(self, adaptive: bool, n_points: int, accel_rows: bool) -> WbqpProgram:
        """The program of a mode and a number of contact points, built on first use.

        One program per point count rather than one at the capacity with the unused
        generator weights boxed at zero: on the recorded wall fall the ticks have 4, 6 or
        8 points of a capacity of 10, and OSQP's setup grows with every variable (the
        Hessian is dense once qddot is eliminated).
        """
        key = (adaptive, n_points, accel_rows)
        prog = self._programs.get(key)
        if prog is None:
            S = self.compliant_joints
            joints = self.torque_joints if adaptive else np.arange(self.n)
            n_offset = len(S) if adaptive and self.config.reference_offset_rad > 0 else 0
            layout = VariableLayout(
                4 * n_points, joints, S if adaptive else np.zeros(0, int), n_offset
            )
            prog = self._programs[key] = WbqpProgram(layout, self.n, accel_rows)
        return prog

    def program(self, adaptive: bool, n_points: int | None = None) -> MathematicalProgram:
        """The MathematicalProgram of a mode, with its acceleration rows (for inspection).

        ``n_points``: the number of contact points, default the capacity.
        """
        n_points = self.max_points if n_points is None else n_points
        return self._program(adaptive, n_points, True).prog

    def generators(self, point: ContactPoint) -> np.ndarray:
        """The point's friction-pyramid edges as columns (3, 4), world frame (eq. 12).

        ``friction_pyramid_edges``' unit edges E (+-mu, +-mu, 1) / sqrt(1 + 2 mu^2),
        taken in the order (+, +), (+, -), (-, -), (-, +) that lambda's columns have
        always had here. The order is a convention, but not a free one for OSQP:
        replaying the 402 recorded wall-fall ticks with the edges in
        ``friction_pyramid_edges``' own order moved the gains by up to 2.2e3 N m/rad and
        qddot by up to 8.6 rad/s^2 (the optimum is not unique along internal-force
        directions), in this order by at most 5e-4 N m/rad and 3e-6 rad/s^2.
        """
        key = (point.E.tobytes(), point.mu)
        G = self._generators.get(key)
        if G is None:
            edges = friction_pyramid_edges(point.mu, point.E)
            G = self._generators[key] = edges[_EDGE_ORDER].T.copy()
        return G

    def _check(self, H, c, q_joints, v_joints, points):
        if len(points) > self.max_points:
            raise WbqpInputError(
                f"whole-body QP: {len(points)} contact points exceed the capacity "
                f"{self.max_points} ({', '.join(sorted({p.limb for p in points}))})"
            )
        for name, arr in (("H", H), ("c", c), ("q", q_joints), ("v", v_joints)):
            if not np.all(np.isfinite(arr)):
                raise NonFiniteInputError(f"whole-body QP: non-finite {name}")

    def _qddot_bounds(self, qddot_bounds):
        q_max = self.config.qddot_max
        return (-q_max, q_max) if qddot_bounds is None else qddot_bounds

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
        impact); ``com``: (s, sdot, J_com, Jdot_v_com), needed by a CoM task, followed by
        (L, A_L, Adot_L v) for an angular-momentum task (``steps.acceleration_tasks``);
        ``qddot_bounds``: optional (lower, upper) joint acceleration bounds [rad/s^2].
        A failed solve returns ``success=False`` with its ``status`` and ``reason``.

        Raises
        ------
        WbqpInputError
            More points than the capacity, or H not positive definite.
        NonFiniteInputError
            A NaN or infinity in H, c, q or v.
        """
        t_tick = time.perf_counter()
        self._check(H, c, q_joints, v_joints, points)
        jv = self.joint_v_index
        prog = self._program(adaptive, len(points), accel_rows=False)
        layout = prog.layout
        v_joints = np.asarray(v_joints, float)
        tick = self._assemble(layout, H, c, q_joints, v_joints, points, tasks, q_gain_ref, com)
        ok, xs, status, reason, elapsed = self._solve_program(prog, tick, qddot_bounds)
        lo, hi = self._qddot_bounds(qddot_bounds)
        qddot_j = tick.qddot_of_x[jv] @ xs + tick.qddot_bias[jv]
        if ok and not np.all((qddot_j >= lo) & (qddot_j <= hi)):
            # The acceleration bounds are rows only when needed: the optimum without them
            # that meets them is the optimum with them (a convex program). None was
            # active in the 402 ticks of the recorded wall fall (largest |qddot_j|
            # 138 rad/s^2 of 500), and the 34 dense rows were a third of OSQP's setup.
            with_rows = self._program(adaptive, len(points), accel_rows=True)
            self.n_accel_row_solves += 1
            ok, xs, status, reason, more = self._solve_program(with_rows, tick, qddot_bounds)
            elapsed += more
        qddot, tau, K, B, P = clipped_solution(
            xs,
            layout,
            tick,
            self.tau_max,
            self.K_max,
            self.B_max,
            self.joint_v_index,
            (self.config.control_dt, self._band(tasks)),
            self.config.reference_offset_rad,
        )
        lam = LAMBDA_SCALE * xs[layout.i_lambda]
        forces = [tick.generators[i] @ lam[4 * i : 4 * i + 4] for i in range(len(points))]
        residual = 0.0
        if points:
            J_points = np.vstack([p.J for p in points])
            Jdot_v_points = np.concatenate([np.asarray(p.Jdot_v).reshape(3) for p in points])
            residual = float(np.abs(J_points @ qddot + Jdot_v_points).max())
        return WbqpResult(
            success=ok,
            status=status,
            qddot=qddot,
            forces=forces,
            tau=tau,
            K=K,
            B=B,
            lam=lam,
            solve_time_s=elapsed,
            adaptive=adaptive,
            contact_residual=residual,
            reason=reason,
            tick_time_s=time.perf_counter() - t_tick,
            x=xs.copy(),
            offset=P if layout.n_offset else None,
        )

    def _band(self, tasks: Tasks):
        """The servo bound's velocity band [rad/s]: the tick's, else the config's.

        A scalar, or over the compliant joints when ``tasks.servo_band_floor`` raises it.
        """
        band = tasks.servo_velocity_jump
        band = self.config.servo_velocity_jump if band is None else band
        if tasks.servo_band_floor is None:
            return band
        return np.maximum(band, np.asarray(tasks.servo_band_floor)[self.compliant_joints])

    def _assemble(self, layout, H, c, q_joints, v_joints, points, tasks, q_gain_ref, com):
        """Steps 1-5 of ``steps``: scaling, torque map, dynamics elimination, cost."""
        cfg, jv = self.config, self.joint_v_index
        scaling, e_S, v_S = None, None, None
        if layout.n_gain:
            S = self.compliant_joints
            e = np.zeros(self.n) if q_gain_ref is None else np.asarray(q_gain_ref) - q_joints
            e_S, v_S = e[S], v_joints[S]
            scaling = gain_scaling(e_S, v_S, self.tau_max[S], self.e_min, self.v_min)
        tau_s = torque_scale(np.diag(H)[jv], self.tau_max)
        tau_of_x = torque_map(layout, tau_s, self.tau_max, scaling)
        generators = [self.generators(p) for p in points]
        force_of_x = generalized_force_map(points, generators, tau_of_x, jv, self.nv)
        qddot_of_x, qddot_bias, H_cholesky = eliminate_dynamics(H, c, force_of_x)
        W, r = acceleration_tasks(cfg, tasks, self.nv, jv, q_joints, v_joints, points, com)
        Q, b = quadratic_cost(qddot_of_x, qddot_bias, W, r)
        w_gain = cfg.w_gain if tasks.w_gain is None else tasks.w_gain
        weights = (cfg.w_tau, cfg.w_lambda, w_gain)
        add_regularisation(
            Q, layout, tau_of_x, self.tau_max, weights, scaling, self.K_max, self.B_max
        )
        damp_hessian(Q, cfg.hessian_damping)
        rows = None
        if scaling is not None:
            rows = gain_rows(scaling, v_S, cfg, self._band(tasks), layout.n_offset > 0)
        return TickTerms(
            scaling,
            e_S,
            v_S,
            tau_s,
            tau_of_x,
            generators,
            qddot_of_x,
            qddot_bias,
            H_cholesky,
            Q,
            b,
            rows,
        )

    def _solve_program(self, prog: WbqpProgram, tick: TickTerms, qddot_bounds):
        """Update ``prog`` with this tick's terms and solve it, warm-started.

        Returns (success, x, status, reason, solve wall time [s]); on failure x is the
        warm start (a finite point to report from).
        """
        joints = prog.layout.torque_joints
        gain_ub = None
        if tick.scaling is not None:
            k_ub = self.K_max / tick.scaling.sigma_K
            p_ub = offset_cap(self.config.reference_offset_rad, tick.scaling) * k_ub
            gain_ub = (k_ub, self.B_max / tick.scaling.sigma_B, p_ub)
        matrices = prog.update(
            self.joint_v_index,
            tick,
            self._qddot_bounds(qddot_bounds),
            self.tau_max[joints] / tick.tau_s[joints],
            gain_ub,
            self.config.force_max / LAMBDA_SCALE,
        )
        adaptive = prog.layout.n_gain > 0
        n_lambda, n_capacity = prog.layout.n_lambda, 4 * self.max_points
        x_last = self._x_last.get(adaptive)
        if x_last is None:
            x_last = self._x_last[adaptive] = np.zeros(n_capacity + prog.layout.nx - n_lambda)
        x_start = np.concatenate([x_last[:n_lambda], x_last[n_capacity:]])
        t0 = time.perf_counter()
        ok, xs, status = self._run_solver(prog, x_start, matrices)
        elapsed = time.perf_counter() - t0
        self.n_solves += 1
        reason = "" if ok else failure_reason(status)
        if ok and not np.all(np.isfinite(xs)):
            ok, xs, reason = False, x_start, "the solver returned a non-finite solution"
        if ok:
            x_last[:n_lambda] = xs[:n_lambda]
            x_last[n_lambda:n_capacity] = 0.0
            x_last[n_capacity:] = xs[n_lambda:]
        return ok, xs, status, reason, elapsed

    def _run_solver(self, prog: WbqpProgram, x_start, matrices=None):
        """(success, x, status) of the configured solver on ``prog`` from ``x_start``.

        ``matrices``: the program's QP as :meth:`WbqpProgram.update` wrote it (DAQP solves
        them without reading the program back).

        DAQP (``dense_qp.DaqpWithFallback``, one per program: its bindings read once) with
        Clarabel for the solves it cannot finish: before ``WbqpConfig.hessian_damping``, a
        nearly singular program (IMPACT drops every task but the gains': Hessian
        eigenvalues 2e-7 to 7e6 at the wall impact) took DAQP 10-18k iterations; the
        interior point solves a miss, at 5-10 ms, for that tick only
        (``n_solver_fallbacks``).
        """
        if self.config.solver == "daqp":
            if prog.daqp is None:
                fallback = self._fallback if self.config.daqp_miss == "clarabel" else None
                prog.daqp = DaqpWithFallback(
                    prog.prog,
                    fallback,
                    write=prog.write_program,
                    iter_limit=self.config.daqp_iter_limit,
                    # The adaptive mode's 100-110 variables: DAQP's own setup was most
                    # of its solve. The standard mode's 79 gain nothing (0.10 -> 0.12 ms).
                    least_distance=prog.layout.n_gain > 0,
                )
            r = prog.daqp.solve(x_start, matrices)
            return r.success, r.x if r.success else x_start, r.status
        result = self._solver.Solve(prog.prog, x_start, self._options)
        ok = result.is_success()
        # x is the program's only decision vector: get_x_val() is it, without a lookup.
        return ok, result.get_x_val() if ok else x_start, str(result.get_solution_result())

    @property
    def n_solver_fallbacks(self) -> int:
        """DAQP solves redone by Clarabel, over every program."""
        return sum(p.daqp.n_fallbacks for p in self._programs.values() if p.daqp is not None)


__all__ = [
    "LAMBDA_SCALE",
    "TAU_ACCEL_SCALE",
    "ContactPoint",
    "GainScaling",
    "Tasks",
    "WbqpConfig",
    "WbqpResult",
    "WholeBodyQP",
]
