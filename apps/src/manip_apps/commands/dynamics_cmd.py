"""``manip dynamics equations`` and ``manip dynamics compare`` (the thesis's Fig. 25)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from .options import number, robot_arg


def run_compare(args) -> int:
    from manip.analysis.dynamics_compare import SHIPPED_REFERENCE, SHIPPED_REFERENCE_RATE, compare, plot
    from manip.model.robot import Robot

    robot = Robot.load(args.robot)
    reference = Path(args.reference) if args.reference and args.reference != "none" else None
    if args.reference is None and robot.name == "manip3" and args.rate == SHIPPED_REFERENCE_RATE:
        reference = SHIPPED_REFERENCE if SHIPPED_REFERENCE.is_file() else None  # the checkout's
    result = compare(robot, args.rate, reference)
    out = plot(result, Path(args.out), robot.joint_names)
    if args.json:
        print(
            json.dumps(
                {k: result[k] for k in ("max_difference", "reference") if k in result} | {"figure": str(out)},
                allow_nan=False,
            )
        )
        return 0
    against = f", against {reference}" if reference is not None else ", no outside reference"
    print(
        f"comparison movement, {len(result['t'])} states at {args.rate:g} Hz{against}; max |difference| per joint [N m]:"
    )
    for pair, diff in result["max_difference"].items():
        print(f"  {pair:<14} " + "  ".join(f"{d:.2e}" for d in diff))
    for method, diff in result.get("reference", {}).items():
        print(f"  {method + '-reference':<14} " + "  ".join(f"{d:.2e}" for d in diff))
    print(f"figure: {out}")
    return 0


def run_equations(args) -> int:
    import sympy as sp

    from manip.model.dynamics import lagrange
    from manip.model.robot import Robot

    robot = Robot.load(args.robot)
    d = lagrange.derive_cached()
    M, C, G = d.M, d.C, d.G
    if args.numeric:
        values = lagrange.parameter_values(robot.params)
        subs = {d.symbols[k]: sp.Float(v, 15) for k, v in values.items() if k in d.symbols}
        M, C, G = (X.xreplace(subs) for X in (M, C, G))
    # products of sines and cosines as sums (terms that cancel vanish: the thesis's compact eq. 3.16)
    M, C, G = (X.applyfunc(lagrange.compact) for X in (M, C, G))
    if args.numeric:
        M, C, G = (X.applyfunc(lambda e: sp.N(e, 6)) for X in (M, C, G))
    out = sys.stdout
    out.write("Equations of motion (thesis eq. 3.14): tau = M(q) ddq + C(q, dq) dq + G(q)\n")
    out.write(
        "Joint convention of parameters.md §3; link i: mass m_i, centre of gravity c_i, inertia I_i in its proximal frame.\n\n"
    )
    for name, X in (("M", M), ("C", C), ("G", G)):
        rows, cols = X.shape
        for i in range(rows):
            for j in range(cols):
                label = f"{name}[{i + 1}]" if cols == 1 else f"{name}[{i + 1},{j + 1}]"
                out.write(f"{label} = {X[i, j]}\n")
        out.write("\n")
    if args.latex:
        out.write("LaTeX:\n")
        for name, X in (("M", M), ("C", C), ("G", G)):
            out.write(f"{name} = {sp.latex(X)}\n\n")
    return 0


def add_parsers(sub) -> None:
    """Its subcommands and their options."""
    dyn = sub.add_parser("dynamics", help="equations of motion, and the three formulations compared").add_subparsers(
        dest="dynamics_command", metavar="SUBCOMMAND", required=True
    )
    p = dyn.add_parser("equations", help="print M(q), C(q, dq), G(q) of the symbolic Lagrange derivation")
    robot_arg(p)
    p.add_argument("--latex", action="store_true", help="also print them as LaTeX")
    p.add_argument("--numeric", action="store_true", help="with the robot's numbers substituted")
    p.set_defaults(func=run_equations)
    p = dyn.add_parser("compare", help="RNEA, Lagrange and DH Newton-Euler along the comparison movement (Fig. 25)")
    robot_arg(p)
    p.add_argument("--rate", type=number(1.0, 10_000.0), default=100.0, help="sample rate [Hz] (default 100; 1-10000)")
    p.add_argument(
        "--reference",
        help="CSV of outside reference torques (t, q, dq, ddq, tau); default for manip3 at 100 Hz: "
        "data/thesis/reference_torques.csv of the checkout; 'none' for none",
    )
    p.add_argument("--out", default="artifacts/fig25_dynamics_compare.png", help="PNG to write")
    p.add_argument(
        "--json", action="store_true", help="the largest differences [N m] between the formulations, as JSON"
    )
    p.set_defaults(func=run_compare)
