"""Limbs off their surfaces: the reach task (fallctl's extension of eq. 1)."""

from types import SimpleNamespace

import numpy as np
import pytest

from fallctl.maths.surfaces import Surface, ground_surface
from fallctl.maths.wbqp.qp import WbqpConfig
from fallctl.maths.wbqp.reach import reach_accelerations, reach_task
from fallctl.model.spec import LIMB_NAMES

CFG = WbqpConfig()
GAINS = dict(
    speed_max=CFG.reach_speed_mps,
    speed_min=CFG.reach_min_speed_mps,
    kp=CFG.reach_kp,
    kd=CFG.reach_kd,
)


def _tilted_wall(angle_deg=15.0):
    a = np.radians(angle_deg)
    n = np.array([-np.cos(a), 0.0, np.sin(a)])  # toward the robot, the wall leaning away
    t = np.array([0.0, 1.0, 0.0])
    E = np.column_stack([np.cross(t, n), t, n])
    return Surface("wall", np.array([1.0, 0.0, 0.0]), n, E)


@pytest.mark.parametrize("surface", [ground_surface(), _tilted_wall()], ids=["ground", "wall"])
def test_free_corners_land_flat_at_the_approach_speed(surface):
    """Four free corners (J = I) driven by a = J qddot: they reach the surface, each at a
    normal speed within [v_min, v_max], and their tangential velocity dies out."""
    rng = np.random.default_rng(3)
    n = surface.n
    tangent = surface.E[:, 0]
    heights = rng.uniform(0.02, 0.2, 4)
    p = (
        surface.p0
        + np.outer(heights, n)
        + rng.normal(scale=0.1, size=(4, 3)) @ np.outer(tangent, tangent)
    )
    v = rng.normal(scale=0.5, size=(4, 3))
    J, dt = np.eye(12), 1e-4
    landed = np.full(4, np.nan)
    arrival_speed = np.full(4, np.nan)
    for step in range(20000):
        a = reach_accelerations(p, J, np.zeros(12), v.reshape(-1), surface, **GAINS).reshape(4, 3)
        v = v + dt * a
        p = p + dt * v
        d = surface.signed_distance(p)
        now = (d <= 0.0) & np.isnan(landed)
        landed[now] = step * dt
        arrival_speed[now] = -(v[now] @ n)
        if not np.isnan(landed).any():
            break
    assert not np.isnan(landed).any()
    # Once the velocity tracks v* (time constant 1 / k_d), d' = -min(v_max, v_min + k_p d):
    # at v_max down to d_c = (v_max - v_min) / k_p, then d + v_min / k_p decays at k_p.
    d_c = (CFG.reach_speed_mps - CFG.reach_min_speed_mps) / CFG.reach_kp
    fast = np.maximum(heights - d_c, 0.0) / CFG.reach_speed_mps
    slow = np.log(
        (CFG.reach_kp * np.minimum(heights, d_c) + CFG.reach_min_speed_mps)
        / CFG.reach_min_speed_mps
    )
    np.testing.assert_allclose(landed, fast + slow / CFG.reach_kp, atol=4.0 / CFG.reach_kd)
    assert np.all(arrival_speed >= 0.9 * CFG.reach_min_speed_mps)
    assert np.all(arrival_speed <= CFG.reach_speed_mps + 1e-9)
    tangential = v - np.outer(v @ n, n)
    assert np.abs(tangential).max() < 1e-3


def test_reach_accelerations_by_hand():
    """One corner 4 cm above the floor, moving sideways at 0.2 m/s and up at 0.1 m/s."""
    p = np.array([[0.3, 0.0, 0.04]])
    v = np.array([0.2, 0.0, 0.1])
    Jdot_v = np.array([0.5, -1.0, 2.0])
    a = reach_accelerations(p, np.eye(3), Jdot_v, v, ground_surface(), **GAINS)
    speed = min(CFG.reach_speed_mps, CFG.reach_min_speed_mps + CFG.reach_kp * 0.04)
    expected = CFG.reach_kd * (np.array([0.0, 0.0, -speed]) - v) - Jdot_v
    np.testing.assert_allclose(a, expected)


def _snapshot(heights):
    """A snapshot-like namespace: each limb's four corners at its height above the floor."""
    nv = 7
    rng = np.random.default_rng(5)
    p = {c: np.column_stack([rng.normal(size=(4, 2)), np.full(4, h)]) for c, h in heights.items()}
    J = {c: rng.normal(size=(12, nv)) for c in heights}
    Jd = {c: rng.normal(size=12) for c in heights}
    return SimpleNamespace(p_corners=p, J_corners=J, Jdot_v_corners=Jd, v=rng.normal(size=nv))


def test_reach_task_stacks_the_limbs_within_reach_only():
    heights = {"lh": 0.5, "rh": 0.01, "lf": 0.1, "rf": 0.0}
    snap = _snapshot(heights)
    surfaces = {c: ground_surface() for c in LIMB_NAMES}
    J, a = reach_task(snap, surfaces, ["lh", "rh", "lf"], CFG)  # lh is beyond reach_gap_m
    np.testing.assert_array_equal(J, np.vstack([snap.J_corners["rh"], snap.J_corners["lf"]]))
    assert a.shape == (24,)
    assert reach_task(snap, surfaces, ["lh"], CFG) is None
    assert reach_task(snap, surfaces, [], CFG) is None
