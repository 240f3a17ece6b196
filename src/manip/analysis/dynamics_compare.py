"""The three dynamics formulations compared along the comparison movement (thesis Fig. 25),
and against an outside reference (``data/thesis/reference_torques.csv``, docs/parameters.md §11).

>>> from manip.model.robot import Robot
>>> result = compare(Robot.load("manip3"), rate=10.0)
>>> max(max(d) for d in result["max_difference"].values()) < 1e-9
True
"""

from __future__ import annotations

import io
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
