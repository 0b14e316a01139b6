"""How the limbs held the robot after the impact, and how still it ended, from its logs.

The paper's fall has its four limbs on the environment from the impact on; the falls
fallctl fails on do not. On the 200 randomised falls of campaigns/wall_mc.yaml
(adaptive-mpc, the corner pads, the CoM task's weight then 10; pushes of 47-85 N s aimed
6-15 deg off the wall's normal in all 21 trunk or head strikes), over the first second
after the impact:

- both feet down (``double_foot_fraction``): 0-0.54 of the time in the 21 (median 0.05:
  the robot lands on the foot on the side of its sideways velocity and keeps the other
  in the air), median 0.97 in the 179 that rest without a strike (5th percentile 0.83,
  lowest 0.74);
- a hand on a surface (``hand_support_fraction``): 0.25-1.00 (median 0.80) against
  0.48-1.00 (median 0.97); the longest stretch without one (``longest_handless_s``)
  0-0.74 s (median 0.16) in the 21.

A hand on the wall 90 % of that second and both feet down half of it holds for 155 of
the 179 and for none of the 21; on the Unitree G1's 200 falls (campaigns/g1_wall_mc.yaml)
for all 134 rests and 9 of the 66 failures (both feet down a median 0.28 of the second in
those). With the box pads (8e85d75): 165 of 184 and none of 16; the G1's 152 of 152 and
6 of 48. With the CoM weight of 50 (``ControllerConfig.w_com``): both feet down 0-0.46
(median 0) in the 14 strikes, median 0.94 (lowest 0.34) in the 185 rests without one;
the rule holds for 148 of the 185 and none of the 14. These columns put the figures in
every run's row, so that a campaign tells a collapse of support from a plan the limbs
could not follow.

``rest_joint_speed_radps`` is the largest joint speed over the log's last
``REST_WINDOW_S``: how still the rest is. It found a contact artifact: with one box per
palm (Drake's point contact puts a box's one contact point at its deepest corner, which
jumped between two corners 56 mm apart from one 1 ms step to the next) the rests of
every controller kept moving, at 0.05 rad/s on the paper's fall under adaptive-mpc and a
median 0.056 rad/s on the 200 falls of campaigns/wall_mc.yaml (56 of 199 below 1e-3
rad/s). With a sphere at each corner of the pad (``fallctl.model.hrp4_class``, the robot
files' ``pad_corners``) the paper's fall rests at 1e-4 rad/s and 180 of those 199 rests
below 1e-3 rad/s (90th percentile 0.0008).

Pure functions of logged arrays, like :mod:`fallctl.app.metrics`; the window after the
impact and the rest window are module constants.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from fallctl.model.spec import FEET, HANDS, LIMB_NAMES

_HAND_COLUMNS = [LIMB_NAMES.index(c) for c in HANDS]
_FOOT_COLUMNS = [LIMB_NAMES.index(c) for c in FEET]
SUPPORT_WINDOW_S = 1.0  # [s] after the impact: the support figures' window
REST_WINDOW_S = 0.5  # [s] the last of the log, for the rest figures


@dataclass(frozen=True)
class SupportMetrics:
    """Support and rest figures of one run; None where undefined (no impact, no log).

    ``hand_support_fraction`` [1]: the share of the plant steps in the window after the
    impact (``SUPPORT_WINDOW_S``) with a hand touching a surface;
    ``double_foot_fraction`` [1]: the share with both feet touching;
    ``longest_handless_s`` [s]: the longest stretch of that window with no hand touching;
    ``rest_joint_speed_radps`` [rad/s]: the largest |qdot| over the joints in the log's
    last ``REST_WINDOW_S`` (the robot's stillness at rest, or at the end).
    """

    hand_support_fraction: float | None = None
    double_foot_fraction: float | None = None
    longest_handless_s: float | None = None
    rest_joint_speed_radps: float | None = None

    def as_row(self) -> dict:
        """The CSV columns: one per field, by its name."""
        return asdict(self)


def longest_run(t: np.ndarray, mask: np.ndarray) -> float:
    """The longest time [s] ``mask`` holds without a break, each sample counting its step.

    ``t`` (N,) sample times [s] at a uniform step, ``mask`` (N,) booleans.
    """
    mask = np.asarray(mask, bool)
    if mask.size == 0 or not mask.any():
        return 0.0
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return round(float((ends - starts).max() * dt), 9)  # to the ns: no 0.09000000000000008


def friction_ratio(forces: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """|f_t| / f_n of each force (N, 3) [N] on a surface of unit ``normal`` (toward the robot).

    NaN where f_n <= 0 (no push on the surface).
    """
    forces = np.asarray(forces, float)
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    f_n = forces @ n
    f_t = np.linalg.norm(forces - np.outer(f_n, n), axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(f_n > 0.0, f_t / f_n, np.nan)


def support_metrics(
    logs: dict,
    t_impact: float | None,
    *,
    state_v_index=None,
) -> SupportMetrics:
    """The figures of :class:`SupportMetrics` from a run's logs.

    ``logs``: ``{name: (t, samples)}`` with limb_touch (and state for the rest figure);
    ``state_v_index``: the joints' velocity columns in the logged state [q; v] (None: no
    rest figure).
    """
    t, touch = logs["limb_touch"]
    t, touch = np.asarray(t), np.asarray(touch) > 0.5
    out = {}
    if t_impact is not None and len(t):
        w = (t > t_impact) & (t <= t_impact + SUPPORT_WINDOW_S)
        if w.any():
            hands = touch[w][:, _HAND_COLUMNS].any(axis=1)
            feet = touch[w][:, _FOOT_COLUMNS].all(axis=1)
            out["hand_support_fraction"] = float(hands.mean())
            out["double_foot_fraction"] = float(feet.mean())
            out["longest_handless_s"] = longest_run(t[w], ~hands)
    if state_v_index is not None and "state" in logs:
        t_x, x = logs["state"]
        t_x, x = np.asarray(t_x), np.asarray(x)
        if len(t_x):
            last = t_x >= t_x[-1] - REST_WINDOW_S + 1e-9
            out["rest_joint_speed_radps"] = float(np.abs(x[last][:, state_v_index]).max())
    return SupportMetrics(**out)


__all__ = [
    "REST_WINDOW_S",
    "SUPPORT_WINDOW_S",
    "SupportMetrics",
    "friction_ratio",
    "longest_run",
    "support_metrics",
]
