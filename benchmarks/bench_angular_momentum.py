"""What the centroidal angular momentum costs: in the snapshot, the contact monitor, the logs.

Run: ``python benchmarks/bench_angular_momentum.py [--repeats 300]``

At the state where the paper's fall (adaptive-mpc) predicts its impact, times, each as a
median and p99 of ``--repeats`` calls: the whole :class:`PlantDynamics` snapshot and its
A_L rows alone (``centroidal_angular_rows``, two 3 x nv products); Drake's
``CalcSpatialMomentumInWorldAboutPoint`` (the other way to get L, without A_L); the
contact monitor's step (``ContactMonitor._calc_sums``) after impact, with the contact
wrench's vectorised cross product alone for comparison; and the post-run L and torso
orientation per logged sample. Ratios come from the same run; timings on a machine
shared with other work are noisy.
"""

import argparse
import time

import numpy as np
from pydrake.common.value import AbstractValue

from fallctl.config import load_scenario
from fallctl.diagrams.stepping import simulate_fall
from fallctl.diagrams.wall_fall import MakeFallDiagram
from fallctl.plant.dynamics import PlantDynamics, centroidal_angular_rows
from fallctl.systems.monitors import CONTACT_SUMMARY_SIZE


def _time(fn, repeats: int) -> np.ndarray:
    out = np.empty(repeats)
    for i in range(repeats):
        t0 = time.perf_counter()
        fn()
        out[i] = time.perf_counter() - t0
    return out * 1e6


def _line(name: str, us: np.ndarray) -> str:
    return f"{name:<46} median {np.median(us):8.1f} us, p99 {np.percentile(us, 99):8.1f} us"


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=300)
    args = parser.parse_args()
    fall = MakeFallDiagram(load_scenario(), "adaptive-mpc")
    run = simulate_fall(fall, 1.0, 0.005, until_impact=True)
    plant = fall.scene.plant
    pc = plant.GetMyContextFromRoot(run.context)
    x = plant.GetPositionsAndVelocities(pc)
    n_q = plant.num_positions()
    dynamics = PlantDynamics(plant, fall.scene.robot)
    snap = dynamics.snapshot(x[:n_q], x[n_q:])
    p_base = dynamics._base.EvalPoseInWorld(dynamics.context).translation()
    w_rows = dynamics._base_w
    snapshot_us = _time(lambda: dynamics.snapshot(x[:n_q], x[n_q:]), args.repeats)
    rows_us = _time(
        lambda: centroidal_angular_rows(snap.H[w_rows], snap.J_com, snap.mass, p_base, snap.com),
        args.repeats,
    )
    drake_us = _time(
        lambda: plant.CalcSpatialMomentumInWorldAboutPoint(dynamics.context, snap.com),
        args.repeats,
    )
    print(_line("PlantDynamics.snapshot (with A_L, L)", snapshot_us))
    print(_line("  centroidal_angular_rows alone", rows_us))
    print(_line("  CalcSpatialMomentumInWorldAboutPoint", drake_us))
    print(f"  A_L share of the snapshot: {np.median(rows_us) / np.median(snapshot_us):.3f}")

    # After the impact: both hands and both feet in contact.
    run.simulator.AdvanceTo(run.context.get_time() + 0.05)
    monitor = fall.diagram.GetSubsystemByName("contact_monitor")
    mc = monitor.GetMyContextFromRoot(run.context)
    value = AbstractValue.Make(np.zeros(CONTACT_SUMMARY_SIZE))
    results = monitor._results.Eval(mc)
    n = results.num_point_pair_contacts()
    p = np.array([results.point_pair_contact_info(i).contact_point() for i in range(n)])
    f = np.array([results.point_pair_contact_info(i).contact_force() for i in range(n)])
    step_us = _time(lambda: monitor._calc_sums(mc, value), args.repeats)

    points, forces = list(p), list(f)

    def wrench():  # the monitor's wrench lines, on the same contacts
        pf = np.array(points + forces)
        S = pf[:n].T @ pf[n:]
        return (S[1, 2] - S[2, 1], S[2, 0] - S[0, 2], S[0, 1] - S[1, 0]), pf[n:].sum(axis=0)

    wrench_us = _time(wrench, args.repeats)
    print(_line(f"ContactMonitor step ({n} contacts)", step_us))
    print(_line("  contact wrench (array, P^T F, sums) alone", wrench_us))
    print(f"  wrench share of the monitor step: {np.median(wrench_us) / np.median(step_us):.3f}")

    torso = plant.GetBodyByName(fall.scene.robot.spec.torso_body)
    context = plant.CreateDefaultContext()

    def sample():
        plant.SetPositionsAndVelocities(context, x)
        s = plant.CalcCenterOfMassPositionInWorld(context)
        plant.CalcSpatialMomentumInWorldAboutPoint(context, s)
        torso.EvalPoseInWorld(context).rotation().ToQuaternion()

    print(_line("post-run L + torso orientation per sample", _time(sample, args.repeats)))


if __name__ == "__main__":
    main()
