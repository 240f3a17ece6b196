"""``manip app``: the Textual teach / execute app."""

from __future__ import annotations

import os

from .options import mismatch_args, mismatch_of, profile_arg, robot_arg


def run_app(args) -> int:
    from manip.arm.base import ArmLinkError

    from ..tui.app import build

    if args.port and not os.path.exists(args.port):  # said here, before the screen takes the terminal
        raise ArmLinkError(f"cannot open {args.port}: no such port")
    mismatch = mismatch_of(args, args.port)
    build(  # a bad parameter file or profile is said here, before the screen takes the terminal
        args.port, args.robot, args.library, profile=args.profile, mismatch=mismatch
    ).run()
    return 0


def add_parsers(sub) -> None:
    """Its subcommands and their options."""
    p = sub.add_parser("app", help="the teach / execute app (Textual) on the simulated arm or --port")
    robot_arg(p)
    p.add_argument("--port", help="serial port of the arm (default: the simulated arm)")
    p.add_argument("--library", help="library folder (default: the user's data folder)")
    mismatch_args(p)
    profile_arg(p)
    p.set_defaults(func=run_app)
