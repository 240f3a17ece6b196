"""``manip app``: the Textual teach / execute app."""

from __future__ import annotations


def run_app(args) -> int:
    from ..tui.app import build

    build(args.port, args.robot, args.library).run()
    return 0
