"""The ``manip`` command. Each subcommand imports what it needs only when it runs."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Sequence

from manip.errors import InputError


def _number(low: float, high: float, integer: bool = False, above: bool = False):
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


_ANGLE = _number(-100.0, 100.0)  # [rad]
_SPEED = _number(0.05, 5.0)  # time scaling of a movement (runner.SPEED_RANGE)
_SCALE = _number(0.1, 10.0)  # a plant mismatch factor
_DURATION = _number(0.0, 3600.0, above=True)  # [s] (trajectory.MAX_DURATION)


def _workers_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--workers",
        type=_number(1, 256, integer=True),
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


def _robot_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--robot",
        default="manip3",
        help="robot name in robot_description/ or path of a parameter file (default: manip3)",
    )


def _cmd_info(args) -> int:
    from manip.model.params import ArmGeometry, load_params

    p = load_params(args.robot)
    print(f"{p.name} ({p.kind}): {p.description}")
    print(f"  parameter file: {p.source_file}")
    g = p.geometry
    if isinstance(g, ArmGeometry):
        print(f"  L1 = {g.L1} m, L2 = {g.L2} m, L3 = {g.L3} m   (reach {g.L2 + g.L3} m from the shoulder)")
    print(f"  {'joint':<10} {'limits [rad]':<16} {'v max':>6} {'a max':>6}  {'drive':<14} {'PID (P, I, D)'}")
    for j in p.joints:
        pid = f"{j.pid.kp:g}, {j.pid.ki:g}, {j.pid.kd:g}"
        print(
            f"  {j.name:<10} [{j.lower:+.2f}, {j.upper:+.2f}]  {j.velocity_limit:6.2f} {j.acceleration_limit:6.2f}  "
            f"{j.drive.name:<14} {pid}"
        )
    print(f"  {'link':<10} {'mass [kg]':<20} {'COG [m]'}")
    for link in p.links:
        mass = f"{link.mass:.4f}" + (" (estimated)" if link.mass_estimated else "")
        print(f"  {link.name:<10} {mass:<20} {list(link.com)}")
    print(f"  friction sets: {', '.join(p.friction_sets)} (plant: {p.plant_friction})")
    print(f"  control: {p.control.rate:g} Hz, supply ±{p.control.supply_voltage:g} V")
    if args.sources:
        print("  provenance:")
        for key, source in p.provenance.items():
            print(f"    {key}: {source}")
    return 0


def _cmd_firmware_config(args) -> int:
    from pathlib import Path

    from manip.arm import firmware_codegen, firmware_device
    from manip.model.params import load_params

    params = load_params(args.robot)
    folder = Path(args.out) if args.out else firmware_device.FIRMWARE_DIR / "generated"
    if args.check:
        stale = firmware_codegen.out_of_sync(params, folder)
        for name in firmware_codegen.generated(params):
            print(f"{'STALE ' if name in stale else 'ok    '} {folder / name}")
        return 1 if stale else 0
    for path in firmware_codegen.write(params, folder):
        print(f"wrote  {path}")
    return 0


def _cmd_urdf(args) -> int:
    from manip.model.params import DESCRIPTION_DIR, load_params
    from manip.model.urdf import urdf_in_sync, urdf_path, write_urdf

    names = args.robots or sorted(p.stem for p in DESCRIPTION_DIR.glob("*.yaml"))
    stale = []
    for name in names:
        params = load_params(name)
        if args.check:
            if urdf_in_sync(params):
                print(f"ok     {urdf_path(params)}")
            else:
                stale.append(str(urdf_path(params)))
                print(f"STALE  {urdf_path(params)}: differs from what {params.source_file} generates")
        elif args.stdout:
            from manip.model.urdf import generate_urdf

            sys.stdout.write(generate_urdf(params))
        else:
            print(f"wrote  {write_urdf(params)}")
    if stale:
        print("run `manip urdf` to regenerate", file=sys.stderr)
        return 1
    return 0


def _parse_floats(values: Sequence[str], what: str) -> list[float]:
    try:
        numbers = [float(v) for v in values]
    except ValueError:
        raise InputError(f"{what} must be numbers, got {' '.join(values)}") from None
    if not all(math.isfinite(v) for v in numbers):
        raise InputError(f"{what} must be finite numbers, got {' '.join(values)}")
    return numbers


def _cmd_fk(args) -> int:
    from manip.model.robot import Robot

    robot = Robot.load(args.robot)
    q = _parse_floats(args.q, "joint angles")
    p = robot.fk(q)
    if args.json:
        print(json.dumps({"q": q, "tool_point": p.tolist()}, allow_nan=False))
    else:
        print(f"tool point [m]: x = {p[0]:.6f}, y = {p[1]:.6f}, z = {p[2]:.6f}")
    return 0


def _cmd_ik(args) -> int:
    from manip.model.robot import Robot

    robot = Robot.load(args.robot)
    p = _parse_floats(args.point, "the point")
    near = _parse_floats(args.near, "--near") if args.near else None
    sol = robot.ik(p, q_near=near, elbow=args.elbow, method=args.method)
    if args.json:
        print(
            json.dumps(
                {
                    "success": bool(sol.success),
                    "reason": sol.reason,
                    "q": None if not sol.success else sol.q.tolist(),
                    "solutions": sol.solutions.tolist(),
                    "within_limits": sol.within_limits.tolist(),
                },
                allow_nan=False,
            )
        )
    elif sol.success:
        print("q [rad]: " + ", ".join(f"{n} = {v:+.6f}" for n, v in zip(robot.joint_names, sol.q)))
        for s, ok in zip(sol.solutions, sol.within_limits):
            print(f"  solution {s.round(6).tolist()}{'' if ok else '  (outside the joint limits)'}")
    else:
        print(f"no solution: {sol.reason}", file=sys.stderr)
    return 0 if sol.success else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="manip",
        description="manip: model, simulate, teach and run the 3-DOF arm of Šuranský (2013).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("info", help="summary of a robot's parameters")
    _robot_arg(p)
    p.add_argument("--sources", action="store_true", help="also list the provenance of every value")
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser("urdf", help="generate the URDFs from the parameter files (or --check they are in sync)")
    p.add_argument(
        "robots", nargs="*", help="robot names or parameter files (default: every file in robot_description/)"
    )
    p.add_argument("--check", action="store_true", help="exit 1 if a committed URDF differs from its YAML")
    p.add_argument("--stdout", action="store_true", help="print the URDF instead of writing it")
    p.set_defaults(func=_cmd_urdf)

    p = sub.add_parser("firmware", help="the C firmware's generated files (firmware/generated/)")
    actions = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    config = actions.add_parser(
        "config", help="write manip_config.h and plant_model.c from the parameter file (or --check they are in sync)"
    )
    _robot_arg(config)
    config.add_argument("--check", action="store_true", help="exit 1 if the committed files differ")
    config.add_argument("--out", help="folder to write them to (default: firmware/generated of this checkout)")
    config.set_defaults(func=_cmd_firmware_config)

    p = sub.add_parser("fk", help="tool point of a joint pose")
    _robot_arg(p)
    p.add_argument("q", nargs=3, metavar="Q", help="joint angles q1 q2 q3 [rad]")
    p.add_argument("--json", action="store_true", help="the tool point [m] and its pose as JSON")
    p.set_defaults(func=_cmd_fk)

    p = sub.add_parser("ik", help="joint angles reaching a tool point")
    _robot_arg(p)
    p.add_argument("point", nargs=3, metavar="X", help="tool point x y z [m]")
    p.add_argument("--near", nargs=3, metavar="Q", help="prefer the solution closest to this pose [rad]")
    p.add_argument("--elbow", choices=["up", "down"], help="elbow branch (default: either)")
    p.add_argument(
        "--method",
        choices=["analytic", "placo"],
        default="analytic",
        help="analytic (eq. 5.14-5.17, all solutions) or placo (numeric)",
    )
    p.add_argument("--json", action="store_true", help="the solutions [rad] and which are within the limits, as JSON")
    p.set_defaults(func=_cmd_ik)

    dyn = sub.add_parser("dynamics", help="equations of motion, and the three formulations compared").add_subparsers(
        dest="dynamics_command", metavar="SUBCOMMAND", required=True
    )
    p = dyn.add_parser("equations", help="print M(q), C(q, dq), G(q) of the symbolic Lagrange derivation")
    _robot_arg(p)
    p.add_argument("--latex", action="store_true", help="also print them as LaTeX")
    p.add_argument("--numeric", action="store_true", help="with the robot's numbers substituted")
    p.set_defaults(func=_lazy("dynamics_cmd", "run_equations"))
    p = dyn.add_parser("compare", help="RNEA, Lagrange and DH Newton-Euler along the comparison movement (Fig. 25)")
    _robot_arg(p)
    p.add_argument("--rate", type=_number(1.0, 10_000.0), default=100.0, help="sample rate [Hz] (default 100; 1-10000)")
    p.add_argument(
        "--reference",
        help="CSV of outside reference torques (t, q, dq, ddq, tau); default for manip3 at 100 Hz: "
        "data/thesis/reference_torques.csv of the checkout; 'none' for none",
    )
    p.add_argument("--out", default="artifacts/fig25_dynamics_compare.png", help="PNG to write")
    p.add_argument(
        "--json", action="store_true", help="the largest differences [N m] between the formulations, as JSON"
    )
    p.set_defaults(func=_lazy("dynamics_cmd", "run_compare"))

    drv = sub.add_parser("drive", help="DC drive model and identification").add_subparsers(
        dest="drive_command", metavar="SUBCOMMAND", required=True
    )
    p = drv.add_parser("identify", help="k_phi, c_phi, b, T from raw motor tests (format of motor_tests_p1p2.yaml)")
    p.add_argument("file", help="the motor tests (YAML, the format of data/thesis/motor_tests_p1p2.yaml)")
    p.add_argument(
        "--pair",
        nargs=2,
        type=_number(-1e4, 1e4),
        action="append",
        default=[],
        metavar=("SPEED1", "SPEED2"),
        help="no-load rows (by speed, rad/s) for the thesis's pairwise b, T; repeat for more pairs",
    )
    p.add_argument(
        "--k-phi",
        type=_number(1e-4, 100.0),
        help="k_phi [N m/A] for the no-load torques (default: the stall-test value)",
    )
    p.add_argument("--json", action="store_true", help="k_phi, c_phi, b, T in SI units as JSON")
    p.set_defaults(func=_lazy("drive_cmd", "run_identify"))
    p = drv.add_parser("speeds", help="steady no-load speeds of the drives at given voltages")
    _robot_arg(p)
    p.add_argument("--drive", help="one drive by name (default: all of the robot's)")
    p.add_argument(
        "voltages",
        nargs="*",
        type=_number(-100.0, 100.0),
        default=[14, 18, 22, 24, 26, 28],
        help="[V] (default 14 18 22 24 26 28)",
    )
    p.set_defaults(func=_lazy("drive_cmd", "run_speeds"))

    p = sub.add_parser(
        "experiment",
        help="the thesis's control experiments on the simulated arm or rig",
        description="arm: Table 20 (PID vs PID + feedforward); rig: Table 3 (PID, static, dynamic compensation); "
        "calibrate: which gain scale and movement timing make the simulated PID errors the thesis's "
        "(docs/fidelity.md). Prints the MSE table, the ranking against the thesis, and writes a figure.",
    )
    p.add_argument("which", choices=["arm", "rig", "calibrate"], help="arm, rig, or calibrate")
    p.add_argument("--runs", type=_number(1, 1000, integer=True), help="runs per controller (default 10; 1-1000)")
    p.add_argument(
        "--variant",
        choices=["default", "table18-friction", "stiff-cable", "calibrated"],
        default="default",
        help="a named change of the experiment (docs/fidelity.md): table18-friction (the thesis's friction in "
        "the feedforward), stiff-cable (arm), calibrated (the gain scale and timing of `calibrate`)",
    )
    p.add_argument("--out", default="artifacts", help="folder for the PNG figures (default artifacts/)")
    p.add_argument("--json", action="store_true", help="mse of every run, mean_mse and the agreement as JSON")
    p.add_argument(
        "--model-params", help="an identified model overlay (manip identify): adds PID + identified feedforward"
    )
    _workers_args(p)
    p.set_defaults(func=_lazy("experiment_cmd", "run_experiment"))

    p = sub.add_parser("emulator", help="the simulated arm behind a pseudo-terminal (or a port), in real time")
    _robot_arg(p)
    p.add_argument("--port", help="serve on this serial port instead of a new pseudo-terminal")
    p.add_argument(
        "--baudrate",
        type=_number(1, 100_000_000, integer=True),
        default=1_000_000,
        help="[bit/s] of --port (default 1000000)",
    )
    p.add_argument(
        "--watchdog-direct",
        type=_number(0.005, 10.0),
        default=0.1,
        help="[s] silence that cuts the drives in direct mode (0.1; 0.005-10)",
    )
    p.add_argument(
        "--watchdog-streaming",
        type=_number(0.005, 10.0),
        default=0.5,
        help="[s] silence that stops the arm in streaming mode (0.5; 0.005-10)",
    )
    p.add_argument("--mass", type=_number(0.1, 10.0), default=1.0, help="plant mismatch: mass scale (0.1-10)")
    p.add_argument("--friction", type=_number(0.0, 10.0), default=1.0, help="plant mismatch: friction scale (0-10)")
    p.add_argument(
        "--cable-spring",
        type=_number(0.0, 100.0),
        default=0.0,
        help="plant mismatch: cable spring on joint 1 [N m/rad] (0-100)",
    )
    p.add_argument("--duration", type=_number(0.0, 1e6, above=True), help="stop after this many seconds")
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
        type=_number(0, 10, integer=True),
        help="with --firmware under QEMU: -icount shift=N, each instruction 2^N ns (to measure the tick)",
    )
    p.set_defaults(func=_lazy("arm_cmd", "run_emulator"))

    p = sub.add_parser("goto", help="a quintic move to a joint pose, on the simulated arm or --port")
    _robot_arg(p)
    p.add_argument("q", nargs="+", type=_ANGLE, metavar="Q", help="target joint angles [rad]")
    p.add_argument("--port", help="serial port of the arm (or the emulator's pty); default: the simulated arm")
    p.add_argument(
        "--mode",
        choices=["streaming", "direct"],
        default="streaming",
        help="streaming: setpoints the device tracks (default); direct: the host closes the loop",
    )
    p.add_argument(
        "--controller", choices=["none", "static", "dynamic"], default="dynamic", help="feedforward (default dynamic)"
    )
    p.add_argument("--duration", type=_DURATION, help="[s] of the move (default: from the distance)")
    p.add_argument("--fast", action="store_true", help="simulated arm only: as fast as possible, not in real time")
    p.add_argument("--log", help="CSV log of every cycle")
    p.set_defaults(func=_lazy("arm_cmd", "run_goto"))

    p = sub.add_parser("play", help="play a movement or a playback script, headless")
    _robot_arg(p)
    p.add_argument("movement", nargs="?", help="movement name in the library, or a movement file")
    p.add_argument("--script", help="a playback script (YAML: movements, waits, repeats)")
    p.add_argument("--port", help="serial port of the arm (default: the simulated arm)")
    p.add_argument("--speed", type=_SPEED, default=1.0, help="time scaling (0.5: half speed; 0.05-5)")
    p.add_argument("--controller", choices=["pid", "ff"], default="ff", help="PID alone or PID + feedforward (default)")
    p.add_argument("--library", help="library folder (default: the user's data folder)")
    p.add_argument("--fast", action="store_true", help="simulated arm: as fast as possible, not in real time")
    p.set_defaults(func=_lazy("library_cmd", "run_play"))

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
        _robot_arg(q)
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
        q.set_defaults(func=_lazy("library_cmd", "run_library"))

    p = sub.add_parser("app", help="the teach / execute app (Textual) on the simulated arm or --port")
    _robot_arg(p)
    p.add_argument("--port", help="serial port of the arm (default: the simulated arm)")
    p.add_argument("--library", help="library folder (default: the user's data folder)")
    p.set_defaults(func=_lazy("app_cmd", "run_app"))

    p = sub.add_parser("identify", help="friction and base parameters from run logs (or --excite to record one)")
    _robot_arg(p)
    p.add_argument("logs", nargs="*", help="run logs (CSV, direct mode); with --excite: where to write the log")
    p.add_argument("--excite", action="store_true", help="run an excitation movement (direct mode) and log it")
    p.add_argument("--port", help="with --excite: the serial port of the arm (default: the simulated arm)")
    p.add_argument("--duration", type=_number(1.0, 3600.0), default=20.0, help="[s] of the excitation (20; 1-3600)")
    p.add_argument(
        "--seed",
        type=_number(0, 2**31 - 1, integer=True),
        default=0,
        help="seed of the excitation's random phases (default 0)",
    )
    p.add_argument("--mass", type=_SCALE, default=1.0, help="excitation plant mismatch: mass scale (0.1-10)")
    p.add_argument("--inertia", type=_SCALE, default=1.0, help="excitation plant mismatch: inertia scale (0.1-10)")
    p.add_argument(
        "--friction", type=_number(0.0, 10.0), default=1.0, help="excitation plant mismatch: friction scale (0-10)"
    )
    p.add_argument(
        "--cable-spring",
        type=_number(0.0, 100.0),
        default=0.0,
        help="excitation plant mismatch: [N m/rad] cable spring on the column (0-100)",
    )
    p.add_argument(
        "--spring",
        action="append",
        metavar="JOINT",
        help="identify a spring (stiffness and offset) on this joint too (repeatable)",
    )
    p.add_argument("--out", default="artifacts/identified.yaml", help="the model overlay file to write")
    p.add_argument(
        "--state-cutoff", type=_number(0.1, 499.0), default=50.0, help="[Hz] zero-phase filter on the positions (50)"
    )
    p.add_argument(
        "--regressor-cutoff",
        type=_number(0.1, 499.0),
        default=8.0,
        help="[Hz] parallel filter on the regressor and torques (8)",
    )
    p.add_argument(
        "--json", action="store_true", help="friction, springs and base parameters with standard errors, as JSON"
    )
    p.set_defaults(func=_lazy("identify_cmd", "run_identify"))

    p = sub.add_parser(
        "tune",
        help="PID gains by optimisation in simulation",
        description="Search the PID gains of every joint that track a movement best on a simulated arm with a "
        "real encoder (counts, noise, one sample of delay) and supply, penalising voltage chatter; prints the "
        "old and new gains, errors and chatter, and every gain the search left on one of its bounds.",
    )
    _robot_arg(p)
    p.add_argument(
        "--movement",
        default="comparison",
        help="a movement of the parameter file (comparison) or of the library by name (default comparison)",
    )
    p.add_argument("--library", help="library folder, for --movement (default: the user's)")
    p.add_argument(
        "--feedforward",
        choices=["none", "static", "dynamic"],
        default="none",
        help="feedforward beside the PID: none, static (gravity) or dynamic (inverse dynamics + friction)",
    )
    p.add_argument("--mass", type=_SCALE, default=1.0, help="plant mismatch: link masses x this (0.1-10; default 1)")
    p.add_argument(
        "--friction", type=_number(0.0, 10.0), default=1.0, help="plant mismatch: friction x this (0-10; default 1)"
    )
    p.add_argument(
        "--iterations", type=_number(1, 10_000, integer=True), default=250, help="simulations at most (250; 1-10000)"
    )
    p.add_argument(
        "--workers",
        type=_number(1, 256, integer=True),
        default=1,
        help="processes for the first scan's simulations (1; Nelder-Mead itself is sequential)",
    )
    p.set_defaults(func=_lazy("identify_cmd", "run_tune"))

    p = sub.add_parser("preview", help="the arm, a movement's plan, or a live arm in a browser (meshcat)")
    _robot_arg(p)
    p.add_argument("movement", nargs="?", help="a movement name or file to preview (plays its plan in a loop)")
    p.add_argument("--port", help="follow the serial arm on this port instead")
    p.add_argument("--no-browser", action="store_true", help="only print the address")
    p.add_argument("--workspace", action="store_true", help="also draw the reachable workspace boundary")
    p.add_argument(
        "--speed", type=_number(0.05, 100.0), default=1.0, help="animation time scaling (0.05-100; display only)"
    )
    p.add_argument("--library", help="library folder")
    p.add_argument("--once", action="store_true", help="play once and exit (scripts, tests)")
    p.set_defaults(func=_lazy("preview_cmd", "run_preview"))

    return parser


def _lazy(module: str, function: str):
    """A subcommand whose module is imported only when it runs (keeps `manip --help` fast)."""

    def run(args):
        import importlib

        return getattr(importlib.import_module(f"manip_apps.commands.{module}"), function)(args)

    return run


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    from manip.arm.base import ArmLinkError, ArmRefused
    from manip.errors import ManipError
    from manip.model.params import ParameterError

    try:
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
        return 130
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
