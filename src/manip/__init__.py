"""manip — kinematics, dynamics, control and teach-and-play for a 3-DOF RRR arm.

The public names load lazily, so ``import manip`` stays fast::

    import manip
    robot = manip.Robot.load("manip3")
    with manip.open_arm(robot.params) as arm:   # the simulated arm; "/dev/ttyUSB0" for a real one
        print(arm.read_state().q)

Every error it raises on purpose is a :class:`manip.ManipError` (``manip.errors``).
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
    "open_arm": "manip.arm",
    "Simulated": "manip.arm",
    "Port": "manip.arm",
    "SimArm": "manip.arm.simulated",
    "ManipError": "manip.errors",
    "InputError": "manip.errors",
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
