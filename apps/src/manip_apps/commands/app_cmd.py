"""``manip app``: the Textual teach / execute app."""

from __future__ import annotations

import os


def run_app(args) -> int:
    from manip.arm.base import ArmLinkError

    from ..tui.app import build

    if args.port and not os.path.exists(args.port):  # said here, before the screen takes the terminal
        raise ArmLinkError(f"cannot open {args.port}: no such port")
    build(args.port, args.robot, args.library).run()
    return 0
