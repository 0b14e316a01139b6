"""The whole-body controller: the gain-adaptive QP of eq. 1 with the paper's task sequence.

The phases, their tasks and the servo-command rules are pure functions of
:mod:`fallctl.maths.controller` (section VI, described there). This LeafSystem reads its
ports, calls them, solves the whole-body QP, stores the result and logs failures.

In the standard QP (PRE, REST) the robot is position controlled, as a real HRP-4 is: its
servos hold the phase's posture with fixed stiff gains (``standard_gains``, the stiff PD
baseline's) and the QP's torques are their feed-forward (why: measured drift under torque
control alone, in :func:`fallctl.maths.controller.servo_choice`).
"""

from __future__ import annotations

import copy
import logging
import time
from dataclasses import dataclass, field, replace

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from fallctl.maths.controller import (
    FALLBACK,
    HELD,
    PHASES,
    PRE,
    REST,
    TRACK,
    ControllerConfig,
    PlannerStatus,
    RestAnchor,
    TrunkAim,
    aimed_posture,
    next_phase,
    phase_tasks,
    rest_anchor,
    servo_choice,
)
from fallctl.maths.lmpc.recombine import slow_since, stopping_rule
from fallctl.maths.planner import nearest_surfaces
from fallctl.maths.surfaces import slide_axis
from fallctl.maths.wbqp.impact_band import landing_floor
from fallctl.maths.wbqp.qp import ContactPoint, WholeBodyQP
from fallctl.maths.wbqp.reach import reach_task
from fallctl.model.spec import HANDS, LIMB_NAMES
from fallctl.systems.servo import ServoCommand

log = logging.getLogger("fallctl.wbc")


@dataclass
class ControllerState:
    """Held servo command, phase, gains and counters (kept small: Drake copies it)."""

    command: np.ndarray
    phase: int = PRE
    K: np.ndarray | None = None
    B: np.ndarray | None = None
    tau: np.ndarray | None = None
    n_solves: int = 0
    n_failures: int = 0
    last_stats: tuple = (0.0, 1.0, 0.0, 0.0, 0.0)
    rest: RestAnchor | None = None
    failures: list = field(default_factory=list)
    v: np.ndarray | None = None  # the joint velocities of the last tick [rad/s]
    t_slow: float | None = None  # since when the CoM is below v_creep (no planner)
    stop_rule: str | None = None  # what started REST without a planner: "stop speed", "creep"

    def __deepcopy__(self, memo):
        # Drake clones an abstract state with copy.deepcopy twice per update (1200 clones
        # in the 3 s wall fall); a shallow copy is enough because the controller never
        # mutates a state in place: each tick builds a new one (``replace``) whose changed
        # fields are new objects.
        return copy.copy(self)

    @property
    def t_rest(self) -> float | None:
        """Time [s] REST started (None before)."""
        return None if self.rest is None else self.rest.t


