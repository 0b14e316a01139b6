"""When and why a fall's commanded torque passes its limit: one line per over-limit run.

For each run of a campaign spec (or the samples given) whose peak commanded torque
(before saturation) exceeds ``--above`` x tau_max, re-simulate it and print, at the peak:
the joint, the phase, the sample's offset in its servo interval (0 = the command's first
1 ms sample), the joint's velocity change from the tick's state to the peak against the
band, the PD law's split (K e, -B qdot, tau_ff), and the limbs whose touch changed within
the interval (a hand or foot landing). ``--summary`` adds a table of every over-limit
interval of those runs by phase and by cause.

    python benchmarks/torque_peaks.py campaigns/wall_mc.yaml --samples 40 [--above 1.0]
    python benchmarks/torque_peaks.py campaigns/wall_mc.yaml --only s0012,s0040

The tick's state is the logged sample before the interval: the plant logs x_{k+1} at t_k,
so the sample logged with a command's first instant is one plant step past the state the
command was computed from (``fallctl.app.metrics.command_start_torque_ratio``).
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np
import yaml
from scipy.linalg import lapack

from fallctl.app.campaign import plan_runs
from fallctl.app.campaign_spec import load_campaign_spec
from fallctl.app.simulate import run_fall
from fallctl.app.variants import apply_variant
from fallctl.diagrams.wall_fall import MakeFallDiagram
from fallctl.maths.controller import PHASES
from fallctl.maths.planner import nearest_surfaces
from fallctl.maths.wbqp.impact_band import closing_speed
from fallctl.model.spec import LIMB_NAMES
from fallctl.plant.dynamics import PlantDynamics

CONTROLLER = "adaptive-mpc"
LOOKAHEADS = (0.005, 0.010)  # [s]: the impact_band look-aheads printed at each peak


def interval_starts(command: np.ndarray) -> np.ndarray:
    """Index of each sample's command start (the first sample logged with that command)."""
    changed = np.concatenate([[True], np.any(np.diff(command, axis=0), axis=1)])
    return np.maximum.accumulate(np.where(changed, np.arange(len(command)), 0))


def phase_at(logs, t: np.ndarray) -> np.ndarray:
    """The controller phase in force at each time ``t`` [s] (logged at the control period)."""
    t_phase, phase = logs["phase"]
    i = np.clip(np.searchsorted(t_phase, t + 1e-9, side="right") - 1, 0, len(t_phase) - 1)
    return phase[i, 0].astype(int)


def peaks(logs, robot, n_q: int):
    """Per-sample ratio, its intervals' starts and the joint velocities (table order)."""
    t, x = logs["state"]
    tau = logs["tau_commanded"][1]
    ratio = np.abs(tau) / np.asarray(robot.tau_max, float)
    v = x[:, n_q + np.asarray(robot.v_index)]
    q = x[:, np.asarray(robot.q_index)]
    return t, ratio, interval_starts(logs["servo_command"][1]), q, v


def approaching_rows(points, J_points, v, surface, lookahead: float):
    """(n^T J_i, v_n,i) of the corners with v_n < 0 and d + v_n lookahead <= 0."""
    p = np.asarray(points, float).reshape(-1, 3)
    J_n = np.einsum("i,kij->kj", surface.n, np.asarray(J_points, float).reshape(len(p), 3, -1))
    v_n = J_n @ v
    hit = (v_n < 0.0) & (surface.signed_distance(p) + v_n * lookahead <= 0.0)
    return J_n[hit], v_n[hit]


def impact_impulses(A, v_N, tol: float = 1e-12) -> np.ndarray:
    """P >= 0, A P + v_N >= 0, P^T (A P + v_N) = 0 (frictionless inelastic LCP), active sets."""
    active = v_N < 0.0
    P = np.zeros(len(v_N))
    for _ in range(2 * len(v_N) + 1):
        P[:] = 0.0
        if active.any():
            sub = np.ix_(active, active)
            P[active] = np.linalg.lstsq(A[sub], -v_N[active], rcond=1e-10)[0]
        if (P < -tol).any():
            active[np.argmin(P)] = False
            continue
        closing = ~active & (A @ P + v_N < -tol)
        if not closing.any():
            break
        active[np.argmin(np.where(closing, A @ P + v_N, np.inf))] = True
    return np.maximum(P, 0.0)


def predicted_jump(dynamics, surfaces, x_tick, n_q: int, lookahead: float) -> np.ndarray:
    """The joints' rigid-impact jump H^-1 J_N^T P at the tick state [rad/s].

    The frictionless inelastic impact on the corners closing within ``lookahead``; the
    rival of ``impact_band``'s approach-speed band, printed to compare with the jump seen.
    """
    snap = dynamics.snapshot(x_tick[:n_q], x_tick[n_q:])
    nearest = nearest_surfaces(snap, surfaces)
    rows = [
        approaching_rows(snap.p_corners[c], snap.J_corners[c], snap.v, nearest[c], lookahead)
        for c in LIMB_NAMES
    ]
    J_N = np.vstack([r[0] for r in rows])
    v_N = np.concatenate([r[1] for r in rows])
    if not len(v_N):
        return np.zeros(len(dynamics.robot.v_index))
    H_inv_Jt = lapack.dpotrs(lapack.dpotrf(snap.H, lower=1)[0], J_N.T.copy(), lower=1)[0]
    dv = H_inv_Jt @ impact_impulses(J_N @ H_inv_Jt, v_N)
    return dv[np.asarray(dynamics.robot.v_index)]


