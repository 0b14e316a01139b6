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


class LimbInputError(FallctlError, ValueError):
    """An array given for a limb has the wrong shape or an invalid value (not a model error)."""


class PolyhedronError(FallctlError, ValueError):
    """A set of halfspaces G x <= h is not a polytope (unbounded, or flat for cdd)."""


class DegenerateZonotopeError(SingularLimbError):
    """The torque zonotope of a limb is flat (generators of rank < 3, eq. 11 undefined)."""

    def __init__(self, limb: str, ratio: float, threshold: float):
        self.limb = limb
        self.condition_number = 1.0 / ratio if ratio > 0.0 else float("inf")
        self.threshold = 1.0 / threshold
        Exception.__init__(
            self,
            f"limb '{limb}': torque zonotope (eq. 11) is degenerate: generators of C_c have "
            f"sigma_3 / sigma_1 = {ratio:.3g} < {threshold:.3g} (rank < 3, all coplanar or "
            "collinear); the torque-limited polytope is not defined in this pose",
        )


class PreviewShapeError(FallctlError, ValueError):
    """An array handed to the preview system or the limb MPC has the wrong shape."""


class GravitySupportInfeasibleError(InfeasibleProblemError):
    """FDQP eq. 22 has no solution: -M g is outside the Minkowski sum of the limb polytopes.

    Attributes ``required`` (-M g), ``closest`` (the achievable sum nearest to it, from a
    least-squares QP over eq. 24-25), ``residual`` = required - closest, all (3,) in [N], and
    ``shares``, the limb forces [N] realising ``closest``.
    """

    def __init__(self, required, closest, shares, program=None, result=None):
        import numpy as np

        def fmt(v):
            return "(" + ", ".join(f"{x + 0.0:.4g}" for x in np.asarray(v, float).ravel()) + ")"

        self.required, self.closest, self.shares = required, closest, shares
        self.residual = required - closest
        per_limb = ", ".join(f"{c} {fmt(f)}" for c, f in shares.items())
        super().__init__(
            f"FDQP eq. 22 (gravity support) infeasible: limbs ({per_limb or 'none'}) sum at "
            f"best to {fmt(closest)} N, required -M g = {fmt(required)} N; missing "
            f"{fmt(self.residual)} N per axis (|r| = {np.linalg.norm(self.residual):.4g} N)",
            program,
            result,
        )


class WbqpInputError(FallctlError, ValueError):
    """The whole-body QP was given an input it cannot use.

    More contact points than the program's capacity, or a mass matrix that is not
    positive definite. (A solve that fails is not an error: the result says so.)
    """
