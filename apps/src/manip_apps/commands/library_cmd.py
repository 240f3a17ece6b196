"""``manip play`` and ``manip library ...``."""

from __future__ import annotations

import sys
from pathlib import Path

from manip.model.robot import Robot
from manip.movements.library import Library, MovementError, dump


def _library(args) -> Library:
    return Library(Robot.load(args.robot).params, Path(args.library) if args.library else None)


def run_play(args) -> int:
    from manip.movements.playback import play

    robot = Robot.load(args.robot)
    names = robot.joint_names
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
            args.controller,
            args.library,
            args.robot,
            realtime=not args.fast,
            on_cycle=bar,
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
    try:
        return _library_action(args)
    except MovementError as exc:  # a name taken, a demo, a file that is not a movement
        print(f"manip library {args.library_command}: {exc}", file=sys.stderr)
        return 2


def _library_action(args) -> int:
    lib = _library(args)
    action = args.library_command
    if action == "list":
        movements, problems = lib.scan()
        print(f"library: {lib.folder}")
        for name, m in sorted(movements.items()):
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
