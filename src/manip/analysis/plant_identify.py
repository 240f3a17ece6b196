"""Identification of the plants where their documents stopped, on simulated experiments.

- :func:`free_swing`: the rotary report's pendulum-only experiment (§3.2.2): the arm at rest,
  the rod released, the potentiometer read at 100 Hz (its quantisation and blind zone), a
  first-order Butterworth low-pass (1.67 Hz) run forward and backward, central differences,
  and least squares on ``J_r1 beta'' + C1 beta' = -m1 g l1 sin beta`` (Table D.1).
- :func:`rotary_arm`: what the report failed at (§3.2.3, Table 3.3): the arm's inertia, its
  damping (viscous and back-EMF), Coulomb friction and input gain, from an excitation that
  keeps the arm turning one way (the report's offset plus sine, and a second offset so the
  two directions' friction shows), by least squares on the arm's row of eq. 2.19 with the
  pendulum's terms known.
- :func:`cart_friction`: the cart's friction and dead zone from force ramps and steps.

Each result carries its estimates and their standard errors (from the residual and the
regressors' covariance), so how well each parameter is determined is said, not guessed.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.signal

from manip.model.plant import PlantModel
from manip.model.plant_params import PlantParams, SensorParams
from manip.sim.sampled_plant import simulate_plant


@dataclasses.dataclass(frozen=True)
class Estimate:
    """Least-squares estimates ``value`` with their standard errors ``error`` (same units),
    by name, and the regressors' condition number."""

    names: tuple[str, ...]
    value: tuple[float, ...]
    error: tuple[float, ...]
    condition: float

    def __getitem__(self, name: str) -> float:
        return self.value[self.names.index(name)]

    def relative_error(self, name: str) -> float:
        i = self.names.index(name)
        return self.error[i] / abs(self.value[i])


def least_squares(Phi: np.ndarray, y: np.ndarray, names: tuple[str, ...]) -> Estimate:
    """``y ~ Phi theta``: estimates, standard errors ``sqrt(diag(s^2 (Phi^T Phi)^-1))``."""
    theta, *_ = np.linalg.lstsq(Phi, y, rcond=None)
    dof = max(1, len(y) - len(theta))
    s2 = float(np.sum((y - Phi @ theta) ** 2) / dof)
    cov = s2 * np.linalg.inv(Phi.T @ Phi)
    return Estimate(
        names, tuple(map(float, theta)), tuple(map(float, np.sqrt(np.diag(cov)))), float(np.linalg.cond(Phi))
    )


def zero_phase_lowpass(x: np.ndarray, cutoff: float, rate: float, passes: int = 1) -> np.ndarray:
    """A first-order Butterworth low-pass at ``cutoff`` [Hz] applied forward and backward
    (MATLAB's ``filtfilt``) ``passes`` times."""
    b, a = scipy.signal.butter(1, cutoff, fs=rate)
    for _ in range(passes):
        x = scipy.signal.filtfilt(b, a, x)
    return x


def _held_arm(plant: PlantModel):
    """A controller that commands nothing (the arm's stiction holds it)."""
    del plant
    return lambda t, reading: 0.0


def setup2(params: PlantParams) -> PlantParams:
    """The report's setup 2: its pendulum (Table D.1), its potentiometer (0.330 deg/count, a
    23 deg blind zone) and its encoder."""
    k = params.constant
    rod = params.links[1]
    m1, l1 = rod.mass, math.dist(rod.com, (0.0, 0.0, 0.0))
    j_x1 = k("J_r1_setup2") - m1 * l1**2
    rod = dataclasses.replace(rod, inertia=(j_x1, j_x1) + rod.inertia[2:])
    arm_j, pend_j = params.joints
    sensor = SensorParams(
        "potentiometer", k("pot_step_setup2"), (k("blind_start_setup2"), k("blind_end_setup2")), 0.0, 0.0
    )
    friction = dataclasses.replace(pend_j.friction, viscous=k("C1_setup2"))
    pend_j = dataclasses.replace(pend_j, sensor=sensor, friction=friction)
    return dataclasses.replace(params, links=(params.links[0], rod), joints=(arm_j, pend_j))


@dataclasses.dataclass(frozen=True)
class SwingRun:
    start: float  #: [rad] the release angle
    estimate: Estimate
    blind_samples: int  #: samples dropped: the potentiometer read nothing valid


