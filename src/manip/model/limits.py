"""The one check of values against per-joint limits: positions, speeds, accelerations.

Every host-side layer asks it — the parameter file's named poses, the robot's
``within_limits``, a plan's check (:meth:`manip.motion.trajectory.Trajectory.check`), a
movement file's waypoints. The device keeps its own line (``firmware/core/device.c``): it
trusts no host.

>>> import numpy as np
>>> first_violation(np.array([[0.0, 0.0], [0.5, 2.5]]), np.array([-1.0, -2.0]), np.array([1.0, 2.0]))
LimitViolation(row=1, joint=1, value=2.5, lower=-2.0, upper=2.0)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LimitViolation:
    """The first value outside its limits: sample ``row``, joint ``joint`` (indices)."""

    row: int
    joint: int
    value: float
    lower: float
    upper: float


def outside(values, lower, upper, tolerance: float = 0.0) -> np.ndarray:
    """Mask of the values (n,) or (N, n) outside [lower - tolerance, upper + tolerance] (n,)."""
    values = np.asarray(values, dtype=float)
    return (values < np.asarray(lower) - tolerance) | (values > np.asarray(upper) + tolerance)


def within(values, lower, upper, tolerance: float = 0.0) -> bool | np.ndarray:
    """Whether the pose (n,) lies within the limits; for poses (N, n), a mask (N,) of rows."""
    bad = outside(values, lower, upper, tolerance)
    return not bool(bad.any()) if bad.ndim == 1 else np.asarray(~bad.any(axis=1))


def first_violation(values, lower, upper, tolerance: float = 0.0) -> LimitViolation | None:
    """The first (earliest row, then lowest joint) of the values (n,) or (N, n) outside the
    limits, or None when all lie within."""
    values = np.atleast_2d(np.asarray(values, dtype=float))
    bad = outside(values, lower, upper, tolerance)
    if not bad.any():
        return None
    k, j = np.argwhere(bad)[0]
    return LimitViolation(int(k), int(j), float(values[k, j]), float(np.asarray(lower)[j]), float(np.asarray(upper)[j]))


def first_violation_coming_back(values, lower, upper, tolerance: float = 0.0) -> LimitViolation | None:
    """As :func:`first_violation` for positions (N, n) along a motion that may start past a
    limit (where a stop left the arm): a joint past its limit may stay or move back inside,
    never farther out than it has already been; inside, the limits hold as ever."""
    values = np.atleast_2d(np.asarray(values, dtype=float))
    past = np.maximum(np.asarray(lower) - values, values - np.asarray(upper))
    allowed = np.minimum.accumulate(np.maximum(past, 0.0), axis=0)  # the farthest-in point so far
    bad = past > allowed + tolerance
    if not bad.any():
        return None
    k, j = np.argwhere(bad)[0]
    return LimitViolation(int(k), int(j), float(values[k, j]), float(np.asarray(lower)[j]), float(np.asarray(upper)[j]))
