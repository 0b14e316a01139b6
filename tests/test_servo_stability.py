"""The explicit servo's damping bound, against the step map it bounds, on both robots."""

import numpy as np
import pytest

from fallctl.config import PdConfig
from fallctl.maths.servo_stability import capped_damping, damping_step_gain
from fallctl.model.robot_file import load_robot
from fallctl.plant.robot_model import load_robot_plant, make_robot_index
from fallctl.plant.scene import set_pose
from fallctl.systems.pd import stiff_pd_gains

DT = 0.001


def _stiff(name):
    robot = load_robot(name)
    plant = load_robot_plant(robot=robot)
    index = make_robot_index(plant, robot)
    context = plant.CreateDefaultContext()
    set_pose(plant, context, robot.pose("half_sitting"), robot)
    H = plant.CalcMassMatrix(context)
    v = index.v_index
    _, B = stiff_pd_gains(index.tau_max, H[v, v], PdConfig())
    return H, v, B


def _growth(H, v, B, steps=40):
    """|v| after ``steps`` explicit damping steps v <- v - dt H^-1 D v, from |v| = 1."""
    D = np.zeros_like(H)
    D[v, v] = B
    step = np.eye(len(H)) - DT * np.linalg.solve(H, D)
    x = np.random.default_rng(3).normal(size=len(H))
    x /= np.linalg.norm(x)
    for _ in range(steps):
        x = step @ x
    return np.linalg.norm(x)


@pytest.mark.parametrize("name, binds", [("hrp4_class", False), ("g1", True)])
def test_cap_keeps_the_damping_step_contracting(name, binds):
    H, v, B = _stiff(name)
    gain = damping_step_gain(B, H, v, DT)
    capped = capped_damping(B, H, v, DT)
    assert damping_step_gain(capped, H, v, DT) <= 1.0 + 1e-9
    if binds:
        assert gain > 2.0  # the uncapped G1 servo diverges ...
        assert _growth(H, v, B) > 1e3
        np.testing.assert_allclose(capped / B, capped[0] / B[0])  # one common factor
    else:
        np.testing.assert_array_equal(capped, B)  # the HRP-4-class gains stay as they were
    assert _growth(H, v, capped) <= 1.0 + 1e-9  # ... the capped one does not
