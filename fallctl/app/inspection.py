"""``fallctl inspect``: every intermediate quantity of the planner at one state of a fall.

The scenario is simulated (adaptive-mpc diagram) up to the instant the impact is predicted
(``at="impact"``) or to a time T, and the planning chain runs once at that state: per limb
the force map (eq. 7-9) and the polytope (eq. 10-13), the force distribution (eq. 14-30),
the limb MPCs (eq. 31-36) and the recombined CoM trajectory (eq. 37); and the state's
centroidal angular momentum L with its matrix A_L (L = A_L v, which the paper leaves out).
"""

from __future__ import annotations

import numpy as np

from fallctl.config import Scenario
from fallctl.diagrams.stepping import plant_snapshot, simulate_fall
from fallctl.diagrams.wall_fall import MakeFallDiagram
from fallctl.errors import ScenarioError
from fallctl.maths.contact_point import contact_limb_terms, nominal_contact_point
from fallctl.maths.planner import PlanStep, ReducedModelPlanner, nearest_surfaces
from fallctl.model.spec import LIMB_NAMES


def state_at(scenario: Scenario, at: str | float = "impact", step: float = 0.001):
    """Simulate ``scenario`` (adaptive-mpc) to ``at`` and return (fall, snapshot)."""
    if at != "impact" and not (isinstance(at, float) and at >= 0):
        raise ScenarioError(f"--at must be 'impact' or a time >= 0 [s], got {at!r}")
    fall = MakeFallDiagram(scenario, "adaptive-mpc")
    until_impact = at == "impact"
    end = scenario.duration_s if until_impact else float(at)
    run = simulate_fall(fall, end, step, until_impact=until_impact)
    if until_impact and not run.impact_found:
        raise ScenarioError(
            f"scenario '{scenario.name}': no impact predicted within {scenario.duration_s} s"
        )
    return fall, plant_snapshot(fall, run.context)


def inspect_fall(scenario: Scenario, at: str | float = "impact", limbs=LIMB_NAMES) -> dict:
    """The planner's quantities at ``at`` as a JSON-ready dict (see the module docstring)."""
    fall, snap = state_at(scenario, at)
    robot = fall.scene.robot
    planner = ReducedModelPlanner(robot, scenario.planner_config())
    surfaces = nearest_surfaces(snap, fall.scene.surfaces, limbs)
    step = planner.plan(snap, limbs, surfaces, scenario.contact.pyramid_mu)
    return _dump(step, snap, robot, surfaces, scenario.contact)


def _dump(step: PlanStep, snap, robot, surfaces, contact) -> dict:
    """The dict of :func:`inspect_fall`.

    Each limb's ``mu`` is eq. 12's coefficient as the polytope used it
    (``contact.pyramid_mu``), beside the plant's Coulomb ``coulomb_mu``.
    """

    def arr(x):
        return np.asarray(x).tolist()

    out = {
        "t_s": snap.t,
        "q": arr(snap.q),
        "v": arr(snap.v),
        "M": arr(snap.H),
        "mass_kg": snap.mass,
        "com_m": arr(snap.com),
        "com_velocity_mps": arr(snap.com_velocity),
        "angular_momentum_Nms": arr(snap.L),
        "A_L": arr(snap.A_L),
        "success": step.success,
        "reason": step.reason,
        "timings_s": step.timings,
        "limbs": {},
    }
    for c in step.limbs:
        idx = robot.limb_joints[c]
        point = step.contact_points.get(c) or nominal_contact_point(snap, c, surfaces[c])
        H_c, J_c, Jd_c, c_c = contact_limb_terms(snap, robot, c, point)
        entry = {
            "contact_point": point.kind,
            "contact_corners": list(point.corners),
            "contact_point_m": arr(point.p),
            "corner_gaps_m": arr(point.gaps_m),
            "joints": [robot.joint_names[i] for i in idx],
            "tau_min_Nm": arr(-robot.tau_max[idx]),
            "tau_max_Nm": arr(robot.tau_max[idx]),
            "H_c": arr(H_c),
            "J_c": arr(J_c),
            "Jdot_v_c": arr(Jd_c),
            "c_c": arr(c_c),
            "mu": contact.pyramid_mu,
            "coulomb_mu": contact.mu,
            "friction_pyramid": contact.friction_pyramid,
            "surface": surfaces[c].name,
            "E_c": arr(surfaces[c].E),
        }
        if c in step.limb_errors:
            entry["error"] = step.limb_errors[c]
        if c in step.force_maps:
            f = step.force_maps[c]
            entry.update(
                {
                    "Lambda_c": arr(f.Lambda_c),
                    "C_c": arr(f.C_c),
                    "d_c_N": arr(f.d_c),
                    "J_c_condition": f.J_c_condition,
                }
            )
        if c in step.polytopes:
            p = step.polytopes[c]
            entry.update(
                {
                    "G_c": arr(p.G_c),
                    "h_c_N": arr(p.h_c),
                    "vertices_N": arr(p.vertices),
                    "G_act": arr(p.G_act),
                    "h_act_N": arr(p.h_act),
                    "zonotope_method": p.method,
                    "vertex_method": p.vertex_method,
                    "origin_in_zonotope": p.origin_in_zonotope,
                    "origin_margin_N": p.origin_margin_N,
                }
            )
        out["limbs"][c] = entry
    d = step.distribution
    if d is not None:
        out["fdqp"] = {
            "k_per_s": d.k,
            "k_lp_per_s": d.k_lp,
            "status": d.status,
            "solver": d.solver,
            "degenerate": d.degenerate_reason,
            "moments": d.moments,
            "moment_residual_g_Nm": arr(d.moment_residual_g),
            "moment_residual_a_Nm": arr(d.moment_residual_a),
            "g_c_mps2": {c: arr(d.g_c[c]) for c in d.limbs},
            "sdot0_c_mps": {c: arr(d.sdot0_c[c]) for c in d.limbs},
            "alpha_g": {c: arr(d.alpha_g[c]) for c in d.limbs},
            "alpha_a": {c: arr(d.alpha_a[c]) for c in d.limbs},
        }
    if step.limb_results:
        out["lmpc"] = {
            c: {
                "U_N": arr(r.U),
                "X": arr(r.X),
                "success": r.success,
                "status": r.status,
                "max_violation_N": r.max_violation,
            }
            for c, r in step.limb_results.items()
        }
    if step.trajectory is not None:
        tr = step.trajectory
        out["trajectory"] = {
            "t_s": arr(tr.times),
            "s_m": arr(tr.s),
            "sdot_mps": arr(tr.sdot),
            "sddot_mps2": arr(tr.sddot),
        }
        if tr.L is not None:
            out["trajectory"]["L_Nms"] = arr(tr.L)
            out["trajectory"]["Ldot_Nm"] = arr(tr.Ldot)
    return out


