"""One planning step of the paper's reduced model: polytopes -> FDQP -> LMPCs -> CoM plan.

:class:`ReducedModelPlanner` chains the stages at one whole-body state
(:class:`fallctl.dynamics.DynamicsSnapshot`): per contacting limb the force map (eq. 7-9)
and the torque-limited friction polytope (eq. 10-13); the force-distribution QP over them
(eq. 14-30); one linear MPC per limb (eq. 31-36); the recombined CoM trajectory (eq. 37).
It never raises on a bad limb or a failed solve: a limb whose polytope cannot be built
leaves the step (its reason is kept), and a failed FDQP or LMPC makes the step fail with
its reason, so that the caller (the LMPC LeafSystem) holds its last good plan.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from fallctl.errors import FallctlError, ScenarioError
from fallctl.maths.contact_point import (
    CONTACT_POINT_MODES,
    DEFAULT_CONTACT_BAND_M,
    ContactPoint,
    contact_limb_terms,
    nominal_contact_point,
    touching_contact_point,
)
from fallctl.maths.fdqp.distribution import FdqpConfig, ForceDistribution, ForceDistributionQP
from fallctl.maths.lmpc.limb import LimbProblem, LimbResult, LmpcConfig
from fallctl.maths.lmpc.multi import LimbMpcSet
from fallctl.maths.lmpc.recombine import (
    CREEP_SPEED_MPS,
    CREEP_TIME_S,
    STOP_SPEED_MPS,
    CoMTrajectory,
    recombine,
)
from fallctl.maths.polytope.batch import limb_force_maps
from fallctl.maths.polytope.force_map import DEFAULT_MAX_CONDITION, LimbForceMap, limb_force_map
from fallctl.maths.polytope.limb import LimbPolytope, limb_polytope
from fallctl.maths.polytope.limb_batch import limb_polytopes
from fallctl.maths.snapshot import DynamicsSnapshot
from fallctl.maths.surfaces import Surface, horizontal_tangent
from fallctl.model.index import RobotIndex
from fallctl.model.spec import LIMB_NAMES
from fallctl.model.world import GRAVITY_W as GRAVITY


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of the planning chain.

    ``polytope_method``: "closed_form" (default) or "cdd" (the paper's path);
    ``max_condition``: largest accepted cond(J_c) [-]; ``fdqp_form``: "hrep" (default:
    the facets, 33 variables for 4 limbs, `fallctl.maths.fdqp.hrep`) or "vertex" (the
    paper's vertex weights, ~261 variables). Both are eq. 22-27 exactly and give the same
    k and the same shares except along eq. 28's flat directions (at k = 0, once braking is
    impossible), where their tie-breaks differ. With the whole-body QP solved exactly that
    no longer shows in the outcome: on the paper's fall the time to rest after impact is
    0.946 s with "hrep" and 0.942 s with "vertex" (k at the impact 30.5106297 1/s both,
    shares within 0.1 N), and on 200 randomised wall falls (campaigns/wall_mc.yaml,
    adaptive-mpc) both rested without a strike in 164 (one fall differing each way), with
    26 strikes each and 179 vs 178 within the torque limits. The planning step on 69
    recorded states x 5 took 7.0 / 11.4 / 12.6 ms (median / p99 / max) with "hrep" against
    8.8 / 28.6 / 42 ms with "vertex" (5 of 345 steps over the 15 ms period, 0 with
    "hrep"); with OSQP's inexact whole-body QP the tie-break had moved the paper's time to
    rest from 0.857 to 0.969 s, hence the earlier "vertex" default.
    ``lmpc_mode``: "sequential", "threads" or "stacked"; ``v_stop`` [m/s]: the stopping
    criterion (paper: 1 cm/s; fallctl: 3 cm/s, ``Scenario.stop_speed_mps``); ``v_creep``
    [m/s] or None and ``creep_time_s`` [s]: the creep rule (``Scenario.creep_speed_mps``).
    ``angular_momentum`` (default false, the paper's method): fallctl's extension beyond
    the paper (which ignores Euler's equation, sec. V), one switch for the whole chain:
    the FDQP's shares get zero net moment about the CoM (gravity) and brake the measured L
    at the rate k (braking), eq. 22'-23' of `fallctl.maths.fdqp.moments`, with p_c the
    limbs' contact points; the whole-body QP gets a centroidal angular-momentum task
    beside the CoM task (`Scenario.controller_config` derives it from this switch). The
    recombined plan carries its predicted L either way (`fallctl.maths.lmpc.recombine`).
    Off by default because the randomised falls favour the paper's method: on 200 wall
    falls (campaigns/wall_mc.yaml, adaptive-mpc, 3 s, exact whole-body QP) the extension
    lowered the peak |L| after impact in 159 and the trunk rotation in 170 (medians 2.09
    vs 2.29 N m s, 13.8 vs 15.1 deg) and left the collapses as they were (25 vs 26 trunk
    or head strikes), but 21 falls against 10 never got below the 1 cm/s rest speed within
    3 s (most creeping at 1-3 cm/s: the task damping L to zero competes with the CoM
    task's hold), so success fell from 73.5 % to 65.5 % (paired difference 8.0 %, 95 %
    Newcombe 2.5-13.5 %). On the 11 scenarios it turned the trunk less in 10 of 11 and
    both variants rested without a strike in 9 of 11. With the moment rows the two FDQP
    forms find the same k (1.1e-6 relative, 65 recorded wall-fall states; 1.2e-4 without)
    but still not the same shares: gravity shares differ by up to 3.9 % of M g (9.6 %
    without), braking shares by 4.6 % of k M |sdot0| (17.7 % without): with 4 limbs the 12
    gravity-force components meet 6 rows (eq. 22, 22'), so 6 directions stay free to the
    tie-break (see ``fdqp_form`` for why that no longer moves the outcome).
    ``contact_point``: the point each limb plans with (eq. 8's J_c, eq. 9-13, the moment
    arm of eq. 22'-23'): "nominal" (the paper's: the patch centre, feet flat) or
    "touching" (the touching corner, edge midpoint or patch centre from the patch
    corners' gaps to the surface, `fallctl.maths.contact_point`); ``contact_band_m`` [m]:
    the gap above the closest corner's within which a corner touches ("touching" only).
    """

    polytope_method: str = "closed_form"
    max_condition: float = DEFAULT_MAX_CONDITION
    fdqp: FdqpConfig = field(default_factory=FdqpConfig)
    fdqp_form: str = "hrep"
    lmpc: LmpcConfig = field(default_factory=LmpcConfig)
    lmpc_mode: str = "sequential"
    v_stop: float = STOP_SPEED_MPS
    v_creep: float | None = CREEP_SPEED_MPS
    creep_time_s: float = CREEP_TIME_S
    angular_momentum: bool = False
    contact_point: str = "nominal"
    contact_band_m: float = DEFAULT_CONTACT_BAND_M

    def __post_init__(self):
        if self.fdqp_form not in ("hrep", "vertex"):
            raise ScenarioError(f"PlannerConfig.fdqp_form: unknown {self.fdqp_form!r}")
        if self.contact_point not in CONTACT_POINT_MODES:
            raise ScenarioError(
                f"planner.contact_point: unknown {self.contact_point!r}, expected one of "
                + ", ".join(CONTACT_POINT_MODES)
            )
        if not 0.0 < self.contact_band_m < float("inf"):
            raise ScenarioError(f"planner.contact_band_m = {self.contact_band_m} must be > 0 [m]")


