"""The simulated arm: a plant with its own "true" parameters, and closed-loop runs.

``simulate(...)`` runs a whole movement in one compiled loop (experiments, tests);
``manip.arm.sim.SimArm`` steps the same plant from Python (the runner, the app).
"""

from .plant import Mismatch, Plant
from .simulate import SimOptions, SimResult, simulate

__all__ = ["Mismatch", "Plant", "SimOptions", "SimResult", "simulate"]
