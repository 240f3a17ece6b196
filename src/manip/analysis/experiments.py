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

from manip.analysis.plotting import pyplot, save
from manip.analysis.sweep import Progress, run_tasks
from manip.control.controllers import DutyCycle, Feedforward, gains_matrix
from manip.errors import InputError
from manip.model.dynamics.identified import IdentifiedModel
from manip.model.robot import Robot
from manip.motion.trajectory import movement, rest_to_rest
from manip.sim import Mismatch, SimOptions, simulate

THESIS_TABLE_20 = {"pid": [4.6e-5, 1.58e-4, 1.05e-4], "ff": [2.0e-4, 2.38e-5, 8.42e-6]}  # rad^2
THESIS_TABLE_3 = {"pid": [5.881e-4], "static": [5.003e-4], "dynamic": [3.276e-5]}  # rad^2
THESIS_RUN_SPREAD = 0.03  #: the runs of the thesis's Table 3 spread about +-3 % about their mean

#: The one reading of the thesis's unknowns that puts every simulated PID figure of both
#: tables within 3x of the thesis's at once (docs/fidelity.md, `manip experiment calibrate`):
#: the Table 19 / Table 2 gains x 11.22, the comparison movement's segments 1.5 s, the
#: rig's 4 s (worst factor 2.56). The nearest unit, a duty cycle of 24 V (DUTY_VOLTS), scores 5.9.
CALIBRATED_GAIN_SCALE = 11.22
CALIBRATED_SEGMENTS = {"manip3": 1.5, "test_rig": 4.0}  #: [s]

#: The duty-cycle reading (docs/fidelity.md): the controller's output is a duty cycle, one
#: unit the supply's volts. Its feedforward is the thesis's own path: the model torque "reduced
#: in ratio of gear constant" by a gain block of 1/31 (chapters 4 and 6); in the rig's dynamic
#: compensator the "effect of static compensation is strengthened by a factor of 5,6" (§4.4).
DUTY_VOLTS = 24.0  #: [V per unit] the arm's and the rig's supply
DUTY_VOLTS_P1P2 = 28.0  #: [V per unit] P1/P2 measured up to 28 V (Table 7): their supply, read as such
THESIS_FF_GEAR = 31.0  #: the thesis's 1/31 gain block in the feedforward path
THESIS_GRAVITY_STRENGTHENING = 5.6  #: the gravity part of the rig's dynamic compensator, §4.4
#: the friction each thesis feedforward used: Table 18's viscous + Coulomb (arm), b = 5.5 (rig)
THESIS_FF_FRICTION = {"manip3": "table18_coulomb_viscous", "test_rig": "thesis_rig_viscous"}


@dataclass(frozen=True)
class RunVariation:
    """What differs between the runs of an experiment, as on a real arm; drawn per run from
    the run's seed. ``friction``: relative standard deviation of the plant's friction;
    ``cable_rest`` [rad]: standard deviation of the cable's rest angle (its preload), when
    a cable is modelled; ``start`` [rad]: of the start pose's offset from the movement's
    first point, per joint."""

    friction: float = 0.03
    cable_rest: float = 0.1
    start: float = 0.002

    def draw(self, seed: int, mismatch: Mismatch, n: int) -> tuple[Mismatch, tuple[float, ...]]:
        rng = np.random.default_rng(seed)
        friction = mismatch.friction * max(0.0, 1.0 + self.friction * rng.standard_normal())
        rest = mismatch.cable_rest + (self.cable_rest * rng.standard_normal() if mismatch.cable_spring else 0.0)
        offset = tuple(float(v) for v in self.start * rng.standard_normal(n))
        return dataclasses.replace(mismatch, friction=friction, cable_rest=rest), offset

    def describe(self) -> str:
        return (
            f"per run: friction ±{self.friction:.0%}, cable preload ±{self.cable_rest:g} rad, "
            f"start pose ±{self.start * 1e3:g} mrad (standard deviations)"
        )


