"""What the screen asks of the arm worker: one small type per command.

The screen posts them (:meth:`~manip_apps.tui.worker.ArmWorker.post`); the worker's thread
carries them out one at a time. The emergency stop, pause and stop are not among them:
they act at once, from the screen's thread (see the worker).
"""

from __future__ import annotations

from dataclasses import dataclass

from manip.movements.library import Movement


@dataclass(frozen=True)
class JogJoint:
    """Move one joint by ``step`` [rad] (clipped to its limits)."""

    joint: int
    step: float


@dataclass(frozen=True)
class JogContinuous:
    """Move one joint in ``direction`` (+1 or -1) at the teaching speed until stopped."""

    joint: int
    direction: int


@dataclass(frozen=True)
class JogTool:
    """Move the tool point by ``step`` [m] along base axis ``axis`` (0 x, 1 y, 2 z)."""

    axis: int
    step: float


@dataclass(frozen=True)
class Capture:
    """Capture the present pose as a waypoint."""


@dataclass(frozen=True)
class DropWaypoint:
    """Remove the last captured waypoint."""


@dataclass(frozen=True)
class ToggleRecording:
    """Start recording the arm's path, or stop and keep it."""


@dataclass(frozen=True)
class FreeDrive:
    """Hold only the arm's weight, so it can be guided by hand, until stopped."""


@dataclass(frozen=True)
class Save:
    """Save what was taught (waypoints, or else the recording) as the movement ``name``."""

    name: str
    description: str = ""


@dataclass(frozen=True)
class Execute:
    """Ease in and play ``movement`` at the worker's speed and controller."""

    movement: Movement


@dataclass(frozen=True)
class Reset:
    """Clear a latched stop and hold the pose (drives on)."""


@dataclass(frozen=True)
class OpenPreview:
    """Open the 3D view, following the arm."""


@dataclass(frozen=True)
class Quit:
    """End the worker's thread."""


Command = (
    JogJoint
    | JogContinuous
    | JogTool
    | Capture
    | DropWaypoint
    | ToggleRecording
    | FreeDrive
    | Save
    | Execute
    | Reset
    | OpenPreview
    | Quit
)

#: the commands that move the arm: refused while it is stopped
MOVES = (JogJoint, JogContinuous, JogTool, FreeDrive, Execute)
