"""The plants' experiments: swing-up and balance on the simulated plant, ten plants varied about
the file's, with the document's figures beside manip's.

``swingup`` (rotary and cart pendulum): the energy swing-up, the catch, LQR balancing and a push;
``balance`` (two-wheeled robot): the LQR from a 0.2 rad tilt and the thesis's PID (24, 8, 15)
after a push, on the thesis's cart-pole and on the physical model with rolling.

Every run is at the document's sample rate with its sensors and actuator (quantisation, noise,
delay, dead zone, saturation); the controller's model is the file's, the plant a varied one
(masses and inertias +-10 %, friction +-20 %, input gain +-10 %; run 0 is the nominal plant).
What the documents say beside the runs is :mod:`manip.analysis.plant_findings`'s.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from manip.control import plants as control
from manip.model.plant import PlantModel
from manip.model.plant_params import PlantParams
from manip.sim.sampled_plant import Push, Trace, simulate_plant


def varied(params: PlantParams, rng: np.random.Generator) -> PlantParams:
    """A plant like ``params``: each link's mass and inertia x U(0.9, 1.1), each joint's
    friction x U(0.8, 1.2), the input's gain x U(0.9, 1.1)."""
    links = []
    for link in params.links:
        s = rng.uniform(0.9, 1.1)
        ixx, iyy, izz, ixy, ixz, iyz = (v * s for v in link.inertia)
        links.append(dataclasses.replace(link, mass=link.mass * s, inertia=(ixx, iyy, izz, ixy, ixz, iyz)))
    joints = []
    for j in params.joints:
        s = rng.uniform(0.8, 1.2)
        f = j.friction
        joints.append(
            dataclasses.replace(
                j, friction=dataclasses.replace(f, viscous=f.viscous * s, coulomb=f.coulomb * s, static=f.static * s)
            )
        )
    inp = dataclasses.replace(params.input, gain=params.input.gain * rng.uniform(0.9, 1.1))
    return dataclasses.replace(params, links=tuple(links), joints=tuple(joints), input=inp)


def plants(name: str, runs: int, seed: int = 0) -> list[PlantModel]:
    model = PlantModel.load(name)
    rng = np.random.default_rng(seed)
    return [model] + [PlantModel(varied(model.params, rng)) for _ in range(runs - 1)]


def tilt(plant: PlantModel, z) -> np.ndarray:
    """The pendulum's angle from upright, wrapped [rad] (N,)."""
    return np.array([control.wrap(v - plant.upright) for v in np.asarray(z)[:, plant.passive_index]])


# --------------------------------------------------------------------------- swing-up


@dataclasses.dataclass
class SwingUpRun:
    """One swing-up: ``time_to_upright`` [s] (the catch that lasted; nan if none), the energy
    overshoot (largest energy before it, share of ``2 m g l`` above upright's), the largest
    excursion of the arm [rad] or cart [m], the balance RMS [rad] over the 2 s before the push,
    whether the pendulum was balanced again over the run's last second (caught again if it
    fell), and the catches."""

    time_to_upright: float
    energy_overshoot: float
    excursion: float
    balance_rms: float
    recovered: bool
    catches: int
    stopped: str

    @property
    def balanced(self) -> bool:
        return math.isfinite(self.time_to_upright) and not self.stopped