@dataclass(frozen=True)
class ExperimentSetup:
    """What an experiment runs: controllers (name -> feedforward mode), runs, plant, noise.

    ``ff_friction``: the friction set the dynamic feedforward uses (default the drives');
    ``gain_scale``: the file's PID gains times this, one factor or one per joint;
    ``segment_duration`` [s]: the movement's segments (default the file's)."""

    robot: str
    movement: str
    controllers: dict
    runs: int
    mismatch: Mismatch
    noise_std: float  #: [rad] per encoder reading
    seed: int
    thesis: dict
    variation: RunVariation = RunVariation()
    variant: str = "default"
    ff_friction: str | None = None
    gain_scale: float | tuple[float, ...] = 1.0
    segment_duration: float | None = None

    def gains(self, robot: Robot) -> np.ndarray:
        """The PID gains (n, 3) the runs use: the file's times the gain scale."""
        return (
            gains_matrix(robot.params) * np.broadcast_to(np.asarray(self.gain_scale, dtype=float), (robot.nq,))[:, None]
        )

    def describe(self) -> str:
        text = (
            f"{self.runs} runs per controller; plant vs model: {self.mismatch.describe()}; "
            f"encoder quantization + noise {self.noise_std:g} rad (seeds {self.seed}..{self.seed + self.runs - 1}); "
            f"{self.variation.describe()}"
        )
        if self.variant != "default":
            text += f". Variant {self.variant}: {VARIANTS[self.variant][0]}"
        return text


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

#: Named variants of the experiments: (what changes, the changes). `manip experiment arm
#: --variant NAME`.
VARIANTS: dict[str, tuple[str, dict]] = {
    "table18-friction": (
        "the feedforward uses the thesis's hand-tuned Table 18 friction (viscous only) instead of the drives' "
        "model: it reproduces the thesis's column ranking (PID better), and ruins the elbow's",
        {"ff_friction": "table18_viscous"},
    ),
    "stiff-cable": (
        "the column's cable 5 N m/rad instead of 1.5: PID and PID + feedforward tie on the column",
        {"mismatch": Mismatch(mass=1.15, inertia=1.15, friction=1.3, cable_spring=5.0)},
    ),
    "calibrated": (
        f"gains x{CALIBRATED_GAIN_SCALE:g} and the segment durations of docs/fidelity.md, the one reading "
        "that puts both tables' PID figures within 3x of the thesis's",
        {"gain_scale": CALIBRATED_GAIN_SCALE},
    ),
    "duty-cycle": (
        f"the controller's output read as a duty cycle of the {DUTY_VOLTS:g} V supply: gains x{DUTY_VOLTS:g}; the "
        f"thesis's own feedforward (model torque / {THESIS_FF_GEAR:g}, the rig's dynamic one with gravity x{THESIS_GRAVITY_STRENGTHENING:g}, "
        "the thesis's friction, x the volts of a unit); *_model: the drive model's exact voltage beside it",
        {"gain_scale": DUTY_VOLTS},
    ),
    "duty-cycle-28": (
        f"as duty-cycle, with P1/P2 (column, shoulder) a duty cycle of {DUTY_VOLTS_P1P2:g} V (Table 7 drove them to "
        f"{DUTY_VOLTS_P1P2:g} V) and P3 of {DUTY_VOLTS:g} V",
        {"gain_scale": (DUTY_VOLTS_P1P2, DUTY_VOLTS_P1P2, DUTY_VOLTS)},
    ),
}


def _duty_cycle(setup: ExperimentSetup, volts: tuple[float, ...]) -> dict:
    """The controllers and thesis figures of a duty-cycle variant: each feedforward of the
    setup as the thesis built it (under its own name, with the thesis's figure), and the
    drive model's exact one beside it (``<name>_model``, no thesis figure)."""
    friction = THESIS_FF_FRICTION[setup.robot]
    controllers: dict = {}
    thesis: dict = {}
    for name, mode in setup.controllers.items():
        if mode == "none":
            controllers[name], thesis[name] = mode, setup.thesis[name]
            continue
        strengthening = THESIS_GRAVITY_STRENGTHENING if (mode == "dynamic" and setup.robot == "test_rig") else 1.0
        controllers[name] = ("duty", mode, friction, strengthening, volts)
        thesis[name] = setup.thesis[name]
        controllers[f"{name}_model"], thesis[f"{name}_model"] = mode, [float("nan")] * len(volts)
    return {"controllers": controllers, "thesis": thesis}


