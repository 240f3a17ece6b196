"""``manip preview``."""

from __future__ import annotations

from pathlib import Path

from .options import number, profile_arg, robot_arg, use_profile


def run_preview(args) -> int:
    from manip.model.robot import Robot
    from manip.movements.library import Library
    from manip.movements.playback import resolve_movement

    from .. import preview as viz

    robot = Robot.load(args.robot)
    movement = (
        resolve_movement(args.movement, Library(robot.params, Path(args.library) if args.library else None))
        if args.movement
        else None
    )
    follow = None
    if args.port:  # a live arm: the profile it is held with, named first, as every command does
        from manip.arm import open_arm
        from manip.arm.profile import arm_settings

        params, settings = arm_settings(use_profile(robot, args.profile), robot.params)
        follow = open_arm(params, args.port, **settings)
        follow.connect()
    elif args.profile is not None:
        from manip.errors import InputError

        raise InputError("--profile goes with --port: a plan's preview shows the parameter file's arm")
    try:
        viz.run(
            robot,
            movement,
            follow,
            args.workspace,
            not args.no_browser,
            args.speed,
            args.once,
            out=lambda s: print(s, flush=True),
            collisions=args.collisions,
        )
    finally:
        if follow is not None:
            follow.close()
    return 0


def add_parsers(sub) -> None:
    """Its subcommands and their options."""
    p = sub.add_parser("preview", help="the arm, a movement's plan, or a live arm in a browser (meshcat)")
    robot_arg(p)
    p.add_argument("movement", nargs="?", help="a movement name or file to preview (plays its plan in a loop)")
    p.add_argument("--port", help="follow the serial arm on this port instead")
    profile_arg(p)
    p.add_argument("--no-browser", action="store_true", help="only print the address")
    p.add_argument("--workspace", action="store_true", help="also draw the reachable workspace boundary")
    p.add_argument(
        "--collisions", action="store_true", help="show the links' collision capsules instead of their visuals"
    )
    p.add_argument(
        "--speed", type=number(0.05, 100.0), default=1.0, help="animation time scaling (0.05-100; display only)"
    )
    p.add_argument("--library", help="library folder")
    p.add_argument("--once", action="store_true", help="play once and exit (scripts, tests)")
    p.set_defaults(func=run_preview)
