"""The simulated plant: the arm's physics with its own "true" parameters, and closed-loop runs.

``Plant`` holds the true parameters and the compiled kernels' constants
(:mod:`manip.sim.plant_kernels`); ``simulate(...)`` runs a whole movement in one compiled
loop (experiments, tests); :class:`manip.sim.motors.SimulatedMotors` steps the same plant
one control period at a time under a device (``manip.arm.simulated``: SimArm, the emulator).
"""

from manip.sim.plant import Mismatch, Plant
from manip.sim.simulate import SimOptions, SimResult, simulate

__all__ = ["Mismatch", "Plant", "SimOptions", "SimResult", "simulate"]
