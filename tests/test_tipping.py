"""The push's tipping impulse (fallctl.maths.tipping): the moment by hand on a box, its
symmetries, and on the plant the edge it names against the contact forces and the
trailing foot's lift."""

import numpy as np
import pytest

from fallctl.app.variants import apply_variant
from fallctl.config import load_scenario
from fallctl.diagrams.stepping import simulate_fall
from fallctl.diagrams.wall_fall import MakeFallDiagram
from fallctl.maths.tipping import leading_edge, tipping_impulse, tipping_moment
from fallctl.model.spec import LIMB_NAMES
from fallctl.plant.tipping import tipping_terms

G = 9.81
# Two soles 0.2 m long, 0.1 m wide, centred 0.1 m either side of the CoM's vertical.
SOLES = np.array(
    [[x, y, 0.0] for y0 in (0.1, -0.1) for x in (0.1, -0.1) for y in (y0 + 0.05, y0 - 0.05)]
)
LEFT = np.array([0.0, 1.0, 0.0])


def _box(force, point=(0.0, 0.0, 1.5), com=(0.0, 0.0, 1.0), mass=10.0, R=None):
    R = np.eye(3) if R is None else R
    return dict(
        force_W=R @ np.asarray(force, float),
        point_W=R @ np.asarray(point, float),
        com_W=R @ np.asarray(com, float),
        mass=mass,
        sole_corners_W=SOLES @ R.T,
        left_W=R @ LEFT,
    )


def test_the_moment_is_the_push_s_beyond_gravity_s_about_the_outer_edge():
    """20 N to the left at 1.5 m, the CoM 0.15 m inside the left sole's outer edge:
    20 * 1.5 - 10 g 0.15; the same moment at any height of the CoM (gravity is vertical)."""
    expected = 20.0 * 1.5 - 10.0 * G * 0.15
    assert tipping_moment(**_box([0.0, 20.0, 0.0])) == pytest.approx(expected)
    assert tipping_moment(**_box([0.0, 20.0, 0.0], com=(0.0, 0.0, 0.3))) == pytest.approx(expected)
    terms = _box([0.0, 20.0, 0.0])
    assert tipping_impulse(duration_s=0.2, **terms) == pytest.approx(0.2 * expected)


def test_mirror_and_yaw_leave_it_unchanged_and_a_straight_push_cannot_tip():
    left = tipping_moment(**_box([30.0, 20.0, 0.0]))
    assert tipping_moment(**_box([30.0, -20.0, 0.0])) == pytest.approx(left)
    c, s = np.cos(0.7), np.sin(0.7)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    assert tipping_moment(**_box([30.0, 20.0, 0.0], R=R)) == pytest.approx(left)
    # Pushed straight ahead, only gravity's hold is left: -M g b, no impulse.
    assert tipping_moment(**_box([200.0, 0.0, 0.0])) == pytest.approx(-10.0 * G * 0.15)
    assert tipping_impulse(duration_s=0.2, **_box([200.0, 0.0, 0.0])) == 0.0
    edge, axis = leading_edge([0.0, -1.0, 0.0], [0.0, 0.0, 1.0], SOLES, LEFT)
    assert edge[1] == pytest.approx(-0.15) and axis == pytest.approx([1.0, 0.0, 0.0])


def _sideways(robot, force_N):
    scenario = apply_variant(
        load_scenario(robot=robot),
        {
            "wall.enabled": False,
            "push.direction": [0.0, 1.0, 0.0],
            "push.duration_s": 0.4,
            "push.force_N": force_N,
        },
    )
    fall = MakeFallDiagram(scenario, "pd")
    plant = fall.scene.plant
    terms = tipping_terms(plant, fall.scene.robot, fall.x0[: plant.num_positions()], fall.push)
    return fall, terms


@pytest.mark.parametrize("robot", [None, "g1"], ids=["hrp4_class", "g1"])
def test_on_the_plant_the_edge_carries_gravity_s_hold_and_the_threshold_lifts_the_foot(robot):
    """Standing still (the stiff pd servos, no wall), the floor's contact moment about
    the leading edge balances gravity's, M g b = -tau_tip of a vanishing push (within 3 %).
    A sideways push of half the threshold force (tau_tip = 0) keeps the trailing foot on
    the floor; 1.2 times it lifts that foot for most of the push."""
    fall, terms = _sideways(robot, 1e-6)
    run = simulate_fall(fall, 0.5, 0.05)
    t, wrench = fall.logs(run.context)["contact_wrench"]
    edge, axis = leading_edge(terms["force_W"], terms["com_W"], terms["sole_corners_W"], LEFT)
    still = (t >= 0.3) & (t <= 0.5)
    about_edge = (wrench[still, :3] - np.cross(edge, wrench[still, 3:])) @ axis
    hold = -tipping_moment(**terms)
    assert hold > 0.0
    assert about_edge.mean() == pytest.approx(hold, rel=0.03)

    # tau_tip is affine in the force's size: its zero is the threshold.
    slope = tipping_moment(**{**terms, "force_W": terms["force_W"] / 1e-6}) + hold
    threshold = hold / slope
    trailing = LIMB_NAMES.index("rf")
    loaded = {}
    for ratio in (0.5, 1.2):
        fall, _ = _sideways(robot, ratio * threshold)
        run = simulate_fall(fall, 0.5, 0.05)
        t, forces = fall.logs(run.context)["limb_forces"]
        pushed = (t >= 0.2) & (t <= 0.5)
        normal = np.linalg.norm(forces.reshape(len(t), 4, 3)[pushed, trailing], axis=1)
        loaded[ratio] = (normal > 0.0).mean()
        if ratio < 1.0:
            assert normal.min() > 10.0
    assert loaded[0.5] == 1.0 and loaded[1.2] < 0.5
