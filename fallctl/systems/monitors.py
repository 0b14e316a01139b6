"""Measurement systems: contact forces per limb and strikes of other bodies.

The CoM signals are not measured in the loop: they are functions of the logged state,
computed after the run (``fallctl.diagrams.fall_logs``), which spares a Python system call
at every 1 ms plant step.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from fallctl.model.spec import LIMB_NAMES, STRIKE_GROUPS

# Layout of the contact summary vector: output port name (after "contact.") -> slice.
CONTACT_SLICES = {
    "limb_forces": slice(0, 12),
    "limb_touch": slice(12, 16),
    "strike_forces": slice(16, 20),
    "wall_touch": slice(20, 24),
    "corner_touch": slice(24, 40),
    "contact_wrench": slice(40, 46),
}
CONTACT_SUMMARY_SIZE = 46
_NONE = (-1, -1, -1)


class ContactMonitor(LeafSystem):
    """Sums the plant's contact results per limb and per strike group.

    Input port: ``contact_results`` (the plant's ContactResults). Output ports:
    ``contact.limb_forces`` (12: the environment's force on each limb lh, rh, lf, rf [N],
    world frame), ``contact.limb_touch`` (4: 1 where the limb's contact geometry touches the
    environment), ``contact.strike_forces`` (4: norm of the environment's force on
    non-limb bodies, by group arm, leg, trunk, head [N]), ``contact.wall_touch`` (4: 1 where
    the limb touches the wall), ``contact.corner_touch`` (16: 4 patch corners per limb,
    1 where the corner's geometry touches; zero for patches made of one geometry),
    ``contact.contact_wrench`` (6: the environment's contact wrench on the whole robot, every
    geometry of it: the moment sum_i p_i x f_i about the world origin [N m], then the force
    sum_i f_i [N], world frame, p_i the contact point where Drake applies f_i; its moment
    about the CoM s, M_O - s x F, is the rate of the centroidal angular momentum when no
    other external force acts, Euler's equation the paper leaves out) and
    ``contact.summary`` (46: all of them, laid out as ``CONTACT_SLICES``).
    """

    def __init__(self, plant, scene_graph, robot_spec, environment_geometries: dict):
        super().__init__()
        inspector = scene_graph.model_inspector()
        self._env = {gid: name for name, gid in environment_geometries.items()}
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
        # One lookup per robot geometry: (corner slot, limb, strike group), -1 for none.
        # Hashing a GeometryId is a Python call: the step's loop makes as few as it can.
        self._robot_geometry = {}
        for gid in inspector.GetAllGeometryIds():
            name = inspector.GetName(gid).split("::")[-1]
            corner = corner_slot.get(name, -1)
            limb = LIMB_NAMES.index(limb_geometry[name]) if name in limb_geometry else -1
            group = strike_group.get(name)
            group = STRIKE_GROUPS.index(group) if (group is not None and limb < 0) else -1
            if max(corner, limb, group) >= 0:
                self._robot_geometry[gid] = (corner, limb, group)
        self._results = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults())
        )
        self._cache = self.DeclareCacheEntry(
            "sums",
            ValueProducer(lambda: AbstractValue.Make(np.zeros(40)), self._calc_sums),
            prerequisites_of_calc={self._results.ticket()},
        )
        for name, sl in CONTACT_SLICES.items():
            self.DeclareVectorOutputPort(
                f"contact.{name}",
                BasicVector(sl.stop - sl.start),
                lambda context, output, sl=sl: output.SetFromVector(self._cache.Eval(context)[sl]),
                prerequisites_of_calc={self._cache.ticket()},
            )
        # All of it in one port, so that a 1 ms logger costs one Python call per step.
        self.DeclareVectorOutputPort(
            "contact.summary",
            BasicVector(CONTACT_SUMMARY_SIZE),
            lambda context, output: output.SetFromVector(self._cache.Eval(context)),
            prerequisites_of_calc={self._cache.ticket()},
        )

    def _calc_sums(self, context, value):
        results: ContactResults = self._results.Eval(context)
        sums = np.zeros(CONTACT_SUMMARY_SIZE)
        limb_f = sums[:12].reshape(4, 3)  # views: the sums are written in place
        touch, wall, corners = sums[12:16], sums[20:24], sums[24:40]
        strike = None
        points_forces, forces = [], []
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            pair = info.point_pair()
            # contact_force() acts on body B; the robot's share is +f if it is B, -f if A.
            env_name = self._env.get(pair.id_A)
            if env_name is not None:
                robot_id, f = pair.id_B, info.contact_force()
            else:
                env_name = self._env.get(pair.id_B)
                if env_name is None:
                    continue
                robot_id, f = pair.id_A, -info.contact_force()
            points_forces.append(info.contact_point())
            forces.append(f)
            corner, k, group = self._robot_geometry.get(robot_id, _NONE)
            if corner >= 0:
                corners[corner] = 1.0
            if k >= 0:
                limb_f[k] += f
                touch[k] = 1.0
                if env_name == "wall":
                    wall[k] = 1.0
            elif group >= 0:
                strike = np.zeros((4, 3)) if strike is None else strike
                strike[group] += f
        if strike is not None:
            sums[16:20] = np.sqrt((strike * strike).sum(axis=1))
        if forces:
            # sum_i p_i x f_i is the axial vector of sum_i p_i f_i^T = P^T F: one product
            # per step (8 us for 6 contacts) instead of an np.cross per contact.
            n = len(forces)
            pf = np.array(points_forces + forces)
            S = pf[:n].T @ pf[n:]
            sums[40:43] = (S[1, 2] - S[2, 1], S[2, 0] - S[0, 2], S[0, 1] - S[1, 0])
            sums[43:46] = pf[n:].sum(axis=0)
        value.set_value(sums)
