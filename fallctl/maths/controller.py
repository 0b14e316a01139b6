"""The whole-body controller's phases and their settings (section VI).

PRE (before the impact is launched), IMPACT (launched, no plan yet), TRACK (a plan
arrived, or the CoM damped without a planner), REST (the stopping criterion fired); what
each phase does is described in :mod:`fallctl.systems.wbc`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from fallctl.maths.wbqp.qp import WbqpConfig

PRE, IMPACT, TRACK, REST = 0, 1, 2, 3
PHASES = ("pre", "impact", "track", "rest")


@dataclass(frozen=True)
class ControllerConfig:
    """Task weights per phase and the fallback gains of the whole-body controller.

    ``posture_kp_pre`` [1/s^2] / ``posture_kd_pre`` [1/s]: the posture gains of the
    standard QP (before the impact and at rest), stiff enough to hold the pre-impact
    posture under the push (the paper assumes the pre-impact phase done; at the default
    25 / 10 the hips yielded 15 deg) and the rest posture still (at 25 / 10 the arms'
    yaw and roll and the body's lateral sway drifted at 1-2 cm/s).
    ``w_posture_track`` / ``w_posture_rest``: posture weight in TRACK ("relatively low",
    here against the CoM task's 10) and in REST ("increased"). At 1 the robot on a
    vertical wall rolled sideways at 1-3 cm/s under the re-anchored plans and never
    stopped; 3 brought every wall fall of scenarios/ to rest; ``w_com``: CoM task weight;
    ``w_gain``: gain minimisation;
    ``fallback_stiffness_s`` [1/rad] and ``fallback_damping_s`` [s/rad]: the compliant
    gains K = tau_max * fallback_stiffness_s, B = tau_max * fallback_damping_s used when a
    QP fails with no earlier adaptive command to hold; ``v_stop`` [m/s]: the rest speed
    of the planner-free variant.
    """

    w_posture_pre: float = 1.0
    posture_kp_pre: float = 400.0
    posture_kd_pre: float = 40.0
    w_posture_track: float = 3.0
    w_posture_rest: float = 10.0
    w_com: float = 10.0
    w_gain: float = 1.0
    fallback_stiffness_s: float = 1.0
    fallback_damping_s: float = 0.2
    v_stop: float = 0.01
    wbqp: WbqpConfig = field(default_factory=WbqpConfig)