# Why a planning step failed (``PlanStep.cause``); the LMPC system counts each per run.
# GRAVITY_SUPPORT is the physical one: eq. 22 has no solution, the torque-limited polytopes
# of the limbs in contact cannot carry M g between them, whatever the controller asks.
NO_LIMB, GRAVITY_SUPPORT, FDQP_FAILED, LMPC_FAILED = "no_limb", "gravity_support", "fdqp", "lmpc"
FAILURE_CAUSES = (NO_LIMB, GRAVITY_SUPPORT, FDQP_FAILED, LMPC_FAILED)


@dataclass
class PlanStep:
    """Everything one planning step computed (for the diagram, its logs and ``inspect``).

    ``reason`` says in words why the step failed, ``cause`` which stage: one of
    ``FAILURE_CAUSES`` (NO_LIMB: no limb in contact has a polytope; GRAVITY_SUPPORT: eq. 22
    is infeasible; FDQP_FAILED: the FDQP failed otherwise; LMPC_FAILED: a limb's MPC
    failed), "" on success.
    """

    t: float
    s0: np.ndarray
    sdot0: np.ndarray
    limbs: tuple[str, ...]
    contact_points: dict[str, ContactPoint] = field(default_factory=dict)
    force_maps: dict[str, LimbForceMap] = field(default_factory=dict)
    polytopes: dict[str, LimbPolytope] = field(default_factory=dict)
    limb_errors: dict[str, str] = field(default_factory=dict)
    distribution: ForceDistribution | None = None
    limb_results: dict[str, LimbResult] = field(default_factory=dict)
    trajectory: CoMTrajectory | None = None
    success: bool = False
    reason: str = ""
    cause: str = ""
    timings: dict[str, float] = field(default_factory=dict)
    surfaces: dict[str, Surface] = field(default_factory=dict)


