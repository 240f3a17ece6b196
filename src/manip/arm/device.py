"""What the arm's microcontroller does, in Python: the "firmware" of the simulated arm.

One :class:`Device` runs behind every arm manip simulates: in-process for ``SimArm``,
behind a pseudo-terminal for the emulator. Each :meth:`Device.tick` is one 1 kHz control
period: read the encoders, check the watchdog and the limits, take the voltage — the
host's (direct mode), or the PID's on the buffered setpoint (streaming mode, the same
:class:`manip.control.PID` the host uses) — clamp it to the supply, and advance the plant.

Stops, as industrial arms define them (IEC 60204-1):

- emergency stop (category 0): drives off at once, latched;
- protective stop (category 1: link loss, watchdog in streaming mode, buffer underrun,
  joint limit, NaN, a host's request): decelerate under control at the joints'
  acceleration limits, then drives off, latched.

Neither resumes by itself: RESET clears the latch (the PID forgets its history) and a
new ENABLE is needed; after a reset the device holds nothing stale — streaming starts
from an empty buffer.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from .. import kernels
from ..control import PID
from ..params import RobotParams
from ..sim.plant import Mismatch, Plant
from .protocol import Flag, Mode

WATCHDOG_DIRECT_S = 0.100
WATCHDOG_STREAMING_S = 0.500
BUFFER_CAPACITY = 1000  # setpoints (1 s at 1 kHz)
_AT_REST = 1e-3  # [rad/s] a setpoint slower than this ends a stream without an underrun


@dataclass
class SetpointSI:
    t: float  #: device time [s]
    q: np.ndarray  #: [rad]
    dq: np.ndarray  #: [rad/s]
    u_ff: np.ndarray  #: [V]


class PlantState:
    """The simulated arm's physical state, advanced by the compiled RK4."""

    def __init__(self, plant: Plant, q0, plant_substeps: int = 2):
        self.plant = plant
        self.q = np.array(q0, dtype=float)
        self.dq = np.zeros_like(self.q)
        self.substeps = plant_substeps
        self._ext = np.zeros_like(self.q)

    def advance(self, u: np.ndarray, dt: float) -> None:
        p = self.plant
        kernels.advance(p.terms, self.q, self.dq, u, self._ext, dt, self.substeps, p.theta, p.P)

    def reading(self) -> np.ndarray:
        """Encoder reading [rad]: the position quantized to whole counts."""
        out = np.empty_like(self.q)
        kernels.quantize(self.q, self.plant.resolution, out)
        return out


