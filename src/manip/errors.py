"""The errors manip raises on purpose, one family: catch :class:`ManipError` for all of them.

| error | raised for |
|---|---|
| :class:`InputError` | a bad argument: wrong shape, non-finite, out of its range, an unknown name |
| :class:`~manip.model.params.ParameterError` | a parameter file (and the YAML files read like one: motor tests, identified models) |
| :class:`~manip.movements.library.MovementError` | a movement file, a movement name, a playback script |
| :class:`~manip.motion.trajectory.TrajectoryError` | a plan that leaves the joint limits |
| :class:`~manip.files.UnreadableFile` | a file that is not a regular, bounded, UTF-8 file |
| :class:`RunLogError` | a file that is not a run log |
| :class:`~manip.arm.base.ArmLinkError` | the serial link: a port that cannot be opened, a device that does not answer |
| :class:`~manip.arm.base.ArmRefused` | the arm said no (it names the device's error code) |

The input errors are also :class:`ValueError`, the arm's :class:`RuntimeError`, so code
written against those still catches them.
"""

from __future__ import annotations


class ManipError(Exception):
    """Every error manip raises on purpose."""


class InputError(ManipError, ValueError):
    """A bad argument to manip's API or CLI: says which and why."""


class UnknownName(InputError, KeyError):
    """A name that is not there (a friction set, a movement of the parameter file); also a
    :class:`KeyError`, as a lookup by name."""

    def __str__(self) -> str:  # KeyError's would quote the message
        return str(self.args[0]) if self.args else ""


class RunLogError(InputError):
    """A file that is not a run log, or a broken row of one (file and line)."""
