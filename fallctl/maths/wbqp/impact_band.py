r"""The servo bound's velocity band at a landing limb (fallctl's extension of eq. 1).

``servo_bound`` keeps the PD law K e - B qdot within the torque limits over the 5 ms
servo interval for any joint velocity within a band Delta_v around the tick's. One
scalar band for every joint (``WbqpConfig.servo_velocity_jump``, 3 rad/s) is too narrow
for a limb that lands within the interval and too wide for the others: a wider band
lowers every joint's damping ceiling B <= tau_max / (|qdot| + Delta_v).

**What overshoots (measured).** 200 randomised wall falls (``campaigns/wall_mc.yaml``,
seed 1, adaptive-mpc): in the first 100, 10 peaks above tau_max, all on a wrist
(tau_max 12 N m), all the damping term alone (K ~ 0, B at its ceiling 12 / 3 = 4 N m s/rad),
9 in the interval where that hand touches the wall (3-4 ms after the tick), the wrist's
velocity changing by 3.2-5.0 rad/s within 1-2 ms of the touch, 1.7-2.3 rad/s per m/s of
the palm's approach speed (1.5-2.6 m/s); the tenth 2 ms after a tick with the hand
already in and still closing.

**Why not the rigid impact.** A frictionless inelastic impact on the closing corners,
Delta v = H^-1 J_N^T P (the LCP of Gauss' principle), predicted that wrist's jump with
the wrong sign in 5 of those 6 cases checked and 2-3 times too large (7-11 rad/s against
3-4 observed); restricted to the limb's block H_c (the paper's decoupled limb) 5-40 rad/s;
a massless hand that stops rotating (the wrist joints take its angular rate) the right
sign on the wrist pitch, the wrong one on its yaw. The compliant palm and the joints'
rotor inertia make the landing a few-ms event that no single impulse model matched, so
the band is set per landing limb from its approach speed, the one measured quantity the
jump scaled with.

**The band.** Limb c lands within the coming interval when one of its patch corners i
(gap d_i = n^T (p_i - p0) to the surface the limb faces, normal rate v_n,i = n^T J_i v,
n toward the robot) has v_n,i < 0 and d_i + v_n,i h <= 0: it touches within h, or it is
in and still closing (the palm compressing). Its joints' band is then

.. math::

    \Delta_{v,j} = \max(\Delta_0, \kappa \, |\min_i v_{n,i}|), \qquad j \in c,

with Delta_0 the configured scalar band and kappa [rad/s per m/s] the landing band's
slope (``WbqpConfig.landing_jump_per_speed``); every other joint keeps Delta_0.
"""

from __future__ import annotations

import numpy as np


def closing_speed(points, J_points, v, surface, lookahead: float) -> float:
    """|v_n| [m/s] of the limb's fastest corner that lands within ``lookahead``; 0 if none.

    Parameters
    ----------
    points : array_like
        (k, 3) positions [m] of the limb's patch corners (world).
    J_points : array_like
        (3k, nv) their translational Jacobians, stacked x, y, z per corner [m].
    v : array_like
        (nv,) the generalised velocity [m/s | rad/s].
    surface : Surface
        The surface the limb faces (``signed_distance`` > 0 on the robot's side, ``n``
        toward the robot).
    lookahead : float
        h [s]: a corner counts when v_n < 0 and 0 < d <= -v_n h (module doc).
    """
    p = np.asarray(points, float).reshape(-1, 3)
    J = np.asarray(J_points, float).reshape(len(p), 3, -1)
    v_n = np.einsum("i,kij,j->k", surface.n, J, np.asarray(v, float))
    d = surface.signed_distance(p)
    landing = (v_n < 0.0) & (d > 0.0) & (d + v_n * lookahead <= 0.0)
    return float(-v_n[landing].min()) if landing.any() else 0.0


def landing_band(speeds, limb_joints, n_joints: int, base: float, per_speed: float):
    """The band Delta_v,j [rad/s] of every joint (table order) for the limbs' closing speeds.

    ``speeds``: {limb: |v_n| [m/s]} (:func:`closing_speed`); ``limb_joints``: {limb:
    table indices of its joints}; ``base``: Delta_0 [rad/s]; ``per_speed``: kappa
    [rad/s per m/s]. Returns (n_joints,) with max(Delta_0, kappa |v_n|) on a landing
    limb's joints and Delta_0 elsewhere.
    """
    band = np.full(n_joints, float(base))
    for limb, speed in speeds.items():
        joints = limb_joints[limb]
        band[joints] = np.maximum(band[joints], per_speed * speed)
    return band


def landing_floor(snap, surfaces, limb_joints, n_joints: int, per_speed: float, h: float):
    """The band's per-joint floor [rad/s] at the limbs landing within the interval, or None.

    :func:`landing_band` with Delta_0 = 0 at each limb's :func:`closing_speed` over ``h``
    [s] (the control period: the gains are held that long). ``snap``: the tick's
    ``DynamicsSnapshot`` (``p_corners``, ``J_corners``, ``v``); ``surfaces``: {limb: the
    surface it faces}; ``limb_joints``: {limb: table indices of its joints} among
    ``n_joints``; ``per_speed``: kappa [rad/s per m/s]. None when kappa is 0 or no limb
    lands: the scalar band alone.
    """
    if per_speed <= 0.0:
        return None
    speeds = {
        c: closing_speed(snap.p_corners[c], snap.J_corners[c], snap.v, surfaces[c], h)
        for c in limb_joints
    }
    if not any(speeds.values()):
        return None
    return landing_band(speeds, limb_joints, n_joints, 0.0, per_speed)


__all__ = ["closing_speed", "landing_band", "landing_floor"]
