"""The one interface every arm has — simulated or serial-linked."""

from __future__ import annotations

import abc
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from manip.arm.protocol import Flag, Mode, gains_id, hold_model_id
from manip.errors import ArmLinkError as ArmLinkError
from manip.errors import ArmRefused as ArmRefused
from manip.model.dynamics.gravity import GravityModel

if TYPE_CHECKING:
    from manip.model.dynamics.gravity import GravityModel
    from manip.model.params import RobotParams

#: [rad/s] an arm slower than this in every joint is at rest for :meth:`Arm.park` (above the
#: filtered speed's quantization noise: one encoder count per tick is 0.1 rad/s on manip3)
PARK_SPEED = 0.2
#: an arm opened with this hold model leaves the device's as it is (a command without a profile)
KEEP_HOLD_MODEL = "device"


def hold_model_fields(gravity) -> tuple[int, tuple[float, ...], tuple[float, ...]]:
    """The id and the coefficients a HOLD_MODEL carries for ``gravity``: its own for a
    :class:`~manip.model.dynamics.gravity.GravityModel`, (0, (), ()) — the device's built-in
    model — for anything else (None)."""
    if not isinstance(gravity, GravityModel):
        return 0, (), ()
    return hold_model_id(gravity.sin, gravity.cos), gravity.sin, gravity.cos


#: an arm opened with these gains leaves the device's as they are (a command without a profile)
KEEP_GAINS = "device"


def gains_fields(gains) -> tuple[int, tuple[tuple[float, float, float], ...]]:
    """The id and the gains a GAINS message carries for ``gains`` (n, 3) [Kp, Ki, Kd], or
    (0, ()) — the device's built-in gains — for None."""
    if gains is None or isinstance(gains, str):
        return 0, ()
    rows = tuple(tuple(float(v) for v in row) for row in np.asarray(gains, dtype=float))
    return gains_id(rows), rows  # type: ignore[return-value]


@dataclass(frozen=True)
class ArmState:
    """What the arm reports: device time [s], positions [rad], speeds [rad/s] (n,),
    the voltages it applied [V] (n,), status flags, setpoint buffer level."""

    time: float
    q: np.ndarray
    dq: np.ndarray
    u: np.ndarray
    flags: Flag
    buffer_level: int = 0
    cause: str = ""
    epoch: int = 0  #: the device's count of stops and DISABLEs (docs/protocol.md): RESET and ENABLE quote it

    @property
    def enabled(self) -> bool:
        return bool(self.flags & Flag.ENABLED)

    @property
    def stopped(self) -> bool:
        return self.flags.latched

    @property
    def stop_cause(self) -> str:
        """Why a latched stop holds, in words: the device's own text where it sends one (the
        simulated arm), else what its flags say (a serial arm's STATE carries no text)."""
        if not self.stopped:
            return ""
        return self.cause or describe_stop(self.flags)


#: what each flag of a latched stop says, most specific first
_STOP_WORDS = (
    (Flag.ESTOP, "emergency stop: drives cut"),
    (
        Flag.RUNAWAY,
        "device fault: a joint ran away from where the device drove it (its motor or its encoder reversed?): drives cut",
    ),
    (Flag.FAULT, "device fault: drives cut"),
    (Flag.LIMIT, "a joint limit or a keep-out (the world, the arm's own body)"),
    (Flag.UNDERRUN, "the setpoint buffer ran dry while the arm moved"),
    (Flag.WATCHDOG, "watchdog: the host went silent"),
)


def describe_stop(flags: Flag, keep_outs: bool = True) -> str:
    """A latched stop's cause from the device's flags (docs/protocol.md, Flags); LIMIT is a
    joint's limit or, on a robot with ``keep_outs`` (an arm in its world), a keep-out too."""
    for flag, words in _STOP_WORDS:
        if flags & flag:
            return "joint limit" if flag == Flag.LIMIT and not keep_outs else words
    if flags & Flag.STOPPING:
        return "protective stop: decelerating"
    return "protective stop: holding the pose"


class Clock:
    """Wall-clock time for arms that run in real time."""

    def now(self) -> float:
        return time.perf_counter()

    def sleep_until(self, deadline: float) -> None:
        """Sleep to an absolute deadline: coarse sleep, then a short spin for precision."""
        while True:
            remaining = deadline - time.perf_counter()
            if remaining <= 0:
                return
            if remaining > 0.0003:  # the kernel's wake-up is ~60-100 us late: sleep short of it
                time.sleep(remaining - 0.00025)