def with_variant(setup: ExperimentSetup, name: str) -> ExperimentSetup:
    """``setup`` changed as the variant ``name`` says (``default``: unchanged)."""
    if name == "default":
        return setup
    if name not in VARIANTS:
        raise InputError(f"no experiment variant {name!r}; variants: default, {', '.join(VARIANTS)}")
    changes = dict(VARIANTS[name][1])
    if name.startswith("duty-cycle"):
        n = Robot.load(setup.robot).nq
        per_drive = np.atleast_1d(np.asarray(changes["gain_scale"], dtype=float))
        if len(per_drive) not in (1, n):  # per P1, P2, P3: the rig's one drive is a P3 (the last)
            per_drive = per_drive[-n:]
        volts = tuple(float(v) for v in np.broadcast_to(per_drive, (n,)))
        changes = {"gain_scale": volts, **_duty_cycle(setup, volts)}
    elif name == "calibrated":
        changes["segment_duration"] = CALIBRATED_SEGMENTS[setup.robot]
    elif "ff_friction" in changes:
        try:
            Robot.load(setup.robot).params.friction(changes["ff_friction"])
        except InputError:
            raise InputError(
                f"the variant {name!r} is for the arm: {setup.robot}'s parameter file has no friction set "
                f"{changes['ff_friction']!r}"
            ) from None
    elif "mismatch" in changes and not setup.mismatch.cable_spring:
        raise InputError(f"the variant {name!r} changes the column's cable, and {setup.robot} has none")
    return dataclasses.replace(setup, variant=name, **changes)


@dataclass(frozen=True)
class ExperimentResult:
    setup: ExperimentSetup
    mse: dict  #: controller -> (runs, n) [rad^2]
    first_runs: dict  #: controller -> SimResult of run 1 (for the figures)

    def mean_mse(self, controller: str) -> np.ndarray:
        return self.mse[controller].mean(axis=0)

    def spread(self, controller: str) -> np.ndarray:
        """Relative standard deviation (n,) of the runs' MSE about their mean."""
        runs = self.mse[controller]
        if len(runs) < 2:
            return np.zeros(runs.shape[1])
        return runs.std(axis=0, ddof=1) / runs.mean(axis=0)

    def as_dict(self) -> dict:
        out: dict = {
            name: {
                "mse": self.mse[name].tolist(),
                "mean_mse": self.mean_mse(name).tolist(),
                "relative_spread": self.spread(name).tolist(),
            }
            for name in self.setup.controllers
        }
        out["setup"] = {
            "robot": self.setup.robot,
            "movement": self.setup.movement,
            "variant": self.setup.variant,
            "runs": self.setup.runs,
            "mismatch": dataclasses.asdict(self.setup.mismatch),
            "variation": dataclasses.asdict(self.setup.variation),
            "noise_std": self.setup.noise_std,
            "seed": self.setup.seed,
            "gain_scale": self.setup.gain_scale,
            "feedforward": {k: describe_controller(v) for k, v in self.setup.controllers.items()},
        }
        # the thesis has no figure for the identified controller: null, not NaN (invalid JSON)
        out["thesis_mean_mse"] = {
            k: [v if math.isfinite(v) else None for v in values] for k, values in self.setup.thesis.items()
        }
        out["agreement"] = [dataclasses.asdict(a) for a in agreement(self)]
        return out


