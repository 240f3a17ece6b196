"""``manip play`` and ``manip library ...``."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

from .options import SPEED, feedforward_arg, mismatch_args, mismatch_of, profile_arg, robot_arg, use_profile

if TYPE_CHECKING:
    from manip.movements.library import Library


def _library(args) -> Library:
    from manip.model.robot import Robot
    from manip.movements.library import Library

    return Library(Robot.load(args.robot).params, Path(args.library) if args.library else None)


def run_play(args) -> int:
    from manip.model.robot import Robot
    from manip.movements.library import MovementError
    from manip.movements.playback import play

    robot = Robot.load(args.robot)
    names = robot.joint_names
    mismatch = mismatch_of(args, args.port)
    profile = use_profile(robot, args.profile)
    progress = {"last": -1.0}

    def bar(state, reference):
        if not sys.stdout.isatty() or state.time - progress["last"] < 0.1:
            return
        progress["last"] = state.time
        sys.stdout.write(f"\r  t = {state.time:7.2f} s  q = [{', '.join(f'{v:+.3f}' for v in state.q)}] rad ")
        sys.stdout.flush()

    try:
        results = play(
            args.movement,
            args.script,
            args.port,
            args.speed,
            args.feedforward,
            args.library,
            args.robot,
            realtime=not args.fast,
            on_cycle=bar,
            profile=profile,
            mismatch=mismatch,
        )
    except MovementError as exc:
        print(f"manip play: {exc}", file=sys.stderr)
        return 2
    if sys.stdout.isatty():
        print()
    for outcome in results:
        print(outcome.summary(names))
    return 0 if results and all(r.result.completed for r in results) else 1


def run_library(args) -> int:
    from manip.movements.library import MovementError

    try:
        return _library_action(args)
    except MovementError as exc:  # a name taken, a demo, a file that is not a movement
        print(f"manip library {args.library_command}: {exc}", file=sys.stderr)
        return 2


def _library_action(args) -> int:
    from manip.movements.library import Problem, dump

    lib = _library(args)
    action = args.library_command
    if action == "list":
        from manip.analysis.sweep import Progress
        from manip.model.robot import Robot
        from manip.movements.library import playable_problem

        # reading and checking are linear in the files, ~0.3 MB/s: each counted on the terminal
        reading = Progress("library: reading", len(lib.files()))
        movements, problems = lib.scan(on_file=lambda _: reading.step())
        robot = Robot(lib.params)
        checking = Progress("library: checking", len(movements))
        checked = {}
        for name, m in sorted(movements.items()):
            checked[name] = playable_problem(m, robot)
            checking.step()
        print(f"library: {lib.folder}")
        for name, m in sorted(movements.items()):
            unplayable = checked[name]
            if unplayable is not None:
                problems.append(Problem(m.source, f"{name}: cannot be played: {unplayable}"))
            kind = (
                f"{len(m.waypoints)} waypoints"
                if m.waypoints
                else f"recorded path, {len(m.path.q) if m.path else 0} samples"
            )
            print(f"  {name:<24} {m.duration:6.1f} s  {kind:<24} {m.taught}{' (shipped)' if m.is_demo else ''}")
        for p in problems:
            print(f"  ! {p.message}", file=sys.stderr)
        return 0
    if action == "show":
        sys.stdout.write(dump(lib.load(args.name)))
        return 0
    if action == "rename":
        print(f"renamed to {lib.rename(args.name, args.new)}")
    elif action == "duplicate":
        print(f"duplicated to {lib.duplicate(args.name, args.new)}")
    elif action == "erase":
        if not args.yes:
            if not sys.stdin.isatty():
                print("manip library erase: add --yes to confirm (no terminal to ask on)", file=sys.stderr)
                return 2
            if input(f"erase {args.name!r} for good? [y/N] ").strip().lower() not in ("y", "yes"):
                print("kept")
                return 0
        lib.erase(args.name, confirm=True)
        print(f"erased {args.name}")
    elif action == "export":
        print(f"exported to {lib.export(args.name, Path(args.target))}")
    elif action == "import":
        existing = "replace" if args.replace else "keep_both" if args.keep_both else "refuse"
        print(f"imported as {lib.import_file(Path(args.file), args.name, existing)}")
    return 0


def add_parsers(sub) -> None:
    """Its subcommands and their options."""
    p = sub.add_parser("play", help="play a movement or a playback script, headless")
    robot_arg(p)
    p.add_argument("movement", nargs="?", help="movement name in the library, or a movement file")
    p.add_argument("--script", help="a playback script (YAML: movements, waits, repeats)")
    p.add_argument("--port", help="serial port of the arm (default: the simulated arm)")
    p.add_argument("--speed", type=SPEED, default=1.0, help="time scaling (0.5: half speed; 0.05-5)")
    feedforward_arg(p, "dynamic")
    p.add_argument("--library", help="library folder (default: the user's data folder)")
    p.add_argument("--fast", action="store_true", help="simulated arm: as fast as possible, not in real time")
    mismatch_args(p)
    profile_arg(p)
    p.set_defaults(func=run_play)

    lib = sub.add_parser(
        "library",
        help="the movement library: list, show, rename, duplicate, erase, export, import",
        description="The movements the app teaches and executes: the shipped demos (never changed) and the "
        "user's own, one YAML file each in the library folder.",
    )
    lsub = lib.add_subparsers(dest="library_command", metavar="ACTION", required=True)
    library_actions = {
        "list": ("every movement: duration, waypoints or samples, how it was taught", ()),
        "show": ("print a movement's file", (("name", "the movement's name"),)),
        "rename": ("rename a movement of the user's", (("name", "its name now"), ("new", "its new name"))),
        "duplicate": (
            "copy a movement (a demo too) under a new name",
            (("name", "the movement"), ("new", "the copy's name")),
        ),
        "erase": ("delete a movement of the user's (asks first)", (("name", "the movement"),)),
        "export": ("write a movement to a file or folder", (("name", "the movement"), ("target", "a file or folder"))),
        "import": ("copy a movement file into the library", (("file", "the movement file (YAML)"),)),
    }
    for name, (summary, arguments) in library_actions.items():
        q = lsub.add_parser(name, help=summary, description=summary[0].upper() + summary[1:] + ".")
        robot_arg(q)
        q.add_argument("--library", help="library folder (default: the user's data folder)")
        for arg, text in arguments:
            q.add_argument(arg, help=text)
        if name == "erase":
            q.add_argument("--yes", action="store_true", help="do not ask for confirmation")
        if name == "import":
            q.add_argument("--name", help="store under this name (default: the file's)")
            taken = q.add_mutually_exclusive_group()
            taken.add_argument(
                "--replace",
                action="store_true",
                help="if the name is taken, replace the user's movement (never a demo)",
            )
            taken.add_argument(
                "--keep-both", action="store_true", help="if the name is taken, store it as NAME_2, NAME_3..."
            )
        q.set_defaults(func=run_library)
