"""The scenario's dataclasses: the scene, the push, the plant, and every stage's settings.

The stage configs (:class:`FdqpConfig`, :class:`LmpcConfig`, :class:`WbqpConfig`,
:class:`PlannerConfig`, :class:`ControllerConfig`) are defined with their maths; the
:class:`Scenario` holds one of each, flat, and derives the values they share from one
source each (:data:`DERIVED_KEYS`).
"""

import dataclasses
from dataclasses import dataclass, field

from fallctl.config.rules import check_scenario
from fallctl.maths.controller import ControllerConfig
from fallctl.maths.fdqp.distribution import FdqpConfig
from fallctl.maths.lmpc.config import LmpcConfig
from fallctl.maths.lmpc.recombine import (
    CREEP_SPEED_MPS,
    CREEP_TIME_S,
    PAPER_REST_SPEED_MPS,
    STOP_SPEED_MPS,
)
from fallctl.maths.planner import PlannerConfig
from fallctl.maths.polytope.friction import pyramid_mu
from fallctl.maths.wbqp.qp import WbqpConfig


@dataclass
class PushConfig:
    """The push that starts the fall.

    A push of ``force_N`` [N] along the world direction
    ``direction`` (normalised), applied for ``duration_s`` [s] from ``start_s`` [s] at
    ``point_m`` [m], a point in the frame of the robot's torso body (default: the middle of
    the back of the torso).
    """

    force_N: float = 300.0
    duration_s: float = 0.15
    start_s: float = 0.1
    direction: list[float] = field(default_factory=lambda: [1.0, 0.0, 0.0])
    point_m: list[float] = field(default_factory=lambda: [-0.1565, 0.0, 0.25])


@dataclass
class WallConfig:
    """A flat wall facing the robot.

    ``distance_m`` [m] is the horizontal distance from the
    robot's initial waist origin to the wall surface at ground level, along ``yaw_deg``
    [deg] (0: in front, +x; 90: to the robot's left). ``angle_deg`` [deg] is the wall's
    inclination from vertical, its top leaning away from the robot, so that the surface
    normal points toward the robot and upward.
    """

    enabled: bool = True
    angle_deg: float = 10.0
    distance_m: float = 0.90
    yaw_deg: float = 0.0
    width_m: float = 2.0
    height_m: float = 2.2
    thickness_m: float = 0.2


@dataclass
class ContactConfig:
    """Contact parameters.

    ``mu`` is the friction coefficient of every robot-environment contact (the scene sets
    both surfaces to it, so Drake's combination returns it). Point contact: the robot's
    geometries have stiffness ``point_stiffness_N_per_m`` [N/m], its palm pads the softer
    ``pad_stiffness_N_per_m`` [N/m] (a padded palm: with a 1 ms step, near-rigid pads turn
    every hand impact into a one-step spike of impulse / time step, whatever the
    controller), the pad's pressed flat: a pad that touches through spheres at its corners
    gives each its share (a quarter); the ground and the wall are
    ``environment_stiffness_N_per_m`` [N/m], stiff enough that a contact's combined
    (series) stiffness is the robot side's.
    ``relaxation_time_s`` [s] is SAP's linear (Kelvin-Voigt) dissipation time constant and
    ``dissipation_s_per_m`` [s/m] the Hunt-Crossley dissipation of the other solvers.
    ``friction_pyramid``: the linearised cone the planner (eq. 12) and the whole-body QP
    (eq. 1's generators) use for ``mu``, ``outer`` (eq. 12 as printed) or ``inner``
    (``fallctl.maths.polytope.friction.pyramid_mu``); the plant's friction stays Coulomb's
    cone of ``mu``. ``pyramid_mu`` is the coefficient they get.
    """

    mu: float = 0.7
    point_stiffness_N_per_m: float = 2.0e5
    pad_stiffness_N_per_m: float = 3.0e4
    environment_stiffness_N_per_m: float = 1.0e8
    relaxation_time_s: float = 0.01
    dissipation_s_per_m: float = 1.0
    friction_pyramid: str = "outer"

    @property
    def pyramid_mu(self) -> float:
        """The pyramid's coefficient for ``mu`` (``friction_pyramid``)."""
        return pyramid_mu(self.mu, self.friction_pyramid)


@dataclass
class PlantConfig:
    """The MultibodyPlant: discrete time step [s] and contact solver."""

    time_step_s: float = 0.001
    discrete_contact_approximation: str = "sap"


@dataclass
class PdConfig:
    """Joint PD gains of the stiff baseline.

    The proportional gain of joint i is
    tau_max_i / ``saturation_error_rad`` (the error at which it saturates) and the
    derivative gain 2 ``damping_ratio`` sqrt(Kp_i H_ii) with H_ii the joint's diagonal
    mass-matrix entry (link + reflected rotor inertia) in the initial pose. H_ii ignores
    the rest of the body, so the whole-body sway over the ankles is far less damped than
    the joint alone: the default ratio 2 keeps that sway's decay under a second.
    ``low_saturation_error_rad``: the ``low-pd`` controller's gains after impact (ref. [7],
    Samy & Kheddar 2015: PD gains dropped at impact to fixed compliant values), the same
    rule with a 10x larger saturation error: K_i = tau_max_i / 1 rad, B_i = 2 zeta
    sqrt(K_i H_ii).
    """

    saturation_error_rad: float = 0.1
    damping_ratio: float = 2.0
    low_saturation_error_rad: float = 1.0


