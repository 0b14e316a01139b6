"""Tests of the recombination of limb plans into a CoM trajectory (eq. 37)."""

import numpy as np
import pytest

from fallctl.errors import ScenarioError
from fallctl.maths.lmpc.preview import PreviewShapeError, get_preview_system
from fallctl.maths.lmpc.recombine import (
    com_stopped,
    recombine,
    recombine_positions,
    slow_since,
    stopping_rule,
)
from fallctl.model.world import GRAVITY_W as GRAVITY

M, T, N = 39.0, 0.015, 15


def random_split(rng, total, parts=4):
    """Split a (3,) vector into ``parts`` random shares that sum to it."""
    shares = rng.standard_normal((parts, 3))
    return shares - shares.mean(axis=0) + total / parts


@pytest.fixture
def plan():
    rng = np.random.default_rng(7)
    s0, sdot0 = np.array([0.1, -0.05, 0.7]), np.array([1.0, 0.0, -0.3])
    forces = [100.0 * rng.standard_normal((N, 3)) for _ in range(4)]
    return s0, sdot0, forces, rng


def test_sum_of_virtual_coms_equals_integrated_com(plan):
    s0, sdot0, forces, rng = plan
    g_c, sdot0_c = random_split(rng, GRAVITY), random_split(rng, sdot0)
    ps = get_preview_system(T, N, M)
    X_c = [ps.predict(np.r_[s0, v], U, g) for U, v, g in zip(forces, sdot0_c, g_c, strict=True)]
    traj = recombine(s0, sdot0, forces, M, T)
    np.testing.assert_allclose(
        traj.s[1:], recombine_positions(s0, [X[:, :3] for X in X_c]), rtol=0, atol=1e-12
    )
    np.testing.assert_allclose(traj.sdot[1:], sum(X[:, 3:] for X in X_c), rtol=0, atol=1e-12)
    # The naive sum of the virtual CoMs is off by (L - 1) s0: each starts at s0.
    naive = sum(X[:, :3] for X in X_c)
    np.testing.assert_allclose(naive - traj.s[1:], np.tile(3 * s0, (N, 1)), atol=1e-12)


def test_acceleration_is_eq_37(plan):
    s0, sdot0, forces, _ = plan
    traj = recombine(s0, sdot0, forces, M, T)
    np.testing.assert_allclose(traj.sddot, sum(forces) / M + GRAVITY, atol=1e-12)
    np.testing.assert_allclose(np.diff(traj.sdot, axis=0), T * traj.sddot, atol=1e-12)


def test_sample_is_exact_at_grid_points(plan):
    s0, sdot0, forces, _ = plan
    traj = recombine(s0, sdot0, forces, M, T, t0=2.0)
    s, sdot, sddot = traj.sample(traj.times)
    np.testing.assert_allclose(s, traj.s, atol=1e-12)
    np.testing.assert_allclose(sdot, traj.sdot, atol=1e-12)
    np.testing.assert_allclose(sddot[:-1], traj.sddot, atol=1e-12)
    np.testing.assert_allclose(sddot[-1], traj.sddot[-1], atol=1e-12)  # t_N closes step N-1


def test_sample_derivatives_are_consistent(plan):
    s0, sdot0, forces, _ = plan
    traj = recombine(s0, sdot0, forces, M, T)
    t = np.arange(0.0025, traj.t_end - 0.0025, 0.005)  # the 5 ms control period, mid-steps
    h = 1e-5
    sp, vp, _ = traj.sample(t + h)
    sm, vm, _ = traj.sample(t - h)
    s, v, a = traj.sample(t)
    far = np.abs((t % T) - T / 2) < T / 2 - 2 * h  # central differences stay in one step
    # Quadratic s: the central difference is exact up to rounding.
    np.testing.assert_allclose(((sp - sm) / (2 * h))[far], v[far], atol=1e-7)
    np.testing.assert_allclose(((vp - vm) / (2 * h))[far], a[far], atol=1e-6)
    # Continuity of s and sdot across the step boundaries.
    k = traj.times[1:-1]
    np.testing.assert_allclose(traj.sample(k - 1e-12)[0], traj.sample(k + 1e-12)[0], atol=1e-9)
    np.testing.assert_allclose(traj.sample(k - 1e-12)[1], traj.sample(k + 1e-12)[1], atol=1e-9)


def test_scalar_and_vector_sampling_agree(plan):
    s0, sdot0, forces, _ = plan
    traj = recombine(s0, sdot0, forces, M, T)
    t = np.array([0.0, 0.0071, 0.1, 0.2249])
    vec = traj.sample(t)
    for i, ti in enumerate(t):
        for a, b in zip(traj.sample(float(ti)), vec, strict=True):
            assert a.shape == (3,)
            np.testing.assert_allclose(a, b[i], atol=0)


def test_beyond_the_horizon_holds_the_final_position(plan):
    s0, sdot0, forces, _ = plan
    traj = recombine(s0, sdot0, forces, M, T, t0=1.0)
    s, sdot, sddot = traj.sample(traj.t_end + 0.1)
    np.testing.assert_allclose(s, traj.s[-1], atol=0)
    assert np.all(sdot == 0.0) and np.all(sddot == 0.0)
    s, sdot, _ = traj.sample(0.5)  # before t0: clamped to the measured state
    np.testing.assert_allclose(s, s0, atol=0)
    np.testing.assert_allclose(sdot, sdot0, atol=0)


def test_stop_criterion():
    assert com_stopped([0.005, 0.0, -0.008], v_stop=0.01)  # 9.4 mm/s
    assert not com_stopped([0.006, 0.0, -0.008], v_stop=0.01)  # 10 mm/s
    assert com_stopped([0.02, 0.0, 0.0], v_stop=0.03)


def _first_stop(speeds, dt, v_stop, v_creep, creep_time):
    """The first time both stopping rules fire along a speed profile (x only), or None."""
    t_slow = None
    for i, speed in enumerate(speeds):
        t = i * dt
        sdot = np.array([speed, 0.0, 0.0])
        t_slow = slow_since(t_slow, t, sdot, v_creep)
        if stopping_rule(sdot, v_stop, t, t_slow, creep_time):
            return t
    return None


def test_creep_rule_fires_after_the_last_crossing_below_the_creep_speed():
    """4 cm/s, a rise to 7 cm/s at 0.2 s, then 4 cm/s again from 0.25 s: the creep rule
    (6 cm/s for 0.3 s) fires at 0.55 s, never without it, and the 3 cm/s stop first
    when the speed drops below it."""
    dt = 0.005
    t = np.arange(0.0, 1.5, dt)
    speeds = np.where((t >= 0.2) & (t < 0.25), 0.07, 0.04)
    assert _first_stop(speeds, dt, 0.03, 0.06, 0.3) == pytest.approx(0.55)
    assert _first_stop(speeds, dt, 0.03, None, 0.3) is None
    dropping = np.where(t < 0.1, 0.04, 0.02)
    assert _first_stop(dropping, dt, 0.03, 0.06, 0.3) == pytest.approx(0.1)
    assert slow_since(None, 1.0, [0.06, 0.0, 0.0], 0.06) is None  # strictly below


def test_bad_input_raises(plan):
    s0, sdot0, forces, _ = plan
    with pytest.raises(ScenarioError, match="mass"):
        recombine(s0, sdot0, forces, 0.0, T)
    with pytest.raises(PreviewShapeError):
        recombine(s0, sdot0, [f[:, :2] for f in forces], M, T)
    with pytest.raises(PreviewShapeError):
        recombine(s0, sdot0, [], M, T)
