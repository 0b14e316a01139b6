r"""Torque limits over the servo interval: the whole-body QP's gain rows (eq. 1, extended).

Eq. 1 bounds the compliant joints' PD torque K e - B edot by the torque limits at the
QP's tick. The servos apply that law at 1 ms with K and B held for the control period
h (5 ms) while q and qdot move, so a gain choice that respects tau_max at the tick can
exceed it a few ms later. Measured on the 22 runs of ``scenarios/`` (adaptive-qp and
adaptive-mpc, 3 s, the planner's angular-momentum rows off) with the tick-only rows: 12
runs commanded more than tau_max, and in
8 the peak was the interval's last sample, 5 ms after the tick's state; of the summed
excess over the limit (11.07) only 4.60 was there at the commands' first samples. The
worst, 2.98 tau_max on a wrist: at the hand's impact its velocity jumped from -0.05 to
2.5 rad/s within the interval, under the K_max, B_max the QP had chosen at near-zero
error and rate.

**The bound.** Joint j, tick state (e, qdot) with e = q_ref - q, gains (K, B) held over
s in [0, h] (v_ref = 0 and no feed-forward on the compliant joints, so tau = K e - B qdot).
Assume that the joint's velocity stays within a band of half-width Delta_v [rad/s] around
its tick value over the interval, |qdot(s) - qdot| <= Delta_v, whatever happens in it (an
impact's velocity jump included). Then e(s) = e - qdot s - delta(s), |delta(s)| <=
Delta_v s, and

.. math::

    |\tau(s)| \le g(s) = |K (e - \dot q s) - B \dot q| + K \Delta_v s + B \Delta_v .

g is convex in s (|affine| + affine), so its maximum over [0, h] is at s = 0 or s = h, and
the two linear conditions

.. math::

    |K e - B \dot q| + B \Delta_v \le \tau_{max}, \qquad
    |K (e - \dot q h) - B \dot q| + K \Delta_v h + B \Delta_v \le \tau_{max}

guarantee |tau(s)| <= tau_max over the whole interval (every 1 ms servo sample of it
included). With the gains scaled as in ``steps.gain_scaling`` (K = tau_max / e^ k,
B = tau_max / v^ b), alpha = e / e^, beta = qdot / v^ and alpha_h = (e - qdot h) / e^,
each is two rows of A [k; b] <= 1:

.. math::

    \pm(\alpha k - \beta b) + m_b b \le 1, \quad
    \pm(\alpha_h k - \beta b) + m_k k + m_b b \le 1, \quad
    m_b = \Delta_v / \hat v, \; m_k = \Delta_v h / \hat e .

k = b = 0 meets every row, so the program stays feasible. With Delta_v = 0 the rows are
the paper's bound at the tick plus the same bound on the linear prediction of q at the
interval's end; with Delta_v > 0, B <= tau_max / (|qdot| + Delta_v) when K = 0: the
damping ceiling of an expected velocity jump. The program stays linear: the QP's own
qddot is not in the rows (K qddot and B qddot would be bilinear); it is covered by the
band when |qddot| h <= Delta_v, true for every acceleration the QP itself may choose
once Delta_v >= qddot_max h = 500 rad/s^2 x 5 ms = 2.5 rad/s (the default, 3 rad/s, and
the damping it leaves the impact: ``WbqpConfig``).

Measured on the same 22 runs (with the stiff standard gains scaled too, see
:func:`fixed_gain_scale`), the summed excess over the limit and the runs above
1.1 tau_max: no band (Delta_v = 0: the end-of-interval rows with q extrapolated) 12.69
and 10, Delta_v = 2.5 rad/s 2.18 and 3, 4 rad/s 0.28 and 2. The band, i.e. a damping
ceiling tied to the expected velocity jump, is what bounds the torque; a jump beyond it
still overshoots (at 2.5 rad/s, a wrist jumping by 3 rad/s at a hand impact reached
1.17 tau_max). With the angular-momentum rows on, the default 3 rad/s took the runs over
the limit from 16 to 3 (above 1.1: 13 to 1) and the summed excess from 10.41 to 0.19.
"""

from __future__ import annotations

import functools

import numpy as np


def interval_rows(alpha, beta, e_hat, v_hat, qdot, h: float, delta_v: float) -> np.ndarray:
    """The rows A (4m, 2m) of A [k; b] <= 1 that keep the PD law within limits over [0, h].

    Parameters
    ----------
    alpha, beta : array_like
        (m,) e / e^ and qdot / v^ of the compliant joints (``steps.GainScaling``) [1].
    e_hat, v_hat : array_like
        (m,) the gains' scale errors e^ [rad] and rates v^ [rad/s].
    qdot : array_like
        (m,) the joints' velocities at the tick [rad/s].
    h : float
        The interval over which the gains are held, the control period [s].
    delta_v : float
        Half-width of the velocity band the bound tolerates over the interval [rad/s].

    Returns
    -------
    numpy.ndarray
        Rows in blocks of m: +(tick), -(tick), +(end), -(end), over [k (m), b (m)].
    """
    a_k, a_b = interval_coefficients(alpha, beta, e_hat, v_hat, qdot, h, delta_v)
    m = len(a_k) // 4
    A = np.zeros((4 * m, 2 * m))
    rows, cols = block_rows(m)
    A[rows, cols] = a_k
    A[rows, cols + m] = a_b
    return A


