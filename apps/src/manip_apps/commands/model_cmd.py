"""``manip info``, ``urdf``, ``firmware config``, ``fk``, ``ik`` and ``world``: the model and its
generated files."""

from __future__ import annotations

import json
import sys

from .options import parse_floats, robot_arg


def run_info(args) -> int:
    from manip.model.params import ArmGeometry, load_params

    p = load_params(args.robot)
    print(f"{p.name} ({p.kind}): {p.description}")
    print(f"  parameter file: {p.source_file}")
    g = p.geometry
    if isinstance(g, ArmGeometry):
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


#: the robot whose generated files the checkout's firmware/generated/ holds
CHECKOUT_FIRMWARE_ROBOT = "manip3"


def run_firmware_config(args) -> int:
    from pathlib import Path

    from manip.arm import firmware_codegen, firmware_device
    from manip.errors import InputError
    from manip.model.params import load_params

    params = load_params(args.robot)
    folder = Path(args.out) if args.out else firmware_device.FIRMWARE_DIR / "generated"
    if not args.out and not args.check and params.name != CHECKOUT_FIRMWARE_ROBOT:
        raise InputError(
            f"firmware/generated/ of this checkout is {CHECKOUT_FIRMWARE_ROBOT}'s firmware (the tests and builds use it): "
            f"write {params.name}'s elsewhere with --out DIR"
        )
    if args.check:
        stale = firmware_codegen.out_of_sync(params, folder)
        for name in firmware_codegen.generated(params):
            print(f"{'STALE ' if name in stale else 'ok    '} {folder / name}")
        return 1 if stale else 0
    for path in firmware_codegen.write(params, folder):
        print(f"wrote  {path}")
    return 0


def run_urdf(args) -> int:
    from manip.model.params import DESCRIPTION_DIR, load_params
    from manip.model.urdf import urdf_in_sync, urdf_path, write_urdf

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
            from manip.model.urdf import generate_urdf

            sys.stdout.write(generate_urdf(params))
        else:
            print(f"wrote  {write_urdf(params)}")
    if stale:
        print("run `manip urdf` to regenerate", file=sys.stderr)
        return 1
    return 0


def run_fk(args) -> int:
    from manip.model.robot import Robot

    robot = Robot.load(args.robot)
    q = parse_floats(args.q, "joint angles")
    p = robot.fk(q)
    if args.json:
        print(json.dumps({"q": q, "tool_point": p.tolist()}, allow_nan=False))
    else:
        print(f"tool point [m]: x = {p[0]:.6f}, y = {p[1]:.6f}, z = {p[2]:.6f}")
    return 0


def run_ik(args) -> int:
    from manip.model.robot import Robot

    robot = Robot.load(args.robot)
    p = parse_floats(args.point, "the point")
    near = parse_floats(args.near, "--near") if args.near else None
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
                },
                allow_nan=False,
            )
        )
    elif sol.success:
        print("q [rad]: " + ", ".join(f"{n} = {v:+.6f}" for n, v in zip(robot.joint_names, sol.q)))
        for s, ok in zip(sol.solutions, sol.within_limits):
            print(f"  solution {s.round(6).tolist()}{'' if ok else '  (outside the joint limits)'}")
    else:
        print(f"no solution: {sol.reason}", file=sys.stderr)
    return 0 if sol.success else 1


def run_world(args) -> int:
    from manip.model.collision import CollisionModel, describe_object, gap_words
    from manip.model.keepouts import keep_outs
    from manip.model.robot import Robot

    robot = Robot.load(args.robot)
    model = CollisionModel.of(robot)
    world = model.world
    print(f"{robot.name}'s world: {world.source or 'none (no world file: nothing but the arm itself)'}")
    print(f"  margin {world.margin * 1000:g} mm; ready pose {list(world.ready) if world.ready else 'none'} rad")
    for obj in world.objects:
        print(f"  {describe_object(obj)}" + (f" (touching {', '.join(obj.touching)})" if obj.touching else ""))
    print(
        f"  {len(model.bodies)} bodies, {len(model.pairs)} pairs checked; a sample at least every {model.step * 1000:.2f} ms"
    )
    print(f"  the device keeps out: {', '.join(k.name for k in keep_outs(robot.params, world)) or 'nothing'}")
    if args.pose:
        import numpy as np

        q = np.array(parse_floats(args.pose, "--pose"))
        hit = model.first_hit(q[None])
        nearest = model.closest(q)
        if nearest is not None:
            pair, distance = nearest
            print(f"  at q = {q.tolist()}: nearest {gap_words(pair, distance)}")
        if hit is not None:
            print(f"  {hit.describe()}", file=sys.stderr)
            return 1
    return 0


def add_parsers(sub) -> None:
    p = sub.add_parser("info", help="summary of a robot's parameters")
    robot_arg(p)
    p.add_argument("--sources", action="store_true", help="also list the provenance of every value")
    p.set_defaults(func=run_info)

    p = sub.add_parser("urdf", help="generate the URDFs from the parameter files (or --check they are in sync)")
    p.add_argument(
        "robots", nargs="*", help="robot names or parameter files (default: every file in robot_description/)"
    )
    p.add_argument("--check", action="store_true", help="exit 1 if a committed URDF differs from its YAML")
    p.add_argument("--stdout", action="store_true", help="print the URDF instead of writing it")
    p.set_defaults(func=run_urdf)

    p = sub.add_parser("firmware", help="the C firmware's generated files (firmware/generated/)")
    actions = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    config = actions.add_parser(
        "config", help="write manip_config.h and plant_model.c from the parameter file (or --check they are in sync)"
    )
    robot_arg(config)
    config.add_argument("--check", action="store_true", help="exit 1 if the committed files differ")
    config.add_argument("--out", help="folder to write them to (default: firmware/generated of this checkout)")
    config.set_defaults(func=run_firmware_config)

    p = sub.add_parser("fk", help="tool point of a joint pose")
    robot_arg(p)
    p.add_argument("q", nargs=3, metavar="Q", help="joint angles q1 q2 q3 [rad]")
    p.add_argument("--json", action="store_true", help="the tool point [m] and its pose as JSON")
    p.set_defaults(func=run_fk)

    p = sub.add_parser("ik", help="joint angles reaching a tool point")
    robot_arg(p)
    p.add_argument("point", nargs=3, metavar="X", help="tool point x y z [m]")
    p.add_argument("--near", nargs=3, metavar="Q", help="prefer the solution closest to this pose [rad]")
    p.add_argument("--elbow", choices=["up", "down"], help="elbow branch (default: either)")
    p.add_argument(
        "--method",
        choices=["analytic", "placo"],
        default="analytic",
        help="analytic (eq. 5.14-5.17, all solutions) or placo (numeric)",
    )
    p.add_argument("--json", action="store_true", help="the solutions [rad] and which are within the limits, as JSON")
    p.set_defaults(func=run_ik)

    p = sub.add_parser("world", help="the arm's world: its file, objects, margin and what the device keeps out")
    robot_arg(p)
    p.add_argument(
        "--pose", nargs=3, metavar="Q", help="also the nearest bodies at this pose [rad] (exit 1: too close)"
    )
    p.set_defaults(func=run_world)