class ReducedModelPlanner:
    """The planning chain for a robot; keeps its programs between steps (warm starts)."""

    def __init__(self, robot: RobotIndex, config: PlannerConfig | None = None, limbs=LIMB_NAMES):
        self.robot = robot
        self.config = config or PlannerConfig()
        self.mass = robot.mass
        self.fdqp = ForceDistributionQP(self.config.fdqp)
        self.lmpcs = LimbMpcSet(self.mass, limbs, self.config.lmpc, mode=self.config.lmpc_mode)

    @property
    def n_solver_fallbacks(self) -> int:
        """DAQP solves redone by the reference solver: LMPC (OSQP), FDQP (Clp, Clarabel)."""
        return self.lmpcs.n_solver_fallbacks + self.fdqp.n_solver_fallbacks

    def limb_polytope(
        self, snapshot: DynamicsSnapshot, limb: str, surface: Surface, mu: float
    ) -> tuple[LimbForceMap, LimbPolytope]:
        """Force map (eq. 9) and polytope (eq. 13) of one limb; raises FallctlError."""
        point = self.contact_point(snapshot, limb, surface)
        H_c, J_c, Jdot_v_c, c_c = contact_limb_terms(snapshot, self.robot, limb, point)
        fmap = limb_force_map(
            limb, H_c, J_c, Jdot_v_c, c_c, max_condition=self.config.max_condition
        )
        return fmap, self._polytope(fmap, limb, surface, mu)

    def contact_point(self, snapshot: DynamicsSnapshot, limb: str, surface: Surface):
        """The point ``limb`` plans with (``PlannerConfig.contact_point``)."""
        if self.config.contact_point == "touching":
            return touching_contact_point(snapshot, limb, surface, self.config.contact_band_m)
        return nominal_contact_point(snapshot, limb, surface)

    def _polytope_args(self, fmap: LimbForceMap, limb: str, surface: Surface, mu: float):
        """(C_c, d_c, tau_min, tau_max, mu, E_c): eq. 10-13's inputs for one limb."""
        tau_max = self.robot.tau_max[self.robot.limb_joints[limb]]
        return fmap.C_c, fmap.d_c, -tau_max, tau_max, mu, surface.E

    def _polytope(self, fmap: LimbForceMap, limb: str, surface: Surface, mu: float):
        """Eq. 10-13 of one limb from its force map; raises FallctlError."""
        return limb_polytope(
            limb,
            *self._polytope_args(fmap, limb, surface, mu),
            method=self.config.polytope_method,
            # The H-form FDQP and the LMPCs read rows only: vertices on demand.
            enumerate_vertices=self.config.fdqp_form == "vertex",
        )

    def polytopes(
        self, snapshot, limbs, surfaces: dict[str, Surface], mu: float, step: PlanStep
    ) -> None:
        """Fill ``step`` with the limbs' force maps and polytopes; errors per limb."""
        t0 = time.perf_counter()
        step.surfaces = {c: surfaces[c] for c in limbs}
        # The limbs' force maps in one stacked computation (eq. 9, polytope.batch), then
        # their polytopes (eq. 10-13): the same maps and rows as limb_polytope's.
        terms = {}
        for c in limbs:
            try:
                step.contact_points[c] = self.contact_point(snapshot, c, surfaces[c])
            except FallctlError as exc:
                step.limb_errors[c] = str(exc)
                continue
            terms[c] = contact_limb_terms(snapshot, self.robot, c, step.contact_points[c])
        fmaps = limb_force_maps(terms, max_condition=self.config.max_condition)
        for limb, fmap in fmaps.items():
            if isinstance(fmap, FallctlError):
                step.limb_errors[limb] = str(fmap)
        maps = {c: f for c, f in fmaps.items() if not isinstance(f, FallctlError)}
        # The H-form FDQP and the LMPCs read rows only (vertices on demand): with the
        # closed form the limbs are stacked (polytope.limb_batch), each polytope
        # limb_polytope's to the bit; the polytope stage went from 0.92 to 0.80 ms median
        # on the recorded wall fall (bench_planner.py, same host).
        polys = limb_polytopes(
            {c: self._polytope_args(f, c, surfaces[c], mu) for c, f in maps.items()},
            method=self.config.polytope_method,
            enumerate_vertices=self.config.fdqp_form == "vertex",
        )
        for limb, poly in polys.items():
            if isinstance(poly, FallctlError):
                step.limb_errors[limb] = str(poly)
                continue
            step.force_maps[limb], step.polytopes[limb] = maps[limb], poly
        step.timings["polytopes"] = time.perf_counter() - t0

    def distribute(self, snapshot: DynamicsSnapshot, step: PlanStep) -> None:
        """Run the FDQP (eq. 22-30) over the polytopes in ``step``.

        Sets ``step.distribution``, or ``step.reason`` when it fails.
        """
        if not step.polytopes:
            errors = "; ".join(f"{c}: {e}" for c, e in step.limb_errors.items())
            step.reason = "no contacting limb has a polytope" + (f": {errors}" if errors else "")
            step.cause = NO_LIMB
            return
        t0 = time.perf_counter()
        moments = {}
        if self.config.angular_momentum:
            points = {c: _contact_position(step, snapshot, c) for c in step.polytopes}
            moments = {"contact_points": points, "com": snapshot.com, "L0": snapshot.L}
        sdot0 = snapshot.com_velocity
        if self.config.fdqp_form == "vertex":
            polytopes = {c: p.vertices for c, p in step.polytopes.items()}
            dist = self.fdqp.solve(polytopes, self.mass, sdot0, GRAVITY, **moments)
        else:
            polytopes = {c: (p.G_c, p.h_c) for c, p in step.polytopes.items()}
            dist = self.fdqp.solve_hrep(polytopes, self.mass, sdot0, GRAVITY, **moments)
        if dist.success:
            step.distribution = dist
        else:
            step.reason = f"FDQP: {dist.reason}"
            step.cause = GRAVITY_SUPPORT if dist.status == "infeasible_gravity" else FDQP_FAILED
        step.timings["fdqp"] = time.perf_counter() - t0

    def brake(self, snapshot: DynamicsSnapshot, step: PlanStep, *, warm_start: bool = True) -> None:
        """Solve the limb MPCs (eq. 31-36) and recombine them (eq. 37).

        Uses the distribution in ``step``; sets ``step.trajectory`` and ``step.success``,
        or ``step.reason``.
        """
        dist = step.distribution
        if dist is None:
            return
        problems = [
            LimbProblem(
                c,
                snapshot.com,
                np.asarray(dist.sdot0_c[c]),
                np.asarray(dist.g_c[c]),
                step.polytopes[c].G_c,
                step.polytopes[c].h_c,
            )
            for c in dist.limbs
        ]
        t0 = time.perf_counter()
        results = self.lmpcs.solve(problems, warm_start=warm_start)
        step.timings["lmpc"] = time.perf_counter() - t0
        step.limb_results = {r.limb: r for r in results}
        failed = [r for r in results if not r.success]
        if failed:
            step.reason = "LMPC: " + "; ".join(r.reason or f"{r.limb}: {r.status}" for r in failed)
            step.cause = LMPC_FAILED
            return
        t0 = time.perf_counter()
        # The plan's predicted L is always reported (the Euler residual of the paper's
        # plan too); it costs one cross product per limb and step.
        step.trajectory = recombine(
            snapshot.com,
            snapshot.com_velocity,
            [r.U for r in results],
            self.mass,
            self.config.lmpc.T,
            t0=snapshot.t,
            g=GRAVITY,
            L0=snapshot.L,
            contact_points=[_contact_position(step, snapshot, r.limb) for r in results],
        )
        step.timings["recombine"] = time.perf_counter() - t0
        step.success = True

    def new_step(self, snapshot: DynamicsSnapshot, limbs) -> PlanStep:
        """An empty step at the snapshot's state."""
        return PlanStep(snapshot.t, snapshot.com.copy(), snapshot.com_velocity.copy(), tuple(limbs))

    def plan(
        self,
        snapshot: DynamicsSnapshot,
        limbs,
        surfaces: dict[str, Surface],
        mu: float,
        *,
        warm_start: bool = True,
    ) -> PlanStep:
        """One whole step from the measured CoM state (s0, sdot0) of ``snapshot``.

        Polytopes, FDQP, LMPCs and recombination, in turn.
        """
        step = self.new_step(snapshot, limbs)
        self.polytopes(snapshot, limbs, surfaces, mu, step)
        self.distribute(snapshot, step)
        self.brake(snapshot, step, warm_start=warm_start)
        return step


