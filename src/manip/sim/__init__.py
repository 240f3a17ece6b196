"""The simulated arm: a plant with its own "true" parameters, and closed-loop runs.

``simulate(...)`` runs a whole movement in one compiled loop (experiments, tests);
``manip.arm.simulated.SimArm`` steps the same plant from Python (the runner, the app).
"""

from manip.sim.plant import Mismatch, Plant
from manip.sim.simulate import SimOptions, SimResult, simulate

__all__ = ["Mismatch", "Plant", "SimOptions", "SimResult", "simulate"]
