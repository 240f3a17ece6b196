"""The errors manip raises on purpose, one family: catch :class:`ManipError` for all of them.

| error | raised for | `manip` exits with |
|---|---|---|
| :class:`InputError` | a bad argument: wrong shape, non-finite, out of its range, an unknown name | 2 |
| :class:`UnknownName` | a name that is not there (also a :class:`KeyError`) | 2 |
| :class:`ParameterError` | a parameter file (and the YAML files read like one: motor tests, identified models) | 2 |
| :class:`MovementError` | a movement file, a movement name, a playback script | 2 |
| :class:`TrajectoryError` | a plan that leaves the joint limits | 2 |
| :class:`CollisionError` | a plan, jog or waypoint that runs into the arm's body or its world | 2 |
| :class:`UnreadableFile` | a file that is not a regular, bounded, UTF-8 file | 2 |
| :class:`RunLogError` | a file that is not a run log | 2 |
| :class:`ProtocolError` | a frame of the serial protocol that cannot be decoded (COBS, CRC, length, layout) | 2 |
| :class:`ArmLinkError` | the serial link: a port that cannot be opened, a device that does not answer | 1 |
| :class:`ArmRefused` | the arm said no (it names the device's error code) | 1 |
| :class:`FirmwareError` | the C firmware cannot run here: not built, no QEMU, an ELF that is not ours | 2 |

The exit codes are the command line's (``manip_apps.cli.main``: "manip: ..." on stderr,
one line); an unexpected exception exits 70. Each is defined here, once; the modules that raise them import them from here (and the
older homes, such as ``manip.model.params.ParameterError``, still name them). The input
errors are also :class:`ValueError`, the arm's :class:`RuntimeError`, so code written
against those still catches them.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from manip.arm.protocol import ErrorCode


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


class ParameterError(InputError):
    """A parameter file is malformed: says which file, which key, and what is allowed."""

    def __init__(self, file: str | Path, key: str, message: str, line: int | None = None):
        self.file, self.key, self.line = str(file), key, line
        where = f"{self.file}:{line}" if line is not None else self.file
        super().__init__(f"{where}: {key or '<top>'}: {message}")


class MovementError(ParameterError):
    """A movement file or name is not acceptable: says which file, key and why."""


class TrajectoryError(InputError):
    """A trajectory that must not be run: says when, which joint and what is wrong."""

    def __init__(self, message: str, t: float | None = None, joint: str | None = None):
        self.t, self.joint = t, joint
        super().__init__(message)


class CollisionError(TrajectoryError):
    """A plan, jog or waypoint that would run into the arm's body or its world: ``hit`` (a
    :class:`manip.model.collision.Hit`) says when, which two bodies and how close."""

    def __init__(self, message: str, hit):
        self.hit = hit
        t = hit.t if hit.t == hit.t else None  # NaN: a pose, not a time into a plan
        super().__init__(message, t, None)


class UnreadableFile(InputError):
    """A file manip will not read: ``path`` and ``reason`` (no contents)."""

    def __init__(self, path: str | Path, reason: str):
        self.path, self.reason = str(path), reason
        super().__init__(f"{path}: {reason}")


class ArmLinkError(ManipError, RuntimeError):
    """The link to the arm is gone (port vanished, device silent, unanswerable frames)."""


class ArmRefused(ManipError, RuntimeError):
    """The arm refused a command (a stop is latched, wrong mode, buffer full, stale): says why.

    ``code``: the device's :class:`~manip.arm.protocol.ErrorCode`, what code branches on
    (None for a refusal of the host's own, such as an arm not yet connected)."""

    def __init__(self, message: str, code: ErrorCode | None = None):
        super().__init__(message)
        self.code = code


class ProtocolError(ManipError, ValueError):
    """A frame that cannot be decoded (bad COBS, CRC, length or layout)."""


class FirmwareError(ManipError):
    """The firmware cannot run here: not built, no QEMU, or it did not start."""
