"""``manip experiment arm|rig|calibrate``: the thesis's control experiments, simulated."""

from __future__ import annotations

import json
from pathlib import Path

from manip.analysis import experiments


def run_experiment(args) -> int:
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
