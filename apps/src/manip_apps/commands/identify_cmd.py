"""``manip identify`` (and ``--excite``) and ``manip tune``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from manip.errors import InputError

from .options import (
    feedforward_arg,
    mismatch_args,
    mismatch_of,
    number,
    profile_arg,
    robot_arg,
    use_profile,
    write_profile_arg,
)

if TYPE_CHECKING:
    from manip.model.robot import Robot


def run_identify(args) -> int:
    from manip.analysis import identify as ident
    from manip.model.robot import Robot

    robot = Robot.load(args.robot)
    unknown = sorted(set(args.spring or ()) - set(robot.joint_names))
    if unknown:
        raise InputError(f"--spring {unknown[0]}: no such joint; joints: {', '.join(robot.joint_names)}")
    if args.excite:
        from manip.arm.protocol import Mode
        from manip.run.runner import Runner, RunOptions

        traj, condition = ident.excitation(robot, args.duration, seed=args.seed)
        out = Path(args.logs[0]) if args.logs else Path("artifacts/excitation.csv")
        from manip.arm import Simulated, open_arm
        from manip.arm.profile import arm_settings
        from manip.sim import Mismatch

        mismatch = mismatch_of(args, args.port)
        profile = use_profile(robot, args.profile)
        params, settings = arm_settings(profile, robot.params)
        identified = profile.identified if profile else None
        if args.port:
            arm, where = (
                open_arm(params, args.port, **settings),
                f"the arm on {args.port}",
            )
            options = RunOptions(mode=Mode.DIRECT, log_path=out, identified=identified)
        else:
            mismatch = mismatch or Mismatch()
            arm = open_arm(params, Simulated(realtime=False, mismatch=mismatch, q0=traj.q[0]), **settings)
            where = f"the simulated arm ({mismatch.describe()})"
            options = RunOptions(
                mode=Mode.DIRECT, log_path=out, tracking_tolerance=1.0, identified=identified
            )  # no stop on a mismatched plant
        with arm:
            result = Runner(arm, robot, options).run(traj)
        print(f"excitation: {traj.duration:g} s Fourier series (regressor condition {condition:.1f}) on {where}")
        print(f"  {'completed' if result.completed else result.cause}; log: {out}")
        return 0 if result.completed else 1
    if not args.logs:
        raise InputError("give one or more run logs (CSV from the runner), or --excite to record one")
    filtering = ident.Filtering(state_cutoff=args.state_cutoff, regressor_cutoff=args.regressor_cutoff)
    estimate = ident.identify_logs(robot, args.logs, filtering, springs=args.spring)
    model = ident.IdentifiedModel.from_estimate(robot, estimate)
    problems = estimate.physical_problems(robot.joint_names, args.spring or ())
    problems = problems or model.physical_problems()  # what every command checks a profile by
    problems += estimate.fit_problems()
    if problems:  # never written: a feedforward built on it would be worse than the file's
        raise InputError("the identification is not physical, so nothing was written:\n  " + "\n  ".join(problems))
    overlay = model.save(Path(args.out))
    if args.write_profile is not None:
        _write_profile(robot, args.write_profile, f"manip identify {' '.join(args.logs)}", identified=model)
    if args.json:
        print(json.dumps(estimate.as_dict(robot.joint_names) | {"overlay": str(overlay)}, allow_nan=False))
        return 0
    print(
        f"identified from {len(args.logs)} log(s), {estimate.samples} rows; regressor condition {estimate.condition:.1f}, residual {estimate.residual_rms:.4f} N m rms"
    )
    print(f"  {'joint':<10} {'viscous B [N m s/rad]':>24} {'Coulomb Qc [N m]':>20}   rotor inertia [kg m^2]")
    for name, b, bs, c, cs, a in zip(
        robot.joint_names,
        estimate.viscous,
        estimate.viscous_se,
        estimate.coulomb,
        estimate.coulomb_se,
        estimate.armature,
    ):
        merged = next(
            (
                base
                for base, d in zip(estimate.base_columns, estimate.base_definitions)
                if base != f"{name}.armature" and f"{name}.armature" in d
            ),
            None,
        )
        rotor = f"in base parameter {merged}" if merged else f"{a:.4f}"
        print(f"  {name:<10} {b:14.4f} ± {bs:.4f} {c:12.4f} ± {cs:.4f}   {rotor}")
    for name, k, ks, c, cs in zip(
        robot.joint_names, estimate.stiffness, estimate.stiffness_se, estimate.spring_offset, estimate.spring_offset_se
    ):
        if name in (args.spring or ()):
            rest = f", rest at {-c / k:+.3f} rad" if abs(k) > 3 * ks else ""
            print(f"  {name:<10} spring: stiffness {k:.4f} ± {ks:.4f} N m/rad, offset {c:+.4f} ± {cs:.4f} N m{rest}")
    print(f"  {'base parameter':<20} {'value':>11} {'std. error':>11}  definition (SI units)")
    for name, v, se, d in zip(estimate.base_columns, estimate.base, estimate.base_se, estimate.base_definitions):
        flag = " " if se < 0.05 * abs(v) else "?"  # ? : not well determined by these logs (error > 5 %)
        print(f"  {name:<20} {v:+11.5f} {se:11.5f} {flag} {_combination(d)}")
    print(f"  ? = standard error above 5 % of the value; overlay for the controller's model: {overlay}")
    return 0


def _write_profile(robot, where: str, source: str, identified=None, gains=None) -> None:
    """Put ``identified`` and/or ``gains`` into the arm profile at ``where`` ("" the robot's
    default), atomically, and print what it changes against the parameter file."""
    from manip.arm.profile import updated

    profile, old = updated(robot, Path(where) if where else None, source, identified=identified, gains=gains)
    profile.save(profile.path)
    print(f"{'updated' if old else 'wrote'} the arm profile {profile.path}; against the parameter file:")
    print("\n".join(profile.diff(robot.params)))


def _combination(terms: dict) -> str:
    """{"a": 1, "b": -0.18} -> "a - 0.18 b"."""
    text = ""
    for name, k in terms.items():
        sign = "-" if k < 0 else "+"
        size = "" if abs(k) == 1.0 else f"{abs(k):g} "
        text += f" {sign} {size}{name}" if text else f"{'-' if k < 0 else ''}{size}{name}"
    return text


def run_tune(args) -> int:
    import numpy as np

    from manip.analysis.tune import REAL_ENCODER, tune
    from manip.control.feedforwards import feedforward_of
    from manip.model.robot import Robot
    from manip.sim import Mismatch

    robot = base_robot = Robot.load(args.robot)
    profile = use_profile(robot, args.profile)
    if profile is not None and profile.gains is not None:  # the search starts from the arm's own gains
        robot = Robot(profile.params(robot.params))
    traj = _tune_movement(robot, args.movement, args.library)
    mismatch = mismatch_of(args) or Mismatch()
    feedforward = feedforward_of(args.feedforward)
    result = tune(robot, traj, feedforward, mismatch, args.iterations, workers=args.workers)
    supply = robot.params.control.supply_voltage
    print(
        f"PID tuning on the {args.movement} movement ({traj.duration:.1f} s, feedforward: {feedforward}), "
        f"{result.evaluations} simulations"
    )
    print(
        f"plant: encoder counts, {REAL_ENCODER.noise_std:g} rad noise per reading, one sample of delay, "
        f"+-{supply:g} V supply; {mismatch.describe()}"
    )
    print()
    columns = ("Kp [V/rad]", "Ki [V/(rad s)]", "Kd [V s/rad]", "RMS error [mrad]", "chatter [V]")
    print(f"{'joint':<10}" + "".join(f"{c:>18}" for c in columns))
    for j, name in enumerate(robot.joint_names):
        cells = [f"{_g(result.old_gains[j, k])} -> {_g(result.new_gains[j, k])}" for k in range(3)]
        cells.append(f"{np.sqrt(result.old.mse[j]) * 1e3:.2f} -> {np.sqrt(result.new.mse[j]) * 1e3:.2f}")
        cells.append(f"{result.old.chatter[j]:.3f} -> {result.new.chatter[j]:.3f}")
        print(f"{name:<10}" + "".join(f"{c:>18}" for c in cells))
    print()
    print(
        f"cost {result.old.cost:.3e} -> {result.new.cost:.3e} rad^2 (MSE + chatter + saturation; "
        f"saturated {result.old.saturated:.1%} -> {result.new.saturated:.1%} of the time)"
    )
    if result.at_bounds:
        print("on a bound of the search:")
        for line in result.at_bounds:
            print(f"  {line}")
    else:
        print("no gain is on a bound of the search: the optimum is inside them")
    if args.write_profile is not None:
        _write_profile(base_robot, args.write_profile, f"manip tune {args.movement}", gains=result.new_gains)
    else:
        print("Try new gains on the simulated arm first; --write-profile puts them in the arm profile.")
    return 0


def _g(value: float) -> str:
    """A gain in 4 significant digits, without an exponent for the usual sizes."""
    return f"{value:.4g}" if 1e-3 <= abs(value) < 1e5 or value == 0 else f"{value:.2e}"


def _tune_movement(robot: Robot, name: str, library_folder: str | None):
    """A movement of the parameter file (``comparison``), or one of the library's by name."""
    from manip.errors import InputError
    from manip.motion.trajectory import movement
    from manip.movements.library import Library, plan

    rate = robot.params.control.rate
    if name in robot.params.movements:
        return movement(robot.params, name, rate)
    library = Library(robot.params, Path(library_folder) if library_folder else None)
    if not library.exists(name):
        known = sorted(robot.params.movements) + library.names()
        raise InputError(f"no movement {name!r}: the parameter file's and the library's are {', '.join(known)}")
    return plan(library.load(name), robot, rate)


