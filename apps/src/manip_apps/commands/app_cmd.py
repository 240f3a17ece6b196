"""``manip app``: the Textual teach / execute app."""

from __future__ import annotations

import os

from .options import robot_arg


def run_app(args) -> int:
    from manip.arm.base import ArmLinkError

    from ..tui.app import build

    if args.port and not os.path.exists(args.port):  # said here, before the screen takes the terminal
        raise ArmLinkError(f"cannot open {args.port}: no such port")
    build(args.port, args.robot, args.library).run()
    return 0


def add_parsers(sub) -> None:
    """Its subcommands and their options."""
    p = sub.add_parser("app", help="the teach / execute app (Textual) on the simulated arm or --port")
    robot_arg(p)
    p.add_argument("--port", help="serial port of the arm (default: the simulated arm)")
    p.add_argument("--library", help="library folder (default: the user's data folder)")
    p.set_defaults(func=run_app)
