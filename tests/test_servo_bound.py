"""The PD law's torque bound over the servo interval (``servo_bound``), without a Simulator.

A joint is integrated by hand over one control period at the servo's 1 ms, its velocity
jumping in the middle as at a hand impact, under the gains the whole-body QP chooses.
"""

import dataclasses

import numpy as np
import pytest

from fallctl.maths.wbqp.qp import Tasks, WbqpConfig, WholeBodyQP
from fallctl.maths.wbqp.servo_bound import interval_rows, interval_torque_bound
from fallctl.maths.wbqp.steps import gain_scaling

H_STEP = 0.005  # [s] control period: the gains are held this long
DT_SERVO = 0.001  # [s]
RNG = np.random.default_rng(11)


def test_rows_are_the_bound_in_scaled_gains():
    """max(A [k; b]) is interval_torque_bound / tau_max: the rows and the direct formula."""
    m = 50
    e, qdot = RNG.normal(0, 0.05, m), RNG.normal(0, 2.0, m)
    tau_max = RNG.uniform(5, 100, m)
    s = gain_scaling(e, qdot, tau_max, np.full(m, 0.02), np.full(m, 1.0))
    k, b = RNG.uniform(0, 1, m), RNG.uniform(0, 1, m)
    K, B = s.sigma_K * k, s.sigma_B * b
    for delta_v in (0.0, 2.5):
        A = interval_rows(s.alpha, s.beta, s.e_hat, s.v_hat, qdot, H_STEP, delta_v)
        rows = (A @ np.concatenate([k, b])).reshape(4, m)
        expected = interval_torque_bound(K, B, e, qdot, H_STEP, delta_v) / tau_max
        np.testing.assert_allclose(rows.max(axis=0), expected, rtol=1e-12)


def test_offset_rows_are_the_bound_with_the_offsets_torque_and_cap_it_by_k():
    """With reference offsets (p = K delta, a constant torque over the interval) the first
    4m rows of gain_rows are interval_torque_bound(..., p) / tau_max, and the last 2m are
    |p~| - (delta_max / e^) k: zero exactly when |delta| = delta_max."""
    from fallctl.maths.wbqp.steps import gain_rows

    m = 40
    e, qdot = RNG.normal(0, 0.05, m), RNG.normal(0, 2.0, m)
    tau_max = RNG.uniform(5, 100, m)
    s = gain_scaling(e, qdot, tau_max, np.full(m, 0.02), np.full(m, 1.0))
    k, b = RNG.uniform(0, 1, m), RNG.uniform(0, 1, m)
    cfg = WbqpConfig(control_dt=H_STEP, reference_offset_rad=0.4)
    K, B = s.sigma_K * k, s.sigma_B * b
    delta = RNG.uniform(-0.4, 0.4, m)
    delta[:5] = 0.4 * np.sign(delta[:5])  # at the cap
    P = K * delta
    A = gain_rows(s, qdot, cfg, 2.5, offsets=True)
    assert A.shape == (6 * m, 3 * m)
    rows = A @ np.concatenate([k, b, P / tau_max])
    expected = interval_torque_bound(K, B, e, qdot, H_STEP, 2.5, P) / tau_max
    np.testing.assert_allclose(rows[: 4 * m].reshape(4, m).max(axis=0), expected, rtol=1e-12)
    cap = rows[4 * m :].reshape(2, m).max(axis=0)  # (|delta| - delta_max) K / tau_max
    np.testing.assert_allclose(cap, (np.abs(delta) - 0.4) * K / tau_max, atol=1e-12)
    assert np.all(cap <= 1e-12) and np.allclose(cap[:5], 0.0, atol=1e-12)


def test_bound_holds_along_any_trajectory_in_the_band():
    """|K e(s) - B qdot(s)| <= the bound at every s for random velocity paths (with jumps)
    within the band, integrated exactly (piecewise-constant velocity on a 0.1 ms grid)."""
    delta_v, ds = 1.5, 1e-4
    s = np.arange(0, H_STEP + ds / 2, ds)
    for _ in range(200):
        K, B = RNG.uniform(0, 500), RNG.uniform(0, 20)
        e, qdot = RNG.normal(0, 0.05), RNG.normal(0, 2.0)
        dv = np.clip(np.cumsum(RNG.normal(0, 0.6, len(s))), -delta_v, delta_v)
        dv[0] = 0.0
        v = qdot + dv
        q_moved = np.concatenate([[0.0], np.cumsum(v[:-1] * ds)])
        p = K * RNG.uniform(-0.3, 0.3)  # a reference offset's torque, K delta
        tau = K * (e - q_moved) - B * v + p
        bound = interval_torque_bound(K, B, e, qdot, H_STEP, delta_v, p)
        assert np.abs(tau).max() <= bound + 1e-9


