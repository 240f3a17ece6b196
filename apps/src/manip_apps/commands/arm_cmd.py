"""``manip emulator``, ``manip goto`` and ``manip reset``."""

from __future__ import annotations

import sys
from pathlib import Path

from manip.constants import BAUD_RATE, WATCHDOG_DIRECT_S, WATCHDOG_RANGE, WATCHDOG_STREAMING_S
from manip.errors import InputError

from .options import (
    ANGLE,
    DURATION,
    feedforward_arg,
    mismatch_args,
    mismatch_of,
    number,
    profile_arg,
    robot_arg,
    use_profile,
)


def run_emulator(args) -> int:
    """The emulator process: once its loop has ended (SIGTERM, SIGINT, --duration), it ends at
    once, skipping the interpreter's teardown (0.15 s idle, over 1 s on a loaded machine):
    it holds no file the OS does not close for it."""
    import os

    from manip.arm import emulator
    from manip.robots import kind_of

    if args.robot and kind_of(args.robot).family == "plant":
        from manip.arm import simulated_plant

        if args.firmware is not None or args.console or args.icount is not None:
            raise InputError(
                "a plant's emulator runs the firmware's core in-process: --firmware, --console and --icount are the arm's"
            )
        code = simulated_plant.serve(
            args.robot,
            port=args.port,
            baudrate=args.baudrate,
            lockstep=args.lockstep,
            watchdog=args.watchdog_direct,
            duration=args.duration,
            mass=args.mass,
            friction=args.friction,
        )
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    if args.lockstep:
        raise InputError("--lockstep is for the lab's plants (--robot rotary_pendulum, ...)")
    if args.firmware is not None:
        from manip.arm import firmware_device

        mismatch = mismatch_of(args)
        shaped = (args.watchdog_direct, args.watchdog_streaming) != (WATCHDOG_DIRECT_S, WATCHDOG_STREAMING_S)
        if args.port or shaped:
            raise InputError(
                "--firmware runs the firmware as it is built: its watchdogs and port come from the "
                "parameter file and QEMU (--port and --watchdog-* are for the Python emulator)"
            )
        if mismatch is not None and args.firmware != "host":
            raise InputError(
                "a mismatched arm (--mass, --inertia, --friction, --cable-spring) runs in the firmware's host build: "
                "--firmware host"
            )
        console = Path(args.console) if args.console else None
        code = firmware_device.serve(args.firmware, args.duration, console, args.icount, mismatch, args.robot)
    else:
        if args.console or args.icount is not None:
            raise InputError("--console and --icount go with --firmware")
        from manip.sim.plant import Mismatch

        options = emulator.EmulatorOptions(
            robot=args.robot or emulator.EmulatorOptions.robot,
            mismatch=mismatch_of(args) or Mismatch(),
            port=args.port,
            baudrate=args.baudrate,
            watchdog_direct=args.watchdog_direct,
            watchdog_streaming=args.watchdog_streaming,
            duration=args.duration,
        )
        code = emulator.serve(options)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


#: [rad] farthest a joint may end from its target for goto to say "reached"
GOAL_TOLERANCE = 0.02


