"""Measurement systems: contact forces per limb, strikes of other bodies, CoM and momentum."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from fallctl.model.spec import LIMB_NAMES, STRIKE_GROUPS


class ContactMonitor(LeafSystem):
    """Sums the plant's contact results per limb and per strike group.

    Input port: ``contact_results`` (the plant's ContactResults). Output ports:
    ``contact.limb_forces`` (12: the environment's force on each limb lh, rh, lf, rf [N],
    world frame), ``contact.limb_touch`` (4: 1 where the limb's contact geometry touches the
    environment), ``contact.strike_forces`` (4: norm of the environment's force on
    non-limb bodies, by group arm, leg, trunk, head [N]), ``contact.wall_touch`` (4: 1 where
    the limb touches the wall), ``contact.corner_touch`` (16: 4 patch corners per limb,
    1 where the corner's geometry touches; zero for patches made of one geometry).
    """

    def __init__(self, plant, scene_graph, robot_spec, environment_geometries: dict):
        super().__init__()
        inspector = scene_graph.model_inspector()
        self._env = {gid: name for name, gid in environment_geometries.items()}
        self._limb_of, self._group_of = {}, {}
        limb_geometry = {
            g: limb.name for limb in robot_spec.limbs.values() for g in limb.contact_geometries
        }
        # Corner slots: 4 per limb in LIMB_NAMES order (unused for single-geometry patches).
        corner_slot = {
            g: 4 * LIMB_NAMES.index(limb.name) + i
            for limb in robot_spec.limbs.values()
            for i, g in enumerate(limb.corner_geometries)
        }
        strike_group = {
            g: group for group, names in robot_spec.strike_groups.items() for g in names
        }
        self._corner_of = {}
        for gid in inspector.GetAllGeometryIds():
            name = inspector.GetName(gid).split("::")[-1]
            if name in corner_slot:
                self._corner_of[gid] = corner_slot[name]
            if name in limb_geometry:
                self._limb_of[gid] = LIMB_NAMES.index(limb_geometry[name])
            else:
                group = strike_group.get(name)
                if group is not None:
                    self._group_of[gid] = STRIKE_GROUPS.index(group)
        self._results = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults())
        )
        self._cache = self.DeclareCacheEntry(
            "sums",
            ValueProducer(lambda: AbstractValue.Make(np.zeros(40)), self._calc_sums),
            prerequisites_of_calc={self._results.ticket()},
        )
        for name, size, sl in (
            ("contact.limb_forces", 12, slice(0, 12)),
            ("contact.limb_touch", 4, slice(12, 16)),
            ("contact.strike_forces", 4, slice(16, 20)),
            ("contact.wall_touch", 4, slice(20, 24)),
            ("contact.corner_touch", 16, slice(24, 40)),
        ):
            self.DeclareVectorOutputPort(
                name,
                BasicVector(size),
                lambda context, output, sl=sl: output.SetFromVector(self._cache.Eval(context)[sl]),
                prerequisites_of_calc={self._cache.ticket()},
            )

    def _calc_sums(self, context, value):
        results: ContactResults = self._results.Eval(context)
        limb_f = np.zeros((4, 3))
        touch = np.zeros(4)
        wall = np.zeros(4)
        strike = np.zeros((4, 3))
        corners = np.zeros(16)
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            pair = info.point_pair()
            # contact_force() acts on body B; the robot's share is +f if it is B, -f if A.
            if pair.id_A in self._env:
                env_name, robot_id, f = self._env[pair.id_A], pair.id_B, info.contact_force()
            elif pair.id_B in self._env:
                env_name, robot_id, f = self._env[pair.id_B], pair.id_A, -info.contact_force()
            else:
                continue
            if robot_id in self._corner_of:
                corners[self._corner_of[robot_id]] = 1.0
            if robot_id in self._limb_of:
                k = self._limb_of[robot_id]
                limb_f[k] += f
                touch[k] = 1.0
                if env_name == "wall":
                    wall[k] = 1.0
            elif robot_id in self._group_of:
                strike[self._group_of[robot_id]] += f
        value.set_value(
            np.concatenate([limb_f.ravel(), touch, np.linalg.norm(strike, axis=1), wall, corners])
        )


class ComMonitor(LeafSystem):
    """CoM position s [m], velocity sdot [m/s] and linear momentum M sdot [kg m/s].

    Input port: ``robot.state``. Output ports: ``com.position``, ``com.velocity``,
    ``com.momentum`` (3 each, world frame).
    """

    def __init__(self, plant):
        super().__init__()
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._mass = plant.CalcTotalMass(self._plant_context)
        n = plant.num_multibody_states()
        self._state = self.DeclareVectorInputPort("robot.state", n)
        self._cache = self.DeclareCacheEntry(
            "com",
            ValueProducer(lambda: AbstractValue.Make(np.zeros(6)), self._calc),
            prerequisites_of_calc={self._state.ticket()},
        )
        deps = {self._cache.ticket()}
        self.DeclareVectorOutputPort(
            "com.position",
            3,
            lambda c, o: o.SetFromVector(self._cache.Eval(c)[:3]),
            prerequisites_of_calc=deps,
        )
        self.DeclareVectorOutputPort(
            "com.velocity",
            3,
            lambda c, o: o.SetFromVector(self._cache.Eval(c)[3:]),
            prerequisites_of_calc=deps,
        )
        self.DeclareVectorOutputPort(
            "com.momentum",
            3,
            lambda c, o: o.SetFromVector(self._mass * self._cache.Eval(c)[3:]),
            prerequisites_of_calc=deps,
        )

    def _calc(self, context, value):
        self._plant.SetPositionsAndVelocities(self._plant_context, self._state.Eval(context))
        s = self._plant.CalcCenterOfMassPositionInWorld(self._plant_context)
        sdot = self._plant.CalcCenterOfMassTranslationalVelocityInWorld(self._plant_context)
        value.set_value(np.concatenate([s, sdot]))
