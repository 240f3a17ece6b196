"""``manip dynamics equations`` and ``manip dynamics compare`` (the thesis's Fig. 25)."""

from __future__ import annotations

import io
import json
import sys
from pathlib import Path

import numpy as np

from manip.errors import InputError
from manip.model.robot import Robot
from manip.motion.trajectory import movement

METHOD_LABELS = {"rnea": "Pinocchio RNEA", "lagrange": "symbolic Lagrange", "dh": "DH Newton-Euler"}


def compare(robot: Robot, rate: float = 100.0, reference: Path | None = None) -> dict:
    """Torques of the three methods along the comparison movement, and their differences.

    Returns ``{"t", "tau": {method: (N, n)}, "max_difference": {pair: [per joint]},
    "reference": {method: [per joint]} (when a reference CSV is given)}``, N m.
    """
    traj = movement(robot.params, "comparison", rate)
    tau = {m: robot.inverse_dynamics(traj.q, traj.dq, traj.ddq, method=m) for m in METHOD_LABELS}
    pairs = (("rnea", "lagrange"), ("rnea", "dh"), ("lagrange", "dh"))
    result: dict = {
        "t": traj.t,
        "tau": tau,
        "max_difference": {f"{a}-{b}": np.abs(tau[a] - tau[b]).max(axis=0).tolist() for a, b in pairs},
    }
    if reference is not None:
        ref = load_reference(reference)
        if len(ref["t"]) != len(traj.t) or np.abs(ref["t"] - traj.t).max() > 1e-9:
            raise InputError(f"{reference}: its times do not match the comparison movement sampled at {rate:g} Hz")
        states = (ref["q"], ref["dq"], ref["ddq"])
        result["reference"] = {
            m: np.abs(robot.inverse_dynamics(*states, method=m) - ref["tau"]).max(axis=0).tolist()
            for m in METHOD_LABELS
        }
    return result


def load_reference(path: Path) -> dict:
    """The outside reference CSV: t, q1..3, dq1..3, ddq1..3, tau1..3 (N m)."""
    from manip.files import read_text

    try:
        data = np.loadtxt(io.StringIO(read_text(path, "reference torque file")), delimiter=",", skiprows=1, ndmin=2)
    except ValueError as exc:
        raise InputError(f"{path}: cannot read the reference torques: {exc}") from None
    if data.shape[1] != 13:
        raise InputError(f"{path}: expected 13 columns (t, q, dq, ddq, tau), got {data.shape[1]}")
    return {"t": data[:, 0], "q": data[:, 1:4], "dq": data[:, 4:7], "ddq": data[:, 7:10], "tau": data[:, 10:13]}


def plot(result: dict, path: Path, joint_names) -> Path:
    from manip.analysis.plotting import pyplot, save

    plt = pyplot()
    fig, axes = plt.subplots(len(joint_names), 1, figsize=(8, 7), sharex=True)
    styles = {"rnea": ("-", 3.0), "lagrange": ("--", 2.0), "dh": (":", 1.5)}
    for j, ax in enumerate(np.atleast_1d(axes)):
        for method, label in METHOD_LABELS.items():
            style, width = styles[method]
            ax.plot(result["t"], result["tau"][method][:, j], style, linewidth=width, label=label)
        ax.set_ylabel(f"τ{j + 1} ({joint_names[j]}) [N m]")
        ax.grid(alpha=0.3)
    axes[0].set_title("Inverse dynamics along the comparison movement, three methods (cf. thesis Fig. 25)")
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    return save(fig, path)


def run_compare(args) -> int:
    robot = Robot.load(args.robot)
    reference = Path(args.reference) if args.reference else None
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
    print(f"comparison movement, {len(result['t'])} states at {args.rate:g} Hz; max |difference| per joint [N m]:")
    for pair, diff in result["max_difference"].items():
        print(f"  {pair:<14} " + "  ".join(f"{d:.2e}" for d in diff))
    for method, diff in result.get("reference", {}).items():
        print(f"  {method + '-reference':<14} " + "  ".join(f"{d:.2e}" for d in diff))
    print(f"figure: {out}")
    return 0


def run_equations(args) -> int:
    import sympy as sp

    from manip.model.dynamics import lagrange

    robot = Robot.load(args.robot)
    d = lagrange.derive_cached()
    M, C, G = d.M, d.C, d.G
    if args.numeric:
        values = lagrange.parameter_values(robot.params)
        subs = {d.symbols[k]: sp.Float(v, 6) for k, v in values.items() if k in d.symbols}
        M, C, G = (X.xreplace(subs).applyfunc(lambda e: sp.N(sp.expand(e), 6)) for X in (M, C, G))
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