def free_swing(
    plant: PlantModel, start: float, duration: float = 10.0, seed: int = 0, commute: bool = True
) -> SwingRun:
    """One free swing from ``start`` [rad] at rest, identified as the report did; ``commute``
    False takes the sine of the filtered angle (the bias the filter then brings is measured
    in docs/plants.md)."""
    p = plant.params
    z0 = np.zeros(plant.nz)
    z0[plant.passive_index] = start
    trace = simulate_plant(plant, _held_arm(plant), z0, duration, seed=seed)
    rate = p.rate
    beta = trace.readings[:, trace.measured.index(p.passive.name)]
    sensor = p.passive.sensor
    valid = np.ones(len(beta), dtype=bool)
    if sensor is not None and sensor.blind_zone is not None:
        start_b, end_b = sensor.blind_zone
        true_wrapped = trace.z[:, plant.passive_index] % (2 * math.pi)
        # the analyst knows the calibrated blind zone: samples whose reading sits inside the
        # (known) zone's span, or that stuck on the last valid value while the rod was in it
        valid = ~((start_b <= true_wrapped) & (true_wrapped < end_b))
    cutoff = p.constant("lowpass_cutoff")
    beta_f = zero_phase_lowpass(beta, cutoff, rate)
    rate_f = np.gradient(beta_f, 1.0 / rate)
    accel_f = np.gradient(rate_f, 1.0 / rate)
    keep = valid.copy()
    keep[:5] = keep[-5:] = False  # the filter's ends
    # a blind stretch spoils the filtered signal around it: drop a filter's length each side
    spread = int(rate / cutoff)
    for i in np.where(~valid)[0]:
        keep[max(0, i - spread) : i + spread + 1] = False
    rod = p.links[1]
    mgl = rod.mass * p.gravity * math.dist(rod.com, (0.0, 0.0, 0.0))
    # the filter commutes with the equation's linear terms, not with the sine: filter sin(beta)
    # itself (filtering beta and taking the sine biases J_r1 upwards with the amplitude)
    held = np.interp(np.arange(len(beta)), np.where(valid)[0], beta[valid])
    sine_f = zero_phase_lowpass(np.sin(held), cutoff, rate)
    Phi = np.column_stack([accel_f[keep], rate_f[keep]])
    y = -mgl * (sine_f[keep] if commute else np.sin(beta_f[keep]))
    return SwingRun(start, least_squares(Phi, y, ("J_r1", "C1")), int((~valid).sum()))


FREE_SWING_STARTS = (0.5, 1.0, 1.5, 2.0, 2.5, 2.9)
"""Release angles [rad] of the six runs (the report's are not given): the larger ones swing
through setup 2's blind zone (beyond 107 deg the other way)."""


def free_swings(plant: PlantModel, starts=FREE_SWING_STARTS, commute: bool = True) -> list[SwingRun]:
    return [free_swing(plant, s, seed=i, commute=commute) for i, s in enumerate(starts)]


# --------------------------------------------------------------------------- the arm (Table 3.3)

#: The simulated arm's true values for :func:`rotary_arm` (the file's placeholders are its
#: model's): what an identification has to find. Decisions, docs/plants.md §1.3.
ROTARY_TRUTH = {"J_z0": 2.6e-3, "viscous": 0.013, "back_emf": 0.022, "coulomb": 0.085, "static": 0.11, "gain": 0.0023}


def rotary_truth(params: PlantParams) -> PlantParams:
    """The rotary plant with :data:`ROTARY_TRUTH` for its arm."""
    t = ROTARY_TRUTH
    arm = params.links[0]
    arm = dataclasses.replace(arm, inertia=(t["J_z0"] / 2, t["J_z0"] / 2, t["J_z0"], 0.0, 0.0, 0.0))
    arm_j = params.joints[0]
    friction = dataclasses.replace(arm_j.friction, viscous=t["viscous"], coulomb=t["coulomb"], static=t["static"])
    arm_j = dataclasses.replace(arm_j, friction=friction)
    inp = dataclasses.replace(params.input, gain=t["gain"], back_emf=t["back_emf"])
    return dataclasses.replace(params, links=(arm, params.links[1]), joints=(arm_j, params.joints[1]), input=inp)


def excitation(offset: float, amplitude: float, frequency: float):
    """The report's input: a balance point plus a sine [input units], staircased by the sample."""
    return lambda t, reading: offset + amplitude * math.sin(2 * math.pi * frequency * t)


