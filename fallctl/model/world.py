"""Facts of the world the robot falls in, with one home each."""

import numpy as np

GRAVITY_W = np.array([0.0, 0.0, -9.81])  # [m/s^2], world frame (z up)
GRAVITY_W.setflags(write=False)