def limb_closing_speed(dynamics, surfaces, x_tick, n_q: int, joint: str, h: float) -> float:
    """``impact_band.closing_speed`` [m/s] of the limb of ``joint`` at the tick state."""
    snap = dynamics.snapshot(x_tick[:n_q], x_tick[n_q:])
    limbs = [c for c in LIMB_NAMES if joint in dynamics.robot.spec.limb(c).joints]
    if not limbs:
        return 0.0
    c = limbs[0]
    surface = nearest_surfaces(snap, surfaces)[c]
    return closing_speed(snap.p_corners[c], snap.J_corners[c], snap.v, surface, h)


def describe(i: int, j: int, logs, robot, n_q: int, band: float, scene=None) -> dict:
    """What happened at sample ``i``, joint ``j``: phase, offset, dv, the law's terms, touches."""
    t, ratio, starts, q, v = peaks(logs, robot, n_q)
    n = len(robot.joint_names)
    c = logs["servo_command"][1][i]
    K, B, tau_ff = c[2 * n + j], c[3 * n + j], c[4 * n + j]
    k0 = starts[i]
    tick = max(k0 - 1, 0)
    touch = logs["limb_touch"][1]
    changed = [
        LIMB_NAMES[limb]
        for limb in range(4)
        if np.any(touch[tick : i + 1, limb] != touch[tick, limb])
    ]
    dv = v[i, j] - v[tick, j]
    x = logs["state"][1]
    predicted = [
        predicted_jump(scene[0], scene[1], x[tick], n_q, t_a)[j] if scene else np.nan
        for t_a in LOOKAHEADS
    ]
    speed = limb_closing_speed(scene[0], scene[1], x[tick], n_q, robot.joint_names[j], 0.005)
    return {
        "speed": speed,
        "predicted": predicted,
        "t": t[i],
        "joint": robot.joint_names[j],
        "ratio": ratio[i, j],
        "phase": PHASES[phase_at(logs, t[i : i + 1])[0]],
        "offset_ms": int(i - k0),
        "dv": dv,
        "over_band": abs(dv) > band,
        "Ke": K * (c[j] - q[i, j]),
        "Bv": B * (c[n + j] - v[i, j]),
        "ff": tau_ff,
        "K": K,
        "B": B,
        "tau_max": robot.tau_max[j],
        "touch": ",".join(changed) or "-",
    }


def cause(d: dict) -> str:
    """The over-limit's kind: a limb landing, a jump beyond the band, or the tick itself."""
    if d["offset_ms"] == 0 and not d["over_band"]:
        return "at tick"
    if d["touch"] != "-":
        return "touch in interval"
    return "jump > band" if d["over_band"] else "within band"


def over_limit_intervals(logs, robot, n_q: int, above: float, band: float, scene) -> list[dict]:
    """The worst sample of every (interval, joint) with a ratio above ``above``."""
    _, ratio, starts, _, _ = peaks(logs, robot, n_q)
    out = []
    for k0 in np.unique(starts):
        span = np.flatnonzero(starts == k0)
        worst = ratio[span].max(axis=0)
        for j in np.flatnonzero(worst > above):
            i = span[np.argmax(ratio[span, j])]
            out.append(describe(i, j, logs, robot, n_q, band, scene))
    return out


def _line(sample: str, d: dict) -> str:
    return (
        f"{sample} {d['ratio']:.3f} {d['joint']:<12} {d['phase']:<6} t={d['t']:.3f} "
        f"+{d['offset_ms']}ms dv={d['dv']:+6.2f} K e={d['Ke']:+7.1f} -B v={d['Bv']:+7.1f} "
        f"ff={d['ff']:+6.1f} K={d['K']:7.1f} B={d['B']:6.2f} tau_max={d['tau_max']:.0f} "
        f"touch={d['touch']} [{cause(d)}] v_n={d['speed']:.2f} rigid "
        + " ".join(f"{x:+.2f}" for x in d["predicted"])
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("spec")
    p.add_argument("--samples", type=int, default=None)
    p.add_argument("--only", default="", help="comma-separated sample ids")
    p.add_argument("--above", type=float, default=1.0)
    p.add_argument("--band", type=float, default=3.0, help="the band to compare dv to [rad/s]")
    p.add_argument("--set", default="", help="dotted overrides, YAML: '{wbqp.x: 1}'")
    p.add_argument("--summary", action="store_true")
    args = p.parse_args()
    spec = load_campaign_spec(args.spec, samples=args.samples)
    _, runs, _ = plan_runs(spec)
    only = set(filter(None, args.only.split(",")))
    runs = [r for r in runs if r.controller == CONTROLLER and (not only or r.sample in only)]
    table = Counter()
    for run in runs:
        scenario = run.scenario
        if args.set:
            scenario = apply_variant(scenario, yaml.safe_load(args.set), "--set")
        result = run_fall(scenario, CONTROLLER, duration=run.duration_s, replay=False, plots=False)
        fall = MakeFallDiagram(scenario, CONTROLLER)
        plant, robot = fall.scene.plant, fall.scene.robot
        n_q = plant.num_positions()
        scene = (PlantDynamics(plant, robot), fall.scene.surfaces)
        intervals = over_limit_intervals(result.logs, robot, n_q, args.above, args.band, scene)
        if not intervals:
            print(f"{run.sample} within {args.above}", flush=True)
            continue
        print(_line(run.sample, max(intervals, key=lambda d: d["ratio"])), flush=True)
        table.update((d["phase"], cause(d)) for d in intervals)
    if args.summary:
        for (phase, why), count in sorted(table.items()):
            print(f"{phase:<6} {why:<18} {count}")


if __name__ == "__main__":
    main()