class Device:
    """The arm's controller board: state machine, setpoint buffer, PID loops, safety."""

    def __init__(
        self,
        params: RobotParams,
        q0=None,
        mismatch: Mismatch = Mismatch(),
        watchdog_direct: float = WATCHDOG_DIRECT_S,
        watchdog_streaming: float = WATCHDOG_STREAMING_S,
        buffer_capacity: int = BUFFER_CAPACITY,
    ):
        self.params = params
        self.n = params.n_joints
        self.rate = params.control.rate
        self.dt = 1.0 / self.rate
        self.supply = params.control.supply_voltage
        self.lower, self.upper = params.lower_limits, params.upper_limits
        self.accel_limits = params.acceleration_limits
        self.plant = PlantState(Plant.build(params, mismatch), np.zeros(self.n) if q0 is None else q0)
        self.pid = PID(params)
        self.watchdog = {Mode.DIRECT: watchdog_direct, Mode.STREAMING: watchdog_streaming}
        self.capacity = buffer_capacity
        self.ticks = 0
        self.flags = Flag(0)
        self.mode = Mode.DIRECT
        self.buffer: deque[SetpointSI] = deque()
        self.voltage_command = np.zeros(self.n)
        self.applied = np.zeros(self.n)
        self.last_frame_tick = 0
        self.cause = ""  # why the last stop happened, in plain words
        self._last_setpoint: SetpointSI | None = None
        self._stop_plan: tuple[float, np.ndarray, np.ndarray] | None = None
        self._speed = np.zeros(self.n)
        self._previous = self.plant.reading()
        self.plant.advance(np.zeros(self.n), 0.0)  # load the compiled kernels before any clock runs

    # ------------------------------------------------------------------ time and state

    @property
    def time(self) -> float:
        """Device time [s] since power-up: the start of the next tick."""
        return self.ticks * self.dt

    @property
    def enabled(self) -> bool:
        return bool(self.flags & Flag.ENABLED)

    def measured(self) -> tuple[np.ndarray, np.ndarray]:
        """Encoder position [rad] and its filtered speed [rad/s] (what a firmware knows)."""
        return self._previous.copy(), self._speed.copy()

    # ------------------------------------------------------------------ commands

    def frame_received(self) -> None:
        """A valid frame arrived: feed the watchdog."""
        self.last_frame_tick = self.ticks

    def enable(self, mode: Mode) -> str | None:
        """Drives on in ``mode``; refused (a reason) while a stop is latched."""
        if self.flags.latched:
            return f"a stop is latched ({self.cause or 'unknown cause'}): send RESET first"
        self.mode = Mode(mode)
        self.flags |= Flag.ENABLED
        self.flags = (self.flags | Flag.STREAMING) if self.mode == Mode.STREAMING else (self.flags & ~Flag.STREAMING)
        self.flags &= ~(Flag.UNDERRUN | Flag.LIMIT | Flag.SATURATED)
        self.buffer.clear()
        # streaming starts by holding where the arm is: never from a stale setpoint
        self._last_setpoint = SetpointSI(self.time, self._previous.copy(), np.zeros(self.n), np.zeros(self.n))
        self.voltage_command[:] = 0.0
        self.pid.reset()
        self.last_frame_tick = self.ticks
        return None

    def disable(self) -> None:
        """Drives off (no latch)."""
        self.flags &= ~(Flag.ENABLED | Flag.STREAMING)
        self.voltage_command[:] = 0.0
        self.buffer.clear()

    def emergency_stop(self, cause: str = "emergency stop requested") -> None:
        """Category 0: drives off now, latched."""
        self.flags = (self.flags | Flag.ESTOP) & ~(Flag.ENABLED | Flag.STREAMING | Flag.STOPPING)
        self.cause = cause
        self.voltage_command[:] = 0.0
        self.buffer.clear()
        self._stop_plan = None

    def protective_stop(self, cause: str) -> None:
        """Category 1: decelerate at the acceleration limits, then drives off, latched."""
        if self.flags & (Flag.ESTOP | Flag.STOPPED | Flag.STOPPING):
            return
        if not self.enabled:
            self.flags |= Flag.STOPPED
            self.cause = cause
            return
        self.cause = cause
        self.flags |= Flag.STOPPING
        self.buffer.clear()
        q, dq = self._previous.copy(), self._speed.copy()
        self._stop_plan = (self.time, q, dq)

    def reset(self) -> None:
        """Clear a latched stop; the drives stay off until the next ENABLE."""
        self.flags &= ~(Flag.ESTOP | Flag.STOPPED | Flag.STOPPING | Flag.WATCHDOG | Flag.FAULT | Flag.UNDERRUN | Flag.LIMIT)
        self.flags &= ~(Flag.ENABLED | Flag.STREAMING)
        self.buffer.clear()
        self._last_setpoint = None
        self._stop_plan = None
        self.pid.reset()
        self.voltage_command[:] = 0.0
        self.cause = ""

    def set_voltages(self, u: np.ndarray) -> str | None:
        """Direct mode: hold these voltages [V] until the next command (clamped at the tick)."""
        if not self.enabled or self.mode != Mode.DIRECT:
            return "voltages need the drives enabled in direct mode"
        u = np.asarray(u, dtype=float)
        if u.shape != (self.n,) or not np.isfinite(u).all():
            self.protective_stop(f"invalid voltage command {u.tolist()}")
            return "voltages must be finite, one per joint"
        self.voltage_command = u.copy()
        return None

    def add_setpoints(self, setpoints: list[SetpointSI]) -> str | None:
        """Streaming mode: append time-stamped setpoints (increasing times, in the future)."""
        if not self.enabled or self.mode != Mode.STREAMING:
            return "setpoints need the drives enabled in streaming mode"
        if len(self.buffer) + len(setpoints) > self.capacity:
            return f"the setpoint buffer holds {self.capacity}; {len(self.buffer)} are queued"
        last_t = self.buffer[-1].t if self.buffer else -math.inf
        for sp in setpoints:
            if not (np.isfinite(sp.q).all() and np.isfinite(sp.dq).all() and np.isfinite(sp.u_ff).all()):
                self.protective_stop("a setpoint holds a non-finite value")
                return "setpoints must be finite"
            if sp.t <= last_t:
                return f"setpoint times must increase (got {sp.t:.6f} s after {last_t:.6f} s)"
            last_t = sp.t
        self.buffer.extend(setpoints)
        return None

    # ------------------------------------------------------------------ the 1 kHz cycle

    @property
    def reading_time(self) -> float:
        """Device time [s] of the last encoder reading (the start of the last tick)."""
        return max(self.ticks - 1, 0) * self.dt

    def tick(self) -> None:
        """One control period: measure at its start, decide the voltage, keep it safe, move the
        plant to the period's end. A voltage commanded now acts from the next tick on."""
        reading = self.plant.reading()
        alpha = self.dt / (self.params.control.derivative_filter_time_constant + self.dt)
        self._speed += alpha * ((reading - self._previous) / self.dt - self._speed)
        self._previous = reading
        u = np.zeros(self.n)
        if self.enabled and not self.flags & (Flag.STOPPING | Flag.ESTOP | Flag.STOPPED):
            silent = (self.ticks - self.last_frame_tick) * self.dt
            if silent > self.watchdog[self.mode]:
                self._watchdog_trip(silent)
            elif self.mode == Mode.DIRECT:
                u = self.voltage_command.copy()
            else:
                u = self._streaming_voltage(reading)
            if self.enabled and not (self.flags & Flag.STOPPING):
                self._check_limits(reading)
        if self.flags & Flag.STOPPING:
            u = self._stopping_voltage(reading)
        if not np.isfinite(u).all() or not np.isfinite(self.plant.q).all():
            self.emergency_stop("a non-finite value in the control loop")
            self.flags |= Flag.FAULT
            u = np.zeros(self.n)
        clamped = np.clip(u, -self.supply, self.supply)
        self.flags = (self.flags | Flag.SATURATED) if (clamped != u).any() else (self.flags & ~Flag.SATURATED)
        self.applied = clamped
        self.plant.advance(clamped, self.dt)
        self.ticks += 1

    def _watchdog_trip(self, silent: float) -> None:
        self.flags |= Flag.WATCHDOG
        cause = f"watchdog: no valid frame from the host for {silent * 1e3:.0f} ms"
        if self.mode == Mode.DIRECT:  # nobody is closing the loop: drives off at once
            self.cause = cause
            self.flags &= ~(Flag.ENABLED | Flag.STREAMING)
            self.voltage_command[:] = 0.0
        else:  # the device still controls: stop under control
            self.protective_stop(cause)

    def _streaming_voltage(self, reading: np.ndarray) -> np.ndarray:
        t = self.time
        while self.buffer and self.buffer[0].t <= t:
            self._last_setpoint = self.buffer.popleft()
        target = self._target(t)
        if target is None:  # stopping after an underrun
            return np.zeros(self.n)
        u, _ = self.pid.update(target.q, reading, target.u_ff, target.dq)
        return u

    def _target(self, t: float) -> SetpointSI | None:
        """The reference at device time t: between the last reached and the next setpoint.

        A dry buffer after a setpoint at rest holds it (the normal end of a stream);
        after a moving one it is an underrun: protective stop.
        """
        previous = self._last_setpoint
        upcoming = self.buffer[0] if self.buffer else None
        if upcoming is None:
            if np.abs(previous.dq).max() > _AT_REST:
                self.flags |= Flag.UNDERRUN
                self.protective_stop(f"the setpoint buffer ran dry at t = {t:.3f} s while the arm was moving")
                return None
            return previous
        span = upcoming.t - previous.t
        w = min(max((t - previous.t) / span, 0.0), 1.0) if span > 0 else 1.0
        return SetpointSI(
            t,
            previous.q + w * (upcoming.q - previous.q),
            previous.dq + w * (upcoming.dq - previous.dq),
            previous.u_ff + w * (upcoming.u_ff - previous.u_ff),
        )

    def _check_limits(self, reading: np.ndarray) -> None:
        outside = (reading < self.lower) | (reading > self.upper)
        if outside.any():
            j = int(np.argmax(outside))
            self.flags |= Flag.LIMIT
            self.protective_stop(
                f"joint {self.params.joints[j].name} reached its limit: {reading[j]:+.3f} rad, allowed [{self.lower[j]:g}, {self.upper[j]:g}]"
            )

    def _stopping_voltage(self, reading: np.ndarray) -> np.ndarray:
        """Track a deceleration to rest at the acceleration limits, then latch drives off."""
        t0, q0, v0 = self._stop_plan
        tau = self.time - t0
        t_stop = np.abs(v0) / self.accel_limits
        a = -np.sign(v0) * self.accel_limits
        tt = np.minimum(tau, t_stop)
        q_ref = q0 + v0 * tt + 0.5 * a * tt**2
        at_rest = tau >= t_stop.max() + 0.05 and np.abs(self._speed).max() < 0.05
        if at_rest or tau > t_stop.max() + 1.0:  # at rest, or not within a second: drives off
            self.flags = (self.flags | Flag.STOPPED) & ~(Flag.STOPPING | Flag.ENABLED | Flag.STREAMING)
            self._stop_plan = None
            return np.zeros(self.n)
        u, _ = self.pid.update(q_ref, reading, None, np.where(tau < t_stop, v0 + a * tt, 0.0))
        return u