def describe_controller(spec) -> str:
    """A controller's feedforward in words (a mode, an identified model, the thesis's own path)."""
    if isinstance(spec, str):
        return spec
    if spec[0] == "identified":
        return f"dynamic (identified model {spec[1]})"
    _, mode, friction, strengthening, volts = spec
    times = f", its gravity x {strengthening:g}," if strengthening != 1 else ""
    return f"{mode} as the thesis built it: torque ({friction}){times} / {THESIS_FF_GEAR:g}, one unit = {list(volts)} V"


@dataclass(frozen=True)
class Agreement:
    """Whether the simulation ranks two controllers on a joint as the thesis does."""

    joint: str
    better: str  #: the controller with the lower MSE in the thesis
    worse: str
    simulation_ratio: float  #: mean MSE of ``worse`` / of ``better`` in the simulation (> 1: the order holds)
    thesis_ratio: float  #: the same of the thesis's means (> 1 by the choice of names)
    agrees: bool


def agreement(result: ExperimentResult) -> list[Agreement]:
    """For every joint and pair of controllers the thesis has figures for: the thesis's
    order (lower MSE first) and whether the simulation's is the same."""
    setup = result.setup
    names = Robot.load(setup.robot).joint_names
    known = [c for c in setup.controllers if all(math.isfinite(v) for v in setup.thesis[c])]
    out = []
    for j, joint in enumerate(names):
        for i, a in enumerate(known):
            for b in known[i + 1 :]:
                ta, tb = setup.thesis[a][j], setup.thesis[b][j]
                better, worse = (a, b) if ta <= tb else (b, a)
                thesis_ratio = max(ta, tb) / min(ta, tb)
                sim = result.mean_mse(worse)[j] / result.mean_mse(better)[j]
                out.append(Agreement(joint, better, worse, float(sim), float(thesis_ratio), bool(sim > 1.0)))
    return out


def agreement_lines(result: ExperimentResult) -> list[str]:
    """The agreement in words, a line per joint and pair, and a count."""
    found = agreement(result)
    table = "Table 20" if result.setup.robot == "manip3" else "Table 3"
    lines = [f"ranking against the thesis's {table} (per joint, each pair of controllers):"]
    for a in found:
        verdict = "agrees" if a.agrees else "DISAGREES"
        thesis = f"  {a.joint:<9} thesis: {a.better} better than {a.worse} ({a.thesis_ratio:.1f}x);"
        simulation = "simulation: " + (
            f"the same ({a.simulation_ratio:.1f}x)" if a.agrees else f"{a.worse} better ({1 / a.simulation_ratio:.1f}x)"
        )
        line = f"{thesis} {simulation} -> {verdict}"
        if len(line) > 100:  # the text stays within 100 columns
            lines.append(thesis)
            line = f"  {'':<9} {simulation} -> {verdict}"
        lines.append(line)
    agree = sum(a.agrees for a in found)
    lines.append(f"  {agree} of {len(found)} rankings agree with the thesis")
    return lines


def run(
    setup: ExperimentSetup,
    runs: int | None = None,
    model_params: Path | None = None,
    workers: int = 1,
    engine: str = "processes",
    progress: bool = False,
) -> ExperimentResult:
    """Run every controller ``runs`` times (default: the setup's) and collect the MSEs.

    Run k of every controller meets the same plant (seed + k draws its friction, cable
    preload and start pose, :class:`RunVariation`) and the same encoder noise.
    ``model_params``: an identified model overlay (``manip identify``); it adds the
    controller ``ff_identified`` (PID + feedforward from the identified model).
    ``workers``, ``engine``: the runs in parallel (:mod:`manip.analysis.sweep`); the
    numbers do not depend on them. ``progress``: a count on the terminal.
    """
    setup = setup if runs is None else dataclasses.replace(setup, runs=runs)
    if model_params is not None:
        robot = Robot.load(setup.robot)
        thesis = dict(setup.thesis) | {"ff_identified": [float("nan")] * robot.nq}
        identified = ("identified", str(Path(model_params)))
        _controller(robot, identified, None)  # a bad overlay is refused here, before any run
        setup = dataclasses.replace(
            setup, controllers=dict(setup.controllers) | {"ff_identified": identified}, thesis=thesis
        )
    tasks = [(setup, name, k) for name in setup.controllers for k in range(setup.runs)]
    counter = Progress(f"{setup.robot} runs", len(tasks)) if progress else None
    outcomes = run_tasks(_one_run, tasks, workers, engine, progress=counter)
    mse: dict[str, list] = {}
    first: dict = {}
    for (_, name, k), (row, result) in zip(tasks, outcomes):
        mse.setdefault(name, []).append(row)
        if k == 0:
            first[name] = result
    return ExperimentResult(setup, {name: np.array(rows) for name, rows in mse.items()}, first)


