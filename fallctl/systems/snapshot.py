"""The shared per-tick dynamics and the impact detector."""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from fallctl.maths.impact_prediction import predicted_clearance
from fallctl.maths.snapshot import DynamicsSnapshot
from fallctl.model.spec import HANDS, LIMB_NAMES
from fallctl.plant.dynamics import PlantDynamics


class DynamicsSystem(LeafSystem):
    """Whole-body dynamics at the current state, computed once per state change.

    Input port ``robot.state``; output port ``dynamics.snapshot`` (DynamicsSnapshot). Every
    consumer in a tick (impact detector, planner, controller) evaluates the same cached
    value.
    """

    def __init__(self, plant, robot):
        super().__init__()
        self._dynamics = PlantDynamics(plant, robot)
        self._nq = plant.num_positions()
        self._state = self.DeclareVectorInputPort("robot.state", plant.num_multibody_states())
        self.DeclareAbstractOutputPort(
            "dynamics.snapshot",
            lambda: AbstractValue.Make(self._empty()),
            self._calc,
            prerequisites_of_calc={self._state.ticket(), self.time_ticket()},
        )

    def _empty(self) -> DynamicsSnapshot:
        return None  # allocated lazily: a real snapshot needs a state

    def _calc(self, context, output):
        x = self._state.Eval(context)
        output.set_value(self._dynamics.snapshot(x[: self._nq], x[self._nq :], context.get_time()))


@dataclass
class ImpactState:
    """Latched impact detection.

    The launch time [s] (None before), the posture at launch [rad] (the q_ref of the
    compliant PD law) and the first hand contact time [s].
    """

    t_launch: float | None = None
    q_ref: np.ndarray | None = None
    t_contact: float | None = None

    def __deepcopy__(self, memo):
        # Drake deep-copies an abstract state around every update; the detector never
        # mutates one in place (each update builds a new ImpactState), so a shallow copy
        # is a faithful clone.
        return copy.copy(self)


class ImpactDetector(LeafSystem):
    """Detects the hands' impact the paper's way (section VI) and says which limbs touch.

    Every ``period`` [s] it predicts, by an Euler step of ``horizon`` [s] (paper: 15 ms),
    the distance of the hands' contact-patch corners to the environment surfaces; when it
    reaches zero (or a hand touches), it latches the launch time and the posture at that
    instant. Input ports: ``dynamics.snapshot``, ``contact.limb_touch`` (4). Output ports:
    ``impact.launched`` (1: 1 from launch on), ``impact.q_ref`` (n joints, the posture at
    launch, or the current posture before), ``contacts.active`` (4: feet touching; hands
    touching, or launched and not yet touching for at most ``pending_s`` [s]),
    ``impact.clearance`` (2: predicted clearance of each hand [m]).
    """

    def __init__(
        self, robot, surfaces: dict, period: float, horizon: float = 0.015, pending_s: float = 0.1
    ):
        super().__init__()
        self._robot = robot
        self._surfaces = list(surfaces.values())
        self._horizon, self._pending = horizon, pending_s
        n = len(robot.joint_names)
        self._snap = self.DeclareAbstractInputPort("dynamics.snapshot", AbstractValue.Make(None))
        self._touch = self.DeclareVectorInputPort("contact.limb_touch", 4)
        self._state = self.DeclareAbstractState(AbstractValue.Make(ImpactState()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "impact.launched",
            1,
            self._calc_launched,
            prerequisites_of_calc={self.all_state_ticket()},
        )
        self.DeclareVectorOutputPort(
            "impact.q_ref",
            BasicVector(n),
            self._calc_q_ref,
            prerequisites_of_calc={self.all_state_ticket(), self._snap.ticket()},
        )
        self.DeclareVectorOutputPort(
            "contacts.active",
            4,
            self._calc_active,
            prerequisites_of_calc={
                self.all_state_ticket(),
                self._touch.ticket(),
                self.time_ticket(),
            },
        )
        self.DeclareVectorOutputPort(
            "impact.clearance", 2, self._calc_clearance, prerequisites_of_calc={self._snap.ticket()}
        )

    def clearance(self, snap: DynamicsSnapshot) -> np.ndarray:
        """Predicted clearance [m] of each hand in ``horizon`` seconds."""
        return np.array(
            [
                predicted_clearance(
                    snap.p_corners[h], snap.J_corners[h] @ snap.v, self._surfaces, self._horizon
                )
                for h in HANDS
            ]
        )

    def _update(self, context, state):
        s: ImpactState = context.get_abstract_state(0).get_value()
        touch = self._touch.Eval(context)
        hands_touch = touch[[LIMB_NAMES.index(h) for h in HANDS]].max() > 0.5
        if s.t_launch is not None and (s.t_contact is not None or not hands_touch):
            return
        snap = self._snap.Eval(context)
        new = ImpactState(s.t_launch, s.q_ref, s.t_contact)
        if new.t_launch is None and (hands_touch or self.clearance(snap).min() <= 0.0):
            new.t_launch = context.get_time()
            new.q_ref = self._robot.joint_positions(snap.q)
        if hands_touch and new.t_contact is None:
            new.t_contact = context.get_time()
        state.get_mutable_abstract_state(0).set_value(new)

    def _calc_launched(self, context, output):
        s = context.get_abstract_state(0).get_value()
        output.SetFromVector([0.0 if s.t_launch is None else 1.0])

    def _calc_q_ref(self, context, output):
        s = context.get_abstract_state(0).get_value()
        if s.q_ref is None:
            output.SetFromVector(self._robot.joint_positions(self._snap.Eval(context).q))
        else:
            output.SetFromVector(s.q_ref)

    def _calc_active(self, context, output):
        s = context.get_abstract_state(0).get_value()
        touch = self._touch.Eval(context) > 0.5
        active = touch.astype(float)
        if s.t_launch is not None and s.t_contact is None:
            if context.get_time() - s.t_launch <= self._pending:
                for h in HANDS:
                    active[LIMB_NAMES.index(h)] = 1.0
        output.SetFromVector(active)

    def _calc_clearance(self, context, output):
        output.SetFromVector(self.clearance(self._snap.Eval(context)))
