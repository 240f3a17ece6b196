"""Closed-loop runs of a trajectory on the simulated arm, in one compiled loop."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from manip.control.controllers import Feedforward, gains_matrix
from manip.errors import InputError
from manip.model.robot import Robot
from manip.motion.trajectory import Trajectory
from manip.sim import plant_kernels
from manip.sim.plant import Mismatch, Plant


@dataclass(frozen=True)
class SimOptions:
    """How the simulated arm behaves, beyond its parameters.

    ``plant_rate`` [Hz]: RK4 integration rate (a multiple of the control rate, >= it; at
    the 1 kHz control rate the arm's positions are within 1e-8 rad of a 16 kHz
    integration, 1e-4 of an encoder count, so one step per period is the default);
    ``quantize``: encoder counts of the parameter file; ``noise_std`` [rad]: Gaussian
    noise on each reading; ``delay``: the controller sees the previous sample; ``seed``;
    ``start_offset`` (n,) [rad]: the arm starts at rest this far from the trajectory's
    first point (empty: on it).
    """

    plant_rate: float = 1000.0
    quantize: bool = True
    noise_std: float = 0.0
    delay: bool = False
    seed: int = 0
    start_offset: tuple[float, ...] = ()


@dataclass(frozen=True)
class SimResult:
    """One run, sampled at the control rate: every array (K, n) but ``t`` (K,) [s]."""

    t: np.ndarray
    q_ref: np.ndarray
    q: np.ndarray  #: true joint positions [rad]
    dq: np.ndarray  #: true joint speeds [rad/s]
    q_measured: np.ndarray  #: what the controller read (encoder, noise, delay)
    u: np.ndarray  #: applied voltages [V]
    u_pid: np.ndarray  #: their PID part [V]
    u_ff: np.ndarray  #: their feedforward part [V] (before saturation)
    controller: str
    mismatch: Mismatch
    options: SimOptions = field(default_factory=SimOptions)

    @property
    def error(self) -> np.ndarray:
        """q_ref - q (K, n) [rad]."""
        return self.q_ref - self.q

    @property
    def mse(self) -> np.ndarray:
        """Mean squared tracking error per joint (n,) [rad^2] of the true positions."""
        return np.mean(self.error**2, axis=0)


def simulate(
    robot: Robot,
    trajectory: Trajectory,
    feedforward: str | Feedforward = "none",
    mismatch: Mismatch = Mismatch(),
    options: SimOptions = SimOptions(),
    model: Robot | None = None,
    gains: np.ndarray | None = None,
    plant: Plant | None = None,
) -> SimResult:
    """Run ``trajectory`` through the PID loops (+ ``feedforward``) on the simulated arm.

    ``robot``: the nominal parameters (plant = them under ``mismatch``, unless ``plant``
    is given); ``feedforward``: a mode (none, static, dynamic) or a :class:`Feedforward`;
    ``model``: the controller's model for a mode (default: the nominal robot); ``gains`` (n, 3) override the file's PID gains. The arm starts at
    rest on the trajectory's first point. The trajectory is sampled at the control rate.
    """
    params = robot.params
    rate = params.control.rate
    _substeps(options.plant_rate, rate)  # refuse a bad plant rate before any work
    if trajectory.n_joints != params.n_joints:
        raise InputError(f"the trajectory has {trajectory.n_joints} joints, {params.name} has {params.n_joints}")
    traj = trajectory if trajectory.rate == rate else trajectory.resample(rate)
    plant = Plant.build(params, mismatch) if plant is None else plant
    dt = 1.0 / rate
    # the voltage is held over [t_k, t_k + dt]: its feedforward is taken mid-interval
    q_mid, dq_mid, ddq_mid = traj.at(traj.t + 0.5 * dt)
    if not isinstance(feedforward, Feedforward):
        feedforward = Feedforward(model or robot, feedforward)
    u_ff = feedforward.voltages(q_mid, dq_mid, ddq_mid)
    q, dq, y, u, u_pid = plant_kernels.closed_loop(*closed_loop_arguments(robot, traj, u_ff, plant, options, gains))
    return SimResult(traj.t, np.asarray(traj.q), q, dq, y, u, u_pid, u_ff, feedforward.mode, mismatch, options)


def closed_loop_arguments(
    robot: Robot, traj: Trajectory, u_ff: np.ndarray, plant: Plant, options: SimOptions = SimOptions(), gains=None
) -> tuple:
    """The arguments of :func:`manip.plant_kernels.closed_loop` for ``traj`` (at the control rate) and
    its feedforward voltages ``u_ff`` (K, n) on ``plant``."""
    params = robot.params
    rate = params.control.rate
    rng = np.random.default_rng(options.seed)
    noise = rng.normal(0.0, options.noise_std, traj.q.shape) if options.noise_std > 0 else np.zeros(traj.q.shape)
    resolution = plant.resolution if options.quantize else np.zeros(params.n_joints)
    return (
        plant.terms,
        plant_kernels.as_array(plant.theta),
        plant_kernels.as_array(plant.P),
        plant_kernels.as_array(traj.q[0] + (np.asarray(options.start_offset) if options.start_offset else 0.0)),
        np.zeros(params.n_joints),
        plant_kernels.as_array(traj.q),
        plant_kernels.as_array(traj.dq),
        plant_kernels.as_array(u_ff),
        plant_kernels.as_array(gains_matrix(params) if gains is None else gains),
        float(params.control.derivative_filter_time_constant),
        float(params.control.supply_voltage),
        plant_kernels.as_array(resolution),
        plant_kernels.as_array(noise),
        bool(options.delay),
        1.0 / rate,
        _substeps(options.plant_rate, rate),
    )


def _substeps(plant_rate: float, rate: float) -> int:
    """RK4 steps of the plant per control period: plant_rate must be a whole multiple of rate [Hz]."""
    substeps = int(round(plant_rate / rate))
    if substeps < 1 or abs(substeps * rate - plant_rate) > 1e-9 * plant_rate:
        raise InputError(f"plant_rate {plant_rate:g} Hz must be a whole multiple of the control rate {rate:g} Hz")
    return substeps
