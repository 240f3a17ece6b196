"""``manip experiment arm|rig|calibrate``: the thesis's control experiments, simulated."""

from __future__ import annotations

import json
from pathlib import Path

from .options import number, workers_args


def run_experiment(args) -> int:
    from manip.analysis import experiments

    if args.which == "calibrate":
        return _calibrate(args)
    setup = experiments.with_variant(experiments.SETUPS[args.which], args.variant)
    result = experiments.run(
        setup,
        runs=args.runs,
        model_params=Path(args.model_params) if args.model_params else None,
        workers=args.workers,
        engine=args.engine,
        progress=not args.json,
    )
    paths = experiments.figures(result, Path(args.out))
    if args.json:
        print(json.dumps(result.as_dict() | {"figures": [str(p) for p in paths]}, allow_nan=False))
        return 0
    print(experiments.table(result))
    print()
    print("The simulation reproduces the thesis's setting, not its hardware: docs/fidelity.md says where it")
    print("agrees with the thesis and why the absolute errors differ.")
    print("figures: " + ", ".join(str(p) for p in paths))
    return 0


def _calibrate(args) -> int:

    from manip.analysis.calibration import GAIN_SCALES, SEGMENTS, search

    readings = search()
    if args.json:
        rows = [
            {
                "gain_scale": r.gain_scale,
                "arm_segment": r.arm_segment,
                "rig_segment": r.rig_segment,
                "ratios": r.ratios.tolist(),
                "worst": r.worst,
            }
            for r in readings
        ]
        print(json.dumps({"readings": rows}, allow_nan=False))
        return 0
    print(
        f"PID-only MSE, simulated / thesis, over {len(GAIN_SCALES)} gain scales x {len(SEGMENTS)} segment durations "
        "per movement (one gain scale for both tables)"
    )
    print(f"{'gain scale':>10} {'arm segment':>12} {'rig segment':>12}   {'Table 20 j1, j2, j3 | Table 3':<32} worst")
    for r in readings[:8]:
        ratios = ", ".join(f"{v:.2f}" for v in r.ratios[:3]) + f" | {r.ratios[3]:.2f}"
        print(f"{r.gain_scale:>10.2f} {r.arm_segment:>10.1f} s {r.rig_segment:>10.1f} s   {ratios:<32} {r.worst:.2f}x")
    for label, scale in (("V/rad (our reading)", 1.0), ("V/deg", 180 / 3.141592653589793)):
        nearest = min(readings, key=lambda r: (abs(r.gain_scale / scale - 1), r.worst))
        print(
            f"best at {label}, gain scale {nearest.gain_scale:.2f}: worst {nearest.worst:.1f}x "
            f"(segments {nearest.arm_segment:g} s / {nearest.rig_segment:g} s)"
        )
    return 0


def add_parsers(sub) -> None:
    """Its subcommands and their options."""
    p = sub.add_parser(
        "experiment",
        help="the thesis's control experiments on the simulated arm or rig",
        description="arm: Table 20 (PID vs PID + feedforward); rig: Table 3 (PID, static, dynamic compensation); "
        "calibrate: which gain scale and movement timing make the simulated PID errors the thesis's "
        "(docs/fidelity.md). Prints the MSE table, the ranking against the thesis, and writes a figure.",
    )
    p.add_argument("which", choices=["arm", "rig", "calibrate"], help="arm, rig, or calibrate")
    p.add_argument("--runs", type=number(1, 1000, integer=True), help="runs per controller (default 10; 1-1000)")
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
    workers_args(p)
    p.set_defaults(func=run_experiment)
