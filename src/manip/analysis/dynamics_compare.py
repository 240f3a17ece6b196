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

from manip.analysis.plotting import pyplot, save
from manip.errors import InputError
from manip.files import read_text
from manip.model.robot import Robot
from manip.motion.trajectory import movement

#: The outside reference of the checkout (manip3, the comparison movement at 100 Hz)
SHIPPED_REFERENCE = Path(__file__).resolve().parents[3] / "data" / "thesis" / "reference_torques.csv"
SHIPPED_REFERENCE_RATE = 100.0  #: [Hz]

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
        result["reference_tau"] = ref["tau"]
        result["reference"] = {
            m: np.abs(robot.inverse_dynamics(*states, method=m) - ref["tau"]).max(axis=0).tolist()
            for m in METHOD_LABELS
        }
    return result


def load_reference(path: Path) -> dict:
    """The outside reference CSV: t, q1..3, dq1..3, ddq1..3, tau1..3 (N m)."""
    try:
        data = np.loadtxt(io.StringIO(read_text(path, "reference torque file")), delimiter=",", skiprows=1, ndmin=2)
    except ValueError as exc:
        raise InputError(f"{path}: cannot read the reference torques: {exc}") from None
    if data.shape[1] != 13:
        raise InputError(f"{path}: expected 13 columns (t, q, dq, ddq, tau), got {data.shape[1]}")
    return {"t": data[:, 0], "q": data[:, 1:4], "dq": data[:, 4:7], "ddq": data[:, 7:10], "tau": data[:, 10:13]}


FLOOR = 1e-17  #: [N m] differences below this are drawn at it (log scale; 0 is exact agreement)


def plot(result: dict, path: Path, joint_names) -> Path:
    """:func:`figure` saved as a PNG at ``path``."""
    return save(figure(result, joint_names), path)


def figure(result: dict, joint_names):
    """Per joint: the torques of the three methods and the outside reference (left), and
    their differences on a log scale (right: each method against RNEA, and against the
    reference when there is one), so an agreement to 1e-12 N m is visible, not hidden
    under three identical curves."""
    plt = pyplot()
    n = len(joint_names)
    fig, axes = plt.subplots(n, 2, figsize=(12, 2.6 * n + 0.6), sharex=True, squeeze=False, layout="constrained")
    styles = {"rnea": ("-", 3.0), "lagrange": ("--", 2.0), "dh": (":", 1.5)}
    t, tau = result["t"], result["tau"]
    reference = result.get("reference_tau")
    for j in range(n):
        left, right = axes[j]
        for method, label in METHOD_LABELS.items():
            style, width = styles[method]
            left.plot(t, tau[method][:, j], style, linewidth=width, label=label)
        if reference is not None:
            left.plot(t[::5], reference[::5, j], "k.", markersize=4, label="outside reference (RTB rne)")
        left.set_ylabel(f"τ{j + 1} ({joint_names[j]}) [N m]")
        differences = {
            "Lagrange - RNEA": tau["lagrange"][:, j] - tau["rnea"][:, j],
            "DH - RNEA": tau["dh"][:, j] - tau["rnea"][:, j],
        }
        if reference is not None:
            differences["RNEA - reference"] = tau["rnea"][:, j] - reference[:, j]
        for label, diff in differences.items():
            right.semilogy(t, np.maximum(np.abs(diff), FLOOR), linewidth=1.0, label=label)
        right.set_ylabel("|difference| [N m]")
        right.set_ylim(FLOOR / 2, 1e-6)
        for ax in (left, right):
            ax.grid(alpha=0.3, which="both" if ax is right else "major")
    axes[0, 0].set_title("torques: three methods" + (" and the outside reference" if reference is not None else ""))
    axes[0, 1].set_title("differences (log scale; below 1e-17 drawn at it)")
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[0, 1].legend(loc="upper right", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle("Inverse dynamics along the comparison movement (cf. thesis Fig. 25)", fontsize=11)
    return fig
