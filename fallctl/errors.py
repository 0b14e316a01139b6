"""Errors raised by fallctl.

Every error names the item at fault (a limb, a joint, a scenario key, a file) and the
quantity that is wrong, so that a user can fix the input without reading a traceback.
"""

from __future__ import annotations


class FallctlError(Exception):
    """Base class of every error fallctl raises on purpose."""


class ModelError(FallctlError):
    """The robot model or its table is wrong.

    For example a missing file, an unknown joint or limb,
    a non-positive torque limit, an invalid inertia.
    """


class ScenarioError(FallctlError):
    """A scenario cannot be simulated as written.

    A scenario (YAML file or dataclass) has an unknown key, a wrong type or a value
    that cannot be simulated (for example a wall intersecting the robot at t = 0).
    """


class SingularLimbError(FallctlError):
    """A limb's contact Jacobian J_c is (near) singular.

    So its force map (eq. 9) and
    its torque-limited polytope are not defined.
    """

    def __init__(self, limb: str, condition_number: float, threshold: float):
        self.limb = limb
        self.condition_number = condition_number
        self.threshold = threshold
        super().__init__(
            f"limb '{limb}': contact Jacobian J_c is near-singular "
            f"(condition number {condition_number:.3g} > {threshold:.3g}); "
            "the torque-limited polytope (eq. 9-11) is not defined in this pose"
        )


class EmptyPolytopeError(FallctlError):
    """The torque zonotope (eq. 11) and the friction pyramid (eq. 12) do not intersect."""

    def __init__(self, limb: str, detail: str = ""):
        self.limb = limb
        super().__init__(
            f"limb '{limb}': torque-limited friction polytope (eq. 13) is empty"
            + (f": {detail}" if detail else "")
        )


class InfeasibleProblemError(FallctlError):
    """An optimisation problem (FDQP, LMPC, whole-body QP) has no solution.

    Carries the program and the solver result so that a caller can inspect them.
    """

    def __init__(self, message: str, program=None, result=None):
        self.program = program
        self.result = result
        super().__init__(message)


class SolverError(FallctlError):
    """A solver returned an error status or a solution that fails its own checks."""

    def __init__(self, message: str, program=None, result=None):
        self.program = program
        self.result = result
        super().__init__(message)


class NonFiniteInputError(FallctlError):
    """A NaN or infinite value reached a stage that cannot use it."""


class CampaignError(FallctlError):
    """A campaign spec or its output folder cannot be run as written.

    For example an unknown dotted scenario key in ``vary``, a distribution with
    low > high or sigma <= 0, samples <= 0, or results of another spec in ``--out``.
    """


class ClusterError(FallctlError):
    """The Ray cluster to run on cannot be reached or started (``--address``)."""
