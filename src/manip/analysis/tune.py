"""PID gains chosen by optimisation in simulation (beyond the thesis's hand tuning).

Cost of a gain set: the tracking MSE of a movement summed over the joints, plus
penalties for time spent at the supply voltage and for overshoot at the end. Nelder-Mead
on the logarithms of the gains (so they stay positive), from the parameter file's
gains (Table 19), bounded to 1/5..5 times them, with the feedforward mode of the run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from manip.control.controllers import gains_matrix
from manip.model.robot import Robot
from manip.sim import Mismatch, Plant, SimOptions, simulate

SPAN = np.log(5.0)  # gains stay within 1/5 and 5 times the thesis's: a simulated encoder is
# perfect, and unbounded gains that win here would chatter on the real arm


@dataclass(frozen=True)
class TuneResult:
    old_gains: np.ndarray  #: (n, 3) Kp, Ki, Kd
    new_gains: np.ndarray
    old_mse: np.ndarray  #: (n,) [rad^2]
    new_mse: np.ndarray
    evaluations: int


def cost(result, limit: float) -> float:
    saturated = np.mean(np.abs(result.u) >= limit - 1e-9)
    overshoot = np.abs(result.error[-200:]).max()
    return float(result.mse.sum() + 1e-2 * saturated + 1e-3 * overshoot**2)


def tune(
    robot: Robot, trajectory, feedforward: str = "none", mismatch: Mismatch = Mismatch(), iterations: int = 120
) -> TuneResult:
    from scipy.optimize import minimize

    start = gains_matrix(robot.params)
    plant = Plant.build(robot.params, mismatch)
    limit = robot.params.control.supply_voltage
    options = SimOptions()
    evaluations = [0]

    def run(gains):
        return simulate(robot, trajectory, feedforward, mismatch, options, gains=gains, plant=plant)

    def objective(x):
        evaluations[0] += 1
        gains = np.exp(np.clip(x, x0 - SPAN, x0 + SPAN)).reshape(start.shape)
        r = run(gains)
        return cost(r, limit) if np.isfinite(r.q).all() else 1e9

    x0 = np.log(np.maximum(start, 1e-4)).ravel()
    best = minimize(objective, x0, method="Nelder-Mead", options={"maxfev": iterations, "xatol": 1e-3, "fatol": 1e-12})
    new = np.exp(np.clip(best.x, x0 - SPAN, x0 + SPAN)).reshape(start.shape)
    return TuneResult(start, new, run(start).mse, run(new).mse, evaluations[0])
