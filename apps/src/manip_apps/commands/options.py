"""What the subcommands' arguments share: checked number types, ``--robot``, ``--workers``.

Each ``*_cmd`` module declares its own subcommands and options (``add_parsers``) beside
their bodies, and imports what a body needs only when it runs, so ``manip --help`` loads
no numerical library.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence

from manip.errors import InputError


def number(low: float, high: float, integer: bool = False, above: bool = False):
    """An argparse type: a finite number within [low, high], or (low, high] if ``above``
    (NaN and inf never pass)."""

    def parse(text: str):
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {'an integer' if integer else 'a number'}") from None
        if not (math.isfinite(value) and (low < value if above else low <= value) and value <= high):
            raise argparse.ArgumentTypeError(f"{text} is outside {'(' if above else '['}{low:g}, {high:g}]")
        return value

    return parse


ANGLE = number(-100.0, 100.0)  # [rad]
SPEED = number(0.05, 5.0)  # time scaling of a movement (runner.SPEED_RANGE)
SCALE = number(0.1, 10.0)  # a plant mismatch factor
DURATION = number(0.0, 3600.0, above=True)  # [s] (trajectory.MAX_DURATION)


def workers_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--workers",
        type=number(1, 256, integer=True),
        default=1,
        help="simulations in parallel processes (1; the numbers do not depend on it)",
    )
    parser.add_argument(
        "--engine",
        choices=["processes", "dask"],
        default="processes",
        help="processes on this machine, or a Dask cluster (pip install 'manip[cluster]'; DASK_SCHEDULER_ADDRESS "
        "for an existing one, else a local cluster of --workers)",
    )


def robot_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--robot",
        default="manip3",
        help="robot name in robot_description/ or path of a parameter file (default: manip3)",
    )


def parse_floats(values: Sequence[str], what: str) -> list[float]:
    try:
        numbers = [float(v) for v in values]
    except ValueError:
        raise InputError(f"{what} must be numbers, got {' '.join(values)}") from None
    if not all(math.isfinite(v) for v in numbers):
        raise InputError(f"{what} must be finite numbers, got {' '.join(values)}")
    return numbers


def mismatch_args(
    parser: argparse.ArgumentParser, what: str = "the simulated arm's plant", inertia: bool = True, wiring: bool = False
) -> None:
    """``--mass``, ``--inertia``, ``--friction``, ``--cable-spring``: how the simulated arm
    differs from its parameter file (:class:`manip.sim.Mismatch`); with ``wiring``, its
    wiring faults too (``--reverse-motor``, ``--reverse-encoder``, ``--encoder-scale``)."""
    parser.add_argument("--mass", type=SCALE, default=1.0, help=f"{what}: link masses x this (0.1-10; default 1)")
    if inertia:
        parser.add_argument("--inertia", type=SCALE, default=1.0, help=f"{what}: inertias x this (0.1-10; default 1)")
    parser.add_argument(
        "--friction", type=number(0.0, 10.0), default=1.0, help=f"{what}: friction x this (0-10; default 1)"
    )
    parser.add_argument(
        "--cable-spring",
        type=number(0.0, 100.0),
        default=0.0,
        help=f"{what}: a cable's spring on the column [N m/rad] (0-100; default 0)",
    )
    if wiring:
        parser.add_argument(
            "--reverse-motor", action="append", metavar="JOINT", help=f"{what}: this joint's motor leads swapped"
        )
        parser.add_argument(
            "--reverse-encoder", action="append", metavar="JOINT", help=f"{what}: this joint's encoder reversed"
        )
        parser.add_argument(
            "--encoder-scale",
            action="append",
            metavar="JOINT=K",
            help=f"{what}: this joint's encoder counts K x the file's counts per radian (4: edges counted as lines)",
        )


def mismatch_of(args, port: str | None = None, joint_names: Sequence[str] = ("column", "shoulder", "elbow")):
    """The :class:`manip.sim.Mismatch` the options ask for; None when they ask for none.
    With a ``port`` any is refused: a real arm is what it is."""
    from manip.sim import Mismatch

    def joint(name: str, option: str) -> int:
        if name not in joint_names:
            raise InputError(f"{option} {name}: no such joint; joints: {', '.join(joint_names)}")
        return list(joint_names).index(name)

    scales = [1.0] * len(joint_names)
    for name in getattr(args, "reverse_encoder", None) or ():
        scales[joint(name, "--reverse-encoder")] *= -1.0
    for item in getattr(args, "encoder_scale", None) or ():
        name, _, value = item.partition("=")
        try:
            factor = float(value)
        except ValueError:
            raise InputError(f"--encoder-scale {item}: expected JOINT=K, K a number") from None
        if not (math.isfinite(factor) and factor != 0):
            raise InputError(f"--encoder-scale {item}: K must be a finite number, not zero")
        scales[joint(name, "--encoder-scale")] *= factor
    motors = tuple(sorted({joint(name, "--reverse-motor") for name in getattr(args, "reverse_motor", None) or ()}))
    mismatch = Mismatch(
        mass=args.mass,
        inertia=getattr(args, "inertia", 1.0),
        friction=args.friction,
        cable_spring=args.cable_spring,
        reversed_motors=motors,
        encoder_scale=tuple(scales) if any(k != 1.0 for k in scales) else (),
    )
    if mismatch == Mismatch():
        return None
    if port:
        raise InputError(
            "--mass, --inertia, --friction, --cable-spring and the wiring faults shape the simulated arm; "
            "a real arm on --port is what it is"
        )
    return mismatch


def feedforward_arg(parser: argparse.ArgumentParser, default: str) -> None:
    """``--feedforward none|static|dynamic`` (``args.feedforward``), the one vocabulary of every
    command; ``--controller`` is its older name and also takes play's first words, pid and ff."""
    from manip.control.feedforwards import CONTROLLERS, FEEDFORWARDS

    parser.add_argument(
        "--feedforward",
        "--controller",
        dest="feedforward",
        choices=[*FEEDFORWARDS, *CONTROLLERS],
        default=default,
        metavar="{" + ",".join(FEEDFORWARDS) + "}",
        help=f"beside the PID: none, static (gravity) or dynamic (inverse dynamics + friction; default {default})",
    )


def profile_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--profile",
        metavar="PATH|none",
        help="the arm profile (identified model, gains) to use: default the robot's own in the config folder "
        "(manip profile show), 'none' for the parameter file alone",
    )


def use_profile(robot, option: str | None, out=None):
    """The profile a command uses (:func:`manip.arm.profile.choose`), named on its first line."""
    import sys

    from manip.arm.profile import choose, describe_choice

    profile = choose(robot, option)
    print(describe_choice(profile, robot, option), file=out or sys.stdout)
    return profile


def write_profile_arg(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument(
        "--write-profile",
        nargs="?",
        const="",
        metavar="PATH",
        help=f"put {what} into the arm profile (default: the robot's own in the config folder), written "
        "atomically, with what it changes against the parameter file",
    )
