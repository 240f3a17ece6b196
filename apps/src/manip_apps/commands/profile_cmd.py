"""``manip profile``: the arm profile every command uses (:mod:`manip.arm.profile`)."""

from __future__ import annotations

from .options import robot_arg


def run_profile_show(args) -> int:
    from manip.arm.profile import choose, describe_choice
    from manip.model.robot import Robot

    robot = Robot.load(args.robot)
    profile = choose(robot, args.profile)
    print(describe_choice(profile, robot, args.profile))
    if profile is None:
        return 0
    if profile.device:
        print("  measured on: " + ", ".join(f"{k} {v}" for k, v in profile.device.items()))
    print("against the parameter file:")
    print("\n".join(profile.diff(robot.params)))
    return 0


def add_parsers(sub) -> None:
    """Its subcommands and their options."""
    p = sub.add_parser("profile", help="the arm profile (identified model, gains) every command uses")
    what = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    show = what.add_parser("show", help="the profile the commands take, and what it changes against the parameter file")
    robot_arg(show)
    show.add_argument("--profile", metavar="PATH", help="another profile than the robot's own")
    show.set_defaults(func=run_profile_show)