def run_goto(args) -> int:
    import numpy as np

    from manip.arm import open_arm, place_of
    from manip.arm.profile import arm_settings
    from manip.arm.protocol import Mode
    from manip.model import limits
    from manip.model.robot import Robot
    from manip.motion.trajectory import rest_to_rest
    from manip.run.runner import RunControl, Runner, RunOptions
    from manip.run.signals import stop_on_signals

    robot = Robot.load(args.robot)
    if len(args.q) != robot.nq:
        raise InputError(f"goto needs {robot.nq} joint angles ({', '.join(robot.joint_names)}), got {len(args.q)}")
    target = np.array(args.q, dtype=float)
    outside = limits.first_violation(target[None, :], robot.params.lower_limits, robot.params.upper_limits)
    if outside is not None:
        j = outside.joint
        raise InputError(
            f"the target {robot.joint_names[j]} = {target[j]:+g} rad is outside its limits "
            f"[{outside.lower:+g}, {outside.upper:+g}]: nothing moved"
        )
    from manip.control.feedforwards import feedforward_of

    mode = Mode.DIRECT if args.mode == "direct" else Mode.STREAMING
    mismatch = mismatch_of(args, args.port)
    profile = use_profile(robot, args.profile)
    params, settings = arm_settings(profile, robot.params)
    options = RunOptions(
        mode=mode,
        feedforward=feedforward_of(args.feedforward),
        log_path=Path(args.log) if args.log else None,
        identified=profile.identified if profile else None,
    )
    control = RunControl()
    with (
        stop_on_signals(control),
        open_arm(params, place_of(args.port, realtime=not args.fast, mismatch=mismatch), **settings) as arm,
    ):  # a link error: manip.cli says it
        start = arm.read_state()
        distance = float(np.abs(target - start.q).max())
        duration = (
            args.duration
            if args.duration is not None
            else max(1.0, 1.875 * distance / (0.5 * robot.params.velocity_limits.min()))
        )
        plan = rest_to_rest([start.q, target], duration)
        result = Runner(arm, robot, options).run(plan, control=control)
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


def _state_lines(state, names) -> list[str]:
    q = ", ".join(f"{n} {v:+.4f}" for n, v in zip(names, state.q))
    flags = _flag_names(state.flags)
    return [f"  flags: {flags}; epoch {state.epoch}", f"  q [rad]: {q}"]


def run_reset(args) -> int:
    """Show the latched stop, then clear it (quoting the epoch just read): the arm goes on
    holding the same pose, unlatched; it never moves. Drives a stop cut stay off."""
    import time

    from manip.arm import open_arm
    from manip.arm.protocol import Flag
    from manip.model.params import load_params
    from manip.robots import kind_of

    if args.robot and kind_of(args.robot).family == "plant":
        return _reset_plant(args)
    params = load_params(args.robot)
    with open_arm(params, args.port) as arm:
        state = arm.read_state()
        print(f"the arm on {args.port}:" if args.port else "the simulated arm (this process's own):")
        print("\n".join(_state_lines(state, params.joint_names)))
        if not state.stopped:
            print("nothing to reset: no stop is latched")
            return 0
        print(f"  latched: {state.stop_cause}")
        deadline = time.monotonic() + 5.0
        while state.flags & Flag.STOPPING and time.monotonic() < deadline:  # a RESET waits for the hold
            time.sleep(0.05)
            state = arm.read_state()
        after = arm.reset()
        held = "holding the pose, drives on" if after.enabled else "drives off (ENABLE, or run a movement, to hold)"
        print(f"reset (epoch {state.epoch}): {held}")
        print("\n".join(_state_lines(after, params.joint_names)))
    return 0


def _reset_plant(args) -> int:
    """``manip reset --robot PLANT --port PORT``: the plant's flags, then RESET (waiting for a
    braking stop to hold): its drive stays off, or a held stop holds on until a run enables
    direct mode. The link leaves with the drive as RESET left it, not with an emergency stop."""
    import time

    from manip.arm.plant_link import PlantLink
    from manip.arm.protocol import LATCHED_FLAGS, Flag
    from manip.model.plant import PlantModel

    if not args.port:
        raise InputError("a plant's stop is its device's: give --port (the emulator's pty or the board's port)")
    link = PlantLink(PlantModel.load(args.robot), args.port, timeout=2.0)  # a reset has time; a loaded machine may not
    try:
        state = link.heartbeat()
        print(f"{link.plant.name} on {args.port}: flags {_flag_names(state.flags)}; epoch {state.epoch}")
        if not state.flags & LATCHED_FLAGS:
            print("nothing to reset: no stop is latched")
            return 0
        deadline = time.monotonic() + 5.0
        while state.flags & Flag.STOPPING and time.monotonic() < deadline:
            time.sleep(0.05)
            state = link.heartbeat()
        after = link.reset()
        held = "the actuated joint held, drive on" if after.flags & Flag.ENABLED else "drive off"
        print(f"reset (epoch {state.epoch}): {held}; flags {_flag_names(after.flags)}")
    finally:
        link.release()
    return 0