def rotary_arm(
    plant: PlantModel,
    runs=((100.0, 40.0, 0.5), (-100.0, 40.0, 0.5), (150.0, 60.0, 1.3), (-150.0, 60.0, 1.3)),
    duration: float = 6.0,
) -> Estimate:
    """The arm's row of eq. 2.19 identified from excitations ``(offset, amplitude, frequency)``.

    Unknowns: the input gain ``f`` [N m/u], ``J_z0`` [kg m^2], ``d = C0 + K_t K_b / R_a``
    [N m s/rad], ``K_f`` [N m]; known: the pendulum (m1, l0, l1, J_x1). The encoder's and the
    potentiometer's readings are differentiated as the report did (a low-pass forward and
    backward, central differences). The arm's own terms scale with ``f`` only through the
    pendulum's reaction, so ``f`` is the least determined: the ratios ``J_z0 / f``, ``d / f``,
    ``K_f / f`` (what computed torque needs) are given too.
    """
    p = plant.params
    rate = p.rate
    rows_Phi, rows_y = [], []
    for i, (offset, amplitude, frequency) in enumerate(runs):
        # the arm turns many times, as the report's did (its counter wraps at a turn)
        trace = simulate_plant(
            plant,
            excitation(offset, amplitude, frequency),
            np.zeros(plant.nz),
            duration,
            seed=i,
            stop_outside_limits=False,
        )
        alpha = trace.readings[:, trace.measured.index(p.joints[0].name)]
        beta = trace.readings[:, trace.measured.index(p.joints[1].name)]
        # differentiate through a light zero-phase filter, build the rows, then filter every
        # column alike (input too): the filter commutes with the equation's linear combination
        a_f, b_f = (zero_phase_lowpass(x, 15.0, rate, passes=2) for x in (alpha, beta))
        ad, bd = (np.gradient(x, 1.0 / rate) for x in (a_f, b_f))
        add, bdd = (np.gradient(x, 1.0 / rate) for x in (ad, bd))
        rod = p.links[1]
        m1, l1 = rod.mass, math.dist(rod.com, (0.0, 0.0, 0.0))
        l0 = math.dist(p.joints[1].origin, (0.0, 0.0, 0.0))
        j_perp, j_axial = rod.inertia[1], rod.inertia[2]
        s, c = np.sin(b_f), np.cos(b_f)
        m11_rod = m1 * l0**2 + (m1 * l1**2 + j_perp) * s**2 + j_axial * c**2
        coriolis = 2 * (m1 * l1**2 + j_perp - j_axial) * s * c * ad * bd - m1 * l0 * l1 * s * bd**2
        known = m11_rod * add + m1 * l0 * l1 * c * bdd + coriolis  # the pendulum's part of row 1
        # a reading at t_k sits between the input held before it and the one after
        held_input = np.concatenate([[trace.u[0]], 0.5 * (trace.u[1:] + trace.u[:-1])])
        columns = [held_input, -add, -ad, -np.sign(ad), known]
        cutoff = max(3.0, 3 * frequency)
        u_f, add_f, ad_f, sign_f, known_f = (zero_phase_lowpass(x, cutoff, rate) for x in columns)
        moving = (np.arange(len(alpha)) > rate) & (np.abs(ad) > 0.5)  # after the start, one direction
        moving[-int(rate / 2) :] = False
        rows_Phi.append(np.column_stack([u_f, add_f, ad_f, sign_f])[moving])
        rows_y.append(known_f[moving])
    return least_squares(np.vstack(rows_Phi), np.concatenate(rows_y), ("gain", "J_z0", "damping", "coulomb"))


def ratio(estimate: Estimate, name: str) -> tuple[float, float]:
    """``name / gain`` and its relative standard error (first order, errors taken independent)."""
    value = estimate[name] / estimate["gain"]
    rel = math.hypot(estimate.relative_error(name), estimate.relative_error("gain"))
    return value, rel


# --------------------------------------------------------------------------- the cart's friction


@dataclasses.dataclass(frozen=True)
class CartFriction:
    """``breakaway`` [N]: the smallest force that starts the cart (dead zone + static friction);
    ``sliding`` [N]: the force lost while it slides (dead zone + Coulomb), with ``mass`` [kg]
    from the steps' accelerations; their standard errors. The input's dead zone and the
    friction are not separable from the cart's motion alone: only their sums are."""

    breakaway: float
    sliding: Estimate


def _ramp(rate: float):
    """The input ``rate * t`` [N]."""
    return lambda t, reading: rate * t


def _constant(force: float):
    return lambda t, reading: force


def cart_friction(plant: PlantModel, levels=(4.0, 5.0, 6.0, 7.0, 8.0)) -> CartFriction:
    """A slow force ramp (0.5 N/s, both ways) for the breakaway; force steps of ``levels`` [N]
    (both ways, the pendulum hanging) for the sliding force and the mass, from the cart
    encoder's readings fitted with a parabola over each step's first 0.3 s."""
    p = plant.params
    rate = p.rate
    starts = []
    for sign in (1.0, -1.0):
        trace = simulate_plant(plant, _ramp(0.5 * sign), np.zeros(plant.nz), 8.0)
        x = trace.readings[:, trace.measured.index(p.input.joint)]
        moved = np.where(x != x[0])[0]  # the first count
        starts.append(abs(trace.u[moved[0]]) if len(moved) else math.nan)
    rows_Phi, rows_y = [], []
    for sign in (1.0, -1.0):
        for level in levels:
            trace = simulate_plant(plant, _constant(sign * level), np.zeros(plant.nz), 0.3)
            x = trace.readings[:, trace.measured.index(p.input.joint)]
            accel = 2 * np.polyfit(trace.t, x, 2)[0]
            # M a = F - sign(F) (dead zone + Coulomb): unknowns M, the lost force
            rows_Phi.append([accel, sign])
            rows_y.append(sign * level)
    sliding = least_squares(np.array(rows_Phi), np.array(rows_y), ("mass", "lost"))
    del rate
    return CartFriction(float(np.mean(starts)), sliding)
