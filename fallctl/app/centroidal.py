"""Centroidal angular-momentum metrics of a fall, from its logs.

The paper enforces Newton's equation when it recombines the limbs' plans (eq. 37) and
leaves Euler's equation out ("as a first approximation", sec. V): nothing in its method
brakes the robot's angular momentum about its CoM, L = sum_B (p_Bcm - s) x m_B v_Bcm +
I_B w_B [kg m^2/s = N m s], world frame. These metrics measure what is left of it: its
peak after the impact, its value once the fall is over, and how far the trunk turned.
Pure functions of logged arrays, like :mod:`fallctl.app.metrics`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class AngularMetrics:
    """Angular-momentum figures of one run; None where undefined (no impact, no log).

    ``peak_Nms`` max_{t >= t_i} |L(t)| [N m s] at ``peak_time_s`` [s] (absolute time):
    on the paper's fall this is |L(t_i)|, the momentum the fall brings to the wall (the
    push leaves L_y ~ 11.8 N m s, the first hand contact brakes it within a few ms), the
    same for every controller; ``impact_Nms`` that |L(t_i)|; ``late_peak_Nms`` max |L| from
    t_i + ``window_s`` (50 ms, the impulse window of :mod:`fallctl.app.metrics`) on, at
    ``late_peak_time_s`` [s]: what the controller leaves or creates once the impact is
    absorbed, the figure that tells controllers apart;
    ``final_Nms`` |L| at the rest instant, or at the end of the log when the robot never
    comes to rest [N m s], and ``final`` that L (3,) [N m s], world frame;
    ``trunk_rotation_rad`` max_{t >= t_i} of the torso's rotation angle from its
    orientation at impact [rad].
    """

    peak_Nms: float | None = None
    peak_time_s: float | None = None
    impact_Nms: float | None = None
    late_peak_Nms: float | None = None
    late_peak_time_s: float | None = None
    final_Nms: float | None = None
    final: tuple[float, float, float] | None = None
    trunk_rotation_rad: float | None = None


def _norms(x: np.ndarray) -> np.ndarray:
    """Row norms of ``x`` (T, 3) without overflow, scaled by each row's largest entry.

    A run that diverges before its NaN logs |L| ~ 1e167 N m s, whose square overflows.
    """
    x = np.atleast_2d(np.asarray(x, float))
    scale = np.abs(x).max(axis=1)
    safe = np.where(scale > 0, scale, 1.0)
    return scale * np.linalg.norm(x / safe[:, None], axis=1)


def _first_at_or_after(t: np.ndarray, time: float) -> int | None:
    idx = np.flatnonzero(np.asarray(t) >= time - 1e-12)
    return int(idx[0]) if idx.size else None


def angular_momentum_peak(
    t: np.ndarray, L: np.ndarray, t_impact: float
) -> tuple[float, float] | None:
    """(max_{t >= t_i} |L(t)| [N m s], its time [s]); None when nothing is logged after t_i.

    ``L`` (T, 3) [kg m^2/s], world frame, sampled at ``t`` (T,) [s].
    """
    start = _first_at_or_after(t, t_impact)
    if start is None:
        return None
    norms = _norms(np.asarray(L, float)[start:])
    k = int(np.argmax(norms))
    return float(norms[k]), float(t[start + k])


def rotation_angles(quaternions: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Rotation angle [rad] of each orientation from ``reference``, in [0, pi].

    ``quaternions`` (T, 4) and ``reference`` (4,): unit quaternions (w, x, y, z) of
    R_WT. The angle of R_ref^T R(t) is 2 acos |<q_ref, q(t)>| (the absolute value: q and
    -q are the same rotation); the product is clipped to [0, 1] against rounding.
    """
    dots = np.abs(np.asarray(quaternions, float) @ np.asarray(reference, float))
    return 2.0 * np.arccos(np.clip(dots, 0.0, 1.0))


def trunk_rotation(t: np.ndarray, quaternions: np.ndarray, t_impact: float) -> float | None:
    """max_{t >= t_i} of the torso's rotation angle from its orientation at impact [rad].

    The orientation at impact is the first sample at or after ``t_impact`` [s]; None when
    nothing is logged after it.
    """
    start = _first_at_or_after(t, t_impact)
    if start is None:
        return None
    q = np.asarray(quaternions, float)
    return float(rotation_angles(q[start:], q[start]).max())


def angular_metrics(
    logs: dict, t_impact: float | None, t_rest: float | None, window_s: float = 0.05
) -> AngularMetrics:
    """The :class:`AngularMetrics` of a run's logs.

    ``logs`` holds ``angular_momentum`` (and ``torso_orientation`` for the trunk
    rotation; a log without them, e.g. an older ``log.npz``, gives None); ``t_impact``
    and ``t_rest`` [s] as :func:`fallctl.app.metrics.compute_metrics` finds them;
    ``window_s`` [s] the impact transient left out of the late peak.
    """
    if "angular_momentum" not in logs or len(logs["angular_momentum"][0]) == 0:
        return AngularMetrics()
    t, L = logs["angular_momentum"]
    k_final = len(t) - 1 if t_rest is None else _first_at_or_after(t, t_rest)
    final = np.asarray(L[k_final], float)
    peak = late = impact = rotation = None
    if t_impact is not None:
        peak = angular_momentum_peak(t, L, t_impact)
        late = angular_momentum_peak(t, L, t_impact + window_s)
        k_impact = _first_at_or_after(t, t_impact)
        impact = None if k_impact is None else float(_norms(L[k_impact])[0])
        if "torso_orientation" in logs:
            rotation = trunk_rotation(*logs["torso_orientation"], t_impact)
    return AngularMetrics(
        peak_Nms=None if peak is None else peak[0],
        peak_time_s=None if peak is None else peak[1],
        impact_Nms=impact,
        late_peak_Nms=None if late is None else late[0],
        late_peak_time_s=None if late is None else late[1],
        final_Nms=float(_norms(final)[0]),
        final=tuple(float(x) for x in final),
        trunk_rotation_rad=rotation,
    )


__all__ = [
    "AngularMetrics",
    "angular_metrics",
    "angular_momentum_peak",
    "rotation_angles",
    "trunk_rotation",
]
