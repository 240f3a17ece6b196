"""``manip bringup``: from a new arm to a trusted one (:mod:`manip.bringup`)."""

from __future__ import annotations

import sys
from pathlib import Path

from .options import mismatch_args, mismatch_of, number, robot_arg


def run_bringup(args) -> int:
    from manip.arm.base import Arm
    from manip.arm.profile import default_path
    from manip.bringup import STEPS
    from manip.bringup.sequence import Bringup
    from manip.model.robot import Robot

    robot = Robot.load(args.robot)
    mismatch = mismatch_of(args, args.port, robot.joint_names)
    steps = tuple(args.step) if args.step else STEPS
    profile_path = default_path(robot.name) if args.profile_out is None else Path(args.profile_out)
    state_path = profile_path.with_name(f"{robot.name}.bringup.json")

    def ask(question: str) -> bool:
        if args.yes:
            print(f"  {question} yes (--yes)")
            return True
        if not sys.stdin.isatty():
            print(f"  {question} no: not a terminal to ask on (--yes goes on without asking)")
            return False
        return input(f"  {question} [y/N] ").strip().lower() in ("y", "yes")

    from manip.arm import Port, Simulated, open_arm

    # measured against the file's model (hold_model None); a new simulated arm powers up with
    # its drives off, as a real one does: nothing holds it before its wiring is known
    place = Port(args.port) if args.port else Simulated(realtime=not args.fast, mismatch=mismatch, held=False)
    arm: Arm = open_arm(robot.params, place, hold_model=None, gains=None)
    if args.port:
        where = f"the arm on {args.port}"
    else:
        from manip.sim import Mismatch

        where = f"the simulated arm ({(mismatch or Mismatch()).describe()})"
    print(f"manip bringup of {robot.name} on {where}: {', '.join(steps)}; what it finds goes to {state_path}")
    with arm:
        done = Bringup(arm, robot, ask, print, state_path, profile_path, args.excitation).run(steps)
    print("\nbring-up " + ("done" if done else "not done"))
    return 0 if done else 1


def add_parsers(sub) -> None:
    """Its subcommands and their options."""
    from manip.bringup import EXCITATION_S, STEPS

    p = sub.add_parser(
        "bringup",
        help="bring up a new arm: link, wiring, gravity, identification, validation, the arm profile",
        description="A guided sequence for a connected arm (docs/bringup.md). Each step says what it will do and "
        "how far the arm may move, and waits for a yes; a step can be run again alone (--step).",
    )
    robot_arg(p)
    p.add_argument("--port", help="serial port of the arm (default: the simulated arm)")
    p.add_argument("--yes", action="store_true", help="do not ask before a step moves the arm")
    p.add_argument(
        "--step", action="append", choices=STEPS, help="run this step alone (repeatable; in the order given)"
    )
    p.add_argument(
        "--profile-out", metavar="PATH", help="where the profile goes (default: the robot's own in the config folder)"
    )
    p.add_argument(
        "--excitation",
        type=number(5.0, 600.0),
        default=EXCITATION_S,
        help=f"[s] of the excitation ({EXCITATION_S:g}; 5-600)",
    )
    p.add_argument("--fast", action="store_true", help="simulated arm: as fast as possible, not in real time")
    mismatch_args(p, "the simulated arm", wiring=True)
    p.set_defaults(func=run_bringup)