def _contact_position(step: PlanStep, snapshot: DynamicsSnapshot, limb: str) -> np.ndarray:
    """[m] The point ``limb`` planned with; the patch centre if ``step`` has none for it.

    (A step whose polytopes a caller filled in has no contact points.)
    """
    point = step.contact_points.get(limb)
    return snapshot.p_ee[limb] if point is None else point.p


def nearest_surfaces(
    snapshot: DynamicsSnapshot, surfaces: dict[str, Surface], limbs=LIMB_NAMES
) -> dict[str, Surface]:
    """For each limb, the environment surface nearest its contact point.

    The wall for the hands of a wall fall, the ground for the feet and for hands falling
    on the floor.
    """
    return {
        c: min(surfaces.values(), key=lambda s: abs(float(s.signed_distance(snapshot.p_ee[c]))))
        for c in limbs
    }


def braking_distance(sdot0, k: float) -> float | None:
    """Shortest CoM travel [m] to stop under eq. 23's largest braking force, held constant.

    Eq. 23 splits the braking force -k M sdot0 among the limbs' polytopes; with the FDQP's
    k (the largest rate the polytopes allow, eq. 27-28) the CoM decelerates at
    k |sdot0| at most, and at that deceleration it stops after |sdot0|^2 / (2 k |sdot0|)
    = |sdot0| / (2 k). A severity measure from the reduced model itself, at the state of
    the first plan (fallctl's; the paper does not use it): on the 200 falls of
    campaigns/wall_mc.yaml (seed 1) it was 2.0 cm median where adaptive-mpc came to rest
    without a trunk or head strike and 5.8 cm where it did not; under 3 cm 121 of 123
    falls ended so, from 4 cm on 26 of 50.
    ``sdot0`` (3,) [m/s], ``k`` [1/s]; None for k <= 0 (no braking capacity: a ground
    fall's first plan has k = 0), so that tables and JSON carry no infinity.
    """
    speed = float(np.linalg.norm(sdot0))
    return speed / (2.0 * k) if k > 0.0 else None