def format_summary(dump: dict) -> str:
    """Human-readable lines of an :func:`inspect_fall` dump."""
    f3 = lambda v: "(" + ", ".join(f"{x:8.3f}" for x in v) + ")"  # noqa: E731
    f0 = lambda v: "(" + ", ".join(f"{x:7.0f}" for x in v) + ")"  # noqa: E731
    lines = [
        f"state at t = {dump['t_s']:.3f} s: CoM {f3(dump['com_m'])} m, "
        f"velocity {f3(dump['com_velocity_mps'])} m/s, mass {dump['mass_kg']:.2f} kg",
        f"  angular momentum about the CoM L {f3(dump['angular_momentum_Nms'])} kg m^2/s "
        f"(|L| {np.linalg.norm(dump['angular_momentum_Nms']):.3f}), world",
    ]
    for c, e in dump["limbs"].items():
        if "error" in e:
            lines.append(f"  {c}: {e['error']}")
            continue
        V = np.asarray(e["vertices_N"])
        n_c = np.asarray(e["E_c"])[:, 2]
        normal = V @ n_c
        corners = ",".join(str(k) for k in e["contact_corners"])
        lines.append(
            f"  {c} ({e['surface']}) at the {e['contact_point']} [{corners}], "
            f"corner gaps {f0(1e3 * np.asarray(e['corner_gaps_m']))} mm"
        )
        lines.append(
            f"    cond(J_c) {e['J_c_condition']:6.1f}, d_c {f0(e['d_c_N'])} N,"
            f" {len(e['h_c_N'])} rows, {len(V)} vertices, normal force {normal.min():.0f}.."
            f"{normal.max():.0f} N, origin {'inside' if e['origin_in_zonotope'] else 'OUTSIDE'}"
            f" ({e['origin_margin_N']:.0f} N), {e['zonotope_method']}/{e['vertex_method']}"
        )
    if "fdqp" in dump:
        d = dump["fdqp"]
        lines.append(
            f"  FDQP: k = {d['k_per_s']:.2f} 1/s (LP max {d['k_lp_per_s']:.2f}), "
            f"{d['solver']} {d['status']} {d['degenerate']}"
        )
        if d.get("moments", "off") != "off":
            lines.append(
                f"    moments about the CoM ({d['moments']}): gravity residual "
                f"{f3(d['moment_residual_g_Nm'])} N m, braking residual "
                f"{f3(d['moment_residual_a_Nm'])} N m"
            )
        for c in d["g_c_mps2"]:
            lines.append(
                f"    {c}: g_c {f3(d['g_c_mps2'][c])} m/s^2, sdot0_c {f3(d['sdot0_c_mps'][c])} m/s"
            )
    if "lmpc" in dump:
        for c, r in dump["lmpc"].items():
            X = np.asarray(r["X"])
            lines.append(
                f"  LMPC {c}: u0 {f0(r['U_N'][0])} N, |sdot_c| at the horizon "
                f"{np.linalg.norm(X[-1, 3:]):.3f} m/s, {r['status']}"
            )
    if "trajectory" in dump:
        tr = dump["trajectory"]
        lines.append(
            f"  recombined CoM: sdot {f3(tr['sdot_mps'][0])} -> "
            f"{f3(tr['sdot_mps'][-1])} m/s over {tr['t_s'][-1] - tr['t_s'][0]:.3f} s"
        )
        if "L_Nms" in tr:
            lines.append(
                f"  plan's angular momentum about the CoM (Euler, not enforced by eq. 37): L "
                f"{f3(tr['L_Nms'][0])} -> {f3(tr['L_Nms'][-1])} kg m^2/s, peak |L| "
                f"{np.linalg.norm(tr['L_Nms'], axis=1).max():.3f}"
            )
    times = ", ".join(f"{k} {v * 1e3:.2f} ms" for k, v in dump["timings_s"].items())
    lines.append(f"  planning step: {times}; success {dump['success']} {dump['reason']}")
    return "\n".join(lines)


__all__ = ["inspect_fall", "format_summary", "state_at"]