def swingup_run(
    model: PlantModel, plant: PlantModel, seed: int = 0, bang_bang: bool = False
) -> tuple[SwingUpRun, Trace]:
    times = control.plant_kind(model).swing_times
    if times is None:
        raise ValueError(f"a {model.params.kind} has no swing-up (it starts upright)")
    push_at, duration = times
    settings = control.swing_settings(model, bang_bang=bang_bang)
    ctl = control.SwingUpAndBalance(
        model, control.EnergySwingUp(model, settings), control.StateFeedback(model, control.lqr_gain(model))
    )
    impulse = np.zeros(model.nz)
    impulse[model.passive_index] = 0.5 * model.pendulum_inertia  # a tap worth 0.5 rad/s
    trace = simulate_plant(
        plant,
        ctl,
        np.zeros(model.nz),
        duration,
        seed=seed,
        pushes=(Push(push_at, tuple(impulse)),),
        mode_of=lambda: ctl.mode,
    )
    off = tilt(model, trace.z)
    before = trace.t < push_at
    swinging = np.where(trace.mode[before] == 0)[0]
    caught = float(trace.t[swinging[-1] + 1]) if len(swinging) and swinging[-1] + 1 < before.sum() else math.nan
    p = model.passive_index
    energy = np.array([model.pendulum_energy(b, bd) for b, bd in zip(trace.z[:, p], trace.zd[:, p])])
    upto = trace.t < (caught if math.isfinite(caught) else push_at)
    overshoot = float(energy[upto].max() / (2 * model.pendulum_mgl)) if upto.any() else math.nan
    window = (trace.t >= push_at - 2.0) & before
    rms = float(np.sqrt(np.mean(off[window] ** 2))) if window.any() and trace.mode[window].all() else math.nan
    late = trace.t >= trace.t[-1] - 1.0
    recovered = bool(trace.t[-1] >= duration - 2 / model.params.rate and trace.mode[late].all() and not trace.stopped)
    excursion = float(np.abs(trace.z[:, model.actuated_coordinate]).max())
    run = SwingUpRun(caught, overshoot, excursion, rms, recovered, ctl.catches, trace.stopped)
    return run, trace


# --------------------------------------------------------------------------- balance


@dataclasses.dataclass
class BalanceRun:
    """One balance run: settling time [s] (the last time the tilt was beyond 5 % of its
    largest), the position's offset at the end [m], the largest input, whether it held."""

    controller: str
    settling: float
    offset: float
    largest_input: float
    held: bool


def balance_run(
    model: PlantModel,
    plant: PlantModel,
    controller: str,
    seed: int = 0,
    tilt0: float = 0.2,
    push: float = 0.0,
    duration: float = 20.0,
) -> tuple[BalanceRun, Trace]:
    """``controller``: "lqr" from a ``tilt0`` [rad] start, or "pid" (the thesis's gains) from
    upright with a push worth ``push`` [rad/s] of tilt rate at 0.5 s."""
    if controller == "lqr":
        ctl: object = control.Balance(model, control.StateFeedback(model, control.lqr_gain(model)))
    else:
        k = model.params.constant
        to_input = control.force_to_duty(model) if model.params.input.kind == "pwm" else None
        ctl = control.TiltPID(model, k("pid_kp"), k("pid_ki"), k("pid_kd"), to_input=to_input)
    z0 = model.upright_pose()
    z0[model.passive_index] += tilt0
    impulse = np.zeros(model.nz)
    impulse[model.passive_index] = push * model.pendulum_inertia
    pushes = (Push(0.5, tuple(impulse)),) if push else ()
    trace = simulate_plant(plant, ctl, z0, duration, seed=seed, pushes=pushes)  # type: ignore[arg-type]
    off = np.abs(tilt(model, trace.z))
    big = np.where(off > 0.05 * off.max())[0]
    settling = float(trace.t[big[-1]]) if len(big) else 0.0
    held = not trace.stopped and off[-1] < 0.05
    scale = 1.0 if model.params.input.kind == "force" else 1.0 / model.params.input.limit
    return BalanceRun(controller, settling, float(trace.z[-1, 0]), float(np.abs(trace.u).max() * scale), held), trace


def figure(traces: list[tuple[str, PlantModel, Trace]], path: Path, title: str) -> Path:
    """The runs' tilt, actuated coordinate and input against time, one column per run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, len(traces), figsize=(5 * len(traces), 7), sharex="col", squeeze=False)
    for col, (label, plant, tr) in enumerate(traces):
        axes[0, col].plot(tr.t, np.degrees(tilt(plant, tr.z)))
        axes[0, col].set_ylabel("tilt from upright [deg]")
        axes[0, col].set_title(label)
        unit = "m" if plant.params.joints[0].type == "prismatic" else "rad"
        axes[1, col].plot(tr.t, tr.z[:, plant.actuated_coordinate])
        axes[1, col].set_ylabel(f"{plant.coordinates[plant.actuated_coordinate]} [{unit}]")
        axes[2, col].plot(tr.t, tr.u)
        axes[2, col].set_ylabel(f"input [{'N' if plant.params.input.kind == 'force' else 'u'}]")
        axes[2, col].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path
