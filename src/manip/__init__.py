"""manip — kinematics, dynamics, control and teach-and-play for a 3-DOF RRR arm.

The public names load lazily, so ``import manip`` stays fast::

    import manip
    robot = manip.Robot.load("manip3")
"""

from __future__ import annotations

import importlib
import importlib.metadata

__version__ = importlib.metadata.version("manip")  # stated once, in pyproject.toml

_EXPORTS = {
    "Robot": "manip.model.robot",
    "load_params": "manip.model.params",
    "ParameterError": "manip.model.params",
    "RobotParams": "manip.model.params",
    "IKSolution": "manip.model.kinematics",
    "play": "manip.movements.playback",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'manip' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(list(globals()) + __all__)
