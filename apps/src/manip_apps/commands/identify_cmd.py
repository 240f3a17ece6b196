"""``manip identify`` (and ``--excite``) and ``manip tune``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from manip.arm.base import Arm
from manip.errors import InputError
from manip.model.robot import Robot


def run_identify(args) -> int:
    from manip.analysis import identify as ident

    robot = Robot.load(args.robot)
    unknown = sorted(set(args.spring or ()) - set(robot.joint_names))
    if unknown:
        raise InputError(f"--spring {unknown[0]}: no such joint; joints: {', '.join(robot.joint_names)}")
    if args.excite:
        from manip.arm.protocol import Mode
        from manip.run.runner import Runner, RunOptions

        traj, condition = ident.excitation(robot, args.duration, seed=args.seed)
        out = Path(args.logs[0]) if args.logs else Path("artifacts/excitation.csv")
        arm: Arm
        if args.port:
            from manip.arm.serial_arm import SerialArm

            if (args.mass, args.inertia, args.friction, args.cable_spring) != (1.0, 1.0, 1.0, 0.0):
                raise InputError(
                    "--mass, --inertia, --friction and --cable-spring shape the simulated arm; a real arm on --port is what it is"
                )
            arm, where, options = (
                SerialArm(args.port, robot.params),
                f"the arm on {args.port}",
                RunOptions(mode=Mode.DIRECT, log_path=out),
            )
        else:
            from manip.arm.simulated import SimArm
            from manip.sim import Mismatch

            mismatch = Mismatch(
                mass=args.mass, inertia=args.inertia, friction=args.friction, cable_spring=args.cable_spring
            )
            arm, where = (
                SimArm(robot.params, q0=traj.q[0], mismatch=mismatch),
                f"the simulated arm ({mismatch.describe()})",
            )
            options = RunOptions(
                mode=Mode.DIRECT, log_path=out, tracking_tolerance=1.0
            )  # no protective stop on a mismatched plant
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
    overlay = model.save(Path(args.out))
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


def _combination(terms: dict) -> str:
    """{"a": 1, "b": -0.18} -> "a - 0.18 b"."""
    text = ""
    for name, k in terms.items():
        sign = "-" if k < 0 else "+"
        size = "" if abs(k) == 1.0 else f"{abs(k):g} "
        text += f" {sign} {size}{name}" if text else f"{'-' if k < 0 else ''}{size}{name}"
    return text


def run_tune(args) -> int:
    from manip.analysis.tune import REAL_ENCODER, tune
    from manip.sim import Mismatch

    robot = Robot.load(args.robot)
    traj = _tune_movement(robot, args.movement, args.library)
    mismatch = Mismatch(mass=args.mass, friction=args.friction)
    result = tune(robot, traj, args.feedforward, mismatch, args.iterations, workers=args.workers)
    supply = robot.params.control.supply_voltage
    print(
        f"PID tuning on the {args.movement} movement ({traj.duration:.1f} s, feedforward: {args.feedforward}), "
        f"{result.evaluations} simulations"
    )
    print(
        f"plant: encoder counts, {REAL_ENCODER.noise_std:g} rad noise per reading, one sample of delay, "
        f"+-{supply:g} V supply; mass x{args.mass:g}, friction x{args.friction:g}"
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
    print("Try new gains on the simulated arm first; they go in the joints' pid entries of the parameter file.")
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
