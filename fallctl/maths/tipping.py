"""How hard a push tips the robot onto one foot: its roll impulse beyond gravity's hold.

fallctl's severity measure, beyond the paper (whose fall is pushed straight at the wall).
A push with a sideways part rolls the standing robot about the outer edge of its leading
sole (the foot on the side it is pushed to). Taken as one rigid body on that edge, the
trailing foot comes off the floor once the push's moment about the edge exceeds
gravity's, and the roll momentum it then gains is the excess moment's impulse over the
push:

    tau_tip = ((p - e) x f + (s - e) x M g) . a,    Pi = max(tau_tip, 0) T

with p the push's point, f its force, T its duration, s the CoM, M the mass, e a point of
the edge and a the edge's direction, oriented so that a positive moment rolls the robot
toward the pushed side. For a horizontal push at height h above the floor, with the CoM
at lateral distance b from the edge, tau_tip = |f_lat| h - M g b.

Why it is a column: the falls that fail are those the push rolls onto one foot
(:mod:`fallctl.app.campaign_report`'s "Success by tipping impulse"). On the 200 falls of
campaigns/wall_mc.yaml (HRP-4 class: M = 39.05 kg, the push 1.21 m above the floor, the
CoM 0.13 m inside the leading sole's outer edge, so a sideways part of 41 N tips it)
adaptive-mpc without PRE's trunk aim failed on none of the 114 falls with Pi = 0 and on
9 of the 12 from 8 N m s on (6 of the 12 with the aim, 3 of the 12 with the aim and
the CoM task's slide weight, the defaults since 7f26ab4); on
campaigns/wall_wide.yaml's 100 (its default arm) on 1 of 53 with Pi = 0 and all 11 from
8 N m s on.
"""

from __future__ import annotations

import numpy as np

from fallctl.model.world import GRAVITY_W


def leading_edge(force_W, com_W, sole_corners_W, left_W) -> tuple[np.ndarray, np.ndarray]:
    """(e, a): a point [m] of the edge the push rolls the robot about, and its direction.

    The pushed side is the sign of ``force_W`` along ``left_W`` (the robot's left, a
    horizontal unit vector); e is the sole corner farthest that way from ``com_W``, and a
    the horizontal unit vector along the robot's forward axis oriented so that a rotation
    about it moves the top of the robot toward the pushed side.
    """
    left = np.asarray(left_W, float)
    outward = (1.0 if np.asarray(force_W, float) @ left >= 0.0 else -1.0) * left
    corners = np.asarray(sole_corners_W, float).reshape(-1, 3)
    edge = corners[np.argmax((corners - np.asarray(com_W, float)) @ outward)]
    # Rolling about a = z x outward moves the top of the robot along +outward.
    return edge, np.cross([0.0, 0.0, 1.0], outward)


def tipping_moment(force_W, point_W, com_W, mass, sole_corners_W, left_W) -> float:
    """tau_tip [N m]: the push's moment about the leading sole's outer edge, gravity's added.

    ``force_W`` (3,) [N] and ``point_W`` (3,) [m]: the push and where it acts;
    ``com_W`` (3,) [m] and ``mass`` [kg]: the robot's CoM and mass; ``sole_corners_W``
    (k, 3) [m]: both feet's sole corners; ``left_W`` (3,): the robot's left, a horizontal
    unit vector; the edge is :func:`leading_edge`'s. Negative when gravity holds the robot
    on both feet; -M g b for a push with no sideways part (toward the robot's left by
    convention).
    """
    f = np.asarray(force_W, float)
    com = np.asarray(com_W, float)
    edge, axis = leading_edge(f, com, sole_corners_W, left_W)
    push = np.cross(np.asarray(point_W, float) - edge, f)
    gravity = np.cross(com - edge, mass * GRAVITY_W)
    return float((push + gravity) @ axis)


def tipping_impulse(force_W, duration_s, point_W, com_W, mass, sole_corners_W, left_W) -> float:
    """Pi [N m s] = max(tau_tip, 0) T (:func:`tipping_moment`), ``duration_s`` = T [s].

    0 for a push that cannot lift the trailing foot (the rigid-body reading: the robot's
    servos and soles give a little, so a push just under the threshold can still unload it).
    """
    moment = tipping_moment(force_W, point_W, com_W, mass, sole_corners_W, left_W)
    return max(moment, 0.0) * float(duration_s)


__all__ = ["leading_edge", "tipping_impulse", "tipping_moment"]