def _controller(robot: Robot, spec, ff_friction: str | None):
    """A feedforward mode, or the Feedforward a spec asks for (built where the run runs)."""
    if isinstance(spec, tuple) and spec[0] == "identified":
        return Feedforward(robot, "dynamic", identified=IdentifiedModel.load(robot, Path(spec[1])))
    if isinstance(spec, tuple) and spec[0] == "duty":
        _, mode, friction, strengthening, volts = spec
        duty = DutyCycle(volts, THESIS_FF_GEAR, strengthening)
        return Feedforward(robot, mode, friction=friction, sign_width=0.0, duty=duty)
    if spec == "dynamic":
        return Feedforward(robot, "dynamic", friction=ff_friction)
    return spec


def _one_run(setup: ExperimentSetup, name: str, k: int):
    """Run k of one controller: its MSE (n,), and the whole result for run 1 (the figures)."""
    robot = Robot.load(setup.robot)
    rate = robot.params.control.rate
    if setup.segment_duration is None:
        traj = movement(robot.params, setup.movement, rate)
    else:
        traj = rest_to_rest(robot.params.movements[setup.movement].poses, setup.segment_duration, rate)
    plant, offset = setup.variation.draw(setup.seed + k, setup.mismatch, robot.nq)
    options = SimOptions(noise_std=setup.noise_std, seed=setup.seed + k, start_offset=offset)
    mode = _controller(robot, setup.controllers[name], setup.ff_friction)
    result = simulate(robot, traj, mode, plant, options, gains=setup.gains(robot))
    return result.mse, (result if k == 0 else None)


TABLE_WIDTH = 100  #: [characters] the widest line :func:`table` writes


def table(result: ExperimentResult) -> str:
    """The MSE table (analogue of Table 20 / Table 3) within :data:`TABLE_WIDTH` columns.

    A row per controller and source (this simulation: mean and the runs' relative spread;
    the thesis's mean, or "none" where the thesis has no such controller), a column per
    joint, the ratios of the means to the first controller's, then whether each ranking
    agrees with the thesis's. MSE in rad^2."""
    setup = result.setup
    names = Robot.load(setup.robot).joint_names
    label_width, cell_width = 26, 22
    lines = [*_wrap(f"{setup.robot}: {setup.movement} movement. {setup.describe()}"), ""]
    lines.append(f"tracking MSE per joint [rad^2]: simulation mean ± relative spread of {setup.runs} runs")
    lines.append(f"(the thesis's Table 3 runs spread about ±{THESIS_RUN_SPREAD:.0%})")
    lines.append("")
    lines.append(" " * label_width + "".join(f"{name:>{cell_width}}" for name in names))
    for controller in setup.controllers:
        cells = [f"{m:.3e} ± {s:.1%}" for m, s in zip(result.mean_mse(controller), result.spread(controller))]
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
        lines.append("")
        lines += agreement_lines(result)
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
    return [save(figure(result), Path(directory) / f"experiment_{result.setup.robot}.png")]


def figure(result: ExperimentResult):
    """Reference vs actual position, tracking error and action value per joint (thesis Fig.
    30-37, 12-14) of run 1 of each controller: a matplotlib Figure, laid out (constrained)."""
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
