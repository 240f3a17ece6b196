"""The thesis's control experiments on the simulated arm and rig (Tables 3 and 20).

Each experiment runs its movement several times per controller under a stated, seeded
mismatch between plant and model and a seeded measurement noise, and reports the MSE
of every run per joint and their mean. The simulation reproduces the thesis's setting,
not its hardware: expect its ranking of the controllers, not its absolute numbers
(parameters.md §7, §9).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from manip.model.robot import Robot
from manip.motion.trajectory import movement
from manip.sim import Mismatch, SimOptions, simulate

THESIS_TABLE_20 = {"pid": [4.6e-5, 1.58e-4, 1.05e-4], "ff": [2.0e-4, 2.38e-5, 8.42e-6]}  # rad^2
THESIS_TABLE_3 = {"pid": [5.881e-4], "static": [5.003e-4], "dynamic": [3.276e-5]}  # rad^2


@dataclass(frozen=True)
class ExperimentSetup:
    """What an experiment runs: controllers (name -> feedforward mode), runs, plant, noise."""

    robot: str
    movement: str
    controllers: dict
    runs: int
    mismatch: Mismatch
    noise_std: float  #: [rad] per encoder reading
    seed: int
    thesis: dict

    def describe(self) -> str:
        return (
            f"{self.runs} runs per controller; plant vs model: {self.mismatch.describe()}; "
            f"encoder quantization + noise {self.noise_std:g} rad (seeds {self.seed}..{self.seed + self.runs - 1})"
        )


ARM = ExperimentSetup(
    robot="manip3",
    movement="comparison",
    controllers={"pid": "none", "ff": "dynamic"},
    runs=10,
    mismatch=Mismatch(mass=1.15, inertia=1.15, friction=1.3, cable_spring=1.5),
    noise_std=1e-4,
    seed=2013,
    thesis=THESIS_TABLE_20,
)

RIG = ExperimentSetup(
    robot="test_rig",
    movement="test",
    controllers={"pid": "none", "static": "static", "dynamic": "dynamic"},
    runs=10,
    mismatch=Mismatch(mass=1.1, inertia=1.1, friction=1.2),
    noise_std=1e-4,
    seed=2013,
    thesis=THESIS_TABLE_3,
)

SETUPS = {"arm": ARM, "rig": RIG}


@dataclass(frozen=True)
class ExperimentResult:
    setup: ExperimentSetup
    mse: dict  #: controller -> (runs, n) [rad^2]
    first_runs: dict  #: controller -> SimResult of run 1 (for the figures)

    def mean_mse(self, controller: str) -> np.ndarray:
        return self.mse[controller].mean(axis=0)

    def as_dict(self) -> dict:
        out = {
            name: {"mse": self.mse[name].tolist(), "mean_mse": self.mean_mse(name).tolist()}
            for name in self.setup.controllers
        }
        out["setup"] = {
            "robot": self.setup.robot,
            "movement": self.setup.movement,
            "runs": self.setup.runs,
            "mismatch": dataclasses.asdict(self.setup.mismatch),
            "noise_std": self.setup.noise_std,
            "seed": self.setup.seed,
            "feedforward": {
                k: v if isinstance(v, str) else "dynamic (identified model)" for k, v in self.setup.controllers.items()
            },
        }
        # the thesis has no figure for the identified controller: null, not NaN (invalid JSON)
        out["thesis_mean_mse"] = {
            k: [v if math.isfinite(v) else None for v in values] for k, values in self.setup.thesis.items()
        }
        return out


def run(setup: ExperimentSetup, runs: int | None = None, model_params: Path | None = None) -> ExperimentResult:
    """Run every controller ``runs`` times (default: the setup's) and collect the MSEs.

    ``model_params``: an identified model overlay (``manip identify``); it adds the
    controller ``ff_identified`` (PID + feedforward from the identified model).
    """
    from manip.control.controllers import Feedforward

    setup = setup if runs is None else dataclasses.replace(setup, runs=runs)
    robot = Robot.load(setup.robot)
    if model_params is not None:
        from manip.analysis.identify import IdentifiedModel

        identified = Feedforward(robot, "dynamic", identified=IdentifiedModel.load(robot, Path(model_params)))
        controllers = dict(setup.controllers) | {"ff_identified": identified}
        thesis = dict(setup.thesis) | {"ff_identified": [float("nan")] * robot.nq}
        setup = dataclasses.replace(setup, controllers=controllers, thesis=thesis)
    traj = movement(robot.params, setup.movement, robot.params.control.rate)
    mse, first = {}, {}
    for name, mode in setup.controllers.items():
        rows = []
        for k in range(setup.runs):
            options = SimOptions(noise_std=setup.noise_std, seed=setup.seed + k)
            result = simulate(robot, traj, mode, setup.mismatch, options)
            rows.append(result.mse)
            if k == 0:
                first[name] = result
        mse[name] = np.array(rows)
    return ExperimentResult(setup, mse, first)


TABLE_WIDTH = 100  #: [characters] the widest line :func:`table` writes


def table(result: ExperimentResult) -> str:
    """The MSE table (analogue of Table 20 / Table 3) within :data:`TABLE_WIDTH` columns.

    A row per controller and source (this simulation: mean ± standard deviation over the
    runs; the thesis's mean, or "none" where the thesis has no such controller), a column
    per joint, then the ratios of the means to the first controller's. MSE in rad^2."""
    setup = result.setup
    names = Robot.load(setup.robot).joint_names
    label_width, cell_width = 26, 22
    lines = [*_wrap(f"{setup.robot}: {setup.movement} movement. {setup.describe()}"), ""]
    lines.append(f"tracking MSE per joint [rad^2]: simulation mean ± standard deviation of {setup.runs} runs")
    lines.append("")
    lines.append(" " * label_width + "".join(f"{name:>{cell_width}}" for name in names))
    for controller in setup.controllers:
        runs = result.mse[controller]
        spread = runs.std(axis=0, ddof=1) if len(runs) > 1 else np.zeros(len(names))
        cells = [f"{m:.3e} ± {s:.1e}" for m, s in zip(runs.mean(axis=0), spread)]
        lines.append(f"{controller:<14}{'simulation':<12}" + "".join(f"{c:>{cell_width}}" for c in cells))
        thesis = [_sci(v) for v in setup.thesis[controller]]
        lines.append(f"{'':<14}{'thesis':<12}" + "".join(f"{c:>{cell_width}}" for c in thesis))
    base = list(setup.controllers)[0]
    if len(setup.controllers) > 1:
        lines.append("")
        lines.append(f"ratio of the mean MSEs, {base} / each (above 1: better than {base}):")
        lines.append(" " * label_width + "".join(f"{name:>{cell_width}}" for name in names))
        for controller in list(setup.controllers)[1:]:
            sim = result.mean_mse(base) / result.mean_mse(controller)
            thesis = np.array(setup.thesis[base]) / np.array(setup.thesis[controller])
            lines.append(f"{controller:<14}{'simulation':<12}" + "".join(f"{_ratio(v):>{cell_width}}" for v in sim))
            lines.append(f"{'':<14}{'thesis':<12}" + "".join(f"{_ratio(v):>{cell_width}}" for v in thesis))
    return "\n".join(lines)


def _sci(value: float) -> str:
    return f"{value:.3e}" if math.isfinite(value) else "none"


def _ratio(value: float) -> str:
    if not math.isfinite(value):
        return "none"
    return f"{value:.1f}x" if value < 1000 else f"{value:,.0f}x"


def _wrap(text: str) -> list[str]:
    import textwrap

    return textwrap.wrap(text, TABLE_WIDTH)


def figures(result: ExperimentResult, directory: Path) -> list[Path]:
    """The experiment's figure as ``experiment_<robot>.png`` in ``directory``."""
    from manip.analysis.plotting import save

    return [save(figure(result), Path(directory) / f"experiment_{result.setup.robot}.png")]


def figure(result: ExperimentResult):
    """Reference vs actual position, tracking error and action value per joint (thesis Fig.
    30-37, 12-14) of run 1 of each controller: a matplotlib Figure, laid out (constrained)."""
    from manip.analysis.plotting import pyplot

    plt = pyplot()
    setup = result.setup
    names = Robot.load(setup.robot).joint_names
    n = len(names)
    fig, axes = plt.subplots(n, 3, figsize=(14, 3.2 * n), squeeze=False, sharex=True, layout="constrained")
    for i in range(n):
        ref = next(iter(result.first_runs.values()))
        axes[i, 0].plot(ref.t, ref.q_ref[:, i], "k--", linewidth=1.5, label="reference")
        for name, sim in result.first_runs.items():
            axes[i, 0].plot(sim.t, sim.q[:, i], label=name)
            axes[i, 1].plot(sim.t, sim.error[:, i] * 1e3, label=name)
            axes[i, 2].plot(sim.t, sim.u[:, i], label=name)
        axes[i, 0].set_ylabel(f"{names[i]} [rad]")
        axes[i, 1].set_ylabel("error [mrad]")
        axes[i, 2].set_ylabel("action value [V]")
        for ax in axes[i]:
            ax.grid(alpha=0.3)
    axes[0, 0].set_title("position: reference and actual")
    axes[0, 1].set_title("tracking error")
    axes[0, 2].set_title("action value (drive voltage)")
    axes[0, 0].legend(fontsize=8)
    axes[0, 2].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(f"{setup.robot}: {setup.movement} movement, run 1 ({setup.mismatch.describe()})", fontsize=10)
    return fig
