"""Metrics of a fall, computed from its logs, the same for every controller.

Every function here is a pure function of logged arrays (times ``t`` [s] and samples), the
torque limits and the impact time, so a metric can be recomputed from a ``log.npz`` and
tested on synthetic logs. Two sampling conventions, both set by the discrete plant:

- a contact force logged at t_k is the result of the plant step that *ends* at t_k: it acts
  over (t_{k-1}, t_k] (the convention of the momentum balance of eq. 37, checked in
  ``tests/test_fall_pd.py``);
- a servo torque logged at t_k is computed from the state at t_k and held for the step
  that *starts* at t_k: it acts over [t_k, t_{k+1}); the last sample acts over nothing.

The impact time t_i is the first hand contact with the wall, or with the floor when no
hand touches a wall (the rule of ``summary["impact_time_s"]``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fallctl.app.centroidal import AngularMetrics, angular_metrics
from fallctl.app.support import SupportMetrics, support_metrics
from fallctl.model.spec import LIMB_NAMES, STRIKE_GROUPS

LogDict = dict[str, tuple[np.ndarray, np.ndarray]]

# A strike of these groups means the fall was not caught by the limbs.
FAILURE_GROUPS = ("trunk", "head")
IMPULSE_WINDOW_S = 0.05
STRIKE_THRESHOLD_N = 1.0


def first_time(t: np.ndarray, mask: np.ndarray) -> float | None:
    """The first time [s] where ``mask`` holds, None if never."""
    idx = np.flatnonzero(mask)
    return float(t[idx[0]]) if idx.size else None


def rest_time(
    t: np.ndarray, speed: np.ndarray, threshold: float, after: float | None
) -> float | None:
    """When the robot comes to rest.

    The first time t_r >= ``after`` [s] from which ``speed`` [m/s] stays below
    ``threshold`` to the end of the log; None if it never does (or ``after`` is None).
    """
    if after is None or t.size == 0:
        return None
    above = np.flatnonzero((speed >= threshold) | (t < after))
    if above.size == 0:
        return float(t[0])
    last = above[-1]
    return float(t[last + 1]) if last + 1 < t.size else None


def impact_time(logs: LogDict) -> float | None:
    """Impact time t_i [s]: first hand contact with the wall, else with the floor.

    The hands' wall-touch flags are used if any hand ever touches the wall, else their
    touch flags with any surface; None if no hand touches anything.
    """
    t, wall = logs["wall_touch"]
    _, touch = logs["limb_touch"]
    hands = [LIMB_NAMES.index("lh"), LIMB_NAMES.index("rh")]
    hand_contact = wall if wall[:, hands].any() else touch
    return first_time(t, hand_contact[:, hands].max(axis=1) > 0.5)


def _limb_force_vectors(f: np.ndarray) -> np.ndarray:
    """(T, 12) logged forces to (T, 4, 3): F_c per limb in LIMB_NAMES order."""
    return np.asarray(f, float).reshape(len(f), len(LIMB_NAMES), 3)


def peak_limb_forces(f: np.ndarray) -> np.ndarray:
    """Peak contact force per limb, max_t |F_c(t)| [N], over the whole log.

    ``f`` (T, 12): environment force on the robot per limb (lh, rh, lf, rf; x, y, z) [N].
    Returns (4,) [N], zeros for an empty log.
    """
    F = _limb_force_vectors(f)
    return np.linalg.norm(F, axis=2).max(axis=0) if len(F) else np.zeros(len(LIMB_NAMES))


def limb_impulse_vectors(
    t: np.ndarray, f: np.ndarray, t_start: float, window_s: float = IMPULSE_WINDOW_S
) -> np.ndarray:
    """Impulse per limb over a window, int F_c dt over [t_start, t_start + window_s] [N s].

    Each sample F_c(t_k) [N] is weighted by the length [s] of (t_{k-1}, t_k] inside the
    window (contact forces act over the step that ends at their sample time), so a
    window that does not fall on the sample grid is integrated exactly for piecewise
    constant forces. By eq. 37, the sum over limbs plus the impulses of gravity and of
    the push is the change of the CoM momentum M sdot over the window [kg m/s].
    Returns (4, 3) [N s], world frame.
    """
    t = np.asarray(t, float)
    F = _limb_force_vectors(f)
    if len(t) < 2:
        return np.zeros((len(LIMB_NAMES), 3))
    a, b = t_start, t_start + window_s
    overlap = np.clip(np.minimum(t[1:], b) - np.maximum(t[:-1], a), 0.0, None)
    return np.einsum("k,kcd->cd", overlap, F[1:])


def limb_impulses(
    t: np.ndarray, f: np.ndarray, t_impact: float, window_s: float = IMPULSE_WINDOW_S
) -> np.ndarray:
    """Impulse norm per limb in the first ``window_s`` [s] after impact, |int F_c dt| [N s].

    The norm of :func:`limb_impulse_vectors` over [t_i, t_i + 50 ms] by default: the
    momentum each limb takes out of (or puts into) the fall as it lands. Returns (4,).
    """
    return np.linalg.norm(limb_impulse_vectors(t, f, t_impact, window_s), axis=1)


def _hold_durations(t: np.ndarray) -> np.ndarray:
    """Length [s] of [t_k, t_{k+1}) per sample; the last sample holds for 0 s."""
    t = np.asarray(t, float)
    return np.append(np.diff(t), 0.0) if len(t) else t


def torque_ratio_peaks(tau_cmd: np.ndarray, tau_max: np.ndarray) -> np.ndarray:
    """Peak torque ratio per joint, max_t |tau_cmd,j(t)| / tau_max,j [1].

    ``tau_cmd`` (T, n) [N m]: the servo torques as commanded, before saturation (the
    bounds of eq. 1 are tau_max); ``tau_max`` (n,) [N m]. A ratio above 1 is a command the
    motor could not deliver. Returns (n,), zeros for an empty log.
    """
    tau_max = np.asarray(tau_max, float)
    if len(tau_cmd) == 0:
        return np.zeros(len(tau_max))
    return (np.abs(np.asarray(tau_cmd, float)) / tau_max).max(axis=0)


def command_start_torque_ratio(tau_cmd: np.ndarray, command: np.ndarray, tau_max) -> float:
    """Peak |tau_cmd| / tau_max over the first servo sample of each command [1].

    ``tau_cmd`` (T, n) [N m] and ``command`` (T, 5n) (the packed servo commands logged at
    the same times). A controller writes a command every control period; the first
    sample it acts on is 1 ms after the state it was computed from. The run's peak torque
    ratio above this one is what the PD law gained *within* the intervals, while its
    gains were held and q, qdot moved (an impact's velocity jump). 0 for an empty log.
    """
    tau_cmd, command = np.asarray(tau_cmd, float), np.asarray(command, float)
    if len(tau_cmd) == 0:
        return 0.0
    starts = np.concatenate([[0], np.flatnonzero(np.any(np.diff(command, axis=0), axis=1)) + 1])
    return float((np.abs(tau_cmd[starts]) / np.asarray(tau_max, float)).max())


def saturation_times(t: np.ndarray, tau_cmd: np.ndarray, tau_max: np.ndarray) -> np.ndarray:
    """Time spent saturated per joint [s]: total hold time of samples with |tau_cmd| > tau_max.

    Each sample is held over [t_k, t_{k+1}) (the servo applies it for the next plant step).
    ``tau_cmd`` (T, n) [N m], ``tau_max`` (n,) [N m]. Returns (n,) [s].
    """
    tau_max = np.asarray(tau_max, float)
    if len(tau_cmd) == 0:
        return np.zeros(len(tau_max))
    saturated = np.abs(np.asarray(tau_cmd, float)) > tau_max
    return _hold_durations(t) @ saturated


def com_travel(t: np.ndarray, s: np.ndarray, t_impact: float) -> float:
    """CoM travel after impact, max_{t >= t_i} |s(t) - s(t_i)| [m].

    ``s`` (T, 3) [m] the CoM position; s(t_i) is the first sample at or after ``t_impact``.
    The LMPC's position target (eq. 36) is s(t_i), so this is its worst position error.
    """
    after = np.flatnonzero(np.asarray(t) >= t_impact)
    if after.size == 0:
        return 0.0
    s = np.asarray(s, float)[after]
    return float(np.linalg.norm(s - s[0], axis=1).max())


def posture_error(t: np.ndarray, q: np.ndarray, t_impact: float) -> float:
    """Final posture error, RMS over joints of q(end) - q(t_i) [rad].

    ``q`` (T, n) [rad]: joint angles; q(t_i), the first sample at or after ``t_impact``, is
    the reference posture of the adaptive QP (eq. 1: q_ref is the state at impact).
    """
    after = np.flatnonzero(np.asarray(t) >= t_impact)
    if after.size == 0:
        return 0.0
    q = np.asarray(q, float)
    return float(np.sqrt(np.mean((q[-1] - q[after[0]]) ** 2)))


def strike_peaks(strike_forces: np.ndarray) -> np.ndarray:
    """Peak strike force per group (arm, leg, trunk, head) [N] over the whole log."""
    strike_forces = np.asarray(strike_forces, float)
    if len(strike_forces) == 0:
        return np.zeros(len(STRIKE_GROUPS))
    return strike_forces.max(axis=0)


@dataclass
class FallMetrics:
    """The metrics of one run (see the module docstring for the conventions).

    Per-limb values are keyed by lh, rh, lf, rf, per-joint values by joint name, strikes
    by group. Impact-relative metrics are None when no hand ever touched a surface;
    ``time_to_rest_s`` is None when the CoM speed never stays below the rest speed;
    ``rest_time_s`` [s] is the absolute time it comes to rest (not a CSV column);
    ``angular`` the centroidal angular-momentum figures (:mod:`fallctl.app.centroidal`),
    four CSV columns: peak |L| after impact, and from 50 ms after it, |L| at rest [N m s],
    trunk rotation [rad]; ``support`` how the limbs held the robot after the impact and
    how still it ended (:mod:`fallctl.app.support`), four CSV columns.
    ``command_start_torque_ratio``: :func:`command_start_torque_ratio` (None without a
    servo command log).
    """

    impact_time_s: float | None
    time_to_rest_s: float | None
    com_travel_m: float | None
    posture_error_rad: float | None
    final_com_speed_mps: float | None
    peak_force_N: dict[str, float]
    impulse_Ns: dict[str, float | None]
    torque_ratio: dict[str, float]
    saturated_s: dict[str, float]
    strike_peak_N: dict[str, float]
    strikes: dict[str, bool]
    failure: bool
    rest_time_s: float | None = None
    angular: AngularMetrics = AngularMetrics()
    support: SupportMetrics = SupportMetrics()
    command_start_torque_ratio: float | None = None

    @property
    def peak_torque_ratio(self) -> float:
        """Max over joints of the peak |tau_cmd| / tau_max [1]."""
        return max(self.torque_ratio.values(), default=0.0)

    @property
    def peak_torque_joint(self) -> str | None:
        """The joint of :attr:`peak_torque_ratio`."""
        if not self.torque_ratio:
            return None
        return max(self.torque_ratio, key=self.torque_ratio.get)

    @property
    def max_saturated_s(self) -> float:
        """Longest time spent saturated by one joint [s]."""
        return max(self.saturated_s.values(), default=0.0)

    def as_row(self) -> dict:
        """One flat dict of scalars (a CSV row): a column per metric, per limb, per joint."""
        row = {
            "impact_time_s": self.impact_time_s,
            "time_to_rest_s": self.time_to_rest_s,
            "com_travel_m": self.com_travel_m,
            "posture_error_rad": self.posture_error_rad,
            "final_com_speed_mps": self.final_com_speed_mps,
            "failure": self.failure,
            "peak_torque_ratio": self.peak_torque_ratio,
            "peak_torque_joint": self.peak_torque_joint,
            "peak_torque_ratio_command_start": self.command_start_torque_ratio,
            "max_saturated_s": self.max_saturated_s,
            "saturated_joints": sum(v > 0 for v in self.saturated_s.values()),
            "peak_angular_momentum_Nms": self.angular.peak_Nms,
            "peak_angular_momentum_after_50ms_Nms": self.angular.late_peak_Nms,
            "final_angular_momentum_Nms": self.angular.final_Nms,
            "trunk_rotation_rad": self.angular.trunk_rotation_rad,
            **self.support.as_row(),
        }
        row.update({f"strike_{g}": v for g, v in self.strikes.items()})
        row.update({f"strike_peak_{g}_N": v for g, v in self.strike_peak_N.items()})
        row.update({f"peak_force_{c}_N": v for c, v in self.peak_force_N.items()})
        row.update({f"impulse_50ms_{c}_Ns": v for c, v in self.impulse_Ns.items()})
        row.update({f"torque_ratio_{j}": v for j, v in self.torque_ratio.items()})
        row.update({f"saturated_{j}_s": v for j, v in self.saturated_s.items()})
        return row


def _keyed(names, values) -> dict[str, float]:
    return {n: float(v) for n, v in zip(names, values, strict=True)}


def compute_metrics(
    logs: LogDict,
    *,
    tau_max: np.ndarray,
    q_index: np.ndarray,
    joint_names,
    rest_speed_mps: float,
    t_impact: float | None = None,
    window_s: float = IMPULSE_WINDOW_S,
    strike_threshold_N: float = STRIKE_THRESHOLD_N,
    state_v_index: np.ndarray | None = None,
) -> FallMetrics:
    """Every metric of a run from its logs.

    Parameters
    ----------
    logs
        ``{name: (t [s], samples)}`` with at least state, tau_commanded, limb_forces,
        limb_touch, wall_touch, strike_forces, com_position and com_velocity; with
        angular_momentum and torso_orientation for the angular figures.
    tau_max
        (n,) torque limits [N m], table joint order (that of ``tau_commanded``).
    q_index
        (n,) indices of the table's joints in the plant's q (``RobotIndex.q_index``), to
        read joint angles [rad] out of the logged state [q; v].
    joint_names
        (n,) names of the joints, table order.
    rest_speed_mps
        CoM speed [m/s] below which the robot is at rest (the paper's stop criterion,
        1 cm/s in section VI).
    t_impact
        Impact time [s]; default :func:`impact_time` of the logs.
    window_s
        Length [s] of the impulse window after impact (default 50 ms).
    strike_threshold_N
        Peak force [N] above which a non-limb group counts as struck (default 1 N, to
        ignore grazing contacts).
    state_v_index
        (n,) columns of the table's joint velocities in the logged state [q; v] (the
        plant's nq + ``RobotIndex.v_index``), for the rest figure of
        :mod:`fallctl.app.support`; None leaves it out.
    """
    if t_impact is None:
        t_impact = impact_time(logs)
    t_f, f = logs["limb_forces"]
    t_tau, tau = logs["tau_commanded"]
    t_s, s = logs["com_position"]
    t_v, v = logs["com_velocity"]
    t_x, x = logs["state"]
    _, strikes = logs["strike_forces"]
    joint_names = list(joint_names)
    speed = np.linalg.norm(v, axis=1) if len(v) else np.zeros(0)
    rest = rest_time(t_v, speed, rest_speed_mps, t_impact)
    if t_impact is None:
        impulses = {c: None for c in LIMB_NAMES}
        travel = posture = None
    else:
        impulses = _keyed(LIMB_NAMES, limb_impulses(t_f, f, t_impact, window_s))
        travel = com_travel(t_s, s, t_impact)
        q = np.asarray(x)[:, np.asarray(q_index)] if len(x) else np.zeros((0, len(joint_names)))
        posture = posture_error(t_x, q, t_impact)
    strike_peak = strike_peaks(strikes)
    struck = {g: bool(strike_peak[i] > strike_threshold_N) for i, g in enumerate(STRIKE_GROUPS)}
    return FallMetrics(
        impact_time_s=t_impact,
        time_to_rest_s=None if rest is None else rest - t_impact,
        com_travel_m=travel,
        posture_error_rad=posture,
        final_com_speed_mps=float(speed[-1]) if len(speed) else None,
        peak_force_N=_keyed(LIMB_NAMES, peak_limb_forces(f)),
        impulse_Ns=impulses,
        torque_ratio=_keyed(joint_names, torque_ratio_peaks(tau, tau_max)),
        saturated_s=_keyed(joint_names, saturation_times(t_tau, tau, tau_max)),
        strike_peak_N=_keyed(STRIKE_GROUPS, strike_peak),
        strikes=struck,
        failure=any(struck[g] for g in FAILURE_GROUPS),
        rest_time_s=rest,
        angular=angular_metrics(logs, t_impact, rest, window_s),
        support=support_metrics(logs, t_impact, state_v_index=state_v_index),
        command_start_torque_ratio=(
            command_start_torque_ratio(tau, logs["servo_command"][1], tau_max)
            if "servo_command" in logs
            else None
        ),
    )


__all__ = [
    "FAILURE_GROUPS",
    "FallMetrics",
    "LogDict",
    "IMPULSE_WINDOW_S",
    "STRIKE_GROUPS",
    "STRIKE_THRESHOLD_N",
    "com_travel",
    "command_start_torque_ratio",
    "compute_metrics",
    "impact_time",
    "first_time",
    "limb_impulse_vectors",
    "limb_impulses",
    "peak_limb_forces",
    "posture_error",
    "rest_time",
    "saturation_times",
    "strike_peaks",
    "torque_ratio_peaks",
]
