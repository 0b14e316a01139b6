"""The whole-body QP's inputs and outputs: contact points, tasks, variables, result."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class ContactPoint:
    """A sticking contact point.

    Its translational Jacobian ``J`` (3, nv) [m], bias acceleration ``Jdot_v`` (3,)
    [m/s^2], contact-to-world rotation ``E`` (z = normal toward the robot), friction
    coefficient ``mu`` and velocity ``velocity`` = J v (3,) [m/s]; ``limb`` names its owner.
    """

    limb: str
    J: np.ndarray
    Jdot_v: np.ndarray
    E: np.ndarray
    mu: float
    velocity: np.ndarray


@dataclass
class Tasks:
    """The tasks of one tick.

    ``com``: (s_ref [m], sdot_ref [m/s], sddot_ref [m/s^2]) or None; ``q_ref`` [rad]: the
    posture reference over the joints or None; ``L_ref`` [kg m^2/s]: the centroidal
    angular momentum's target (zero: damp L), or None for no such task (fallctl's
    extension, :func:`fallctl.maths.wbqp.steps.angular_momentum_task`); weights and
    posture gains [1/s^2], [1/s] override the config's; ``servo_velocity_jump`` [rad/s]
    overrides the band of the servo bound (the impact phase's larger one);
    ``servo_band_floor`` (n,) [rad/s] over the joints raises it joint by joint (a landing
    limb's band, :mod:`fallctl.maths.wbqp.impact_band`), None for none; ``reach``:
    (J (m, nv), a (m,) [m/s^2]) of the reach task on the patch corners of the limbs off
    their surfaces (fallctl's extension, :mod:`fallctl.maths.wbqp.reach`), None for none;
    ``com_slide``: (t (3,), factor) weights the CoM task's component along the unit
    direction t by ``factor`` times the task's weight, the other two by the weight
    (fallctl's extension, ``ControllerConfig.com_slide_factor``), None: alike.
    """

    com: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    q_ref: np.ndarray | None = None
    w_com: float | None = None
    w_posture: float | None = None
    w_gain: float | None = None
    posture_kp: float | None = None
    posture_kd: float | None = None
    w_qddot: float | None = None
    L_ref: np.ndarray | None = None
    servo_velocity_jump: float | None = None
    servo_band_floor: np.ndarray | None = None
    reach: tuple[np.ndarray, np.ndarray] | None = None
    com_slide: tuple[np.ndarray, float] | None = None


@dataclass(frozen=True)
class VariableLayout:
    """Where each unknown sits in x = [lambda~, tau~ of the torque joints, k, b, p~].

    ``n_lambda``: generator weights (4 per contact point of the capacity);
    ``torque_joints``: joints (table indices) whose scaled torque is a variable;
    ``compliant_joints``: joints whose scaled gains k, b are variables (empty in the
    standard mode), their torque then being tau_max (alpha k - beta b + p~);
    ``n_offset``: 0, or the compliant joints' number when their servo reference may move
    off q_impact (``WbqpConfig.reference_offset_rad``): p~ = K delta / tau_max, the
    offset delta's torque.
    """

    n_lambda: int
    torque_joints: np.ndarray
    compliant_joints: np.ndarray
    n_offset: int = 0

    @property
    def n_gain(self) -> int:
        """Number of compliant joints (each has a k and a b)."""
        return len(self.compliant_joints)

    @property
    def nx(self) -> int:
        """Number of variables."""
        return self.n_lambda + len(self.torque_joints) + 2 * self.n_gain + self.n_offset

    @property
    def i_lambda(self) -> np.ndarray:
        """Indices of the scaled generator weights lambda~."""
        return np.arange(self.n_lambda)

    @property
    def i_tau(self) -> np.ndarray:
        """Indices of the scaled torques tau~ of ``torque_joints``."""
        return self.n_lambda + np.arange(len(self.torque_joints))

    @property
    def i_k(self) -> np.ndarray:
        """Indices of the scaled stiffnesses k of ``compliant_joints``."""
        return self.n_lambda + len(self.torque_joints) + np.arange(self.n_gain)

    @property
    def i_b(self) -> np.ndarray:
        """Indices of the scaled dampings b of ``compliant_joints``."""
        return self.n_lambda + len(self.torque_joints) + self.n_gain + np.arange(self.n_gain)

    @property
    def i_p(self) -> np.ndarray:
        """Indices of the scaled reference offsets p~ of ``compliant_joints`` (or none)."""
        return self.n_lambda + len(self.torque_joints) + 2 * self.n_gain + np.arange(self.n_offset)


@dataclass
class WbqpResult:
    """A solve: qddot, contact forces [N] per point (world), torques [N m], gains.

    ``success``, ``status`` (the solver's result code) and ``reason`` (why it failed, in
    words; empty on success) say how the solve went: a failed solve is a result, not an
    exception. K [N m/rad] and B [N m s/rad] are over the joints (zero off the compliant
    joints); ``lam`` [N] are the generator weights; ``contact_residual`` [m/s^2] is the
    largest |J_p qddot + Jdot_p v|; ``solve_time_s`` the solver call's wall time and
    ``tick_time_s`` the whole :meth:`WholeBodyQP.solve`'s (updates + solve + result) [s].
    ``offset`` [N m] over the joints: K delta, the torque of the compliant joints'
    reference offsets (None without them); the servo reference is q_impact + offset / K.
    """

    success: bool
    status: str
    qddot: np.ndarray
    forces: list[np.ndarray]
    tau: np.ndarray
    K: np.ndarray
    B: np.ndarray
    lam: np.ndarray
    solve_time_s: float
    adaptive: bool
    contact_residual: float = 0.0
    reason: str = ""
    tick_time_s: float = 0.0
    x: np.ndarray = field(repr=False, default=None)
    offset: np.ndarray | None = None


__all__ = ["ContactPoint", "Tasks", "VariableLayout", "WbqpResult"]
