"""The whole-body controller: the gain-adaptive QP of eq. 1 with the paper's task sequence.

Phases (section VI):

- PRE (before the impact is launched): the standard QP holding the pre-impact posture;
- IMPACT (launched, no plan yet): the adaptive QP with every task removed but the
  minimisation of the stiffness and damping;
- TRACK (a plan arrived): the adaptive QP tracking the planner's CoM trajectory, with a
  low-weight posture task toward the posture at impact. The plan is tracked from the
  first hand contact on: the planner is launched on the *predicted* contact and its first
  plan can arrive before the hands touch, when only the feet could brake (tracking it
  then made the QP stiffen the legs to the gain bounds);
- REST (the planner's stopping criterion fired): back to the standard QP, the posture
  weight increased and the CoM task a set-point at the CoM position of the stop. The
  posture reference is the posture of the stop, not the one at impact: with the hands
  held on the wall, pulling toward the impact posture kept a lateral sway going.

In the standard QP the robot is position controlled, as a real HRP-4 is: its servos hold
the phase's posture reference with fixed stiff gains (``standard_gains``, the stiff PD
baseline's) and the QP's torques are their feed-forward. Torque control alone, held for
5 ms between ticks, let the arms' yaw and roll and a lateral sway drift and grow at rest
(1-4 cm/s), whatever the posture gains of the QP.

Without a planner (``adaptive-qp``, ref. [8]) TRACK damps the CoM velocity instead of
following a plan (an instantaneous task with no foresight: sddot_ref = 0, sdot_ref = 0,
no position target), and REST starts when the CoM speed falls below ``v_stop``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from fallctl.maths.controller import IMPACT, PHASES, PRE, REST, TRACK, ControllerConfig
from fallctl.maths.planner import nearest_surfaces
from fallctl.maths.wbqp.qp import ContactPoint, Tasks, WholeBodyQP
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
    last_stats: tuple = (0.0, 1.0, 0.0)
    s_rest: np.ndarray | None = None
    q_rest: np.ndarray | None = None
    t_rest: float | None = None
    failures: list = field(default_factory=list)


class WholeBodyController(LeafSystem):
    """The adaptive whole-body QP at ``period`` [s] (paper: 5 ms).

    Input ports: ``dynamics.snapshot``, ``contact.corner_touch`` (16), ``contact.limb_touch``
    (4), ``impact.launched`` (1), ``impact.q_ref`` (n), and with a planner
    ``planner.com_ref`` (9) and ``planner.status`` (4). Output ports: ``servo.command``,
    ``wbc.gains`` (2n: K [N m/rad] then B [N m s/rad]), ``wbc.phase`` (1),
    ``wbc.tau_qp`` (n: the QP's torques [N m]), ``wbc.qp_stats`` (3: the last solve's time
    [s], success, largest contact residual [m/s^2]).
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
    ):
        super().__init__()
        self.config = cfg = config or ControllerConfig()
        self._robot, self._surfaces, self._mu = robot, surfaces, mu
        self._with_planner = with_planner
        n = self._n = len(robot.joint_names)
        groups = [j.group for j in robot.spec.joints]
        self.compliant = np.array([g in LIMB_NAMES for g in groups])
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
            3,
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

    def contact_points(self, snap, context) -> list[ContactPoint]:
        """The sticking contacts of this tick: touching foot corners and touching hands."""
        corners = self._corners.Eval(context)
        touch = self._touch.Eval(context)
        surfaces = nearest_surfaces(snap, self._surfaces)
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

    def _phase(self, old: ControllerState, context, snap) -> int:
        if self._launched.Eval(context)[0] < 0.5:
            return PRE
        touch = self._touch.Eval(context)
        hand_contact = (
            old.phase in (TRACK, REST) or max(touch[LIMB_NAMES.index(h)] for h in HANDS) > 0.5
        )
        if self._with_planner:
            has_plan, stopped = self._status.Eval(context)[:2]
            if stopped > 0.5:
                return REST
            return TRACK if (has_plan > 0.5 and hand_contact) else IMPACT
        if old.phase == REST or (
            old.phase == TRACK and np.linalg.norm(snap.com_velocity) < self.config.v_stop
        ):
            return REST
        return TRACK if hand_contact else IMPACT

    def _update(self, context, state):
        cfg = self.config
        old = self.state(context)
        snap = self._snap.Eval(context)
        t = context.get_time()
        robot = self._robot
        q, v = robot.joint_positions(snap.q), robot.joint_velocities(snap.v)
        phase = self._phase(old, context, snap)
        q_impact = self._q_ref.Eval(context)
        com = (snap.com, snap.com_velocity, snap.J_com, snap.Jdot_v_com)
        s_rest, t_rest, q_rest = old.s_rest, old.t_rest, old.q_rest
        if phase == REST and s_rest is None:
            s_rest, t_rest, q_rest = snap.com.copy(), t, q.copy()
        zero3 = np.zeros(3)
        if phase == PRE:
            tasks = Tasks(
                q_ref=self._q_init,
                w_posture=cfg.w_posture_pre,
                posture_kp=cfg.posture_kp_pre,
                posture_kd=cfg.posture_kd_pre,
            )
            adaptive = False
        elif phase == IMPACT:
            # "All tasks are removed but the minimisation of the stiffness and damping"
            # (section VI): the acceleration regulariser too, the contacts stay.
            tasks, adaptive = Tasks(w_gain=cfg.w_gain, w_qddot=0.0), True
        elif phase == TRACK:
            if self._with_planner:
                ref = self._com_ref.Eval(context)
                com_task = (ref[:3], ref[3:6], ref[6:])
                tasks = Tasks(
                    com=com_task,
                    q_ref=q_impact,
                    w_com=cfg.w_com,
                    w_posture=cfg.w_posture_track,
                    w_gain=cfg.w_gain,
                )
            else:
                tasks = Tasks(
                    com=(snap.com, zero3, zero3),
                    q_ref=q_impact,
                    w_com=cfg.w_com,
                    w_posture=cfg.w_posture_track,
                    w_gain=cfg.w_gain,
                )
            adaptive = True
        else:
            target = self._com_ref.Eval(context)[:3] if self._with_planner else s_rest
            tasks = Tasks(
                com=(target, zero3, zero3),
                q_ref=q_rest,
                w_com=cfg.w_com,
                w_posture=cfg.w_posture_rest,
                posture_kp=cfg.posture_kp_pre,
                posture_kd=cfg.posture_kd_pre,
            )
            adaptive = False
        points = self.contact_points(snap, context)
        result = self.qp.solve(
            snap.H, snap.c, q, v, points, tasks, adaptive=adaptive, q_gain_ref=q_impact, com=com
        )
        new = replace(
            old,
            phase=phase,
            n_solves=old.n_solves + 1,
            s_rest=s_rest,
            t_rest=t_rest,
            q_rest=q_rest,
            last_stats=(result.solve_time_s, float(result.success), result.contact_residual),
        )
        n = self._n
        zeros = np.zeros(n)
        if result.success:
            if adaptive:
                S = self.compliant
                tau_ff = np.where(S, 0.0, result.tau)
                command = ServoCommand(q_impact, zeros, result.K, result.B, tau_ff)
            else:
                # Standard mode: fixed (stiff) servo gains around the phase's posture, the
                # QP's torque as feed-forward (module docstring).
                command = ServoCommand(tasks.q_ref, zeros, self._K_fixed, self._B_fixed, result.tau)
            new.command = command.to_vector()
            new.K, new.B, new.tau = result.K, result.B, result.tau
        else:
            new.n_failures = old.n_failures + 1
            if len(old.failures) < 20:
                new.failures = old.failures + [(t, PHASES[phase], result.status)]
            if adaptive and old.phase not in (IMPACT, TRACK):
                tau_max = robot.tau_max
                K = np.where(self.compliant, tau_max * cfg.fallback_stiffness_s, 0.0)
                B = np.where(self.compliant, tau_max * cfg.fallback_damping_s, 0.0)
                new.command = ServoCommand(q_impact, zeros, K, B, zeros).to_vector()
                new.K, new.B = K, B
                held = "compliant fallback gains"
            else:
                held = "the last command"
            log.warning(
                "t = %.3f s: whole-body QP failed in phase %s (%s); holding %s",
                t,
                PHASES[phase],
                result.status,
                held,
            )
        state.get_mutable_abstract_state(0).set_value(new)
