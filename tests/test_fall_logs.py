"""The 1 ms signals derived from the logs after the run, and the one BLAS thread."""

import ctypes

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from fallctl.config import load_scenario
from fallctl.diagrams.threads import limit_blas_threads, loaded_openblas_libraries
from fallctl.diagrams.wall_fall import MakeFallDiagram


def test_derived_logs_are_what_the_systems_output():
    """At a plant step between ticks and at a tick (where the logger still sees the previous
    command), the derived samples are bit for bit the servo's, the plant's and the push's."""
    fall = MakeFallDiagram(load_scenario(), "adaptive-qp")
    context = fall.create_context()
    simulator = Simulator(fall.diagram, context)
    servo = fall.diagram.GetSubsystemByName("servo")
    contact = fall.diagram.GetSubsystemByName("contact_monitor")
    plant = fall.scene.plant
    for t in (0.046, 0.047, 0.05):
        simulator.AdvanceTo(t)
        logs = fall.logs(context)
        sc = servo.GetMyContextFromRoot(context)
        for name in ("tau_commanded", "tau_applied"):
            port = servo.GetOutputPort(f"robot.{name}").Eval(sc)
            np.testing.assert_array_equal(logs[name][1][-1], port)
        pc = plant.GetMyContextFromRoot(context)
        s = plant.CalcCenterOfMassPositionInWorld(pc)
        np.testing.assert_array_equal(logs["com_position"][1][-1], s)
        np.testing.assert_array_equal(
            logs["angular_momentum"][1][-1],
            plant.CalcSpatialMomentumInWorldAboutPoint(pc, s).rotational(),
        )
        cc = contact.GetMyContextFromRoot(context)
        for name in ("limb_forces", "limb_touch", "wall_touch", "strike_forces", "contact_wrench"):
            port = contact.GetOutputPort(f"contact.{name}").Eval(cc)
            np.testing.assert_array_equal(logs[name][1][-1], port)
        np.testing.assert_array_equal(logs["push_force"][1][-1], fall.push.force_at(t))
        assert logs["tau_commanded"][0][-1] == pytest.approx(t)
    # The command changed across the ticks: the check above is not of a constant.
    commands = logs["servo_command"][1]
    assert len(np.unique(commands[:, -len(fall.scene.robot.joint_names) :], axis=0)) > 5


def test_blas_limited_to_one_thread():
    changed = limit_blas_threads(1)
    assert changed == loaded_openblas_libraries() and changed
    for path in changed:
        lib = ctypes.CDLL(path)
        getter = next(
            getattr(lib, n)
            for n in ("scipy_openblas_get_num_threads64_", "scipy_openblas_get_num_threads")
            if hasattr(lib, n)
        )
        assert getter() == 1
