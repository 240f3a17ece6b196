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

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from manip.analysis.experiments import ARM, DUTY_VOLTS, DUTY_VOLTS_P1P2, RIG, ExperimentSetup
from manip.analysis.sweep import Progress, run_tasks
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


def pid_mse(setup: ExperimentSetup, gain_scale, segment: float) -> np.ndarray:
    """MSE (n,) [rad^2] of run 1 of the setup's PID-only controller; ``gain_scale``: one
    factor, or one per joint."""
    robot = Robot.load(setup.robot)
    traj = rest_to_rest(robot.params.movements[setup.movement].poses, segment, robot.params.control.rate)
    options = SimOptions(noise_std=setup.noise_std, seed=setup.seed)
    gains = dataclasses.replace(setup, gain_scale=gain_scale).gains(robot)
    return simulate(robot, traj, "none", setup.mismatch, options, gains=gains).mse


def search(
    gain_scales=GAIN_SCALES, segments=SEGMENTS, workers: int = 1, engine: str = "processes", progress: bool = False
) -> list[Reading]:
    """Every reading of the grid, best (smallest worst factor) first: 2 x scales x segments
    simulations (:func:`manip.analysis.sweep.run_tasks`), counted on the terminal with ``progress``."""
    arm_thesis, rig_thesis = np.array(ARM.thesis["pid"]), np.array(RIG.thesis["pid"])
    grid = [(k, d) for k in gain_scales for d in segments]
    tasks = [(setup, k, d) for setup in (ARM, RIG) for k, d in grid]
    counter = Progress("calibrate: PID-only simulations", len(tasks)) if progress else None
    mse = run_tasks(pid_mse, tasks, workers=workers, engine=engine, progress=counter)
    arm = {key: m / arm_thesis for key, m in zip(grid, mse[: len(grid)], strict=True)}
    rig = {key: m / rig_thesis for key, m in zip(grid, mse[len(grid) :], strict=True)}
    readings = [
        Reading(k, da, dr, np.concatenate([arm[(k, da)], rig[(k, dr)]]))
        for k in gain_scales
        for da in segments
        for dr in segments
    ]
    return sorted(readings, key=lambda r: r.worst)


def determined_range(readings: list[Reading], within: float = 0.10) -> tuple[float, float]:
    """How well the search determines the scale: the smallest and largest gain scale of the
    readings whose worst factor is within ``within`` (relative) of the best's."""
    best = min(r.worst for r in readings)
    scales = [r.gain_scale for r in readings if r.worst <= best * (1.0 + within)]
    return min(scales), max(scales)


@dataclass(frozen=True)
class NamedReading:
    """A unit reading of the gains, at its own exact scale (not the grid's): its best segments."""

    name: str
    arm_scale: tuple[float, ...]  #: per joint of the arm
    rig_scale: float
    best: Reading  #: the best segment durations for this scale (``gain_scale``: the rig's)


def named_readings(segments=SEGMENTS) -> list[NamedReading]:
    """The readings the docs discuss (fidelity.md): volts per rad (the parameter file's), a duty
    cycle of 24 V, the same with P1/P2 at 28 V, volts per degree."""
    arm_thesis, rig_thesis = np.array(ARM.thesis["pid"]), np.array(RIG.thesis["pid"])
    out = []
    for name, arm_scale, rig_scale in (
        ("V/rad (the parameter file's)", (1.0,) * 3, 1.0),
        (f"duty cycle of {DUTY_VOLTS:g} V", (DUTY_VOLTS,) * 3, DUTY_VOLTS),
        (
            f"duty cycle, P1/P2 {DUTY_VOLTS_P1P2:g} V, P3 {DUTY_VOLTS:g} V",
            (DUTY_VOLTS_P1P2, DUTY_VOLTS_P1P2, DUTY_VOLTS),
            DUTY_VOLTS,
        ),
        ("V/deg", (180 / math.pi,) * 3, 180 / math.pi),
    ):
        arm = {d: pid_mse(ARM, arm_scale, d) / arm_thesis for d in segments}
        rig = {d: pid_mse(RIG, rig_scale, d) / rig_thesis for d in segments}
        best = min(
            (Reading(rig_scale, da, dr, np.concatenate([arm[da], rig[dr]])) for da in segments for dr in segments),
            key=lambda r: r.worst,
        )
        out.append(NamedReading(name, arm_scale, rig_scale, best))
    return out
