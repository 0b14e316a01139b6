"""Impact prediction (paper section VI).

"The detection of the impact is done through the distance between the hands and the wall.
As the algorithm computation time is higher than the control loop time, it is launched at
an estimated position of the hand touching the wall. This estimation is done with a
simple Euler integration over 15 ms of the nearest point of a hand to the wall."
"""

from __future__ import annotations

import numpy as np


def predicted_clearance(points, velocities, surfaces, horizon: float = 0.015) -> float:
    """Smallest signed distance [m] to any surface of ``points`` moved by one Euler step.

    Parameters
    ----------
    points : array_like
        (k, 3) positions [m] of the limb's candidate contact points (its patch corners).
    velocities : array_like
        (3k,) or (k, 3) their velocities [m/s].
    surfaces : iterable of Surface
        Environment surfaces (``signed_distance`` > 0 on the robot's side).
    horizon : float
        Prediction horizon [s] (paper: 15 ms).

    Returns
    -------
    float
        min over points and surfaces of n . (p + v horizon - p0); <= 0 predicts contact.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    v = np.asarray(velocities, dtype=float).reshape(-1, 3)
    predicted = p + horizon * v
    return float(min(np.min(s.signed_distance(predicted)) for s in surfaces))
