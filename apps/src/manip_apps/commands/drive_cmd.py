"""``manip drive identify`` and ``manip drive speeds``."""

from __future__ import annotations

import json

from manip.errors import UnknownName
from manip.model.drive import Drive, identify, read_motor_tests
from manip.model.params import load_params


def run_identify(args) -> int:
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
    params = load_params(args.robot)
    if args.drive and args.drive not in params.drives:
        raise UnknownName(f"no drive {args.drive!r} in {params.name}; drives: {', '.join(params.drives)}")
    drives = [params.drives[args.drive]] if args.drive else list(params.drives.values())
    for drive in drives:
        model = Drive(drive)
        speeds = ", ".join(f"{u:g} V: {model.steady_speed(u):.2f}" for u in args.voltages)
        print(f"{drive.name:<14} steady no-load speed [rad/s]  {speeds}")
    return 0
