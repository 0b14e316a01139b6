"""The fall's logged signals, from the few signals the loop records at every plant step.

At the 1 ms plant step the diagram logs three vectors: the plant state [q; v], the servo
command in force (a cached controller output: logging it calls no Python) and the
contact monitor's summary. Every other 1 ms signal is a function of those samples and is
computed here after the run, with the same expressions the loop would have evaluated at
the same sample times: the commanded torque (``servo_law`` of the logged state and
command, bit-for-bit the servo's ``robot.tau_commanded``), the applied torque (its
saturation), the CoM position and velocity, the centroidal angular momentum L and the
torso's orientation (the plant's own functions on the logged state), the momentum M sdot,
the contact moment about the CoM (from the logged contact wrench) and the push force (a
function of time). Each Python output
logged at 1 ms cost one Python call per plant step in the loop (50-130 us each).
"""

from __future__ import annotations

import numpy as np

from fallctl.systems.monitors import CONTACT_SLICES
from fallctl.systems.servo import servo_law

Log = tuple[np.ndarray, np.ndarray]


def torque_logs(state: Log, command: Log, robot, n_q: int) -> dict[str, Log]:
    """``tau_commanded`` and ``tau_applied`` [N m] (table order) from the state and command.

    ``state``: (t [s], (T, n_q + n_v)) plant states; ``command``: (t [s], (T, 5n)) servo
    commands logged at the same times (two loggers of the same period).
    """
    t, x = state
    _, c = command
    q = x[:, np.asarray(robot.q_index)]
    v = x[:, n_q + np.asarray(robot.v_index)]
    tau = servo_law(q, v, c) if len(t) else np.zeros((0, len(robot.joint_names)))
    tau_max = np.asarray(robot.tau_max, float)
    return {"tau_commanded": (t, tau), "tau_applied": (t.copy(), np.clip(tau, -tau_max, tau_max))}


def contact_logs(summary: Log) -> dict[str, Log]:
    """The contact monitor's signals (limb forces [N], touch flags, strikes [N]) by name."""
    t, s = summary
    return {name: (t.copy(), s[:, sl].copy()) for name, sl in CONTACT_SLICES.items()}


def com_logs(state: Log, plant, torso=None) -> dict[str, Log]:
    """CoM and centroidal signals on each logged state, world frame.

    CoM position s [m], velocity sdot [m/s] and momentum M sdot [kg m/s] (the plant's
    ``CalcCenterOfMassPositionInWorld`` and ``CalcCenterOfMassTranslationalVelocityInWorld``);
    the centroidal angular momentum L [kg m^2/s], the angular momentum about s
    (``CalcSpatialMomentumInWorldAboutPoint`` at s: the angular part of Euler's equation,
    dL/dt = sum_c (p_c - s) x f_c, that the paper's eq. 37 leaves out); and, when the
    ``torso`` body is given, its orientation R_WT as a unit quaternion (w, x, y, z) [1].
    """
    t, x = state
    context = plant.CreateDefaultContext()
    mass = plant.CalcTotalMass(context)
    s = np.zeros((len(t), 3))
    sdot = np.zeros((len(t), 3))
    L = np.zeros((len(t), 3))
    quat = np.zeros((len(t), 4))
    for k in range(len(t)):
        plant.SetPositionsAndVelocities(context, x[k])
        s[k] = plant.CalcCenterOfMassPositionInWorld(context)
        sdot[k] = plant.CalcCenterOfMassTranslationalVelocityInWorld(context)
        L[k] = plant.CalcSpatialMomentumInWorldAboutPoint(context, s[k]).rotational()
        if torso is not None:
            quat[k] = torso.EvalPoseInWorld(context).rotation().ToQuaternion().wxyz()
    out = {
        "com_position": (t.copy(), s),
        "com_velocity": (t.copy(), sdot),
        "com_momentum": (t.copy(), mass * sdot),
        "angular_momentum": (t.copy(), L),
    }
    if torso is not None:
        out["torso_orientation"] = (t.copy(), quat)
    return out


def contact_moment_log(com_position: Log, contact_wrench: Log) -> Log:
    """The contact forces' moment about the CoM, sum_c (p_c - s) x f_c [N m], world frame.

    From the logged wrench (moment M_O about the world origin, then force F) and CoM s:
    M_O - s x F. The wrench logged at t_k is the result of the plant step (t_{k-1}, t_k],
    whose contact points come from the geometry at its start, so the moment is taken about
    s(t_{k-1}) (s(t_0) for the first sample, whose wrench precedes any step). Measured on
    the paper's fall under the stiff PD (1.2 s, after the push): integrated, this moment
    matches the change of the logged L to 1.4e-4 of max |L|; about s(t_k) to 6.3e-3.
    """
    t, s = com_position
    _, w = contact_wrench
    s_start = np.vstack([s[:1], s[:-1]]) if len(s) else s
    return t.copy(), w[:, :3] - np.cross(s_start, w[:, 3:])


def push_log(t: np.ndarray, push) -> Log:
    """The push force [N] (world) at each sample time [s], from ``push.force_at``."""
    return t.copy(), np.array([push.force_at(tk) for tk in t]).reshape(len(t), 3)


__all__ = ["com_logs", "contact_logs", "contact_moment_log", "push_log", "torque_logs"]
