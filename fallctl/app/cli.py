"""The ``fallctl`` command line.

fallctl simulate [--robot NAME|PATH] [--scenario FILE] [--controller NAME] [--out DIR]
fallctl compare [--robot NAME|PATH ...] [--scenarios ...] [--controllers ...] [--out DIR] [--jobs N]
fallctl campaign SPEC.yaml [--out DIR] [--samples N] [--address ADDR] [--resume] [--jobs N]
fallctl model-info [--robot NAME|PATH] [--json]
fallctl build-model [PATH]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from fallctl.errors import FallctlError

DEFAULT_OUT = Path("out") / "wall_fall"


def _cmd_simulate(args) -> int:
    from fallctl.app.simulate import run_fall
    from fallctl.config import load_scenario
    from fallctl.diagrams.controllers import check_controller

    check_controller(args.controller)
    scenario = load_scenario(args.scenario, text=args.scenario_text, robot=args.robot)
    out = Path(args.out) if args.out else Path("out") / f"{scenario.name}_{args.controller}"
    result = run_fall(
        scenario,
        args.controller,
        duration=args.duration,
        out_dir=out,
        progress=not args.quiet,
        replay=not args.no_replay,
        model_path=args.model,
    )
    s = result.summary
    print(
        f"scenario {s['scenario']}, controller {s['controller']}: {s['sim_time_s']:.2f} s "
        f"simulated in {s['wall_time_s']:.1f} s"
    )
    fmt = lambda x, unit: "never" if x is None else f"{x:.3f} {unit}"  # noqa: E731
    print(
        f"  impact at {fmt(s['impact_time_s'], 's')}, at rest {fmt(s['time_to_rest_s'], 's')} "
        f"after impact, final CoM speed {s['final_com_speed_mps'] * 100:.2f} cm/s"
    )
    print(
        "  peak contact force [N]: "
        + ", ".join(f"{k} {v:.0f}" for k, v in s["peak_contact_force_N"].items())
    )
    print(
        f"  peak |tau_cmd| / tau_max: {s['peak_torque_ratio']:.2f} ({s['peak_torque_ratio_joint']})"
    )
    if s.get("peak_angular_momentum_Nms") is not None:
        print(
            f"  angular momentum about the CoM: peak {s['peak_angular_momentum_Nms']:.3f} "
            f"N m s after impact (t = {s['peak_angular_momentum_time_s']:.3f} s), "
            f"{s['peak_angular_momentum_after_50ms_Nms'] or 0.0:.3f} N m s from 50 ms after, "
            f"{s['final_angular_momentum_Nms']:.3f} N m s at rest (or at the end); "
            f"trunk turned {math.degrees(s['trunk_rotation_rad'] or 0.0):.1f} deg"
        )
    if s["nan_detected"]:
        print(f"  NaN detected at t = {s['nan_time_s']:.4f} s: the run stopped there")
    if s.get("error"):
        print(f"  simulation error: {s['error']}")
    print(f"  outputs in {out}/")
    return 1 if (s["nan_detected"] or s.get("error")) else 0


def _cmd_inspect(args) -> int:
    from fallctl.app.inspection import format_summary, inspect_fall
    from fallctl.config import load_scenario

    scenario = load_scenario(args.scenario, text=args.scenario_text, robot=args.robot)
    at = "impact" if args.at == "impact" else _time(args.at)
    dump = inspect_fall(scenario, at)
    print(format_summary(dump))
    if args.json:
        Path(args.json).write_text(json.dumps(dump, indent=1) + "\n")
        print(f"full dump in {args.json}")
    return 0


def _time(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise FallctlError(f"--at must be 'impact' or a time in seconds, got '{text}'") from None


def _cmd_compare(args) -> int:
    from fallctl.app.compare import DEFAULT_OUT as COMPARE_OUT
    from fallctl.app.compare import run_comparison
    from fallctl.app.variants import parse_variant_args
    from fallctl.config import Scenario

    out = Path(args.out) if args.out else COMPARE_OUT
    variants = parse_variant_args(args.variants, Scenario())
    rows = run_comparison(
        args.scenarios,
        args.controllers,
        out,
        duration_s=args.duration,
        jobs=args.jobs,
        address=args.address,
        replay=not args.no_replay,
        progress=not args.quiet,
        robot=args.robot,
        variants=variants,
    )
    bad = [r for r in rows if r.get("status") != "ok"]
    print(
        f"{len(rows)} runs, {len(rows) - len(bad)} ok"
        + (f", {len(bad)} failed or stopped early" if bad else "")
        + f"; metrics in {out / 'metrics.csv'}, report in {out / 'report.html'}"
    )
    return 1 if bad else 0


def _cmd_campaign(args) -> int:
    from fallctl.app.campaign import DEFAULT_OUT as CAMPAIGN_OUT
    from fallctl.app.campaign import run_campaign
    from fallctl.app.campaign_spec import load_campaign_spec

    spec = load_campaign_spec(args.spec, samples=args.samples)
    out = Path(args.out) if args.out else CAMPAIGN_OUT / spec.name
    done = run_campaign(
        spec,
        out,
        address=args.address,
        jobs=args.jobs,
        resume=args.resume,
        progress=not args.quiet,
        artifacts=args.artifacts,
    )
    print(
        f"campaign {spec.name}: {done['runs']} runs ({done['skipped']} already done, "
        f"{done['ran']} run in {done['wall_s']:.1f} s), {done['failed']} errors; peak RSS "
        f"driver {done['driver_max_rss_mb']:.0f} MB, workers {done['worker_max_rss_mb']:.0f} MB; "
        f"results in {out / 'results'}/, report in {out / 'report.html'}"
    )
    return 1 if done["failed"] else 0


def _cmd_model_info(args) -> int:
    from fallctl.plant.model_info import model_info

    info = model_info(args.model, robot=args.robot)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(
        f"{info['name']}: {info['n_joints']} actuated joints, total mass "
        f"{info['total_mass_kg']:.2f} kg, CoM height in half-sitting "
        f"{info['com_height_half_sitting_m']:.3f} m (zero pose "
        f"{info['com_height_zero_pose_m']:.3f} m)"
    )
    header = (
        f"{'joint':<27}{'limb':<11}{'axis':<5}{'lower':>8}{'upper':>8}{'vmax':>7}"
        f"{'tau_max':>9}{'rotor':>8}"
    )
    print(header)
    print("-" * len(header))
    for j in info["joints"]:
        print(
            f"{j['name']:<27}{j['limb']:<11}{j['axis']:<5}"
            f"{math.degrees(j['lower_rad']):>8.1f}{math.degrees(j['upper_rad']):>8.1f}"
            f"{j['velocity_rad_s']:>7.2f}{j['torque_Nm']:>9.2f}{j['rotor_inertia_kgm2']:>8.4f}"
        )
    print("(limits in deg, vmax in rad/s, tau_max in N m, rotor inertia in kg m^2, reflected)")
    return 0


def _cmd_build_model(args) -> int:
    from fallctl.model.hrp4_robot_file import write_robot_file
    from fallctl.model.urdf import DEFAULT_MODEL_PATH, write_model

    urdf = write_model(args.path or DEFAULT_MODEL_PATH)
    print(urdf)
    print(write_robot_file(urdf.with_name(urdf.stem + ".robot.yaml")))
    return 0


def _add_robot_option(p) -> None:
    p.add_argument(
        "--robot",
        metavar="NAME|PATH",
        help="robot name (models/<NAME>.robot.yaml: hrp4_class, g1) or robot file; "
        "default: the scenario's, else hrp4_class",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``fallctl``."""
    parser = argparse.ArgumentParser(prog="fallctl", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("simulate", help="simulate a fall and write its outputs")
    p.add_argument("--scenario", help="scenario YAML file (default: the paper's wall fall)")
    p.add_argument("--scenario-text", help="YAML overrides applied after --scenario")
    p.add_argument(
        "--controller",
        default="adaptive-mpc",
        help="controller name (default: adaptive-mpc, the paper's method)",
    )
    p.add_argument("--duration", type=float, help="simulated time [s] (default: scenario's)")
    p.add_argument("--out", help="output folder (default: out/<scenario>_<controller>)")
    p.add_argument("--model", help="URDF to load instead of the robot file's")
    p.add_argument("--no-replay", action="store_true", help="skip replay.html")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_robot_option(p)
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("inspect", help="dump the planner's quantities at the impact (or T)")
    p.add_argument("--scenario", help="scenario YAML file (default: the paper's wall fall)")
    p.add_argument("--scenario-text", help="YAML overrides applied after --scenario")
    p.add_argument("--at", default="impact", help="'impact' (default) or a time [s]")
    p.add_argument("--json", help="write the full dump to this JSON file")
    _add_robot_option(p)
    p.set_defaults(func=_cmd_inspect)

    p = sub.add_parser("compare", help="run scenarios x controllers, write metrics and a report")
    p.add_argument(
        "--scenarios",
        nargs="+",
        metavar="NAME_OR_FILE",
        help="scenario names (files of scenarios/) or YAML paths (default: all of scenarios/)",
    )
    p.add_argument(
        "--controllers", nargs="+", metavar="NAME", help="controller names (default: all)"
    )
    p.add_argument("--out", help="output folder (default: out/compare)")
    p.add_argument("--jobs", type=int, help="parallel runs (default: the cores)")
    p.add_argument("--address", help="HOST:PORT of a running Ray cluster (default: embedded)")
    p.add_argument("--duration", type=float, help="simulated time of each run [s]")
    p.add_argument("--no-replay", action="store_true", help="skip each run's replay.html")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument(
        "--variants",
        nargs="+",
        metavar="NAME=YAML",
        help="scenario overrides per column, e.g. paper='{}' "
        "L='{planner.angular_momentum: true}': every controller once per variant, "
        "column <controller>@<variant>",
    )
    p.add_argument(
        "--robot",
        nargs="+",
        metavar="NAME|PATH",
        help="robot names or robot files (default: each scenario's); several run side by "
        "side, every scenario once per robot as <scenario>@<robot>",
    )
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser("campaign", help="every controller on sampled falls, on Ray, resumable")
    p.add_argument("spec", help="campaign spec YAML (base scenario, controllers, vary)")
    p.add_argument("--out", help="output folder (default: out/campaign/<name>)")
    p.add_argument("--samples", type=int, help="number of samples (overrides the spec's)")
    p.add_argument("--address", help="HOST:PORT of a running Ray cluster (default: embedded)")
    p.add_argument("--resume", action="store_true", help="skip the pairs already in --out")
    p.add_argument("--jobs", type=int, help="runs in flight (default: the cluster's CPUs)")
    p.add_argument("--artifacts", type=int, default=0, help="plots and replay for the N worst runs")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_campaign)

    p = sub.add_parser("model-info", help="print the robot model's facts")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--model", help="URDF to load instead of the robot file's")
    _add_robot_option(p)
    p.set_defaults(func=_cmd_model_info)

    p = sub.add_parser(
        "build-model", help="regenerate the HRP-4-class URDF and robot file from its table"
    )
    p.add_argument("path", nargs="?", help="output path (default: models/hrp4_class.urdf)")
    p.set_defaults(func=_cmd_build_model)
    return parser


def main(argv=None) -> int:
    """Entry point of the ``fallctl`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except FallctlError as exc:
        print(f"fallctl: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
