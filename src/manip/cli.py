"""The ``manip`` command. Each subcommand imports what it needs only when it runs."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Sequence


def _robot_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--robot", default="manip3", help="robot name in robot_description/ or path of a parameter file (default: manip3)"
    )


def _cmd_info(args) -> int:
    from .params import load_params

    p = load_params(args.robot)
    print(f"{p.name} ({p.kind}): {p.description}")
    print(f"  parameter file: {p.source_file}")
    if p.kind == "rrr_arm":
        g = p.geometry
        print(f"  L1 = {g.L1} m, L2 = {g.L2} m, L3 = {g.L3} m   (reach {g.L2 + g.L3} m from the shoulder)")
    print(f"  {'joint':<10} {'limits [rad]':<16} {'v max':>6} {'a max':>6}  {'drive':<14} {'PID (P, I, D)'}")
    for j in p.joints:
        pid = f"{j.pid.kp:g}, {j.pid.ki:g}, {j.pid.kd:g}"
        print(
            f"  {j.name:<10} [{j.lower:+.2f}, {j.upper:+.2f}]  {j.velocity_limit:6.2f} {j.acceleration_limit:6.2f}  "
            f"{j.drive.name:<14} {pid}"
        )
    print(f"  {'link':<10} {'mass [kg]':<20} {'COG [m]'}")
    for link in p.links:
        mass = f"{link.mass:.4f}" + (" (estimated)" if link.mass_estimated else "")
        print(f"  {link.name:<10} {mass:<20} {list(link.com)}")
    print(f"  friction sets: {', '.join(p.friction_sets)} (plant: {p.plant_friction})")
    print(f"  control: {p.control.rate:g} Hz, supply ±{p.control.supply_voltage:g} V")
    if args.sources:
        print("  provenance:")
        for key, source in p.provenance.items():
            print(f"    {key}: {source}")
    return 0


def _cmd_urdf(args) -> int:
    from .params import DESCRIPTION_DIR, load_params
    from .urdf import urdf_in_sync, urdf_path, write_urdf

    names = args.robots or sorted(p.stem for p in DESCRIPTION_DIR.glob("*.yaml"))
    stale = []
    for name in names:
        params = load_params(name)
        if args.check:
            if urdf_in_sync(params):
                print(f"ok     {urdf_path(params)}")
            else:
                stale.append(str(urdf_path(params)))
                print(f"STALE  {urdf_path(params)}: differs from what {params.source_file} generates")
        elif args.stdout:
            from .urdf import generate_urdf

            sys.stdout.write(generate_urdf(params))
        else:
            print(f"wrote  {write_urdf(params)}")
    if stale:
        print("run `manip urdf` to regenerate", file=sys.stderr)
        return 1
    return 0


def _parse_floats(values: Sequence[str], what: str) -> list[float]:
    try:
        return [float(v) for v in values]
    except ValueError:
        raise SystemExit(f"manip: {what} must be numbers, got {' '.join(values)}") from None


def _cmd_fk(args) -> int:
    from .model import Robot

    robot = Robot.load(args.robot)
    q = _parse_floats(args.q, "joint angles")
    p = robot.fk(q)
    if args.json:
        print(json.dumps({"q": q, "tool_point": p.tolist()}))
    else:
        print(f"tool point [m]: x = {p[0]:.6f}, y = {p[1]:.6f}, z = {p[2]:.6f}")
    return 0


def _cmd_ik(args) -> int:
    from .model import Robot

    robot = Robot.load(args.robot)
    p = _parse_floats(args.point, "the point")
    near = _parse_floats(args.near, "--near") if args.near else None
    sol = robot.ik(p, q_near=near, elbow=args.elbow, method=args.method)
    if args.json:
        print(
            json.dumps(
                {
                    "success": bool(sol.success),
                    "reason": sol.reason,
                    "q": None if not sol.success else sol.q.tolist(),
                    "solutions": sol.solutions.tolist(),
                    "within_limits": sol.within_limits.tolist(),
                }
            )
        )
    elif sol.success:
        print("q [rad]: " + ", ".join(f"{n} = {v:+.6f}" for n, v in zip(robot.joint_names, sol.q)))
        for s, ok in zip(sol.solutions, sol.within_limits):
            print(f"  solution {s.round(6).tolist()}{'' if ok else '  (outside the joint limits)'}")
    else:
        print(f"no solution: {sol.reason}", file=sys.stderr)
    return 0 if sol.success else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="manip",
        description="manip: model, simulate, teach and run the 3-DOF arm of Šuranský (2013).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("info", help="summary of a robot's parameters")
    _robot_arg(p)
    p.add_argument("--sources", action="store_true", help="also list the provenance of every value")
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser("urdf", help="generate the URDFs from the parameter files (or --check they are in sync)")
    p.add_argument("robots", nargs="*", help="robot names or parameter files (default: every file in robot_description/)")
    p.add_argument("--check", action="store_true", help="exit 1 if a committed URDF differs from its YAML")
    p.add_argument("--stdout", action="store_true", help="print the URDF instead of writing it")
    p.set_defaults(func=_cmd_urdf)

    p = sub.add_parser("fk", help="tool point of a joint pose")
    _robot_arg(p)
    p.add_argument("q", nargs=3, metavar="Q", help="joint angles q1 q2 q3 [rad]")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_cmd_fk)

    p = sub.add_parser("ik", help="joint angles reaching a tool point")
    _robot_arg(p)
    p.add_argument("point", nargs=3, metavar="X", help="tool point x y z [m]")
    p.add_argument("--near", nargs=3, metavar="Q", help="prefer the solution closest to this pose [rad]")
    p.add_argument("--elbow", choices=["up", "down"], help="elbow branch (default: either)")
    p.add_argument("--method", choices=["analytic", "placo"], default="analytic")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_cmd_ik)

    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    from .params import ParameterError

    try:
        return args.func(args)
    except ParameterError as exc:
        print(f"manip: invalid parameter file: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
