"""``manip preview``."""

from __future__ import annotations

from pathlib import Path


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
    if args.port:
        from manip.arm.serial_arm import SerialArm

        follow = SerialArm(args.port, robot.params)
        follow.connect()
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
        )
    finally:
        if follow is not None:
            follow.close()
    return 0
