"""The planner as three LeafSystems: polytopes -> FDQP -> LMPC (paper sections III-V).

The polytope and FDQP systems compute their outputs on demand and Drake caches them; the
LMPC system holds the only periodic event (the MPC period, 15 ms) and the current plan in
its state, so that its update pulls the whole chain at one state, with no delay from stage
to stage.
"""

from __future__ import annotations

import copy
import logging
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from fallctl.maths.lmpc.recombine import (
    CREEP_TIME_S,
    CoMTrajectory,
    slow_since,
    stopping_rule,
)
from fallctl.maths.planner import (
    FAILURE_CAUSES,
    ReducedModelPlanner,
    braking_distance,
    deadline_stats,
    nearest_surfaces,
    sideways_speed,
)
from fallctl.model.spec import LIMB_NAMES

log = logging.getLogger("fallctl.planner")


class PolytopeSystem(LeafSystem):
    """Torque-limited friction polytopes of the active limbs (eq. 5-13).

    Input ports: ``dynamics.snapshot``, ``contacts.active`` (4 flags, lh rh lf rf).
    Output port: ``planner.polytopes`` (a PlanStep with force maps, polytopes and per-limb
    errors filled in).
    """

    def __init__(self, planner: ReducedModelPlanner, surfaces: dict, mu: float):
        super().__init__()
        self._planner, self._surfaces, self._mu = planner, surfaces, mu
        self._snap = self.DeclareAbstractInputPort("dynamics.snapshot", AbstractValue.Make(None))
        self._active = self.DeclareVectorInputPort("contacts.active", 4)
        self.DeclareAbstractOutputPort(
            "planner.polytopes",
            lambda: AbstractValue.Make(None),
            self._calc,
            prerequisites_of_calc={self._snap.ticket(), self._active.ticket()},
        )

    def _calc(self, context, output):
        snap = self._snap.Eval(context)
        active = self._active.Eval(context)
        limbs = tuple(c for c, a in zip(LIMB_NAMES, active, strict=True) if a > 0.5)
        step = self._planner.new_step(snap, limbs)
        self._planner.polytopes(
            snap, limbs, nearest_surfaces(snap, self._surfaces, limbs), self._mu, step
        )
        output.set_value(step)


class FdqpSystem(LeafSystem):
    """The force-distribution QP over the polytopes (eq. 14-30).

    Input ports: ``planner.polytopes``, ``dynamics.snapshot`` (CoM velocity sdot0).
    Output port: ``planner.distribution`` (the PlanStep with its distribution, or with the
    reason it has none).
    """

    def __init__(self, planner: ReducedModelPlanner):
        super().__init__()
        self._planner = planner
        self._polytopes = self.DeclareAbstractInputPort(
            "planner.polytopes", AbstractValue.Make(None)
        )
        self._snap = self.DeclareAbstractInputPort("dynamics.snapshot", AbstractValue.Make(None))
        self.DeclareAbstractOutputPort(
            "planner.distribution",
            lambda: AbstractValue.Make(None),
            self._calc,
            prerequisites_of_calc={self._polytopes.ticket(), self._snap.ticket()},
        )

    def _calc(self, context, output):
        step = copy.copy(self._polytopes.Eval(context))  # upstream values are cached: no edits
        step.timings = dict(step.timings)
        self._planner.distribute(self._snap.Eval(context), step)
        output.set_value(step)


@dataclass
class PlannerState:
    """The LMPC system's state.

    The current plan, the last distribution's k and shares, the stop, the event counts,
    and the wall and CPU time [s] of every planning step (``step_times``,
    ``step_cpu_times``: this thread's, without the waits for a core; ``n_overruns`` of
    them exceeded the MPC period by the wall clock); kept small, since Drake copies it at
    every update.
    """

    trajectory: CoMTrajectory | None = None
    k: float = 0.0
    shares: np.ndarray = field(default_factory=lambda: np.zeros(24))
    times: np.ndarray = field(default_factory=lambda: np.zeros(4))
    t_first_plan: float | None = None
    stopped: bool = False
    t_stop: float | None = None
    s_stop: np.ndarray | None = None
    n_plans: int = 0
    n_fallbacks: int = 0
    # The failed steps by cause, in the order of planner.FAILURE_CAUSES.
    fallback_causes: tuple = (0,) * len(FAILURE_CAUSES)
    events: list = field(default_factory=list)
    step_times: tuple = ()
    step_cpu_times: tuple = ()
    n_overruns: int = 0
    n_overrun_holds: int = 0
    # (k [1/s], CoM velocity sdot0 [m/s], the wall's normal or None) of the first plan
    first_plan: tuple | None = None
    t_slow: float | None = None  # since when the CoM is below v_creep (recombine.slow_since)
    stop_rule: str | None = None  # which rule stopped the planner: "stop speed" or "creep"

    def __deepcopy__(self, memo):
        # Drake clones an abstract state with copy.deepcopy before every update (405
        # clones in the 3 s wall fall, 26 ms, measured); a shallow copy is enough because
        # LmpcSystem never mutates a state in place: every update builds a new one whose
        # changed fields are new objects (tuples and lists are rebuilt, arrays replaced).
        return copy.copy(self)


