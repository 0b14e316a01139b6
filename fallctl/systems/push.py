"""The push that starts the fall, as an externally applied spatial force."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem


class PushSystem(LeafSystem):
    """The push: a constant force during a time window.

    A constant force ``f_W`` [N] (world frame) at point ``p_BQ`` [m] of body ``body_index``
    during [t_start, t_start + duration) [s], zero otherwise.

    The four are kept as attributes (``body_index``, ``p_BQ``, ``f_W``, ``duration_s``).
    Output ports: ``push.spatial_force`` (list[ExternallyAppliedSpatialForce], for the
    plant's ``applied_spatial_force`` input) and ``push.force_W`` (3, the force [N]).
    """

    def __init__(self, body_index, p_BQ, f_W, t_start: float, duration: float):
        super().__init__()
        self.body_index = body_index
        self.p_BQ = np.asarray(p_BQ, dtype=float)
        self.f_W = np.asarray(f_W, dtype=float)
        self.duration_s = float(duration)
        self._force = ExternallyAppliedSpatialForce()
        self._force.body_index = body_index
        self._force.p_BoBq_B = self.p_BQ
        self._t0, self._t1 = t_start, t_start + duration
        self.DeclareAbstractOutputPort(
            "push.spatial_force",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc,
            prerequisites_of_calc={self.time_ticket()},
        )
        self.DeclareVectorOutputPort(
            "push.force_W",
            3,
            lambda c, o: o.SetFromVector(self.force_at(c.get_time())),
            prerequisites_of_calc={self.time_ticket()},
        )

    def force_at(self, t: float) -> np.ndarray:
        """The push force [N] at time ``t`` [s]."""
        return self.f_W if self._t0 <= t < self._t1 else np.zeros(3)

    def _calc(self, context, output):
        self._force.F_Bq_W = SpatialForce(np.zeros(3), self.force_at(context.get_time()))
        output.set_value([self._force])