class WholeBodyController(LeafSystem):
    """The adaptive whole-body QP at ``period`` [s] (paper: 5 ms).

    Input ports: ``dynamics.snapshot``, ``contact.corner_touch`` (16), ``contact.limb_touch``
    (4), ``impact.launched`` (1), ``impact.q_ref`` (n), and with a planner
    ``planner.com_ref`` (9) and ``planner.status`` (4). Output ports: ``servo.command``,
    ``wbc.gains`` (2n: K [N m/rad] then B [N m s/rad]), ``wbc.phase`` (1),
    ``wbc.tau_qp`` (n: the QP's torques [N m]), ``wbc.qp_stats`` (5: the last solve's time
    [s], success, largest contact residual [m/s^2], the whole tick's wall time [s], from
    the snapshot's evaluation to the command, and the same tick's CPU time [s], this
    thread's: wall time less the waits for a core that other processes cause).
    ``trunk_aim`` (:func:`fallctl.plant.trunk_aim.trunk_aim`, None: no aim): the joint
    PRE's posture reference turns toward the CoM's sideways motion
    (:func:`~fallctl.maths.controller.aimed_posture`).
    """

    def __init__(
        self,
        robot,
        surfaces: dict,
        mu: float,
        H_joint_diag,
        q_init,
        period: float,
        *,
        with_planner: bool,
        config: ControllerConfig | None = None,
        standard_gains=None,
        trunk_aim: TrunkAim | None = None,
    ):
        super().__init__()
        self.config = cfg = config or ControllerConfig()
        self._robot, self._surfaces, self._mu = robot, surfaces, mu
        self._with_planner = with_planner
        n = self._n = len(robot.joint_names)
        groups = [j.group for j in robot.spec.joints]
        self.compliant = np.array([g in cfg.compliant_limbs for g in groups])
        nv = int(max(robot.v_index)) + 1
        self.qp = WholeBodyQP(
            nv,
            robot.v_index,
            robot.tau_max,
            self.compliant,
            H_joint_diag,
            max_points=sum(max(len(robot.spec.limb(c).corner_geometries), 1) for c in LIMB_NAMES),
            config=cfg.wbqp,
        )
        self._q_init = np.asarray(q_init, float)
        self._trunk_aim = trunk_aim
        # The hands' surface is the robot file's; its line is fixed for the run.
        self._slide_axis = slide_axis(surfaces.get(robot.spec.limb(HANDS[0]).surface))
        zeros = np.zeros(n)
        K0, B0 = standard_gains if standard_gains is not None else (zeros, zeros)
        self._K_fixed, self._B_fixed = K0, B0
        initial = ServoCommand(self._q_init, zeros, K0, B0, zeros).to_vector()

        self._snap = self.DeclareAbstractInputPort("dynamics.snapshot", AbstractValue.Make(None))
        self._corners = self.DeclareVectorInputPort("contact.corner_touch", 16)
        self._touch = self.DeclareVectorInputPort("contact.limb_touch", 4)
        self._launched = self.DeclareVectorInputPort("impact.launched", 1)
        self._q_ref = self.DeclareVectorInputPort("impact.q_ref", n)
        if with_planner:
            self._com_ref = self.DeclareVectorInputPort("planner.com_ref", 9)
            self._status = self.DeclareVectorInputPort("planner.status", 4)
        self.DeclareAbstractState(AbstractValue.Make(ControllerState(initial)))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)
        deps = {self.all_state_ticket()}
        self.DeclareVectorOutputPort(
            "servo.command",
            BasicVector(ServoCommand.size(n)),
            lambda c, o: o.SetFromVector(self.state(c).command),
            prerequisites_of_calc=deps,
        )
        self.DeclareVectorOutputPort(
            "wbc.gains", BasicVector(2 * n), self._calc_gains, prerequisites_of_calc=deps
        )
        self.DeclareVectorOutputPort(
            "wbc.phase",
            1,
            lambda c, o: o.SetFromVector([self.state(c).phase]),
            prerequisites_of_calc=deps,
        )
        self.DeclareVectorOutputPort(
            "wbc.tau_qp", BasicVector(n), self._calc_tau, prerequisites_of_calc=deps
        )
        self.DeclareVectorOutputPort(
            "wbc.qp_stats",
            5,
            lambda c, o: o.SetFromVector(self.state(c).last_stats),
            prerequisites_of_calc=deps,
        )

    @staticmethod
    def state(context) -> ControllerState:
        """The controller state of a context of this system."""
        return context.get_abstract_state(0).get_value()

    def _calc_gains(self, context, output):
        s = self.state(context)
        zeros = np.zeros(self._n)
        output.SetFromVector(
            np.concatenate([zeros if s.K is None else s.K, zeros if s.B is None else s.B])
        )

    def _calc_tau(self, context, output):
        s = self.state(context)
        output.SetFromVector(np.zeros(self._n) if s.tau is None else s.tau)

    def contact_points(self, snap, context, surfaces=None) -> list[ContactPoint]:
        """The sticking contacts of this tick: touching foot corners and touching hands.

        ``surfaces``: each limb's nearest surface (``nearest_surfaces``) if the tick has it.
        """
        corners = self._corners.Eval(context)
        touch = self._touch.Eval(context)
        surfaces = surfaces or nearest_surfaces(snap, self._surfaces)
        points = []
        v = snap.v
        for i, c in enumerate(LIMB_NAMES):
            limb = self._robot.spec.limb(c)
            E = surfaces[c].E
            if limb.corner_geometries:
                for k in range(len(limb.corner_geometries)):
                    if corners[4 * i + k] > 0.5:
                        J = snap.J_corners[c][3 * k : 3 * k + 3]
                        Jd = snap.Jdot_v_corners[c][3 * k : 3 * k + 3]
                        points.append(ContactPoint(c, J, Jd, E, self._mu, J @ v))
            elif touch[i] > 0.5:
                J = snap.J_ee[c]
                points.append(ContactPoint(c, J, snap.Jdot_v_ee[c], E, self._mu, J @ v))
        return points

    def _planner_inputs(self, context):
        """(PlannerStatus, (s_ref, sdot_ref, sddot_ref)) from the planner's ports, or Nones."""
        if not self._with_planner:
            return None, None
        has_plan, stopped = self._status.Eval(context)[:2]
        ref = self._com_ref.Eval(context)
        return PlannerStatus(has_plan > 0.5, stopped > 0.5), (ref[:3], ref[3:6], ref[6:])

    def _update(self, context, state):
        t_tick, cpu_tick = time.perf_counter(), time.thread_time()
        cfg, robot = self.config, self._robot
        old = self.state(context)
        snap = self._snap.Eval(context)
        t = context.get_time()
        q, v = robot.joint_positions(snap.q), robot.joint_velocities(snap.v)
        touch = self._touch.Eval(context)
        planner, com_ref = self._planner_inputs(context)
        # Without a planner the controller applies the stopping rules itself, in TRACK.
        t_slow, rule = None, None
        if planner is None and old.phase == TRACK:
            t_slow = slow_since(old.t_slow, t, snap.com_velocity, cfg.v_creep)
            rule = stopping_rule(snap.com_velocity, cfg.v_stop, t, t_slow, cfg.creep_time_s)
        phase = next_phase(
            old.phase,
            launched=self._launched.Eval(context)[0] > 0.5,
            hand_touch=max(touch[LIMB_NAMES.index(h)] for h in HANDS) > 0.5,
            com_velocity=snap.com_velocity,
            planner=planner,
            v_stop=cfg.v_stop,
            creeping=rule == "creep",
        )
        rest = rest_anchor(phase, old.rest, t, snap.com, q)
        q_impact = self._q_ref.Eval(context)
        q_pre = self._q_init
        if phase == PRE:
            q_pre = aimed_posture(self._q_init, self._trunk_aim, snap.com_velocity, cfg)
        plan = phase_tasks(
            phase,
            cfg,
            q_init=q_pre,
            q_impact=q_impact,
            com_now=snap.com,
            com_ref=com_ref,
            rest=rest,
            slide_axis=self._slide_axis,
        )
        result = self._solve(context, snap, q, v, plan, q_impact)
        choice = servo_choice(
            result,
            plan,
            old.phase,
            q_impact=q_impact,
            compliant=self.compliant,
            standard_gains=(self._K_fixed, self._B_fixed),
            tau_max=robot.tau_max,
            config=cfg,
            q_joints=q,
            v_joints=v,
            rest_elapsed_s=None if rest is None else t - rest.t,
            v_change=None if old.v is None else v - old.v,
        )
        new = replace(
            old,
            v=v,
            t_slow=t_slow,
            stop_rule=rule if phase == REST and old.phase == TRACK else old.stop_rule,
            phase=phase,
            n_solves=old.n_solves + 1,
            rest=rest,
            last_stats=(
                result.solve_time_s,
                float(result.success),
                result.contact_residual,
                time.perf_counter() - t_tick,
                time.thread_time() - cpu_tick,
            ),
        )
        if choice.kind != HELD:
            zeros = np.zeros(self._n)
            command = ServoCommand(choice.q_ref, zeros, choice.K, choice.B, choice.tau_ff)
            new.command = command.to_vector()
            new.K, new.B = choice.gains_K, choice.gains_B
            if choice.tau is not None:
                new.tau = choice.tau
        if not result.success:
            self._record_failure(old, new, t, phase, result.status, choice.kind)
        state.get_mutable_abstract_state(0).set_value(new)

    def landing_floor(self, snap, surfaces) -> np.ndarray | None:
        """The servo band's per-joint floor [rad/s] (``impact_band.landing_floor``)."""
        wbqp = self.config.wbqp
        per_speed, h = wbqp.landing_jump_per_speed, wbqp.control_dt
        return landing_floor(snap, surfaces, self._robot.limb_joints, self._n, per_speed, h)

    def _solve(self, context, snap, q, v, plan, q_impact):
        """The whole-body QP of eq. 1 at this tick's state, contacts and tasks."""
        surfaces = nearest_surfaces(snap, self._surfaces)
        tasks = plan.tasks
        if plan.adaptive:
            floor = self.landing_floor(snap, surfaces)
            if floor is not None:
                tasks = replace(tasks, servo_band_floor=floor)
        points = self.contact_points(snap, context, surfaces)
        if plan.reach:
            on = {p.limb for p in points}
            off = [c for c in self.config.reach_limbs if c not in on]
            reach = reach_task(snap, surfaces, off, self.config.wbqp)
            if reach is not None:
                tasks = replace(tasks, reach=reach)
        return self.qp.solve(
            snap.H,
            snap.c,
            q,
            v,
            points,
            tasks,
            adaptive=plan.adaptive,
            q_gain_ref=q_impact,
            com=(
                snap.com,
                snap.com_velocity,
                snap.J_com,
                snap.Jdot_v_com,
                snap.L,
                snap.A_L,
                snap.Adot_L_v,
            ),
        )

    @staticmethod
    def _record_failure(old, new, t, phase, status, kind):
        new.n_failures = old.n_failures + 1
        if len(old.failures) < 20:
            new.failures = old.failures + [(t, PHASES[phase], status)]
        held = "compliant fallback gains" if kind == FALLBACK else "the last command"
        log.warning(
            "t = %.3f s: whole-body QP failed in phase %s (%s); holding %s",
            t,
            PHASES[phase],
            status,
            held,
        )
