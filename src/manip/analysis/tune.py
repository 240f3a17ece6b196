"""PID gains chosen by optimisation in simulation (beyond the thesis's hand tuning).

The plant is the one a real arm gives its controller, not the simulator's ideal one:
the encoder's counts, Gaussian noise on each reading, one sample of delay between
reading and voltage, and the supply's saturation. On an ideal plant (exact readings,
no delay) more gain always wins, and the optimum is whatever bound the search has.

Cost of a gain set, over the movement::

    sum_j MSE_j  +  w_chatter * sum_j mean((u_j[k+1] - u_j[k])^2)  +  0.01 * (fraction of samples saturated)

[rad^2]: the tracking error of the true positions, the voltage's step-to-step change
(chatter, which heats a drive and rattles its gears) weighed by ``chatter_weight``
[rad^2/V^2] (1e-3: 0.1 V RMS of chatter costs as much as 3.2 mrad RMS of error), and
time spent at the supply.

Each joint's PID is searched as a gain and two times, ``Kp`` [V/rad], ``Ti = Kp / Ki``
[s] and ``Td = Kd / Kp`` [s], on their logarithms: first a common scale of the three Kp
(a coarse scan), then Nelder-Mead over all nine. The bounds (:data:`BOUNDS`) have a
meaning when a result sits on one: Ti at its top is "no integral action", Td at its
bottom "no D term", Kp at a bound "the search wanted more (or less) gain than it may
give" — :attr:`TuneResult.at_bounds` lists each, in words.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from manip.analysis.sweep import run_tasks
from manip.constants import GAINS_KP_MAX, GAINS_KP_MIN
from manip.control.controllers import gains_matrix
from manip.model.robot import Robot
from manip.sim import Mismatch, Plant, SimOptions, simulate

#: Kp bounds, times the parameter file's: what a device takes (GAINS), a hair inside (a bound's
#: own value may round past it in the device's float32)
KP_RANGE = (GAINS_KP_MIN * 1.0001, GAINS_KP_MAX * 0.9999)
TI_RANGE = (0.01, 1000.0)  #: [s] integral time: 1000 s is no integral action over any movement
TD_RANGE = (1e-5, 0.05)  #: [s] derivative time: 0.01 ms is no D term at a 1 ms period
CHATTER_WEIGHT = 1e-3  #: [rad^2/V^2]
SATURATION_WEIGHT = 1e-2  #: [rad^2] per unit fraction of saturated samples
REAL_ENCODER = SimOptions(quantize=True, noise_std=1e-4, delay=True, seed=1)  #: the plant the search runs on
SCAN_POINTS = 14  #: common Kp scales tried before Nelder-Mead
SIMPLEX_STEP = 0.7  #: initial simplex edge, in log units (x2)


@dataclass(frozen=True)
class Score:
    """What a gain set does on the movement."""

    mse: np.ndarray  #: (n,) [rad^2] tracking error of the true positions
    chatter: np.ndarray  #: (n,) [V] RMS of the voltage's change per control period
    saturated: float  #: fraction of the samples at the supply voltage, any joint
    cost: float  #: the optimised figure [rad^2]


@dataclass(frozen=True)
class TuneResult:
    old_gains: np.ndarray  #: (n, 3) Kp [V/rad], Ki [V/(rad s)], Kd [V s/rad]
    new_gains: np.ndarray
    old: Score
    new: Score
    evaluations: int
    at_bounds: list[str] = field(default_factory=list)  #: each gain on a bound, and what it means

    @property
    def old_mse(self) -> np.ndarray:
        return self.old.mse

    @property
    def new_mse(self) -> np.ndarray:
        return self.new.mse


def score(result, limit: float, chatter_weight: float = CHATTER_WEIGHT) -> Score:
    """The cost of a simulated run (:class:`~manip.sim.simulate.SimResult`) at supply ``limit`` [V]."""
    if not np.isfinite(result.q).all():
        n = result.q.shape[1]
        return Score(np.full(n, np.inf), np.full(n, np.inf), 1.0, 1e9)
    du = np.diff(result.u, axis=0)
    chatter = np.sqrt(np.mean(du**2, axis=0))
    saturated = float(np.mean(np.any(np.abs(result.u) >= limit - 1e-9, axis=1)))
    cost = result.mse.sum() + chatter_weight * np.sum(chatter**2) + SATURATION_WEIGHT * saturated
    return Score(result.mse, chatter, saturated, float(cost))


class _Space:
    """Gains <-> the search vector x = log(Kp (n), Ti (n), Td (n)), clipped to the bounds."""

    def __init__(self, start: np.ndarray):
        n = len(start)
        kp = start[:, 0]
        self.lo = np.log(np.concatenate([kp * KP_RANGE[0], np.full(n, TI_RANGE[0]), np.full(n, TD_RANGE[0])]))
        self.hi = np.log(np.concatenate([kp * KP_RANGE[1], np.full(n, TI_RANGE[1]), np.full(n, TD_RANGE[1])]))
        self.n = n

    def encode(self, gains: np.ndarray) -> np.ndarray:
        kp, ki, kd = gains.T
        ti = np.where(ki > 0, kp / np.maximum(ki, 1e-300), TI_RANGE[1])
        return np.clip(np.log(np.concatenate([kp, ti, np.maximum(kd / kp, TD_RANGE[0])])), self.lo, self.hi)

    def decode(self, x: np.ndarray) -> np.ndarray:
        x = np.clip(x, self.lo, self.hi)
        n = self.n
        kp, ti, td = np.exp(x[:n]), np.exp(x[n : 2 * n]), np.exp(x[2 * n :])
        return np.column_stack([kp, kp / ti, kp * td])

    def bounds_hit(self, x: np.ndarray, names: list[str]) -> list[str]:
        x = np.clip(x, self.lo, self.hi)
        n, out = self.n, []
        for i in range(3 * n):
            joint, kind = names[i % n], ("Kp", "Ti", "Td")[i // n]
            low, high = abs(x[i] - self.lo[i]) < 1e-3, abs(x[i] - self.hi[i]) < 1e-3
            if not (low or high):
                continue
            if kind == "Ti" and high:
                out.append(f"{joint}: Ti at {TI_RANGE[1]:g} s, no integral action — it does not pay on this movement")
            elif kind == "Td" and low:
                out.append(
                    f"{joint}: Td at {TD_RANGE[0] * 1e3:g} ms, no D term — with the encoder's noise and the "
                    "one-sample delay it chatters more than it damps"
                )
            elif kind == "Kp":
                side, factor = ("upper", KP_RANGE[1]) if high else ("lower", KP_RANGE[0])
                out.append(
                    f"{joint}: Kp at its {side} bound ({factor:g}x the file's): the optimum lies beyond it on this "
                    "plant; the gain is not the best one, only the best allowed"
                )
            else:
                value = TI_RANGE[0] if kind == "Ti" else TD_RANGE[1]
                out.append(f"{joint}: {kind} at its bound {value:g} s: the optimum lies beyond it")
        return out


def _score_of(robot_name: str, trajectory, feedforward, mismatch, options, gains, chatter_weight) -> Score:
    """:func:`score` of one gain set (a top-level function: a sweep's task)."""
    robot = Robot.load(robot_name)
    run = simulate(robot, trajectory, feedforward, mismatch, options, gains=gains)
    return score(run, robot.params.control.supply_voltage, chatter_weight)


def tune(
    robot: Robot,
    trajectory,
    feedforward: str = "none",
    mismatch: Mismatch = Mismatch(),
    iterations: int = 250,
    options: SimOptions = REAL_ENCODER,
    chatter_weight: float = CHATTER_WEIGHT,
    workers: int = 1,
) -> TuneResult:
    """PID gains (n, 3) that lower :func:`score` of ``trajectory`` from the file's gains.

    ``iterations``: simulations at most (the scan's included); ``options``: the plant's
    readings (default :data:`REAL_ENCODER`: counts, 1e-4 rad noise, one-sample delay);
    ``workers``: the scan's simulations in parallel processes (Nelder-Mead is sequential)."""
    from scipy.optimize import minimize

    start = gains_matrix(robot.params)
    plant = Plant.build(robot.params, mismatch)
    limit = robot.params.control.supply_voltage
    space = _Space(start)
    evaluations = [0]

    def evaluate(gains: np.ndarray) -> Score:
        evaluations[0] += 1
        run = simulate(robot, trajectory, feedforward, mismatch, options, gains=gains, plant=plant)
        return score(run, limit, chatter_weight)

    def objective(x: np.ndarray) -> float:
        return evaluate(space.decode(x)).cost

    x0 = space.encode(start)
    n = robot.nq
    old = evaluate(start)
    points = max(1, min(SCAN_POINTS, iterations // 3))
    scales = np.linspace(np.log(KP_RANGE[0]), np.log(KP_RANGE[1]), points)
    scan = [x0] + [x0 + np.r_[np.full(n, s), np.zeros(2 * n)] for s in scales]
    name = str(robot.params.source_file)
    tasks = [(name, trajectory, feedforward, mismatch, options, space.decode(x), chatter_weight) for x in scan[1:]]
    scanned = run_tasks(_score_of, tasks, workers)
    evaluations[0] += len(scanned)
    costs = [old.cost] + [sc.cost for sc in scanned]
    best_x, best_cost = scan[int(np.argmin(costs))], min(costs)
    remaining = iterations - evaluations[0] - 1  # one more scores the result
    if remaining > len(best_x):
        simplex = np.vstack([best_x] + [best_x + SIMPLEX_STEP * row for row in np.eye(len(best_x))])
        found = minimize(
            objective,
            best_x,
            method="Nelder-Mead",
            options={"maxfev": remaining, "xatol": 1e-3, "fatol": 1e-12, "adaptive": True, "initial_simplex": simplex},
        )
        if found.fun < best_cost:
            best_x = found.x
    new = space.decode(best_x)
    hits = space.bounds_hit(best_x, list(robot.joint_names))
    return TuneResult(start, new, old, evaluate(new), evaluations[0], hits)