class LmpcSystem(LeafSystem):
    """The limb MPCs and their recombination (eq. 31-37), re-planned every ``period``.

    From launch on, every period it reads the distribution (which pulls the polytopes and
    the FDQP at the current state), solves the LMPCs and stores the recombined CoM plan.
    A failed step keeps the last good plan and is counted and logged. Once the measured
    CoM speed falls below ``v_stop`` [m/s], or has stayed below ``v_creep`` [m/s] (None:
    no such rule) for ``creep_time_s`` [s], it stops and holds a set-point at the CoM
    position of that instant.

    Deadline accounting: every step times itself (wall time of the update, which pulls the
    polytopes and the FDQP, or the sum of the stage timings if larger); a step longer than
    ``deadline_s`` [s] (default: ``period``) is an overrun, counted and logged. The
    simulated clock waits for a late step, so by default its plan is used (deterministic
    results); with ``hold_on_overrun`` it is dropped and the last plan held, as a real-time
    controller whose new plan misses its deadline would do (results then depend on the
    machine).

    Input ports: ``planner.distribution``, ``dynamics.snapshot``, ``impact.launched``.
    Output ports: ``planner.com_ref`` (9: s [m], sdot [m/s], sddot [m/s^2] at the current
    time), ``planner.status`` (4: has plan, stopped, fallbacks, k [1/s]),
    ``planner.shares`` (24: M sdot0_c [kg m/s] then M g_c [N] per limb lh rh lf rf, from
    the last distribution), ``planner.times`` (4: the last step's polytopes, FDQP, LMPC
    and recombination times [s]).
    """

    def __init__(
        self,
        planner: ReducedModelPlanner,
        period: float,
        v_stop: float,
        hold_on_overrun: bool = False,
        deadline_s: float | None = None,
        v_creep: float | None = None,
        creep_time_s: float = CREEP_TIME_S,
    ):
        super().__init__()
        self._planner, self._v_stop = planner, v_stop
        self._v_creep, self._creep_time = v_creep, creep_time_s
        self._period = period if deadline_s is None else deadline_s
        self._hold_on_overrun = hold_on_overrun
        self._dist = self.DeclareAbstractInputPort("planner.distribution", AbstractValue.Make(None))
        self._snap = self.DeclareAbstractInputPort("dynamics.snapshot", AbstractValue.Make(None))
        self._launched = self.DeclareVectorInputPort("impact.launched", 1)
        self.DeclareAbstractState(AbstractValue.Make(PlannerState()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)
        state_and_time = {self.all_state_ticket(), self.time_ticket()}
        self.DeclareVectorOutputPort(
            "planner.com_ref", 9, self._calc_ref, prerequisites_of_calc=state_and_time
        )
        self.DeclareVectorOutputPort(
            "planner.status", 4, self._calc_status, prerequisites_of_calc={self.all_state_ticket()}
        )
        self.DeclareVectorOutputPort(
            "planner.shares", 24, self._calc_shares, prerequisites_of_calc={self.all_state_ticket()}
        )
        self.DeclareVectorOutputPort(
            "planner.times", 4, self._calc_times, prerequisites_of_calc={self.all_state_ticket()}
        )

    @staticmethod
    def planner_state(context) -> PlannerState:
        """The state of a context of this system."""
        return context.get_abstract_state(0).get_value()

    def deadline_summary(self, context) -> dict:
        """Planning-step wall times and overruns of a context of this system (ms, counts)."""
        s = self.planner_state(context)
        out = deadline_stats(np.asarray(s.step_times), self._period, s.step_cpu_times)
        out["planner_overrun_action"] = (
            "held the last plan" if self._hold_on_overrun else "used the late plan (simulated)"
        )
        out["planner_overrun_holds"] = s.n_overrun_holds
        # Solves DAQP could not finish, redone by the reference solver (OSQP for the
        # LMPC, Clp and Clarabel for the FDQP's two stages); the planner is one per run.
        out["planner_solver_fallbacks"] = self._planner.n_solver_fallbacks
        return out

    def first_plan_summary(self, context) -> dict:
        """K, CoM speed, braking distance (eq. 23) and sideways speed at the first plan.

        [1/s], [m/s], [m], [m/s]; the sideways speed is along the wall
        (:func:`~fallctl.maths.planner.sideways_speed`), None without a wall.
        """
        first = self.planner_state(context).first_plan
        if first is None:
            return {}
        k, sdot0, wall_normal = first
        sideways = None if wall_normal is None else sideways_speed(sdot0, wall_normal)
        return {
            "first_plan_k_per_s": float(k),
            "first_plan_com_speed_mps": float(np.linalg.norm(sdot0)),
            "braking_distance_m": braking_distance(sdot0, k),
            "first_plan_sideways_speed_mps": sideways,
        }

    def _update(self, context, state):
        t_start, cpu_start = time.perf_counter(), time.thread_time()
        old: PlannerState = context.get_abstract_state(0).get_value()
        if old.stopped or self._launched.Eval(context)[0] < 0.5:
            return
        new = copy.copy(old)
        snap = self._snap.Eval(context)
        t = context.get_time()
        rule = None
        if old.t_first_plan is not None:
            new.t_slow = slow_since(old.t_slow, t, snap.com_velocity, self._v_creep)
            rule = stopping_rule(snap.com_velocity, self._v_stop, t, new.t_slow, self._creep_time)
        if rule is not None:
            new.stopped, new.t_stop, new.s_stop = True, t, snap.com.copy()
            new.stop_rule = rule
            state.get_mutable_abstract_state(0).set_value(new)
            return
        step = copy.copy(self._dist.Eval(context))
        step.timings = dict(step.timings)
        self._planner.brake(snap, step)
        dist = step.distribution
        if dist is not None:
            new.k = dist.k
            new.shares = np.zeros(24)
            for c in dist.limbs:
                i = LIMB_NAMES.index(c)
                new.shares[3 * i : 3 * i + 3] = self._planner.mass * np.asarray(dist.sdot0_c[c])
                new.shares[12 + 3 * i : 15 + 3 * i] = self._planner.mass * np.asarray(dist.g_c[c])
        new.times = np.array(
            [step.timings.get(k, 0.0) for k in ("polytopes", "fdqp", "lmpc", "recombine")]
        )
        wall = max(time.perf_counter() - t_start, float(new.times.sum()))
        new.step_times = old.step_times + (wall,)
        new.step_cpu_times = old.step_cpu_times + (time.thread_time() - cpu_start,)
        late = wall > self._period
        if late:
            new.n_overruns += 1
            log.warning(
                "t = %.3f s: planning step took %.1f ms > the %.1f ms period%s",
                t,
                wall * 1e3,
                self._period * 1e3,
                "; holding the last plan" if self._hold_on_overrun else "",
            )
        if step.success and not (late and self._hold_on_overrun and old.trajectory is not None):
            new.trajectory = step.trajectory
            new.n_plans += 1
            if new.t_first_plan is None:
                new.t_first_plan = t
                new.first_plan = (new.k, snap.com_velocity.copy(), _wall_normal(step))
        elif step.success:
            new.n_overrun_holds += 1
        else:
            new.n_fallbacks += 1
            if step.cause in FAILURE_CAUSES:
                counts = list(old.fallback_causes)
                counts[FAILURE_CAUSES.index(step.cause)] += 1
                new.fallback_causes = tuple(counts)
            if len(old.events) < 20:
                new.events = old.events + [(t, step.reason)]
            held = "holding the last plan" if old.trajectory is not None else "no plan yet"
            log.warning("t = %.3f s: planning step failed (%s); %s", t, step.reason, held)
        state.get_mutable_abstract_state(0).set_value(new)

    def _calc_ref(self, context, output):
        s = self.planner_state(context)
        if s.stopped:
            output.SetFromVector(np.concatenate([s.s_stop, np.zeros(6)]))
        elif s.trajectory is not None:
            output.SetFromVector(np.concatenate(s.trajectory.sample(context.get_time())))
        else:
            output.SetFromVector(np.zeros(9))

    def _calc_status(self, context, output):
        s = self.planner_state(context)
        output.SetFromVector(
            [float(s.trajectory is not None), float(s.stopped), float(s.n_fallbacks), s.k]
        )

    def _calc_shares(self, context, output):
        output.SetFromVector(self.planner_state(context).shares)

    def _calc_times(self, context, output):
        output.SetFromVector(self.planner_state(context).times)


def _wall_normal(step) -> np.ndarray | None:
    """The normal of the first non-horizontal surface a limb of ``step`` plans against."""
    for surface in step.surfaces.values():
        if abs(float(surface.n[2])) < 1.0 - 1e-6:
            return surface.n
    return None
