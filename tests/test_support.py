"""The support and rest figures (fallctl.app.support) on built logs and on the paper's fall."""

import numpy as np
import pytest

from fallctl.app.support import (
    REST_WINDOW_S,
    SUPPORT_WINDOW_S,
    friction_ratio,
    longest_run,
    support_metrics,
)
from fallctl.config import load_scenario
from fallctl.model.spec import LIMB_NAMES
from fallctl.plant.robot_model import load_robot_plant, make_robot_index
from fallctl.plant.scene import wall_surface

DT = 1e-3


def _touch_log(n, **columns):
    """A limb_touch log of n steps whose columns are given by limb name (default 0)."""
    t = DT * np.arange(n)
    touch = np.zeros((n, len(LIMB_NAMES)))
    for limb, values in columns.items():
        touch[:, LIMB_NAMES.index(limb)] = values
    return {"limb_touch": (t, touch)}


def test_longest_run_counts_each_sample_its_step():
    t = DT * np.arange(12)
    mask = np.array([0, 1, 1, 0, 1, 1, 1, 1, 0, 0, 1, 0], bool)
    assert longest_run(t, mask) == pytest.approx(4 * DT)
    assert longest_run(t, np.zeros(12, bool)) == 0.0
    assert longest_run(t, np.ones(12, bool)) == pytest.approx(12 * DT)


def test_support_fractions_count_the_window_after_the_impact_only():
    n, t_i = 3000, 0.5
    t = DT * np.arange(n)
    after = (t > t_i) & (t <= t_i + SUPPORT_WINDOW_S)
    # the left hand on from the impact for 0.3 s, then off 0.2 s, then the right hand on;
    # one foot down throughout, the other from 0.4 s after the impact.
    lh = (t > t_i) & (t <= t_i + 0.3)
    rh = t > t_i + 0.5
    lf = np.ones(n)
    rf = t > t_i + 0.4
    logs = _touch_log(n, lh=lh, rh=rh, lf=lf, rf=rf)
    m = support_metrics(logs, t_i)
    hands = (lh | rh)[after]
    assert m.hand_support_fraction == pytest.approx(hands.mean())
    assert m.hand_support_fraction == pytest.approx(0.8, abs=2e-3)
    assert m.double_foot_fraction == pytest.approx(0.6, abs=2e-3)
    assert m.longest_handless_s == pytest.approx(0.2, abs=2e-3)
    # before the impact nothing counts: the same limbs touching earlier change nothing
    early = _touch_log(n, lh=lh | (t < t_i), rh=rh, lf=lf, rf=rf | (t < t_i))
    assert support_metrics(early, t_i) == m
    assert support_metrics(logs, None).hand_support_fraction is None


def test_friction_ratio_on_a_tilted_surface():
    th = np.radians(10)
    n = np.array([-np.cos(th), 0.0, np.sin(th)])
    up = np.array([np.sin(th), 0.0, np.cos(th)])
    side = np.cross(n, up)
    forces = np.array([40 * n + 12 * up, 40 * n - 16 * side, -5 * n, 30 * n])
    r = friction_ratio(forces, 2.0 * n)  # the normal's length does not matter
    np.testing.assert_allclose(r[[0, 1, 3]], [0.3, 0.4, 0.0], atol=1e-12)
    assert np.isnan(r[2])  # a pull off the surface has no ratio


def test_the_paper_fall_under_pd_agrees_with_its_wall_contacts_and_coulomb(pd_fall):
    """The paper's fall (pd, 1.2 s, impact at ~0.4 s): both feet down throughout; the hands
    can touch only the wall, so their support fraction is also the wall-touch log's (an
    independent flag of the contact monitor); Coulomb's law holds in the logged hand
    forces (the monitor's sums against the plant's friction, mu = 0.7)."""
    plant = load_robot_plant()
    robot = make_robot_index(plant)
    logs = pd_fall.logs
    t_i = pd_fall.summary["impact_time_s"]
    m = support_metrics(logs, t_i, state_v_index=plant.num_positions() + robot.v_index)
    assert m.double_foot_fraction == 1.0
    t_w, on_wall = logs["wall_touch"]
    window = (t_w > t_i) & (t_w <= t_i + SUPPORT_WINDOW_S)
    hands = [LIMB_NAMES.index("lh"), LIMB_NAMES.index("rh")]
    assert m.hand_support_fraction == (on_wall[window][:, hands] > 0.5).any(axis=1).mean()
    assert 0.0 < m.hand_support_fraction < 1.0  # the stiff PD bounces off the wall
    span = t_w[window][-1] - t_i
    assert 0.0 < m.longest_handless_s <= (1.0 - m.hand_support_fraction) * span + DT
    # the last REST_WINDOW_S of the log, through the robot index's own accessor
    t_x, x = logs["state"]
    last = np.flatnonzero(t_x >= t_x[-1] - REST_WINDOW_S + 1e-9)
    assert len(last) == round(REST_WINDOW_S / DT)
    nq = plant.num_positions()
    speeds = [np.abs(robot.joint_velocities(x[k, nq:])).max() for k in last]
    assert m.rest_joint_speed_radps == max(speeds)

    wall = wall_surface(load_scenario())
    _, f = logs["limb_forces"]
    for hand in ("lh", "rh"):
        c = LIMB_NAMES.index(hand)
        touching = on_wall[:, c] > 0.5
        assert touching.any()
        r = friction_ratio(f[touching, 3 * c : 3 * c + 3], wall.n)
        r = r[np.isfinite(r)]
        assert r.size and r.max() <= 0.7 + 1e-6