class SimulatedClock(Clock):
    """Virtual time: sleeping is instant, so a simulated arm runs as fast as it can."""

    def __init__(self, start: float = 0.0):
        self._now = start

    def now(self) -> float:
        return self._now

    def sleep_until(self, deadline: float) -> None:
        self._now = max(self._now, deadline)


class Arm(abc.ABC):
    """An arm: connect, read, command, enable/disable, stop, close. A context manager.

    Two command modes (:class:`~manip.arm.protocol.Mode`): DIRECT, the host sends the
    voltages every cycle and closes the loop; STREAMING, the host sends time-stamped
    setpoints ahead into the device's buffer and the device runs the PID loops.
    Commands return what was actually applied after clamping.
    """

    params: RobotParams  #: the parameter file of the arm
    #: setpoints one send_setpoints call may carry (a serial frame's share; in-process, any)
    max_setpoints: int = 100
    #: setpoints the device's buffer holds (HELLO_REPLY): the runner spaces its setpoints so
    #: that its look-ahead fits
    buffer_capacity: int
    clock: Clock

    def __enter__(self):
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @abc.abstractmethod
    def connect(self) -> None: ...

    @abc.abstractmethod
    def close(self) -> None:
        """Release the link, leaving the arm held (:meth:`park`); safe to call twice."""

    def park(self) -> ArmState | None:
        """Leave the arm safe without a host: held by its device, never dropped (no brakes).

        Streaming with setpoints queued, or moving in direct or free-drive mode: a protective
        stop (decelerate, hold, latched). At rest in direct or free-drive mode: the device
        takes over the hold (streaming mode, holding the measured pose). Idle in streaming
        mode, stopped or off: as it is.
        Returns the last state, or None when the arm could not be reached.
        """
        try:
            state = self.read_state()
            if not state.enabled or state.flags.latched:
                return state
            if state.flags & Flag.STREAMING:  # the device interpolates: moving while setpoints are queued
                return self.protective_stop() if state.buffer_level else state
            if np.abs(state.dq).max() > PARK_SPEED:
                return self.protective_stop()
            return self.enable(Mode.STREAMING)
        except (ArmLinkError, ArmRefused):
            return None

    @abc.abstractmethod
    def read_state(self) -> ArmState: ...

    @abc.abstractmethod
    def enable(self, mode: Mode = Mode.STREAMING) -> ArmState: ...

    @abc.abstractmethod
    def disable(self) -> ArmState: ...

    @abc.abstractmethod
    def command_voltages(self, u) -> np.ndarray:
        """DIRECT mode: apply voltages [V] (n,); returns them as clamped to the supply."""

    def drive(self, u) -> tuple[np.ndarray, ArmState]:
        """DIRECT mode, one round trip: apply voltages [V] (n,) and return them as clamped,
        with the state the device's reply carries — its reading at the last tick before the
        voltages arrived, so one sample old when the host next uses it (the device's own
        measurement delay, docs/protocol.md). This default takes two round trips; arms
        whose reply carries a state override it."""
        applied = self.command_voltages(u)
        return applied, self.read_state()

    @abc.abstractmethod
    def send_setpoints(self, times, q, dq, u_ff, replace: bool = False) -> ArmState:
        """STREAMING mode: queue setpoints at device times [s] (K,), q, dq, u_ff (K, n);
        ``replace``: in place of those queued from ``times[0]`` on (REPLAN)."""

    @abc.abstractmethod
    def set_hold_model(self, gravity: GravityModel | None | str) -> ArmState:
        """HOLD_MODEL: the device holds and stops with ``gravity`` (an arm profile's,
        :meth:`manip.arm.profile.ArmProfile.hold_model`) until it powers up again, or with its
        built-in model for None (or anything not a GravityModel). It refuses (:class:`ArmRefused`) a model far from its own, or
        while the arm may be moving."""

    @abc.abstractmethod
    def set_gains(self, gains) -> ArmState:
        """GAINS: the device's PID loops run with ``gains`` (n, 3) [Kp V/rad, Ki V/(rad s), Kd
        V s/rad] (an arm profile's) until it powers up again, or with its built-in gains for
        None. It refuses (:class:`ArmRefused`) gains out of its bounds, or while the arm may be
        moving."""

    @abc.abstractmethod
    def emergency_stop(self) -> ArmState: ...

    @abc.abstractmethod
    def protective_stop(self) -> ArmState: ...

    @abc.abstractmethod
    def reset(self) -> ArmState: ...

    @property
    def description(self) -> str:
        return type(self).__name__
