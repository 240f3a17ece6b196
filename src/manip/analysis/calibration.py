"""Which reading of the thesis's unknowns makes the simulated PID errors its own?

Two things the thesis does not say decide the absolute size of the simulated errors:
the unit of its PID gains' output (we read volts per rad, parameters.md §7) and the
timing of its test movements (the comparison movement's segments, the rig's
0 -> 1 -> 2 -> 3 rad steps). This search runs the PID-only experiments of both tables
over a grid of one common gain scale (a unit reading is one factor for every gain of
both setups) and a segment duration per movement, and ranks the readings by the worst
ratio of a simulated PID figure to the thesis's (Table 20: three joints; Table 3: one).
Nothing is fitted per table: the gain scale is shared.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from manip.analysis.experiments import ARM, RIG, ExperimentSetup
from manip.control.controllers import gains_matrix
from manip.model.robot import Robot
from manip.motion.trajectory import rest_to_rest
from manip.sim import SimOptions, simulate

GAIN_SCALES = tuple(float(v) for v in np.geomspace(1.0, 100.0, 41))  #: 1 (V/rad) .. 100 in steps of 12 %; 56.2 ~ V/deg
SEGMENTS = (1.0, 1.5, 2.0, 3.0, 4.0, 6.0)  #: [s]


@dataclass(frozen=True)
class Reading:
    gain_scale: float
    arm_segment: float  #: [s]
    rig_segment: float  #: [s]
    ratios: np.ndarray  #: (4,) simulated / thesis PID MSE: Table 20 joints 1-3, Table 3

    @property
    def worst(self) -> float:
        """The largest factor between a simulated figure and the thesis's (>= 1)."""
        return float(np.exp(np.abs(np.log(self.ratios)).max()))


def pid_mse(setup: ExperimentSetup, gain_scale: float, segment: float) -> np.ndarray:
    """MSE (n,) [rad^2] of run 1 of the setup's PID-only controller."""
    robot = Robot.load(setup.robot)
    traj = rest_to_rest(robot.params.movements[setup.movement].poses, segment, robot.params.control.rate)
    options = SimOptions(noise_std=setup.noise_std, seed=setup.seed)
    gains = gains_matrix(robot.params) * gain_scale
    return simulate(robot, traj, "none", setup.mismatch, options, gains=gains).mse


def search(gain_scales=GAIN_SCALES, segments=SEGMENTS) -> list[Reading]:
    """Every reading of the grid, best (smallest worst factor) first."""
    arm_thesis, rig_thesis = np.array(ARM.thesis["pid"]), np.array(RIG.thesis["pid"])
    arm = {(k, d): pid_mse(ARM, k, d) / arm_thesis for k in gain_scales for d in segments}
    rig = {(k, d): pid_mse(RIG, k, d) / rig_thesis for k in gain_scales for d in segments}
    readings = [
        Reading(k, da, dr, np.concatenate([arm[(k, da)], rig[(k, dr)]]))
        for k in gain_scales
        for da in segments
        for dr in segments
    ]
    return sorted(readings, key=lambda r: r.worst)
