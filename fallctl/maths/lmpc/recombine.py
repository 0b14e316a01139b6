"""Recombination of the limb plans into one CoM trajectory (eq. 37) and its sampling.

The limb MPCs return forces u_c^k [N], constant over each step of length T. Eq. 37 gives
the CoM acceleration ``sddot = (1/M) sum_c F_c + g``, integrated exactly (zero-order hold,
so s is quadratic on each step) from the measured (s0, sdot0). A
:class:`CoMTrajectory` samples it at any time, e.g. the 5 ms control period.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fallctl.errors import PreviewShapeError, ScenarioError
from fallctl.model.world import GRAVITY_W

__all__ = [
    "PAPER_REST_SPEED_MPS",
    "CREEP_SPEED_MPS",
    "CREEP_TIME_S",
    "STOP_SPEED_MPS",
    "CoMTrajectory",
    "com_stopped",
    "predicted_angular_momentum",
    "recombine",
    "recombine_positions",
    "slow_since",
    "stopping_rule",
]

# The paper's rest (section VI): the robot is at rest below 1 cm/s of CoM speed, and its
# stopping criterion fires there. Scenario.rest_speed_mps takes it as its default: the
# summaries' rest time.
PAPER_REST_SPEED_MPS = 0.01
# fallctl's stopping criterion (Scenario.stop_speed_mps, the planner's and the
# controller's v_stop): 3 cm/s. In TRACK the joints are springs about the impact posture
# with gains the whole-body QP keeps low, and once the fall's momentum is absorbed the
# robot can sag along the wall at 1-5 cm/s for seconds: 10 of the 40 failed falls of 200
# randomised wall falls (campaigns/wall_mc.yaml, adaptive-mpc) never fell below 1 cm/s
# within 3 s, without a strike. Stopping at 2 cm/s brought 8 of those 10 to rest (below
# 1 cm/s to the end of the run), at 3 cm/s all 10; the stiff REST posture took the CoM
# below 1 cm/s within 0.1 s of the stop in 12 of 14 falls, with at most 4.4 cm/s after
# it and the same peak torques. 3 cm/s of the HRP-4 class's 39 kg is 1.2 N s of momentum.
# Over the 200 falls: 10 rests gained, 1 lost, success 80 -> 85 %; the paper's fall rests
# 0.281 s after impact instead of 0.955 s (the momentum gone in the same 0.28 s).
STOP_SPEED_MPS = 0.03
# fallctl's second stopping rule (Scenario.creep_speed_mps, creep_time_s; None turns it
# off): the CoM held below CREEP_SPEED_MPS for CREEP_TIME_S is a creep, not a fall whose
# momentum is still being absorbed (at 6 cm/s 39 kg carry 2.3 N s, of the 40-90 N s a
# fall brings to the wall, and in 0.3 s the CoM moves at most 18 mm), and the stiff REST
# posture holds it. In TRACK the QP can leave the robot creeping at 4-20 cm/s for
# seconds, above the 3 cm/s stop, where its polytopes leave no braking capacity (the
# FDQP's k = 0: holding the weight takes the torque) or hands chatter on and off the
# wall. Adaptive-mpc, against the rule off, same falls: campaigns/wall_mc.yaml 180 rests
# without a trunk or head strike against 179 (one gained, none lost), every other figure
# the same; campaigns/wall_wide.yaml 83 against 82 (one gained, none lost); the G1's
# first 40 of campaigns/g1_wall_mc.yaml 13 against 14 (one lost: a wrist at 1.0125 tau_max
# 0.44 s into REST, the G1's REST stick-slip), 7 of the 40 at rest up to 0.62 s sooner.
# With the reach task (wbqp.w_reach 3, now the default) it takes back most falls the
# task left creeping: on wall_mc the task and the rule 184 against the rule's 180 (5
# gained, 1 lost), on wall_wide 81 against 83 before the hold bands, 83 both with them.
CREEP_SPEED_MPS = 0.06
CREEP_TIME_S = 0.3


@dataclass(frozen=True)
class CoMTrajectory:
    """CoM trajectory on the MPC grid ``t_k = t0 + k T``, k = 0..N (eq. 37).

    Attributes
    ----------
    t0 : float
        Start time [s] (time of the measured state).
    T : float
        Step [s].
    s : numpy.ndarray
        (N+1, 3) positions s(t_k) [m].
    sdot : numpy.ndarray
        (N+1, 3) velocities [m/s].
    sddot : numpy.ndarray
        (N, 3) accelerations on [t_k, t_{k+1}) [m/s^2].
    L : numpy.ndarray or None
        (N+1, 3) predicted angular momentum about the planned CoM [kg m^2/s], world frame
        (:func:`predicted_angular_momentum`); None when no L^0 was given.
    Ldot : numpy.ndarray or None
        (N, 3) the plan's moment about the CoM on each step, dL/dt [N m].
    """

    t0: float
    T: float
    s: np.ndarray
    sdot: np.ndarray
    sddot: np.ndarray
    L: np.ndarray | None = None
    Ldot: np.ndarray | None = None

    @property
    def times(self) -> np.ndarray:
        """Grid times t_k [s], (N+1,)."""
        return self.t0 + self.T * np.arange(self.s.shape[0])

    @property
    def t_end(self) -> float:
        """End of the horizon t_N [s]."""
        return self.t0 + self.T * self.sddot.shape[0]

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r"""Return (s, sdot, sddot) at time(s) t [s], exact for the piecewise-constant sddot.

        On step k, with :math:`\tau = t - t_k`,
        :math:`s = s_k + \dot s_k \tau + \tfrac12 \ddot s_k \tau^2`,
        :math:`\dot s = \dot s_k + \ddot s_k \tau`, :math:`\ddot s = \ddot s_k`.
        Before t0 the trajectory is clamped to t0 (rounding of the caller's clock). After
        the horizon it **holds the final position with zero velocity and acceleration**:
        the set-point the paper switches to once the CoM stops, and a safe target if the
        planner failed for N steps in a row (it re-plans every T, so this is rare).

        Parameters
        ----------
        t : float or array_like
            Time(s) [s].

        Returns
        -------
        tuple of numpy.ndarray
            s [m], sdot [m/s], sddot [m/s^2]; each (3,) for scalar t, else (len(t), 3).
        """
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        n = self.sddot.shape[0]
        rel = np.maximum(t_arr - self.t0, 0.0)
        # 1e-9 steps of slack: t0 + k T must land on step k, not k - 1, despite rounding.
        k = np.minimum(np.floor(rel / self.T + 1e-9).astype(int), n - 1)
        tau = (rel - k * self.T)[:, None]
        a = self.sddot[k]  # fancy indexing: a copy, safe to overwrite below
        s = self.s[k] + self.sdot[k] * tau + 0.5 * a * tau**2
        sdot = self.sdot[k] + a * tau
        beyond = t_arr > self.t_end
        s[beyond], sdot[beyond], a[beyond] = self.s[-1], 0.0, 0.0
        if np.ndim(t) == 0:
            return s[0], sdot[0], a[0]
        return s, sdot, a


def recombine(
    s0,
    sdot0,
    forces: Sequence[np.ndarray],
    M: float,
    T: float,
    t0: float = 0.0,
    g=GRAVITY_W,
    *,
    L0=None,
    contact_points: Sequence[np.ndarray] | None = None,
) -> CoMTrajectory:
    r"""Sum the limb forces into the CoM acceleration and integrate it (eq. 37).

    .. math::
        \ddot s^k = \frac1M \sum_c u_c^k + g, \quad
        s^{k+1} = s^k + T \dot s^k + \tfrac{T^2}{2} \ddot s^k, \quad
        \dot s^{k+1} = \dot s^k + T \ddot s^k,

    from the measured ``(s^0, sdot^0)``. Since ``sum_c g_c = g`` and
    ``sum_c sdot0_c = sdot0``, this equals ``s^0 + sum_c (s_c - s^0)`` over the virtual
    CoMs (eq. 14-15; :func:`recombine_positions`).

    Parameters
    ----------
    s0 : array_like
        (3,) measured CoM position [m].
    sdot0 : array_like
        (3,) measured CoM velocity [m/s].
    forces : sequence of numpy.ndarray
        One (N, 3) plan U_c [N] per contacting limb.
    M : float
        Total mass [kg].
    T : float
        MPC step [s].
    t0 : float
        Time of the measured state [s].
    g : array_like
        (3,) gravity [m/s^2].
    L0 : array_like, optional
        (3,) measured angular momentum about the CoM [kg m^2/s]; with ``contact_points``
        (one (3,) p_c [m] per force plan, in the same order) the trajectory carries the
        predicted L and its rate (:func:`predicted_angular_momentum`).

    Returns
    -------
    CoMTrajectory
        The trajectory on the MPC grid.
    """
    if not (M > 0.0 and T > 0.0):
        raise ScenarioError(f"recombine: mass M = {M!r} kg and step T = {T!r} s must be > 0")
    if len(forces) == 0:
        raise PreviewShapeError("recombine: no limb force plan given")
    F = np.sum([np.asarray(U, dtype=float) for U in forces], axis=0)
    if F.ndim != 2 or F.shape[1] != 3:
        raise PreviewShapeError(f"recombine: force plans must be (N, 3), got {F.shape}")
    a = F / M + np.asarray(g, dtype=float)
    sdot = np.vstack([sdot0, sdot0 + T * np.cumsum(a, axis=0)])
    ds = T * sdot[:-1] + 0.5 * T**2 * a
    s = np.vstack([s0, s0 + np.cumsum(ds, axis=0)])
    L, Ldot = None, None
    if L0 is not None and contact_points is not None:
        L, Ldot = predicted_angular_momentum(L0, contact_points, forces, s, sdot, a, T)
    return CoMTrajectory(float(t0), float(T), s, sdot, a, L, Ldot)


def predicted_angular_momentum(L0, contact_points, forces, s, sdot, sddot, T):
    r"""The plan's angular momentum about its CoM: L^{k+1} = L^k + T sum_c (p_c - sbar^k) x u_c^k.

    Euler's equation about the CoM, dL/dt = sum_c (p_c - s(t)) x u_c(t) (gravity has no
    moment there), integrated exactly on each step: u_c is constant and s quadratic, so
    the moment's mean is at :math:`\bar s^k = s^k + \tfrac T2 \dot s^k + \tfrac{T^2}6 \ddot s^k`
    (the step's mean position). The contact points p_c [m] are held (sticking contacts).

    Parameters
    ----------
    L0 : array_like
        (3,) [kg m^2/s] measured L.
    contact_points : sequence of (3,) arrays
        [m] p_c per limb, in the order of ``forces``.
    forces : sequence of (N, 3) arrays
        [N] Limb force plans u_c.
    s, sdot, sddot : arrays
        (N+1, 3) [m], (N+1, 3) [m/s], (N, 3) [m/s^2]: the recombined CoM.
    T : float
        [s] Step.

    Returns
    -------
    (L (N+1, 3) [kg m^2/s], Ldot (N, 3) [N m])
    """
    if len(contact_points) != len(forces):
        raise PreviewShapeError(
            f"recombine: {len(contact_points)} contact points for {len(forces)} force plans"
        )
    s_mean = s[:-1] + 0.5 * T * sdot[:-1] + (T**2 / 6.0) * sddot
    # All limbs in one cross product (each np.cross call costs ~10 us of wrapper).
    levers = np.asarray(contact_points, float)[:, None, :] - s_mean[None]
    Ldot = np.cross(levers, np.asarray(forces, float)).sum(axis=0)
    L = np.vstack([L0, np.asarray(L0, float) + T * np.cumsum(Ldot, axis=0)])
    return L, Ldot


def recombine_positions(s0, virtual_positions: Sequence[np.ndarray]) -> np.ndarray:
    """Return the CoM positions ``s^0 + sum_c (s_c - s^0)`` from the virtual CoMs [m].

    Every virtual CoM starts at s^0, so the CoM is not ``sum_c s_c``: that sum is
    off by (L - 1) s^0 for L limbs.

    Parameters
    ----------
    s0 : array_like
        (3,) common start [m].
    virtual_positions : sequence of numpy.ndarray
        One (K, 3) position track s_c per limb [m].
    """
    s0 = np.asarray(s0, dtype=float)
    return s0 + np.sum([np.asarray(p, dtype=float) - s0 for p in virtual_positions], axis=0)


def com_stopped(sdot, v_stop: float) -> bool:
    """Stopping criterion of sec. VI: ``|sdot| < v_stop``.

    Parameters
    ----------
    sdot : array_like
        (3,) CoM velocity [m/s].
    v_stop : float
        Threshold [m/s] (paper: :data:`PAPER_REST_SPEED_MPS`, 1 cm/s); no default, so
        that every caller passes the scenario's ``rest_speed_mps``.
    """
    return bool(np.linalg.norm(np.asarray(sdot, dtype=float)) < v_stop)


def slow_since(t_slow: float | None, t: float, sdot, v_creep: float | None) -> float | None:
    """The time [s] since which the CoM speed has stayed below ``v_creep``, or None.

    ``t_slow``: the last tick's answer; ``t`` [s] this tick's time; ``sdot`` (3,) [m/s];
    ``v_creep`` [m/s] or None (no creep rule). None whenever |sdot| >= v_creep.
    """
    if v_creep is None or np.linalg.norm(np.asarray(sdot, dtype=float)) >= v_creep:
        return None
    return t if t_slow is None else t_slow


def stopping_rule(
    sdot, v_stop: float, t: float, t_slow: float | None, creep_time_s: float
) -> str | None:
    """The stopping rule that fires at time ``t`` [s]: "stop speed", "creep" or None.

    "stop speed": |sdot| < v_stop (sec. VI's criterion, :func:`com_stopped`), checked
    first; "creep": the CoM below v_creep for ``creep_time_s`` [s] (fallctl's), with
    ``t_slow`` :func:`slow_since`'s at ``t`` (None: not creeping).
    """
    if com_stopped(sdot, v_stop):
        return "stop speed"
    if t_slow is not None and t - t_slow >= creep_time_s:
        return "creep"
    return None
