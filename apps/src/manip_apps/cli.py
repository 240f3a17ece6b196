"""The ``manip`` command: the subcommands of :data:`COMMANDS` (``manip_apps.commands``), each
declaring its own options; each imports what it needs only when it runs."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from .commands import (
    app_cmd,
    arm_cmd,
    bringup_cmd,
    drive_cmd,
    dynamics_cmd,
    experiment_cmd,
    identify_cmd,
    library_cmd,
    model_cmd,
    preview_cmd,
    profile_cmd,
)

#: the modules of the subcommands, each with its ``add_parsers(sub)``
COMMANDS = (
    model_cmd,
    dynamics_cmd,
    drive_cmd,
    experiment_cmd,
    arm_cmd,
    bringup_cmd,
    library_cmd,
    app_cmd,
    identify_cmd,
    profile_cmd,
    preview_cmd,
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="manip",
        description="manip: model, simulate, teach and run the 3-DOF arm of Šuranský (2013).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in COMMANDS:  # in the order of `manip --help`
        module.add_parsers(sub)
    return parser


#: the commands that simulate or control an arm: the first of them on a machine derives and
#: compiles the dynamics kernels (about a minute), which would otherwise be a silent wait
DYNAMICS_COMMANDS = {
    "dynamics",
    "experiment",
    "emulator",
    "goto",
    "bringup",
    "play",
    "app",
    "identify",
    "tune",
    "preview",
}


def _say_if_first_run(command: str) -> None:
    from manip.model.dynamics.lagrange import can_write, kernel_path

    kernel = kernel_path("rrr_arm")  # an unwritable cache is said at once instead (one line)
    if command in DYNAMICS_COMMANDS and not kernel.is_file() and can_write(kernel.parent):
        print(
            "manip: first use on this machine: deriving and compiling the dynamics kernels "
            "(once, about a minute; kept in the cache folder)",
            file=sys.stderr,
            flush=True,
        )


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    from manip.arm.base import ArmLinkError, ArmRefused
    from manip.errors import ManipError
    from manip.model.params import ParameterError
    from manip.run.signals import Ended, end_children, end_on_signals

    end_on_signals()
    try:
        _say_if_first_run(args.command)
        return args.func(args)
    except ParameterError as exc:
        print(f"manip: invalid input file: {exc}", file=sys.stderr)
        return 2
    except (ArmLinkError, ArmRefused) as exc:  # a port that cannot be opened, an arm that said no
        print(f"manip: {exc}", file=sys.stderr)
        return 1
    except ManipError as exc:  # a bad argument, a plan beyond the limits, a file that is not a run log
        print(f"manip: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # `manip ... | head`: the reader left; not an error of ours
        sys.stderr.close()
        return 0
    except OSError as exc:  # a path that cannot be written or read: a folder, /proc, a full disk
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"manip: {where}{exc.strerror or exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("manip: interrupted", file=sys.stderr)
        end_children()
        return 130
    except Ended as exc:  # SIGTERM or SIGHUP while no run was under way
        print(f"manip: ended: {exc}", file=sys.stderr)
        end_children()
        return 128 + exc.signum
    except Exception as exc:  # a bug of ours: still one line, and the way to the traceback
        if os.environ.get("MANIP_DEBUG"):
            raise
        print(
            f"manip: internal error: {type(exc).__name__}: {exc} (MANIP_DEBUG=1 shows the traceback; please report it)",
            file=sys.stderr,
        )
        return 70


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
