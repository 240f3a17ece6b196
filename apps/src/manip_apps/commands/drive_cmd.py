"""``manip drive identify`` and ``manip drive speeds``."""

from __future__ import annotations

import json
import textwrap

from manip.errors import UnknownName

from .options import number, robot_arg


def run_identify(args) -> int:
    from manip.model.drive import identify, read_motor_tests

    tests = read_motor_tests(args.file)
    estimate = identify(tests, k_phi=args.k_phi)
    pairwise = identify(tests, pairs=[tuple(p) for p in args.pair], k_phi=args.k_phi) if args.pair else None
    if args.json:
        out = estimate.as_dict() | {"method": estimate.method, "residual_rms": estimate.residual_rms}
        if pairwise is not None:
            out["pairwise"] = {"b": pairwise.b, "T": pairwise.T, "pairs": [list(p) for p in pairwise.pairs]}
        print(json.dumps(out, allow_nan=False))
        return 0
    print(f"drive identification from {tests.source}")
    print(f"  k_phi = {estimate.k_phi:.4f} N m/A    (mean over {len(tests.stall)} stall rows, Table 4)")
    print(
        f"  c_phi = {estimate.c_phi:.4f} V s/rad  (mean of (U - R I)/speed over {len(tests.no_load)} no-load rows, Table 6)"
    )
    print(
        f"  b     = {estimate.b:.4f} N m s/rad, T = {estimate.T:.4f} N m  (least squares, residual {estimate.residual_rms:.2e} N m rms)"
    )
    if pairwise is not None:
        pairs = ", ".join(f"{a:g} & {b:g}" for a, b in pairwise.pairs)
        print(
            f"  b     = {pairwise.b:.4f} N m s/rad, T = {pairwise.T:.4f} N m  (pairwise, thesis Table 5 method: {pairs})"
        )
    return 0


def run_speeds(args) -> int:
    from manip.model.drive import Drive
    from manip.model.params import load_params

    params = load_params(args.robot)
    if args.drive and args.drive not in params.drives:
        raise UnknownName(f"no drive {args.drive!r} in {params.name}; drives: {', '.join(params.drives)}")
    drives = [params.drives[args.drive]] if args.drive else list(params.drives.values())
    for drive in drives:
        model = Drive(drive)
        speeds = ", ".join(f"{u:g} V: {model.steady_speed(u):.2f}" for u in args.voltages)
        print(f"{drive.name:<14} steady no-load speed [rad/s]  {speeds}")
    table7 = [d for d in drives if d.name.startswith("P1P2")]
    if table7:
        print()
        print("\n".join(table_7_lines(table7)))
    return 0


def table_7_lines(drives) -> list[str]:
    """The P1/P2 parameter sets beside the thesis's Table 7 (measured and model speeds)."""
    from manip.model.drive import THESIS_TABLE_7 as T7
    from manip.model.drive import Drive

    volts = T7["voltage"]
    lines = ["Table 7: steady no-load speeds of P1/P2 [rad/s]; max |difference| to the thesis's model / measured"]
    lines.append(f"  {'voltage [V]':<16}" + "".join(f"{u:>8g}" for u in volts))
    lines.append(f"  {'measured':<16}" + "".join(f"{v:>8.2f}" for v in T7["measured"]))
    lines.append(f"  {'thesis model':<16}" + "".join(f"{v:>8.2f}" for v in T7["model"]))
    for drive in drives:
        speeds = [Drive(drive).steady_speed(u) for u in volts]
        to_model = max(abs(a - b) for a, b in zip(speeds, T7["model"]))
        to_measured = max(abs(a - b) for a, b in zip(speeds, T7["measured"]))
        lines.append(
            f"  {drive.name:<16}" + "".join(f"{v:>8.2f}" for v in speeds) + f"   {to_model:.2f} / {to_measured:.2f}"
        )
    note = (
        "Neither set gives Table 7's model column exactly, and the thesis does not say how it was computed. "
        "The refined set (the one Table 7 prints, and the simulated arm's) runs 0.12-0.24 rad/s (1-2 %) above "
        "it; a back-EMF constant of 1.19 instead of 1.18 V s/rad would give it within 0.15. The first estimate "
        "(Tables 4-6) is closer to both columns."
    )
    lines += textwrap.wrap(note, 98, initial_indent="  ", subsequent_indent="  ")
    return lines


def add_parsers(sub) -> None:
    """Its subcommands and their options."""
    drv = sub.add_parser("drive", help="DC drive model and identification").add_subparsers(
        dest="drive_command", metavar="SUBCOMMAND", required=True
    )
    p = drv.add_parser("identify", help="k_phi, c_phi, b, T from raw motor tests (format of motor_tests_p1p2.yaml)")
    p.add_argument("file", help="the motor tests (YAML, the format of data/thesis/motor_tests_p1p2.yaml)")
    p.add_argument(
        "--pair",
        nargs=2,
        type=number(-1e4, 1e4),
        action="append",
        default=[],
        metavar=("SPEED1", "SPEED2"),
        help="no-load rows (by speed, rad/s) for the thesis's pairwise b, T; repeat for more pairs",
    )
    p.add_argument(
        "--k-phi",
        type=number(1e-4, 100.0),
        help="k_phi [N m/A] for the no-load torques (default: the stall-test value)",
    )
    p.add_argument("--json", action="store_true", help="k_phi, c_phi, b, T in SI units as JSON")
    p.set_defaults(func=run_identify)
    p = drv.add_parser("speeds", help="steady no-load speeds of the drives at given voltages")
    robot_arg(p)
    p.add_argument("--drive", help="one drive by name (default: all of the robot's)")
    p.add_argument(
        "voltages",
        nargs="*",
        type=number(-100.0, 100.0),
        default=[14, 18, 22, 24, 26, 28],
        help="[V] (default 14 18 22 24 26 28)",
    )
    p.set_defaults(func=run_speeds)
