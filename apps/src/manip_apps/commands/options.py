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
