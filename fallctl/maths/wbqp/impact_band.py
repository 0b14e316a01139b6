r"""The servo bound's velocity band at a landing limb (fallctl's extension of eq. 1).

``servo_bound`` keeps the PD law K e - B qdot within the torque limits over the 5 ms
servo interval for any joint velocity within a band Delta_v around the tick's. One
scalar band for every joint (``WbqpConfig.servo_velocity_jump``, 3 rad/s) is too narrow
for a limb that lands within the interval and too wide for the others: a wider band
lowers every joint's damping ceiling B <= tau_max / (|qdot| + Delta_v).

**What overshoots (measured).** 200 randomised wall falls (``campaigns/wall_mc.yaml``,
seed 1, adaptive-mpc; ``benchmarks/torque_peaks.py``): 21 peaks above tau_max, 20 on a
wrist (tau_max 12 N m), one on an ankle roll at a foot's touch. 19 grew within the
servo interval in which that limb touched (1-4 ms after the tick), 17 of them the
damping term alone at its ceiling (K ~ 0, B = tau_max / 3: 4 N m s/rad on a wrist), the
joint's velocity moving by 3.1-5.6 rad/s within 1-2 ms of the touch and little after; in
the 18 hand landings, per m/s of the palm's fastest closing corner at the tick
(1.05-3.12 m/s), that jump was 1.2-3.2 rad/s (median 1.8, 16 of 18 under 2.45). The two
others: a hand in and closing at 3.7 m/s (1.08 tau_max) and a feed-forward torque on a
wrist at the tick (1.04).

**Why not the rigid impact.** A frictionless inelastic impact on the corners closing
within the interval, Delta v = H^-1 J_N^T P (the LCP of Gauss' principle, P >= 0),
predicted the wrist's jump with the wrong sign in 11 of those 18 hand landings and
0.6-3.0 times its size in the other 7; restricted to the limb's block H_c (the paper's decoupled
limb) 5-40 rad/s; a massless hand that stops rotating (the wrist joints take its
angular rate) the right sign on the wrist pitch, the wrong one on its yaw. The compliant
palm (cm-deep at 1.5e4-6e4 N/m) and the rotor inertia make the landing a few-ms event
that no impulse model matched, so the band is set per landing limb from its approach
speed, the quantity the jump scaled with.

**The band.** Limb c lands within the coming interval when one of its patch corners i (gap
d_i = n^T (p_i - p0) to the surface the limb faces, normal rate v_n,i = n^T J_i v, n
toward the robot) has v_n,i < 0 and d_i + v_n,i h <= 0: it touches within h, or it is in
and still closing (the palm compressing). Counting only the corners not yet in (d_i > 0)
left a hand whose corner was 0.1 mm in at the tick, its jump still to come, at 1.095
tau_max; over the 200 falls (kappa = 2.5) 193 within the limits instead of 196, at rest
with no strike 164 instead of 165. Its joints' band is then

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
        h [s]: a corner counts when v_n < 0 and d + v_n h <= 0 (module doc).
    """
    p = np.asarray(points, float).reshape(-1, 3)
    J = np.asarray(J_points, float).reshape(len(p), 3, -1)
    v_n = np.einsum("i,kij,j->k", surface.n, J, np.asarray(v, float))
    d = surface.signed_distance(p)
    landing = (v_n < 0.0) & (d + v_n * lookahead <= 0.0)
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