def sideways_speed(sdot0, normal) -> float | None:
    """CoM speed [m/s] along a horizontal tangent t (:func:`horizontal_tangent`): |sdot0 . t|.

    For a wall (normal ``n`` (3,) toward the robot) the sideways part of the fall, which
    no normal force brakes: only friction at the hands and the feet does, and a robot on
    one foot must also stop rolling about it. A severity measure beside
    :func:`braking_distance` (fallctl's; the paper's fall has none): on the 200 falls of
    campaigns/wall_mc.yaml (seed 1), on an early tree with 27 strikes, adaptive-mpc came
    to rest without a trunk or head strike in 167 of the 176 falls under 0.3 m/s and in 5
    of the 24 above; 23 of its 27 strikes came from 0.2 m/s on. With PRE's trunk aim and
    the CoM task's slide weight (7f26ab4) 194 of the 200 hold, 9 of them faster than 0.4
    m/s at the first plan and none faster than 0.56; 5 of the 6 strikes slide at 0.55-1.04.
    None for a horizontal surface (the floor).
    """
    t = horizontal_tangent(normal)
    return None if t is None else abs(float(np.dot(sdot0, t)))


def period_stats(stem: str, times_s, period_s: float, cpu_times_s=None) -> dict:
    """Median, p99, max [ms] and sum [s] of a periodic step's wall times; the steps over the period.

    Keys ``{stem}_time_p50_ms``, ``_p99_ms``, ``_max_ms``, ``{stem}_time_total_s`` (the
    run's wall time in these steps: what they cost a simulated fall) and
    ``{stem}s_over_period`` (``stem``: "planner_step", "qp_tick"). With ``cpu_times_s``
    (the same steps' CPU time, the stepping thread's) also ``{stem}_cpu_time_p99_ms``,
    ``_max_ms`` and ``{stem}s_over_period_cpu``: a step over the period by the wall clock
    but not by the CPU clock waited for a core (another process), it was not slow.
    ``times_s`` must not be empty.
    """
    times = np.asarray(times_s, dtype=float)
    out = {
        f"{stem}_time_p50_ms": float(np.median(times) * 1e3),
        f"{stem}_time_p99_ms": float(np.percentile(times, 99) * 1e3),
        f"{stem}_time_max_ms": float(times.max() * 1e3),
        f"{stem}_time_total_s": float(times.sum()),
        f"{stem}s_over_period": int(np.count_nonzero(times > period_s)),
    }
    if cpu_times_s is not None and len(cpu_times_s) == times.size:
        cpu = np.asarray(cpu_times_s, dtype=float)
        out[f"{stem}_cpu_time_p99_ms"] = float(np.percentile(cpu, 99) * 1e3)
        out[f"{stem}_cpu_time_max_ms"] = float(cpu.max() * 1e3)
        out[f"{stem}s_over_period_cpu"] = int(np.count_nonzero(cpu > period_s))
    return out


def deadline_stats(step_times_s: np.ndarray, period_s: float, cpu_times_s=None) -> dict:
    """The planning steps' count, period [ms] and :func:`period_stats` (stem "planner_step").

    Parameters
    ----------
    step_times_s : (n,) array
        [s] Wall time of each planning step.
    period_s : float
        [s] The MPC period (the deadline of a step).
    cpu_times_s : (n,) array, optional
        [s] The same steps' CPU time (the planner thread's).
    """
    times = np.asarray(step_times_s, dtype=float)
    if times.size == 0:
        return {"planner_steps": 0, "planner_steps_over_period": 0}
    return {
        "planner_steps": int(times.size),
        "planner_period_ms": float(period_s * 1e3),
        **period_stats("planner_step", times, period_s, cpu_times_s),
    }
