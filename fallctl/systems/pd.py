"""Joint PD controllers: the stiff baseline and its low-gain variant."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from fallctl.config import PdConfig
from fallctl.systems.servo import ServoCommand


def stiff_pd_gains(tau_max: np.ndarray, H_diag: np.ndarray, config: PdConfig):
    """Stiff joint gains.

    K_i = tau_max_i / e_sat [N m/rad] (saturating at an error of
    ``config.saturation_error_rad``) and B_i = 2 zeta sqrt(K_i H_ii) [N m s/rad], critically
    damped (zeta = 1) on the joint's own inertia H_ii [kg m^2].
    """
    K = np.asarray(tau_max) / config.saturation_error_rad
    B = 2.0 * config.damping_ratio * np.sqrt(K * np.asarray(H_diag))
    return K, B


class PdController(LeafSystem):
    """Holds a joint posture with PD gains, optionally switching gains at impact.

    Input port (optional, only with ``gains_after_impact``): ``impact.detected``
    (1 once the impact is detected). Output port: ``servo.command``.
    """

    def __init__(
        self,
        q_ref: np.ndarray,
        K: np.ndarray,
        B: np.ndarray,
        gains_after_impact: tuple[np.ndarray, np.ndarray] | None = None,
    ):
        super().__init__()
        n = len(q_ref)
        zeros = np.zeros(n)
        self._before = ServoCommand(q_ref, zeros, K, B, zeros).to_vector()
        self._after = None
        self._impact = None
        if gains_after_impact is not None:
            K1, B1 = gains_after_impact
            self._after = ServoCommand(q_ref, zeros, K1, B1, zeros).to_vector()
            self._impact = self.DeclareVectorInputPort("impact.detected", 1)
        deps = (
            {self.all_input_ports_ticket()} if self._impact is not None else {self.nothing_ticket()}
        )
        self.DeclareVectorOutputPort(
            "servo.command",
            BasicVector(ServoCommand.size(n)),
            self._calc,
            prerequisites_of_calc=deps,
        )

    def _calc(self, context, output):
        if self._impact is not None and self._impact.Eval(context)[0] > 0.5:
            output.SetFromVector(self._after)
        else:
            output.SetFromVector(self._before)
