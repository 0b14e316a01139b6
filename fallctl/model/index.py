"""The robot table mapped onto a plant's state and actuation vectors (plain index arrays).

Built from a finalized plant by :func:`fallctl.plant.scene.make_robot_index`; everything
downstream (the planner, the QPs, the systems) indexes q, v and the actuation through it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fallctl.model.spec import RobotSpec


@dataclass(frozen=True)
class RobotIndex:
    """The robot table mapped onto a finalized plant.

    Vectors over joints (``tau_max``, gains, posture errors) are in the table's joint order
    ``joint_names``; ``q_index`` / ``v_index`` pick those joints out of the plant's q and v;
    ``actuator_order`` maps table order to the plant's actuation input order.
    """

    spec: RobotSpec
    joint_names: tuple[str, ...]
    q_index: np.ndarray
    v_index: np.ndarray
    actuator_order: np.ndarray
    tau_max: np.ndarray
    limb_joints: dict[str, np.ndarray]
    limb_v_index: dict[str, np.ndarray]
    mass: float

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """Joint angles in table order from the plant's q."""
        return q[self.q_index]

    def joint_velocities(self, v: np.ndarray) -> np.ndarray:
        """Joint rates in table order from the plant's v."""
        return v[self.v_index]

    def to_actuation(self, tau: np.ndarray) -> np.ndarray:
        """Table-order torques to the plant's actuation input order."""
        u = np.empty_like(tau)
        u[self.actuator_order] = tau
        return u
