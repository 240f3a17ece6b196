"""``manip emulator`` and ``manip goto``."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from manip.arm import open_arm
from manip.arm.protocol import Mode
from manip.errors import InputError


def run_emulator(args) -> int:
    """The emulator process: once its loop has ended (SIGTERM, SIGINT, --duration), it ends at
    once, skipping the interpreter's teardown (0.15 s idle, over 1 s on a loaded machine):
    it holds no file the OS does not close for it."""
    import os

    from manip.arm import emulator

    if args.firmware is not None:
        from manip.arm import firmware_device

        shaped = (args.mass, args.friction, args.cable_spring, args.watchdog_direct, args.watchdog_streaming)
        if args.port or shaped != (1.0, 1.0, 0.0, 0.1, 0.5):
            raise InputError(
                "--firmware runs the firmware as it is built: its arm, watchdogs and port come from the "
                "parameter file and QEMU (--port, --mass, --friction, --cable-spring, --watchdog-* are for the Python emulator)"
            )
        if args.robot != "manip3":
            raise InputError("the firmware is generated for manip3 (firmware/generated/manip_config.h)")
        code = firmware_device.main(args)
    else:
        if args.console or args.icount is not None:
            raise InputError("--console and --icount go with --firmware")
        code = emulator.main(args)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


#: [rad] farthest a joint may end from its target for goto to say "reached"
GOAL_TOLERANCE = 0.02


def run_goto(args) -> int:
    from manip.model.robot import Robot
    from manip.motion.trajectory import rest_to_rest
    from manip.run.runner import RunControl, Runner, RunOptions
    from manip.run.signals import stop_on_signals

    robot = Robot.load(args.robot)
    if len(args.q) != robot.nq:
        raise InputError(f"goto needs {robot.nq} joint angles ({', '.join(robot.joint_names)}), got {len(args.q)}")
    target = np.array(args.q, dtype=float)
    mode = Mode.DIRECT if args.mode == "direct" else Mode.STREAMING
    control = RunControl()
    with (
        stop_on_signals(control),
        open_arm(robot.params, args.port, realtime=not args.fast) as arm,
    ):  # a link error: manip.cli says it
        start = arm.read_state()
        distance = float(np.abs(target - start.q).max())
        duration = (
            args.duration
            if args.duration is not None
            else max(1.0, 1.875 * distance / (0.5 * robot.params.velocity_limits.min()))
        )
        plan = rest_to_rest([start.q, target], duration)
        log = Path(args.log) if args.log else None
        result = Runner(arm, robot, RunOptions(mode=mode, feedforward=args.controller, log_path=log)).run(
            plan, control=control
        )
        final = result.final_state
    names = robot.joint_names
    if not result.completed:
        print(f"manip goto: stopped: {result.cause}", file=sys.stderr)
        if result.log_path:
            print(f"log: {result.log_path}", file=sys.stderr)
        return 1
    if final is None:  # pragma: no cover - a completed run always reads the final state
        print("manip goto: the arm's final state could not be read", file=sys.stderr)
        return 1
    off = float(np.abs(final.q - target).max())
    if off > GOAL_TOLERANCE:  # the plan ended, the arm did not get there: not "reached"
        print(
            f"manip goto: the move ended {off * 1e3:.1f} mrad from the target (more than {GOAL_TOLERANCE * 1e3:.0f} mrad)",
            file=sys.stderr,
        )
        return 1
    print(f"reached in {duration:.2f} s on the {arm.description} ({mode.name.lower()} mode):")
    print(
        "  "
        + ", ".join(
            f"{n} = {v:+.4f} rad (error {e * 1e3:+.2f} mrad)" for n, v, e in zip(names, final.q, final.q - target)
        )
    )
    stats = result.period_stats()
    if stats:
        print(
            f"  host loop: median period {stats['median_ms']:.2f} ms, p99 {stats['p99_ms']:.2f} ms, {stats['overruns']} overruns"
        )
    if result.log_path:
        print(f"  log: {result.log_path}")
    return 0
