r"""The reach task: a limb off its surface is brought onto it (fallctl's extension of eq. 1).

The paper's fall has all four limbs on the environment from the impact on, and eq. 1's
tasks (CoM, posture, gains) say nothing about a limb that is not. On falls pushed
sideways that limb can be the difference between a rest and a collapse: the push rolls
the robot onto one foot before the hands land, a hand bounces off the wall, and the
posture task holds the lifted leg where it was at impact. Six trunk strikes of the 200
falls of campaigns/wall_mc.yaml (adaptive-mpc), re-run: in the first second after the
impact a foot was off the floor 63-100 % of the time and a hand off the wall 88-98 %, the
robot on one hand and one foot, a line it toppled about (one of them, s0049: 0.56 s
after the impact on the left hand and foot, the CoM nearly stopped, it rolled over that
line and struck the trunk at 1.6 s; with the task at weight 10 the right foot and hand
came down and it rested 0.49 s after the impact on all four).

Each limb off its surface within ``reach_gap_m`` gets an acceleration task on its patch
corners p_k (the sole's, the palm's): with d_k the corner's signed distance to the
surface it faces (normal n toward the robot) and v_k = J_k v its velocity,

    v*_k = -min(v_max, v_min + k_p max(d_k, 0)) n,
    a_k = k_d (v*_k - v_k) - Jdot_k v,

a weighted term w |J_k qddot - a_k|^2 of eq. 1's task sum: the corner approaches the
surface along its normal, at v_min when it is at the surface so that it arrives, and its
tangential velocity is damped (the limb is put down where it is, not swept along). Task
on every corner, not on the patch's centre: the corners nearest the surface slow first,
so the patch lands flat. A limb is off when none of its patch's geometries touches
(``contact.corner_touch``, or ``contact.limb_touch`` for a patch of one geometry); it then
joins eq. 1's contacts, and the planner's.

On by default (``WbqpConfig.w_reach`` 3; 0 turns it off). Measured, adaptive-mpc,
against the task off on the same falls (this tree: the creep rule, the hold bands):

- the G1's 200 falls of campaigns/g1_wall_mc.yaml: 152 rests without a trunk or head
  strike against 129 (28 gained, 5 lost), strikes 47 against 65, within the torque
  limits 156 against 148 (184 and 182 within 1.1x, largest 3.04 against 2.31), success
  133 against 111 (66.5 against 55.5 %; paired +11.0 points, 95 % Newcombe 5.6-16.3).
  The feet alone (``controller.reach_limbs: [lf, rf]``): 148 rests, success 118. On
  this robot the push often rolls it onto one foot before the hands land (in 61 of its
  65 strikes without the task a foot was off the floor most of the 200 ms after the
  impact, as in 20 of 27 falls that held): in s0017 (355 N for 0.14 s) the left
  foot is up from before the impact, the CoM nearly stops 0.5 s after it, then the
  robot rocks from foot to foot and a hand leaves the wall, the CoM at 0.1-0.2 m/s
  (above the creep rule's 6 cm/s) until the trunk strikes 2.0 s after the impact; with
  the task it rests 1.52 s after the impact;
- the HRP-4 class's 200 falls of campaigns/wall_mc.yaml: 184 against 180 (5 gained, 1
  lost), strikes 16 against 19, within the limits 200 against 199, success 92.0
  against 90.0 %;
- the 100 of campaigns/wall_wide.yaml: 83 against 83 (2 gained, 2 lost), strikes 17
  against 16, within the limits 98 against 100 (largest 1.26 against 1.00: a shoulder's
  damping term when the arm is struck, 1.33 s after the impact of a fall already on one
  foot with both hands off the wall), success 82 against 83 %.

It was off before the hold bands: on that tree wall_wide gave 81 against 83 and 97
within the limits against 100 (largest 1.27), the G1's first 40 falls 15 against 14;
``w_reach`` 10 on wall_mc's falls 180 (5 gained, 4 lost); the feet alone 176 (wall_mc)
and 82 (wall_wide), the hands alone 181 and 81. Without the creep rule the falls it
lost mostly never came to rest (with more limbs on the surfaces the CoM crept at
4-20 cm/s in TRACK, above the 3 cm/s stop): the rule ends such a creep.
"""

from __future__ import annotations

import numpy as np


def reach_accelerations(p, J, Jdot_v, v, surface, *, speed_max, speed_min, kp, kd):
    """The corners' desired accelerations a_k (3k,) [m/s^2] toward ``surface`` (module doc).

    ``p`` (k, 3) [m] the corners, ``J`` (3k, nv) their Jacobians, ``Jdot_v`` (3k,)
    [m/s^2] their bias accelerations, ``v`` (nv,) the generalised velocity; ``speed_max``,
    ``speed_min`` [m/s], ``kp``, ``kd`` [1/s].
    """
    p = np.asarray(p, float).reshape(-1, 3)
    d = np.maximum(surface.signed_distance(p), 0.0)
    speed = np.minimum(speed_max, speed_min + kp * d)
    v_target = -speed[:, None] * surface.n[None, :]
    v_now = (np.asarray(J) @ v).reshape(-1, 3)
    return (kd * (v_target - v_now)).reshape(-1) - np.asarray(Jdot_v, float)


def reach_task(snap, surfaces, off_limbs, cfg):
    """(J (m, nv), a (m,)) of the reach task over ``off_limbs``, or None when none is within reach.

    ``snap``: the tick's ``DynamicsSnapshot`` (``p_corners``, ``J_corners``,
    ``Jdot_v_corners``, ``v``); ``surfaces``: {limb: the surface it faces}; ``off_limbs``:
    the limbs not touching; ``cfg``: ``WbqpConfig`` (``reach_gap_m``, ``reach_speed_mps``,
    ``reach_min_speed_mps``, ``reach_kp``, ``reach_kd``). A limb counts when its nearest
    corner is within ``reach_gap_m`` of its surface.
    """
    rows, targets = [], []
    for limb in off_limbs:
        p, surface = snap.p_corners[limb], surfaces[limb]
        if float(surface.signed_distance(p).min()) > cfg.reach_gap_m:
            continue
        rows.append(snap.J_corners[limb])
        targets.append(
            reach_accelerations(
                p,
                snap.J_corners[limb],
                snap.Jdot_v_corners[limb],
                snap.v,
                surface,
                speed_max=cfg.reach_speed_mps,
                speed_min=cfg.reach_min_speed_mps,
                kp=cfg.reach_kp,
                kd=cfg.reach_kd,
            )
        )
    if not rows:
        return None
    return np.vstack(rows), np.concatenate(targets)


__all__ = ["reach_accelerations", "reach_task"]
