"""``manip experiment arm|rig``: the thesis's control experiments, simulated."""

from __future__ import annotations

import json
from pathlib import Path

from manip.analysis import experiments


def run_experiment(args) -> int:
    setup = experiments.SETUPS[args.which]
    result = experiments.run(setup, runs=args.runs, model_params=Path(args.model_params) if args.model_params else None)
    paths = experiments.figures(result, Path(args.out))
    if args.json:
        print(json.dumps(result.as_dict() | {"figures": [str(p) for p in paths]}, allow_nan=False))
        return 0
    print(experiments.table(result))
    print()
    print("The simulation reproduces the thesis's setting, not its hardware: compare the ranking of")
    print("the controllers, not the absolute MSE (docs/parameters.md §7, §9).")
    print("figures: " + ", ".join(str(p) for p in paths))
    return 0
