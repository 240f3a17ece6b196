"""Joint friction, Coulomb + viscous (eq. 3.17): ``F(dq) = B dq + Qc sign(dq)``.

Two signs: the exact one for feedforward (what the thesis's controller adds), and a
smooth one for simulation, ``sign(v) ~ tanh(v / width)``, so that an integrator with a
fixed step does not chatter around zero speed. ``width`` [rad/s] is the parameter
file's ``friction.smooth_sign_width`` (0.01 rad/s for manip3: at 0.01 rad/s the
Coulomb part has 76 % of its full value, at 0.03 rad/s 99.5 %).

>>> from manip.model.params import FrictionSet
>>> f = FrictionSet("demo", viscous=(1.0,), coulomb=(0.5,))
>>> friction_torque(f, [2.0]).tolist(), friction_torque(f, [0.0]).tolist()
([2.5], [0.0])
>>> round(float(friction_torque(f, [0.01], smooth_width=0.01)[0]), 4)
0.3908
"""

from __future__ import annotations

import numpy as np

from manip.model.params import FrictionSet, RobotParams


def resolve(params: RobotParams, friction: str | FrictionSet) -> FrictionSet:
    """A friction set from its name in the parameter file, or the set itself."""
    if isinstance(friction, FrictionSet):
        return friction
    if isinstance(friction, str):
        return params.friction(friction)
    raise TypeError(f"friction must be a set's name or a FrictionSet, got {type(friction).__name__}")


def friction_torque(friction: FrictionSet, dq, smooth_width: float | None = None) -> np.ndarray:
    """Torque [N m] a joint needs to overcome its friction at speed dq, (n,) or (N, n).

    It points along dq and is *added* to the inverse dynamics (eq. 3.17); the plant
    feels its negative. ``smooth_width`` [rad/s]: None for the exact
    sign, a width for ``tanh(dq / width)``.
    """
    dq = np.asarray(dq, dtype=float)
    viscous = np.asarray(friction.viscous)
    coulomb = np.asarray(friction.coulomb)
    sign = np.sign(dq) if smooth_width is None else np.tanh(dq / smooth_width)
    return viscous * dq + coulomb * sign