def _one_compliant_joint(delta_v, tau_max, inertia):
    cfg = WbqpConfig(
        eps_abs=1e-8,
        eps_rel=1e-8,
        max_iter=50000,
        control_dt=H_STEP,
        servo_dt=DT_SERVO,
        servo_velocity_jump=delta_v,
        reference_offset_rad=0.0,  # eq. 1's law: the damping ceiling is what is checked
    )
    return WholeBodyQP(1, [0], [tau_max], [True], [inertia], 0, config=cfg)


def _servo_interval(K, B, q_ref, q, qdot, inertia, tau_max, jump, jump_at):
    """The 1 ms servo over one control period (semi-implicit Euler, as the plant steps),
    torque saturated; the velocity jumps by ``jump`` [rad/s] before sample ``jump_at``.

    Returns the commanded torques [N m] and velocities [rad/s] at s = 0, 1, ..., 5 ms.
    """
    taus, vs = [], []
    for step in range(round(H_STEP / DT_SERVO) + 1):
        if step == jump_at:
            qdot += jump
        tau = K * (q_ref - q) - B * qdot
        taus.append(tau)
        vs.append(qdot)
        qdot += DT_SERVO * np.clip(tau, -tau_max, tau_max) / inertia
        q += DT_SERVO * qdot
    return np.array(taus), np.array(vs)


@pytest.mark.parametrize("delta_v", [0.0, 2.5])
def test_velocity_jump_within_the_interval(delta_v):
    """A wrist-like joint (tau_max 10 N m, H_ii 0.05 kg m^2) moving at 0.3 rad/s, asked to
    stop hard (a posture task wanting ten times the torque limit): the QP damps as much as
    its rows allow. 2 ms later an impact adds 1.5 rad/s. With the band rows (2.5 rad/s)
    the commanded torque stays within the limit over the interval; with the tick's row
    alone (delta_v = 0) it reaches 1.7 times the limit."""
    tau_max, inertia, qdot0, jump = 10.0, 0.05, 0.3, 1.5
    qp = _one_compliant_joint(delta_v, tau_max, inertia)
    q0 = 0.0
    tasks = Tasks(q_ref=np.array([q0]), w_posture=1.0, posture_kp=0.0, posture_kd=2000.0)
    r = qp.solve(
        np.array([[inertia]]),
        np.zeros(1),
        np.array([q0]),
        np.array([qdot0]),
        [],
        tasks,
        adaptive=True,
        q_gain_ref=np.array([q0]),
    )
    assert r.success
    K, B = r.K[0], r.B[0]
    assert abs(K * 0 - B * qdot0) <= tau_max * (1 + 1e-6)  # the paper's bound at the tick
    taus, vs = _servo_interval(K, B, q0, q0, qdot0, inertia, tau_max, jump, jump_at=2)
    in_band = np.abs(vs - qdot0).max() <= max(delta_v, 1e-12)
    peak = np.abs(taus).max() / tau_max
    if delta_v > 0:
        assert in_band  # the bound's assumption holds on this path ...
        assert peak <= 1.0 + 1e-6  # ... so its conclusion must
        np.testing.assert_allclose(B, tau_max / (qdot0 + delta_v), rtol=1e-4)  # the ceiling
    else:
        assert not in_band
        np.testing.assert_allclose(B, qp.B_max[0], rtol=1e-4)  # the tick allows B_max ...
        assert peak > 1.6  # ... and the jump takes the command to 1.7 tau_max


def test_a_tick_band_overrides_the_configs():
    """Tasks.servo_velocity_jump (the impact phase's band) replaces the config's in the
    rows and in the clipping: a QP configured with no band, given 2.5 rad/s for its tick,
    damps to the same ceiling tau_max / (|qdot| + 2.5) as one configured with 2.5."""
    tau_max, inertia, qdot0 = 10.0, 0.05, 0.3
    q0 = np.array([0.0])
    tasks = Tasks(q_ref=q0, w_posture=1.0, posture_kp=0.0, posture_kd=2000.0)
    args = (np.array([[inertia]]), np.zeros(1), q0, np.array([qdot0]), [])
    configured = _one_compliant_joint(2.5, tau_max, inertia).solve(
        *args, tasks, adaptive=True, q_gain_ref=q0
    )
    overridden = _one_compliant_joint(0.0, tau_max, inertia).solve(
        *args, dataclasses.replace(tasks, servo_velocity_jump=2.5), adaptive=True, q_gain_ref=q0
    )
    assert configured.success and overridden.success
    np.testing.assert_allclose(overridden.B, tau_max / (qdot0 + 2.5), rtol=1e-4)
    np.testing.assert_allclose(overridden.B, configured.B, rtol=1e-6)
    np.testing.assert_allclose(overridden.K, configured.K, atol=1e-9)
