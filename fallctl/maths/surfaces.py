"""Flat environment surfaces (the ground, a wall) as the planner and the QPs see them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# A surface whose normal's horizontal part is below this is level: it has no yaw and no
# horizontal line along it.
LEVEL_TOLERANCE = 1e-6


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


def horizontal_tangent(normal) -> np.ndarray | None:
    """The unit horizontal tangent z x n / |z x n| (3,) of a surface of normal n; None: level."""
    along = np.cross([0.0, 0.0, 1.0], np.asarray(normal, float))
    norm = float(np.linalg.norm(along))
    return along / norm if norm > LEVEL_TOLERANCE else None


def slide_axis(surface: Surface | None) -> np.ndarray | None:
    """The unit horizontal direction along ``surface`` (3,), or None if it is level or absent.

    The line along which a CoM leaning on a wall can slide with nothing but friction to
    stop it (the CoM task's slide weight, ``ControllerConfig``). Its sign is arbitrary;
    only the line is used.
    """
    return None if surface is None else horizontal_tangent(surface.n)


def ground_surface() -> Surface:
    """The floor z = 0."""
    return Surface("ground", np.zeros(3), np.array([0.0, 0.0, 1.0]), np.eye(3))