@dataclass
class Scenario:
    """One fall: the scene, the push, the initial pose, the timing and every stage's settings.

    Attributes
    ----------
    name, description : str
        The scenario's name (its run folder) and what it tests.
    robot : str
        The robot: a name of ``models/<robot>.robot.yaml`` or a robot file path (empty:
        the HRP-4-class model). Where the scenario does not set them, ``wall.distance_m``
        and ``push.point_m`` take the robot file's scene defaults.
    initial_pose : str
        A pose of the robot (``pre_impact``, ``pre_impact_ground``, ...).
    duration_s : float
        Simulated time [s].
    control_period_s : float
        Period [s] of the whole-body controller and the impact detector (paper: 5 ms),
        the time its servo gains are held: the one source of ``WbqpConfig.control_dt``.
    mpc_period_s : float
        Period [s] of the planner, and the LMPC's sampling period T (paper: T = 15 ms):
        the one source of ``LmpcConfig.T``.
    rest_speed_mps : float
        CoM speed [m/s] below which the robot is at rest (paper: 1 cm/s): the summaries'
        rest time (below it from then to the end of the run).
    stop_speed_mps : float
        CoM speed [m/s] at which the adaptive phase ends and the stiff REST posture takes
        over (the stopping criterion of section VI): the one source of the planner's and
        the controller's ``v_stop``. 3 cm/s by default, where the paper stops at 1 cm/s
        (``stop_speed_mps: 0.01`` is the paper's): after the momentum is absorbed the
        compliant robot can sag at 1-5 cm/s and never reach 1 cm/s
        (:data:`~fallctl.maths.lmpc.recombine.STOP_SPEED_MPS`).
    creep_speed_mps : float or None
    creep_time_s : float
        fallctl's second stopping rule (None: off): the adaptive phase also ends once the
        CoM speed has stayed below ``creep_speed_mps`` [m/s] for ``creep_time_s`` [s], a
        creep rather than a fall (the one source of the planner's and the controller's
        ``v_creep`` and ``creep_time_s``;
        :data:`~fallctl.maths.lmpc.recombine.CREEP_SPEED_MPS`).
    push, wall, contact, plant, pd
        The push, the wall, the contact parameters, the MultibodyPlant (its
        ``time_step_s`` [s] is also the servo period, the source of
        ``WbqpConfig.servo_dt``) and the PD baselines' gains.
    fdqp, lmpc, wbqp, planner, controller
        The stages' settings (eq. 14-30, 31-36, 1, the planning chain, the controller's
        phases). Their shared values are not read from them but derived
        (:data:`DERIVED_KEYS`): use :meth:`lmpc_config`, :meth:`wbqp_config`,
        :meth:`planner_config` and :meth:`controller_config`.
    """

    name: str = "wall_fall"
    description: str = "The paper's wall fall (section VI): 300 N push for 0.15 s, 10 deg wall."
    robot: str = ""
    initial_pose: str = "pre_impact"
    duration_s: float = 3.0
    control_period_s: float = 0.005
    mpc_period_s: float = 0.015
    rest_speed_mps: float = PAPER_REST_SPEED_MPS
    stop_speed_mps: float = STOP_SPEED_MPS
    creep_speed_mps: float | None = CREEP_SPEED_MPS
    creep_time_s: float = CREEP_TIME_S
    push: PushConfig = field(default_factory=PushConfig)
    wall: WallConfig = field(default_factory=WallConfig)
    contact: ContactConfig = field(default_factory=ContactConfig)
    plant: PlantConfig = field(default_factory=PlantConfig)
    pd: PdConfig = field(default_factory=PdConfig)
    fdqp: FdqpConfig = field(default_factory=FdqpConfig)
    lmpc: LmpcConfig = field(default_factory=LmpcConfig)
    wbqp: WbqpConfig = field(default_factory=WbqpConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)

    def lmpc_config(self) -> LmpcConfig:
        """The limb MPC's settings, sampled at ``mpc_period_s`` (T of eq. 31-36)."""
        return dataclasses.replace(self.lmpc, T=self.mpc_period_s)

    def wbqp_config(self) -> WbqpConfig:
        """The whole-body QP's settings: servo period = plant step, hold = control period."""
        return dataclasses.replace(
            self.wbqp, servo_dt=self.plant.time_step_s, control_dt=self.control_period_s
        )

    def planner_config(self) -> PlannerConfig:
        """The planning chain's settings, holding this scenario's FDQP and LMPC settings."""
        return dataclasses.replace(
            self.planner,
            fdqp=self.fdqp,
            lmpc=self.lmpc_config(),
            v_stop=self.stop_speed_mps,
            v_creep=self.creep_speed_mps,
            creep_time_s=self.creep_time_s,
        )

    def controller_config(self) -> ControllerConfig:
        """The whole-body controller's settings, holding this scenario's WBQP settings.

        Its angular-momentum task follows ``planner.angular_momentum`` (one switch).
        """
        return dataclasses.replace(
            self.controller,
            wbqp=self.wbqp_config(),
            v_stop=self.stop_speed_mps,
            v_creep=self.creep_speed_mps,
            creep_time_s=self.creep_time_s,
            angular_momentum=self.planner.angular_momentum,
        )

    def validate(self) -> None:
        """Raise ScenarioError naming the first value that cannot be simulated.

        The rules (:mod:`fallctl.config.rules`): every number finite, durations,
        periods, stiffnesses and the friction coefficient > 0, the push force and start
        >= 0, 3-vectors of 3 numbers and a non-zero push direction, the wall's angle
        within [-45, 45] deg, periods that are multiples of the plant step, a known
        contact solver, and no derived copy (:data:`DERIVED_KEYS`) set.
        """
        check_scenario(self)