def add_parsers(sub) -> None:
    """Its subcommands and their options."""
    p = sub.add_parser("identify", help="friction and base parameters from run logs (or --excite to record one)")
    robot_arg(p)
    p.add_argument("logs", nargs="*", help="run logs (CSV, direct mode); with --excite: where to write the log")
    p.add_argument("--excite", action="store_true", help="run an excitation movement (direct mode) and log it")
    p.add_argument("--port", help="with --excite: the serial port of the arm (default: the simulated arm)")
    p.add_argument("--duration", type=number(1.0, 3600.0), default=20.0, help="[s] of the excitation (20; 1-3600)")
    p.add_argument(
        "--seed",
        type=number(0, 2**31 - 1, integer=True),
        default=0,
        help="seed of the excitation's random phases (default 0)",
    )
    mismatch_args(p, "with --excite, the simulated arm's plant")
    profile_arg(p)
    p.add_argument(
        "--spring",
        action="append",
        metavar="JOINT",
        help="identify a spring (stiffness and offset) on this joint too (repeatable)",
    )
    p.add_argument("--out", default="artifacts/identified.yaml", help="the model overlay file to write")
    write_profile_arg(p, "the identified model")
    p.add_argument(
        "--state-cutoff", type=number(0.1, 499.0), default=50.0, help="[Hz] zero-phase filter on the positions (50)"
    )
    p.add_argument(
        "--regressor-cutoff",
        type=number(0.1, 499.0),
        default=8.0,
        help="[Hz] parallel filter on the regressor and torques (8)",
    )
    p.add_argument(
        "--json", action="store_true", help="friction, springs and base parameters with standard errors, as JSON"
    )
    p.set_defaults(func=run_identify)

    p = sub.add_parser(
        "tune",
        help="PID gains by optimisation in simulation",
        description="Search the PID gains of every joint that track a movement best on a simulated arm with a "
        "real encoder (counts, noise, one sample of delay) and supply, penalising voltage chatter; prints the "
        "old and new gains, errors and chatter, and every gain the search left on one of its bounds.",
    )
    robot_arg(p)
    p.add_argument(
        "--movement",
        default="comparison",
        help="a movement of the parameter file (comparison) or of the library by name (default comparison)",
    )
    p.add_argument("--library", help="library folder, for --movement (default: the user's)")
    feedforward_arg(p, "none")
    mismatch_args(p, "the tuning's plant", inertia=False)
    profile_arg(p)
    write_profile_arg(p, "the tuned gains")
    p.add_argument(
        "--iterations", type=number(1, 10_000, integer=True), default=250, help="simulations at most (250; 1-10000)"
    )
    p.add_argument(
        "--workers",
        type=number(1, 256, integer=True),
        default=1,
        help="processes for the first scan's simulations (1; Nelder-Mead itself is sequential)",
    )
    p.set_defaults(func=run_tune)