def interval_coefficients(alpha, beta, e_hat, v_hat, qdot, h: float, delta_v: float):
    """The k and b coefficients (4m,) each of :func:`interval_rows`' rows, in its order.

    Row i of A [k; b] <= 1 (eq. 1's torque bound over the servo interval, module
    docstring) is a_k[i] k_j + a_b[i] b_j, j = i mod m: the rows' only two nonzero
    entries (each row is one joint's).
    """
    alpha, beta = np.asarray(alpha, float), np.asarray(beta, float)
    e_hat = np.asarray(e_hat, float)
    m_b = delta_v / np.asarray(v_hat, float)
    m_k = delta_v * h / e_hat
    alpha_h = alpha - np.asarray(qdot, float) * h / e_hat
    a_k = np.concatenate([alpha, -alpha, alpha_h + m_k, m_k - alpha_h])
    a_b = np.concatenate([m_b - beta, beta + m_b, m_b - beta, beta + m_b])
    return a_k, a_b


@functools.lru_cache(maxsize=8)
def block_rows(m: int):
    """(rows, joints) of :func:`interval_rows`' 4 blocks of m rows: row b m + j is joint j's.

    Read-only index arrays, made once per m.
    """
    rows = np.arange(4 * m)
    joints = np.tile(np.arange(m), 4)
    rows.flags.writeable = joints.flags.writeable = False
    return rows, joints


def interval_torque_bound(K, B, e, qdot, h: float, delta_v: float, p=0.0) -> np.ndarray:
    """The largest of g(s) over s in [0, h], the bound on |K e(s) - B qdot(s)| [N m] (module doc).

    ``K`` [N m/rad], ``B`` [N m s/rad], ``e`` [rad], ``qdot`` [rad/s] at the tick, arrays
    of one shape; ``h`` [s]; ``delta_v`` [rad/s]; ``p`` [N m] a constant torque added to
    the law (a reference offset's, K delta). The largest torque the PD law can command
    over the interval for any velocity within the band.
    """
    K, B, e, qdot, p = (np.asarray(a, float) for a in (K, B, e, qdot, p))
    at_tick = np.abs(K * e - B * qdot + p) + B * delta_v
    at_end = np.abs(K * (e - qdot * h) - B * qdot + p) + K * delta_v * h + B * delta_v
    return np.maximum(at_tick, at_end)


def fixed_gain_scale(K, B, e, qdot, tau_ff, tau_max, h: float, delta_v=0.0) -> np.ndarray:
    r"""The factor c in [0, 1] per joint that keeps fixed servo gains within the limits.

    The standard mode (PRE, REST) commands fixed stiff gains (K, B) around its posture
    with the QP torque ``tau_ff`` as feed-forward: tau(s) = tau_ff + c P(s), P(s) =
    K (e - qdot s) - B qdot over the interval [0, h] with q extrapolated at its tick rate
    (no landing band: no limb lands in these phases). P is affine in s, so the two ends
    bound it, and the largest c with -tau_max <= tau_ff + c P <= tau_max at both is

    .. math::

        c = \min\Big(1, \min_{s \in \{0, h\},\, P(s) \ne 0}
            \frac{\tau_{max} - \operatorname{sign}(P(s))\, \tau_{ff}}{|P(s)|}\Big),

    non-negative because |tau_ff| <= tau_max. Measured: entering REST with a wrist still
    at 3.7 rad/s, the stiff damping alone commanded 2.35 tau_max (scenarios/friction_0.3,
    adaptive-mpc); c is 1 whenever the robot is still, so the rest posture is held as
    stiffly as before. ``K`` [N m/rad], ``B`` [N m s/rad], ``e`` [rad], ``qdot``
    [rad/s], ``tau_ff`` and ``tau_max`` [N m] over the joints; ``h`` [s].

    ``delta_v`` [rad/s] (scalar or per joint), the velocity band of the adaptive rows: the
    bound then holds for any velocity within delta_v of the tick's over the interval,
    |P(s)| <= |P_0(s)| + B delta_v (+ K delta_v h at s = h), and c <= (tau_max - |tau_ff|)
    / (|P_0(s)| + those terms). For REST's intervals (``controller.rest_band_s``, where
    the figures are), where the stiff servo takes over the torque the adaptive law held
    and a joint's velocity changes within an interval more than its tick value says (and
    a hand at the edge of its friction cone sticks and slips within it): the largest
    peak of the 200 falls of campaigns/wall_mc.yaml with reference offsets
    (``WbqpConfig.reference_offset_rad`` 0.5), 1.25 tau_max on a hip, rose from 0.39 to
    1.25 tau_max within the first 4 ms of REST. The controller also passes each joint's
    velocity change over the last interval (``controller.servo_choice``'s ``v_change``):
    a push accelerating a joint held at its limit.
    """
    K, B, e, qdot = (np.asarray(a, float) for a in (K, B, e, qdot))
    tau_ff, tau_max = np.asarray(tau_ff, float), np.asarray(tau_max, float)
    c = np.ones(np.broadcast(K, e).shape)
    band = np.broadcast_to(np.asarray(delta_v, float), c.shape)
    if np.any(band > 0.0):
        room = np.maximum(tau_max - np.abs(tau_ff), 0.0)
        for P, extra in (
            (K * e - B * qdot, B * band),
            (K * (e - qdot * h) - B * qdot, K * band * h + B * band),
        ):
            size = np.abs(P) + extra
            moving = size > 0
            c[moving] = np.minimum(c[moving], room[moving] / size[moving])
        return c
    for P in (K * e - B * qdot, K * (e - qdot * h) - B * qdot):
        moving = P != 0
        room = np.maximum(tau_max - np.sign(P) * tau_ff, 0.0)
        c[moving] = np.minimum(c[moving], room[moving] / np.abs(P[moving]))
    return c


__all__ = [
    "block_rows",
    "fixed_gain_scale",
    "interval_coefficients",
    "interval_rows",
    "interval_torque_bound",
]