def _flag_names(flags) -> str:
    from manip.arm.protocol import Flag

    return " ".join(f.name for f in Flag if f in Flag(flags) and f.name) or "none"


def add_parsers(sub) -> None:
    """Its subcommands and their options."""
    p = sub.add_parser("emulator", help="the simulated arm behind a pseudo-terminal (or a port), in real time")
    robot_arg(p)
    p.set_defaults(robot=None)  # with --firmware: the firmware's own (its identity); else manip3
    p.add_argument("--port", help="serve on this serial port instead of a new pseudo-terminal")
    p.add_argument(
        "--baudrate",
        type=number(1, 100_000_000, integer=True),
        default=BAUD_RATE,
        help=f"[bit/s] of --port (default {BAUD_RATE})",
    )
    p.add_argument(
        "--watchdog-direct",
        type=number(*WATCHDOG_RANGE),
        default=WATCHDOG_DIRECT_S,
        help=f"[s] silence that cuts the drives in direct mode ({WATCHDOG_DIRECT_S:g}; {WATCHDOG_RANGE[0]:g}-{WATCHDOG_RANGE[1]:g})",
    )
    p.add_argument(
        "--watchdog-streaming",
        type=number(*WATCHDOG_RANGE),
        default=WATCHDOG_STREAMING_S,
        help=f"[s] silence that stops the arm in streaming mode ({WATCHDOG_STREAMING_S:g}; {WATCHDOG_RANGE[0]:g}-{WATCHDOG_RANGE[1]:g})",
    )
    mismatch_args(p, "the emulated arm", wiring=True)
    p.add_argument("--duration", type=number(0.0, 1e6, above=True), help="stop after this many seconds")
    p.add_argument(
        "--lockstep",
        action="store_true",
        help="a plant's device advances one period per VOLTAGES frame instead of in real time (tests, fast runs)",
    )
    p.add_argument(
        "--firmware",
        nargs="?",
        const="sim",
        metavar="ELF",
        help="run the C firmware instead (docs/firmware.md): the simulated-arm build under QEMU (no value), "
        "an ELF of it, or 'host' for the host build; built by `make firmware`",
    )
    p.add_argument("--console", help="with --firmware under QEMU: the file that gets the firmware's console")
    p.add_argument(
        "--icount",
        type=number(0, 10, integer=True),
        help="with --firmware under QEMU: -icount shift=N, each instruction 2^N ns (to measure the tick)",
    )
    p.set_defaults(func=run_emulator)

    p = sub.add_parser("goto", help="a quintic move to a joint pose, on the simulated arm or --port")
    robot_arg(p)
    p.add_argument("q", nargs="+", type=ANGLE, metavar="Q", help="target joint angles [rad]")
    p.add_argument("--port", help="serial port of the arm (or the emulator's pty); default: the simulated arm")
    p.add_argument(
        "--mode",
        choices=["streaming", "direct"],
        default="streaming",
        help="streaming: setpoints the device tracks (default); direct: the host closes the loop",
    )
    feedforward_arg(p, "dynamic")
    p.add_argument("--duration", type=DURATION, help="[s] of the move (default: from the distance)")
    p.add_argument("--fast", action="store_true", help="simulated arm only: as fast as possible, not in real time")
    p.add_argument("--log", help="CSV log of every cycle")
    mismatch_args(p)
    profile_arg(p)
    p.set_defaults(func=run_goto)

    p = sub.add_parser(
        "reset",
        help="clear a latched stop (it never moves the arm)",
        description="Show the arm's state and the stop that holds it (emergency stop, watchdog, joint limit, "
        "underrun, fault, protective stop), then clear it, quoting the epoch just read: a held arm goes on holding "
        "its pose, unlatched; drives a stop cut stay off. After a limit stop a joint may rest past its limit: a "
        "goto or a movement inside brings it back.",
    )
    robot_arg(p)
    p.add_argument("--port", help="serial port of the arm (or the emulator's pty); default: the simulated arm")
    p.set_defaults(func=run_reset)
