"""The plants' experiments: swing-up and balance on the simulated plant, ten plants varied about
the file's, with the document's figures beside manip's.

``swingup`` (rotary and cart pendulum): the energy swing-up, the catch, LQR balancing and a push;
``balance`` (two-wheeled robot): the LQR from a 0.2 rad tilt and the thesis's PID (24, 8, 15)
after a push, on the thesis's cart-pole and on the physical model with rolling.

Every run is at the document's sample rate with its sensors and actuator (quantisation, noise,
delay, dead zone, saturation); the controller's model is the file's, the plant a varied one
(masses and inertias +-10 %, friction +-20 %, input gain +-10 %; run 0 is the nominal plant).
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


# --------------------------------------------------------------------------- the document's own figures


def swings_to_upright(n: float, duration: float = 60.0, step: float = 1e-3) -> tuple[int, float]:
    """Eq. 4.3 (``beta'' + sin beta + v cos beta = 0``, time in ``1/omega_0``) under the
    minimum-time strategy, always full acceleration to pump, ``v = -n sign(beta' cos beta)``
    (eq. 4.7 while ``E < E0``), from rest below with the kick ``v = n``: how many times the
    pendulum turns back before it first reaches upright, and its energy there as a share of
    ``2 m g l`` (the overshoot). Fixed-step RK4 with the law held over each step (it switches;
    an adaptive solver would chatter on it)."""

    def accel(beta: float, v: float) -> float:
        return -math.sin(beta) - v * math.cos(beta)

    beta, rate, turns, last_sign = 0.0, 0.0, 0, 0.0
    for _ in range(int(duration / step)):
        drive = -rate * math.cos(beta)
        v = n * math.copysign(1.0, drive) if abs(drive) > 1e-12 else n
        k1b, k1r = rate, accel(beta, v)
        k2b, k2r = rate + 0.5 * step * k1r, accel(beta + 0.5 * step * k1b, v)
        k3b, k3r = rate + 0.5 * step * k2r, accel(beta + 0.5 * step * k2b, v)
        k4b, k4r = rate + step * k3r, accel(beta + step * k3b, v)
        beta += step / 6 * (k1b + 2 * k2b + 2 * k3b + k4b)
        rate += step / 6 * (k1r + 2 * k2r + 2 * k3r + k4r)
        if rate and last_sign and math.copysign(1.0, rate) != last_sign:
            turns += 1
        last_sign = math.copysign(1.0, rate) if rate else last_sign
        if abs(abs(beta) - math.pi) < 1e-3 or abs(beta) > math.pi:
            break
    energy = 0.5 * rate**2 - math.cos(beta) - 1.0
    return turns, float(energy / 2.0)


def report_poles_hold(model: PlantModel) -> tuple[bool, str]:
    """Whether pole placement at the report's poles (§4.4) balances the model from 3 deg, and
    the LQR's continuous closed-loop poles for comparison [rad/s]."""
    K = control.placed_gain(model, [-0.4, -0.9, -0.45 + 0.2j, -0.45 - 0.2j])
    z0 = model.upright_pose()
    z0[model.passive_index] += math.radians(3.0)
    trace = simulate_plant(model, control.Balance(model, control.StateFeedback(model, K)), z0, 5.0)
    held = bool(not trace.stopped and abs(tilt(model, trace.z)[-1]) < math.radians(5.0))
    Ad, Bd = control.discrete(model, model.params.rate)
    poles = np.log(np.linalg.eigvals(Ad - Bd @ control.lqr_gain(model))) * model.params.rate
    return held, ", ".join(
        f"{p.real:.1f}{p.imag:+.1f}i" if abs(p.imag) > 1e-9 else f"{p.real:.1f}"
        for p in sorted(poles, key=lambda p: p.real)
    )


@dataclasses.dataclass
class Finding:
    """One reported figure of a document and manip's: ``agrees`` None when there is nothing to
    hold it to (a qualitative statement)."""

    what: str
    document: str
    manip: str
    agrees: bool | None


def swingup_findings(model: PlantModel, runs: list[SwingUpRun]) -> list[Finding]:
    k = model.params.kind
    ok = [r for r in runs if r.balanced]
    found: list[Finding] = []
    if k == "rotary_pendulum":
        zeta = model.params.passive.friction.viscous / (2 * math.sqrt(model.pendulum_inertia * model.pendulum_mgl))
        found.append(
            Finding(
                "pendulum natural frequency",
                "7.04 rad/s (sheet 001 §2)",
                f"{model.natural_frequency:.2f} rad/s",
                abs(model.natural_frequency - 7.04) < 0.01,
            )
        )
        found.append(Finding("pendulum damping ratio", "0.0071 (setup 1)", f"{zeta:.4f}", abs(zeta - 0.0071) < 0.0002))
        single = {n: swings_to_upright(n) for n in (1.0, 1.2, 1.3, 4 / 3, 1.34, 1.4, 1.5, 2.0, 5.0)}
        threshold = min(n for n, (turns, _) in single.items() if all(single[m][0] == 0 for m in single if m >= n))
        turns_text = ", ".join(f"n={n:.2f}: {t}" for n, (t, _) in single.items())
        found.append(
            Finding(
                "single swing (Åström-Furuta)",
                "one swing for n >= 4/3 (L1021-1023, garbled; the paper's 4/3)",
                f"turns back before upright: {turns_text}; none from n = {threshold:.2f}",
                abs(threshold - 4 / 3) < 0.01,
            )
        )
        held, report_poles = report_poles_hold(model)
        found.append(
            Finding(
                "the report's balancing poles",
                "-0.4, -0.9, -0.45 +- 0.2i (§4.4, on made-up parameters)",
                f"placed on this model they {'hold' if held else 'do not hold'} the rod from 3 deg at 100 Hz; "
                f"the LQR's closed loop: {report_poles}",
                None,
            )
        )
        e2, e5 = single[2.0][1], single[5.0][1]
        found.append(
            Finding(
                "energy overshoot, minimum-time law",
                "50 % at n = 2, 200 % at n = 5 (L1029)",
                f"{100 * e2:.0f} % at n = 2, {100 * e5:.0f} % at n = 5 of 2 m g l: the same ratio, twice the figures (the normalisation is not stated)",
                abs(e5 / e2 - 4.0) < 0.1,
            )
        )
    else:
        period = 2 * math.pi / model.natural_frequency
        found.append(
            Finding(
                "hanging period, cart held",
                "1.16 s measured (Fig. 3-11 L587)",
                f"{period:.3f} s",
                abs(period - 1.16) < 0.005,
            )
        )
        poles = np.linalg.eigvals(model.linearise()[0])
        found.append(
            Finding(
                "unstable pole upright",
                "3.875 rad/s with the vendor set (sheet 000 §3)",
                f"{poles.real.max():.3f} rad/s with the consistent set (the vendor set gives 3.875)",
                None,
            )
        )
        found.append(
            Finding(
                "largest cart excursion",
                "inside the 1 m rail, length control at the ends",
                f"{max(r.excursion for r in runs):.3f} m",
                max(r.excursion for r in runs) < 0.45,
            )
        )
    found.append(
        Finding(
            "swung up and balanced",
            "no closed-loop data in the document",
            f"{len(ok)} of {len(runs)} varied plants",
            None,
        )
    )
    return found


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


def balance_findings(model: PlantModel, rows: list[tuple[BalanceRun, BalanceRun]], push: float) -> list[Finding]:
    """The thesis's figures beside the runs': ``rows`` (LQR run, PID run) per plant."""
    k = model.params.constants
    lqr0, pid0 = rows[0]
    found = [
        Finding(
            "LQR from a 0.2 rad tilt",
            f"back within about {k.get('lqr_settling', 2.0):g} s, the cart about 5 mm away, |u| <= 22 N (Fig. 6.1; never run on the robot)",
            f"{lqr0.settling:.2f} s, {1e3 * abs(lqr0.offset):.1f} mm, largest input {lqr0.largest_input:.3g}"
            + (" N" if model.params.input.kind == "force" else " of the duty"),
            lqr0.held and lqr0.settling < 3.0,
        ),
        Finding(
            "the thesis's PID (24, 8, 15) after a push",
            "settles in 12 s in the thesis's simulation, 2.2 s on the robot (L518-527)",
            (f"settles in {pid0.settling:.2f} s" if pid0.held else "does not hold") + f" (push {push:.2f} rad/s)",
            None,
        ),
        Finding(
            "held on the varied plants",
            "-",
            f"LQR {sum(a.held for a, _ in rows)} of {len(rows)}, PID {sum(b.held for _, b in rows)} of {len(rows)}",
            None,
        ),
    ]
    return found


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
