"""Flat environment surfaces (the ground, a wall) as the planner and the QPs see them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Surface:
    """A flat environment surface.

    A point ``p0`` on it [m], its unit normal ``n`` pointing
    toward the robot, and ``E``, the rotation from its contact frame (z = n) to the world
    frame (the paper's 0E_c, eq. 12).
    """

    name: str
    p0: np.ndarray
    n: np.ndarray
    E: np.ndarray

    def signed_distance(self, p: np.ndarray) -> np.ndarray:
        """Signed distance [m] of points ``p`` (..., 3) to the surface, > 0 on the robot side."""
        return (np.asarray(p) - self.p0) @ self.n


def ground_surface() -> Surface:
    """The floor z = 0."""
    return Surface("ground", np.zeros(3), np.array([0.0, 0.0, 1.0]), np.eye(3))
