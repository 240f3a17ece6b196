"""What the arm's microcontroller does, in Python: the twin of ``firmware/core/device.c``.

One :class:`Device` runs behind every arm manip simulates: in-process for ``SimArm``,
behind a pseudo-terminal for the emulator, each wired to simulated motors
(:class:`manip.arm.simulated.SimulatedDevice`). Like the C core it never touches the
plant: :meth:`Device.tick` is one 1 kHz control period — take the encoders' counts, check
the watchdog and the limits, decide the voltage — the host's (direct mode), the PID's on
the buffered setpoint (streaming mode, the same :class:`manip.control.controllers.PID`
the host uses) or the arm's weight alone (free-drive) — clamp it to the supply and return
it; :meth:`Device.handle` answers one valid frame of the wire (``device_handle``).

The arm has no brakes, so the device holds it whenever it can. A *hold* is the PID on a
fixed pose plus the gravity voltage of that pose from the device's own model
(:class:`manip.model.dynamics.gravity.GravityModel` of the parameter file, turned into volts by
the inverse drive model at rest). Stops, as IEC 60204-1 defines them:

- emergency stop (category 0): drives off at once, latched; also a direct-mode watchdog
  (the host closing the loop is gone) and device faults (NaN in the loop);
- protective stop (category 2: the host's STOP, watchdog in streaming or free-drive mode,
  buffer underrun, joint limit, invalid command): decelerate under control at the joints'
  acceleration limits, then hold the pose with the drives on, latched.

A latched stop refuses new motion until RESET; RESET never moves the arm (a held arm goes
on holding the same pose, now unlatched, in streaming mode; a cut one stays cut), and
ENABLE holds the pose it measures. A device idle in streaming mode (empty buffer, at rest)
holds through any host silence: its watchdog guards motion, and a hold is already safe.
"""

from __future__ import annotations

import math
import os
from collections import deque
from dataclasses import dataclass

import numpy as np

from manip.arm import protocol as P
from manip.arm.constants import (
    ACCELERATION_MARGIN,
    AT_REST,
    BUFFER_CAPACITY,
    GAINS_KP_MAX,
    GAINS_TD_MAX_S,
    GAINS_TI_MIN_S,
    HOLD_CORRECTION_LIMIT_V,
    HOLD_INTEGRAL_TIME_S,
    HOLD_MODEL_CHANGE,
    HOLD_RAMP_S,
    HOLD_STIFFENING,
    KEEP_OUT_ROUNDING,
    KEEP_OUT_SLACK,
    LIMIT_OVERTRAVEL,
    LIMIT_SLACK,
    REST_MOTION,
    REST_WINDOW,
    RUNAWAY_ERROR,
    RUNAWAY_MARGIN_V,
    RUNAWAY_SPEED,
    RUNAWAY_TIME_S,
    RUNAWAY_WEIGHT_FACTOR,
    SETPOINT_FIRST_SPAN_S,
    SETPOINT_HORIZON_S,
    SETPOINT_LATE_S,
    SETTLE_TIMEOUT,
    VELOCITY_MARGIN,
    WATCHDOG_DIRECT_S,
    WATCHDOG_RANGE,
    WATCHDOG_STREAMING_S,
)
from manip.arm.protocol import ErrorCode, Flag, Mode
from manip.control import pid_kernel
from manip.control.controllers import PID
from manip.errors import InputError
from manip.model import keepouts
from manip.model.drive import Drive
from manip.model.dynamics.gravity import GravityModel
from manip.model.params import ArmGeometry, RobotParams


@dataclass(frozen=True)
class Refusal:
    """Why the device refused a command: the protocol's error code and plain words."""

    code: ErrorCode
    text: str

    def __str__(self) -> str:
        return self.text


@dataclass
class SetpointSI:
    t: float  #: device time [s]
    q: np.ndarray  #: [rad]
    dq: np.ndarray  #: [rad/s]
    u_ff: np.ndarray  #: [V]


def gains_problem(gains: np.ndarray, built_in_kp: np.ndarray) -> str | None:
    """What is wrong with PID gains (n, 3) [Kp V/rad, Ki V/(rad s), Kd V s/rad] for a device
    whose built-in Kp are ``built_in_kp`` (n,), or None: each finite, 0 < Kp <= GAINS_KP_MAX x
    the built-in, 0 <= Ki <= Kp / GAINS_TI_MIN_S, 0 <= Kd <= Kp x GAINS_TD_MAX_S (the bounds of
    ``manip tune``'s search, so that what it finds a device takes)."""
    kp, ki, kd = gains[:, 0], gains[:, 1], gains[:, 2]
    within = (
        (kp > 0.0)
        & (kp <= GAINS_KP_MAX * built_in_kp)
        & (ki >= 0.0)
        & (ki <= kp / GAINS_TI_MIN_S)
        & (kd >= 0.0)
        & (kd <= kp * GAINS_TD_MAX_S)
    )  # NaN fails too
    if within.all():
        return None
    j = int(np.flatnonzero(~within)[0])
    return (
        f"of joint {j + 1} {np.round(gains[j], 4).tolist()}: each finite, 0 < Kp <= {GAINS_KP_MAX:g} x the "
        f"built-in {built_in_kp[j]:g} V/rad, 0 <= Ki <= Kp / {GAINS_TI_MIN_S:g} s, 0 <= Kd <= Kp x {GAINS_TD_MAX_S:g} s"
    )


class Device:
    """The arm's controller board: state machine, setpoint buffer, PID loops, safety.

    ``counts`` (n,): what the encoders read at power-up (default all zero)."""

    def __init__(
        self,
        params: RobotParams,
        counts=None,
        watchdog_direct: float = WATCHDOG_DIRECT_S,
        watchdog_streaming: float = WATCHDOG_STREAMING_S,
        buffer_capacity: int = BUFFER_CAPACITY,
    ):
        for name, seconds in (("watchdog_direct", watchdog_direct), ("watchdog_streaming", watchdog_streaming)):
            if not (math.isfinite(seconds) and WATCHDOG_RANGE[0] <= seconds <= WATCHDOG_RANGE[1]):
                raise InputError(f"{name} must be {WATCHDOG_RANGE[0]:g} to {WATCHDOG_RANGE[1]:g} s, got {seconds!r}")
        if not (isinstance(buffer_capacity, int) and 1 <= buffer_capacity <= 0xFFFF):  # u16 in HELLO_REPLY
            raise InputError(f"buffer_capacity must be 1 to 65535 setpoints, got {buffer_capacity!r}")
        self.params = params
        self.n = params.n_joints
        self.rate = params.control.rate
        self.dt = 1.0 / self.rate
        self.supply = params.control.supply_voltage
        self.lower, self.upper = params.lower_limits, params.upper_limits
        self.accel_limits = params.acceleration_limits
        #: [counts/rad] (n,) of the encoders the parameter file names, and its inverse
        self.counts_per_rad = np.array([j.encoder_resolution for j in params.joints]) / (2 * np.pi)
        self.rad_per_count = 2 * np.pi / np.array([j.encoder_resolution for j in params.joints], dtype=float)
        self.gravity = GravityModel.from_params(params)
        self._built_in_gravity = self.gravity
        self.hold_model = 0  #: the gravity model's id: 0 the built-in one, else the last HOLD_MODEL's
        #: the inverse drive model (eq. 5.13) of every joint, for the holds' and stops' feedforward
        self.drives = Drive.of_joints([j.drive for j in params.joints])
        #: [V/(N m)] (n,) at rest: the joint torque a volt holds
        self.volts_per_newton_metre = self.drives.voltage(np.ones(self.n), 0.0, friction=False, rotor=False)
        self.velocity_limits = params.velocity_limits
        self.pid = PID(params)
        self._built_in_gains = self.pid.gains.copy()
        self.gains_id = 0  #: the PID gains' id: 0 the built-in ones, else the last GAINS's
        self._derive_hold_gains()
        #: [V] (n,) what the present hold learned its model's gravity voltage misses
        self.hold_correction = np.zeros(self.n)
        self._hold_ticks = 0  #: ticks the present hold has run (its stiffening's ramp)
        self._hold_ramp_ticks = max(round(HOLD_RAMP_S * self.rate), 1)
        self._fading = np.zeros(self.n)  #: [V] a released hold's correction, fading out (:meth:`_fade`)
        self._fade_ticks = self._hold_ramp_ticks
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
        self.corrupt = 0  #: the link's count of dropped frames, reported in STATE (the link sets it)
        self.refused = 0  #: commands refused with an ERROR reply
        #: counts every stop and DISABLE (u16), from a random start at power-up: a RESET or
        #: ENABLE must quote the present one, so a stale or replayed one is refused (STALE)
        self.epoch = int.from_bytes(os.urandom(2), "little")
        self._last_setpoint: SetpointSI | None = None
        self._stop_plan: tuple[float, np.ndarray, np.ndarray] | None = None
        self._hold: SetpointSI | None = None  #: the pose a latched protective stop holds
        self._rest_window: deque[np.ndarray] = deque(maxlen=REST_WINDOW)
        self._speed = np.zeros(self.n)
        self._overtravel = np.zeros(self.n)  #: [rad] how far past its limit each joint may be (_check_limits)
        #: the keep-outs of the tool point and the elbow (manip.model.keepouts), and how deep
        #: [m] (K,) each point may lie inside each (enabled inside one: the way out)
        self.keep_outs = keepouts.keep_outs(params)
        self._keep_out_allowance = np.zeros(len(self.keep_outs))
        self._previous = self._reading(np.zeros(self.n, dtype=np.int64) if counts is None else counts)
        #: the loop closed this tick (:meth:`_check_runaway`): the reference [rad] (n,) and the
        #: model's feedforward [V] (n,) it follows, None where nothing follows a reference
        self._loop: tuple[np.ndarray, np.ndarray] | None = None
        self._runaway_ticks = np.zeros(self.n, dtype=int)  #: ticks each joint has run away on end
        self._runaway_limit = max(round(RUNAWAY_TIME_S * self.rate), 1)
        #: [rad/s] (n, 2) each joint's speed at the start and in the middle of its runaway's window
        self._runaway_speed = np.zeros((self.n, 2))
        #: [V] (n,) what each drive's Coulomb friction needs
        self._coulomb_volts = np.array([j.drive.resistance / j.drive.k_phi * j.drive.coulomb for j in params.joints])

    # ------------------------------------------------------------------ time and state

    @property
    def time(self) -> float:
        """Device time [s] since power-up: the start of the next tick."""
        return self.ticks * self.dt

    @property
    def enabled(self) -> bool:
        return bool(self.flags & Flag.ENABLED)

    def _reading(self, counts) -> np.ndarray:
        """Encoder counts (n,) as a position [rad]."""
        counts = np.asarray(counts)
        if counts.shape != (self.n,):
            raise InputError(f"encoder counts for {counts.size} joints; the device has {self.n}")
        return counts * self.rad_per_count

    def measured(self) -> tuple[np.ndarray, np.ndarray]:
        """Encoder position [rad] and its filtered speed [rad/s] (what a firmware knows)."""
        return self._previous.copy(), self._speed.copy()

    # ------------------------------------------------------------------ holding

    def gravity_voltage(self, q: np.ndarray) -> np.ndarray:
        """Voltages (n,) [V] that carry the arm's weight at rest at q [rad] (the device's model)."""
        return self.gravity.torque(q) * self.volts_per_newton_metre

    def stopping_voltage(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Feedforward (n,) [V] of a decelerating joint: the weight at q, the drive's own rotor
        inertia, friction and back-EMF (eq. 5.13 inverted; the links' inertia, small beside the
        rotors', is left to the PID)."""
        return self.drives.voltage(self.gravity.torque(q), dq, ddq)

    def _learn_hold(self, error: np.ndarray, u: np.ndarray) -> None:
        """One tick of a hold's integral on its position ``error`` [rad] (n,), given the
        voltage ``u`` [V] (n,) the drives got: the correction grows at ``hold_gain`` while
        the output is not saturated in the error's direction (as the PID's integral, no
        wind-up), within +-HOLD_CORRECTION_LIMIT_V. A hold on an arm heavier or lighter than
        its model settles in a second instead of the PID's integral time (Kp / Ki: 17 s at
        manip3's shoulder)."""
        free = (np.abs(u) < self.supply) | (u * error < 0.0)
        grown = self.hold_correction + np.where(free, self.hold_gain * error * self.dt, 0.0)
        self.hold_correction = np.clip(grown, -HOLD_CORRECTION_LIMIT_V, HOLD_CORRECTION_LIMIT_V)

    def _holding(self, hold: SetpointSI, reading: np.ndarray) -> np.ndarray:
        """Voltages (n,) [V] that hold ``hold``'s pose: the PID, stiffened, on the model's
        gravity voltage and the correction learned so far."""
        error = hold.q - reading
        if self._hold_ticks == 0:  # the PID's integral (a run's bias) becomes the hold's to keep or unlearn
            integral = self.pid.gains[:, 1] * self.pid.state[:, pid_kernel.PID_INTEGRAL]
            self.hold_correction = np.clip(integral, -HOLD_CORRECTION_LIMIT_V, HOLD_CORRECTION_LIMIT_V)
            self.pid.forget_integral()
        ramp = min(self._hold_ticks / self._hold_ramp_ticks, 1.0)
        self._hold_ticks += 1
        stiffening = ramp * self.hold_stiffness * error
        model = hold.u_ff + self.hold_correction
        self._loop = (hold.q, model)
        u, _ = self.pid.update(hold.q, reading, model + stiffening, hold.dq)
        self._learn_hold(error, u)
        return u

    def _release_hold(self) -> None:
        """Motion resumes from a hold: its correction fades out over HOLD_RAMP_S (no step in
        the voltage, and no stale bias in the motion: part of what a hold learns is the
        friction it rested on, which the next motion does not meet)."""
        if self._hold_ticks:
            fading = self.hold_correction.copy()
            self._forget_hold()
            self._fading, self._fade_ticks = fading, 0

    def _fade(self) -> np.ndarray:
        """The released hold's correction [V] (n,) this tick, fading linearly to zero."""
        if self._fade_ticks >= self._hold_ramp_ticks:
            return np.zeros(self.n)
        self._fade_ticks += 1
        return self._fading * (1.0 - self._fade_ticks / self._hold_ramp_ticks)

    def _forget_hold(self) -> None:
        """A new hold starts from the model's gravity alone, its stiffening ramping in (and
        nothing of an earlier one fades on)."""
        self.hold_correction[:] = 0.0
        self._hold_ticks = 0
        self._fade_ticks = self._hold_ramp_ticks

    def set_hold_model(self, model_id: int, sin, cos) -> Refusal | None:
        """HOLD_MODEL: hold and stop with the gravity coefficients ``sin``, ``cos`` [N m] (one
        of each per loaded joint, :class:`GravityModel`) under ``model_id`` until power-up;
        id 0 with no coefficients brings back the built-in model. Refused (a reason) for
        another count of joints, a value not finite or farther than HOLD_MODEL_CHANGE of the
        largest built-in coefficient from the built-in one, and while the arm may be moving
        (anything but drives off, a latched hold, or streaming with nothing queued at rest).
        A hold in progress goes on without a step: its correction takes the difference."""
        built_in = self._built_in_gravity
        sin, cos = np.asarray(sin, dtype=float), np.asarray(cos, dtype=float)
        if model_id == 0 and len(sin) == 0:
            sin, cos = np.array(built_in.sin), np.array(built_in.cos)
        elif model_id == 0:
            return Refusal(ErrorCode.BAD_REQUEST, "HOLD_MODEL id 0 is the built-in model: it takes no coefficients")
        if len(sin) != len(built_in.joints):
            return Refusal(
                ErrorCode.BAD_REQUEST,
                f"HOLD_MODEL for {len(sin)} loaded joints; the device's model has {len(built_in.joints)}",
            )
        reference = np.concatenate([built_in.sin, built_in.cos])
        given = np.concatenate([sin, cos])
        allowed = HOLD_MODEL_CHANGE * np.abs(reference).max()
        if not (np.abs(given - reference) <= allowed).all():  # NaN fails too
            return Refusal(
                ErrorCode.BAD_REQUEST,
                f"HOLD_MODEL coefficients {np.round(given, 4).tolist()} N m: each must be finite and within "
                f"{allowed:.3g} N m of the built-in {np.round(reference, 4).tolist()}",
            )
        if not self._still():
            return Refusal(ErrorCode.BAD_REQUEST, "HOLD_MODEL only while the arm is still: held, or drives off")
        self.gravity = GravityModel(self.n, built_in.joints, tuple(map(float, sin)), tuple(map(float, cos)))
        if model_id == 0:
            self.gravity = built_in
        self.hold_model = model_id & 0xFFFF
        holding = self._hold if self.flags & Flag.STOPPED else (self._last_setpoint if self._idly_holding() else None)
        if self.enabled and holding is not None:
            new = self.gravity_voltage(holding.q)
            self.hold_correction -= new - holding.u_ff  # the same voltage now: no step
            holding.u_ff = new
        return None

    def _idly_holding(self) -> bool:
        """Streaming with nothing queued, the last setpoint at rest: a stream's end, held."""
        return self.mode == Mode.STREAMING and not self._guarded()

    def _still(self) -> bool:
        """Whether the arm is still, so that its hold model or gains may change: drives off, a
        latched hold, or an idle streaming hold."""
        return not self.enabled or bool(self.flags & Flag.STOPPED) or self._idly_holding()

    def _derive_hold_gains(self) -> None:
        """The holds' gains from the PID's proportional gain: ``hold_gain`` [V/(rad s)] (n,) of
        their own integral (:meth:`_learn_hold`), ``hold_stiffness`` [V/rad] (n,) on top of Kp."""
        self.hold_gain = self.pid.gains[:, 0] * HOLD_STIFFENING / HOLD_INTEGRAL_TIME_S
        self.hold_stiffness = self.pid.gains[:, 0] * (HOLD_STIFFENING - 1.0)

    def set_gains(self, gains_id: int, gains) -> Refusal | None:
        """GAINS: the PID loops run with ``gains`` (n, 3) [Kp V/rad, Ki V/(rad s), Kd V s/rad]
        under ``gains_id`` until power-up; id 0 with no gains brings back the built-in ones.
        Refused (a reason) for another joint count, a gain not finite or outside the bounds
        (GAINS_KP_MAX x the built-in Kp, Ki up to Kp / GAINS_TI_MIN_S, Kd up to Kp x
        GAINS_TD_MAX_S), and while the arm may be moving (as HOLD_MODEL)."""
        gains = np.asarray(gains, dtype=float).reshape(-1, 3) if len(gains) else np.empty((0, 3))
        if gains_id == 0 and len(gains) == 0:
            gains = self._built_in_gains
        elif gains_id == 0:
            return Refusal(ErrorCode.BAD_REQUEST, "GAINS id 0 is the built-in gains: it takes none")
        if len(gains) != self.n:
            return Refusal(ErrorCode.BAD_REQUEST, f"GAINS for {len(gains)} joints; the device has {self.n}")
        problem = gains_problem(gains, self._built_in_gains[:, 0])
        if problem is not None:
            return Refusal(ErrorCode.BAD_REQUEST, f"GAINS {problem}")
        if not self._still():
            return Refusal(ErrorCode.BAD_REQUEST, "GAINS only while the arm is still: held, or drives off")
        self.pid.gains = np.ascontiguousarray(gains, dtype=float)
        self._derive_hold_gains()
        self.gains_id = gains_id & 0xFFFF
        return None

    def _hold_at(self, q: np.ndarray) -> SetpointSI:
        """A setpoint that holds pose q [rad] at rest against gravity."""
        q = np.array(q, dtype=float)
        return SetpointSI(self.time, q, np.zeros(self.n), self.gravity_voltage(q))

    # ------------------------------------------------------------------ commands

    def frame_received(self) -> None:
        """A valid frame arrived: feed the watchdog."""
        self.last_frame_tick = self.ticks

    def _next_epoch(self) -> None:
        self.epoch = (self.epoch + 1) & 0xFFFF

    def _stale(self, what: str, epoch: int | None) -> Refusal | None:
        """Refusal of a RESET or ENABLE quoting another epoch than the present one.

        ``epoch`` None: the device's own code asks (a test bench, a simulator's start);
        every frame from a host quotes one."""
        if epoch is None or epoch == self.epoch:
            return None
        return Refusal(
            ErrorCode.STALE,
            f"{what} quotes epoch {epoch}, the device is at {self.epoch}: a stop or DISABLE came since; read STATE and decide again",
        )

    def enable(self, mode: Mode, epoch: int | None = None) -> Refusal | None:
        """Drives on in ``mode``, holding the measured pose; refused (a reason) while a stop is
        latched or when ``epoch`` is not the present one.

        Also switches the mode of enabled drives. The PID keeps its history when the device
        was already closing the loop in streaming mode (no jolt), and starts afresh otherwise.
        """
        if self.flags.latched:
            return Refusal(ErrorCode.LATCHED, f"a stop is latched ({self.cause or 'unknown cause'}): send RESET first")
        stale = self._stale("ENABLE", epoch)
        if stale:
            return stale
        mode = Mode(mode)
        device_was_holding = self.enabled and self.mode == Mode.STREAMING
        self.mode = mode
        self.flags &= ~(Flag.STREAMING | Flag.FREE_DRIVE | Flag.UNDERRUN | Flag.LIMIT | Flag.SATURATED)
        self.flags |= (
            Flag.ENABLED
            | {Mode.DIRECT: Flag(0), Mode.STREAMING: Flag.STREAMING, Mode.FREE_DRIVE: Flag.FREE_DRIVE}[mode]
        )
        self.buffer.clear()
        # streaming starts by holding where the arm is: never from a stale setpoint
        self._last_setpoint = self._hold_at(self._previous)
        self._allow_overtravel(self._previous)
        # direct mode: the arm's weight is carried until the host's first VOLTAGES
        self.voltage_command = self._last_setpoint.u_ff.copy()
        if not device_was_holding:
            self.pid.reset()
            self._forget_hold()
        self.last_frame_tick = self.ticks
        return None

    def disable(self) -> None:
        """Drives off (the host asked: the arm, which has no brakes, is let go). A stop in
        progress stays latched, its deceleration cut short."""
        if self.flags & Flag.STOPPING:
            self.flags |= Flag.STOPPED
        self._next_epoch()
        self.flags &= ~(Flag.ENABLED | Flag.STREAMING | Flag.FREE_DRIVE | Flag.STOPPING)
        self.voltage_command[:] = 0.0
        self.buffer.clear()
        self._stop_plan = None

    def emergency_stop(self, cause: str = "emergency stop requested") -> None:
        """Category 0: drives off now, latched."""
        self.flags |= Flag.ESTOP
        self._cut(cause)

    def _fault(self, flags: Flag, cause: str) -> None:
        """Category 0 for a fault: drives off now, ``flags`` and FAULT latched (no hold is
        left to claim: STOPPED goes)."""
        self.flags = (self.flags | Flag.FAULT | flags) & ~Flag.STOPPED
        self._cut(cause)

    def _runs_away(self, reading: np.ndarray, u: np.ndarray) -> bool:
        """Whether a joint runs away (constants.RUNAWAY_ERROR), and then the drives are cut
        (FAULT, RUNAWAY). Either the joint moves away from the reference its loop follows
        while the voltage ``u`` [V] (n,) pushes it back harder than its weight and friction
        can explain (:meth:`_runaway_voltage`), for RUNAWAY_TIME_S on end, speeding up away
        from it in the window's second half at least as much as in its first (a push that
        grows brakes an arm that is wired right, whatever else pulls it: its cable, a hand);
        or it lies past its limit farther than any stop overshoots, still moving out."""
        speed = self._speed
        away = np.zeros(self.n, dtype=bool)
        error = np.zeros(self.n)
        if self._loop is not None:
            error = self._loop[0] - reading
            away = (
                (np.abs(error) > RUNAWAY_ERROR)
                & (error * speed < 0.0)
                & (np.abs(speed) > RUNAWAY_SPEED)
                & (u * error > 0.0)
                & (np.abs(u) > self._runaway_voltage(reading))
            )
        outward = np.where(reading > self.upper, speed, -speed)
        escaping = (self._past_limits(reading) > LIMIT_OVERTRAVEL + LIMIT_SLACK) & (outward > RUNAWAY_SPEED)
        running = away | escaping
        ticks = np.where(running, self._runaway_ticks + 1, 0)
        half = self._runaway_limit // 2
        self._runaway_speed[:, 0] = np.where(ticks == 1, np.abs(speed), self._runaway_speed[:, 0])
        self._runaway_speed[:, 1] = np.where(ticks == 1 + half, np.abs(speed), self._runaway_speed[:, 1])
        ending = ticks >= 1 + 2 * half
        first, second = self._runaway_speed[:, 1] - self._runaway_speed[:, 0], np.abs(speed) - self._runaway_speed[:, 1]
        tripped = ending & (escaping | ((first > 0.0) & (second >= first)))
        self._runaway_ticks = np.where(ending, 0, ticks)  # judged: the next window starts afresh
        if not tripped.any():
            return False
        j = int(np.argmax(tripped))
        name = self.params.joints[j].name
        if escaping[j]:
            how = f"it is {self._past_limits(reading)[j]:.3f} rad past its limit and still moving out at {speed[j]:+.2f} rad/s"
        else:
            how = (
                f"it moves away from its reference at {speed[j]:+.2f} rad/s ({error[j]:+.3f} rad off) "
                f"while the drive pushes it back with {u[j]:+.1f} V"
            )
        self._fault(
            Flag.RUNAWAY,
            f"fault: joint {name} runs away: {how}: its motor or its encoder is reversed, or a gain is wrong; drives cut",
        )
        return True

    def _runaway_voltage(self, q: np.ndarray) -> np.ndarray:
        """[V] (n,) more than the arm's weight at pose q [rad] (its model's, half again) and
        the drives' Coulomb friction need, by RUNAWAY_MARGIN_V: a voltage beyond it that
        pushes a joint back brakes it, whatever the arm truly weighs."""
        return RUNAWAY_WEIGHT_FACTOR * np.abs(self.gravity_voltage(q)) + self._coulomb_volts + RUNAWAY_MARGIN_V

    def _cut(self, cause: str) -> None:
        """Drives off at once (the stop's flag is the caller's)."""
        self._runaway_ticks[:] = 0
        self._next_epoch()
        self.flags &= ~(Flag.ENABLED | Flag.STREAMING | Flag.FREE_DRIVE | Flag.STOPPING)
        self.cause = cause
        self.voltage_command[:] = 0.0
        self.buffer.clear()
        self._stop_plan = None
        self._hold = None
        self._forget_hold()

    def protective_stop(self, cause: str) -> None:
        """Category 2: decelerate at the acceleration limits, then hold the pose, latched.

        The first cause wins: a stop already latched is left as it is."""
        if self.flags.latched:
            return
        self._next_epoch()
        self.cause = cause
        self.buffer.clear()
        if not self.enabled:
            self.flags |= Flag.STOPPED
            return
        self.flags |= Flag.STOPPING
        self._release_hold()
        if self.mode != Mode.STREAMING:  # the device's PID was not running: it takes over now
            self.pid.reset()
        # a joint slower than AT_REST is at rest: no deceleration (a 1e-79 rad/s tail of the
        # speed filter would otherwise plan a full-rate deceleration for no time: a 1 ms kick)
        speed = np.where(np.abs(self._speed) < AT_REST, 0.0, self._speed)
        self._stop_plan = (self.time, self._previous.copy(), speed)

    def reset(self, epoch: int | None = None) -> Refusal | None:
        """Clear a latched stop without moving the arm (a reason when refused).

        A held arm goes on holding the same pose, unlatched, in streaming mode (ready for
        setpoints); drives that a stop cut stay off until ENABLE. Refused while a protective
        stop is still decelerating, and when ``epoch`` is not the present one (a RESET sent
        before the latest stop)."""
        stale = self._stale("RESET", epoch)
        if stale:
            return stale
        if self.flags & Flag.STOPPING:
            return Refusal(
                ErrorCode.LATCHED, "the arm is still decelerating from a protective stop: RESET once it holds (STOPPED)"
            )
        self.flags &= ~(
            Flag.ESTOP | Flag.STOPPED | Flag.WATCHDOG | Flag.FAULT | Flag.RUNAWAY | Flag.UNDERRUN | Flag.LIMIT
        )
        self.cause = ""
        if self.enabled and self._hold is not None:  # held by a protective stop: hold on, unlatched
            self.mode = Mode.STREAMING
            self.flags = (self.flags | Flag.STREAMING) & ~Flag.FREE_DRIVE
            self.buffer.clear()
            self._last_setpoint = SetpointSI(self.time, self._hold.q, self._hold.dq, self._hold.u_ff)
            self._allow_overtravel(self._previous)
        elif not self.enabled:  # cut drives stay off, and nothing stale survives
            self.buffer.clear()
            self._last_setpoint = None
            self.pid.reset()
            self._forget_hold()
            self.voltage_command[:] = 0.0
        # enabled and not stopped: nothing was latched, the arm goes on as it was
        self._hold = None
        return None

    def _refuse_motion(self, needed: Mode, what: str) -> Refusal | None:
        if self.flags.latched:
            return Refusal(
                ErrorCode.LATCHED,
                f"{what} refused: a stop is latched ({self.cause or 'unknown cause'}); send RESET first",
            )
        if not self.enabled or self.mode != needed:
            return Refusal(ErrorCode.NOT_ENABLED, f"{what} need the drives enabled in {needed.name.lower()} mode")
        return None

    def set_voltages(self, u: np.ndarray) -> Refusal | None:
        """Direct mode: hold these voltages [V] until the next command (clamped at the tick)."""
        refusal = self._refuse_motion(Mode.DIRECT, "voltages")
        if refusal:
            return refusal
        u = np.asarray(u, dtype=float)
        if u.shape != (self.n,):
            return Refusal(ErrorCode.BAD_REQUEST, f"voltages for {u.size} joints; the device has {self.n}")
        if not np.isfinite(u).all():
            self.protective_stop(f"invalid voltage command {u.tolist()}")
            return Refusal(ErrorCode.BAD_REQUEST, "voltages must be finite")
        self.voltage_command = u.copy()
        return None

    def add_setpoints(self, setpoints: list[SetpointSI], replace: bool = False) -> Refusal | None:
        """Streaming mode: append time-stamped setpoints (increasing times, in the future).

        ``replace`` (REPLAN): first drop every queued setpoint at or after the first new
        one's time — a pause or a stop acts now, not after the queued look-ahead."""
        refusal = self._refuse_motion(Mode.STREAMING, "setpoints")
        if refusal:
            return refusal
        kept = len(self.buffer)
        if replace and setpoints:
            kept = sum(1 for queued in self.buffer if queued.t < setpoints[0].t)  # times increase
        if kept + len(setpoints) > self.capacity:
            return Refusal(ErrorCode.BUFFER_FULL, f"the setpoint buffer holds {self.capacity}; {kept} are queued")
        last_t = self.buffer[kept - 1].t if kept else -math.inf
        # what the arm follows before the first new setpoint: the one queued before it, from its
        # time; else the reference it follows now, from now and over SETPOINT_FIRST_SPAN_S at least
        previous = self.buffer[kept - 1] if kept else self._last_setpoint
        since, span = (previous.t, self.dt) if kept and previous is not None else (self.time, SETPOINT_FIRST_SPAN_S)
        for sp in setpoints:
            if not sp.q.shape == sp.dq.shape == sp.u_ff.shape == (self.n,):
                return Refusal(ErrorCode.BAD_REQUEST, f"a setpoint for {sp.q.size} joints; the device has {self.n}")
            if not (np.isfinite(sp.q).all() and np.isfinite(sp.dq).all() and np.isfinite(sp.u_ff).all()):
                self.protective_stop("a setpoint holds a non-finite value")
                return Refusal(ErrorCode.BAD_REQUEST, "setpoints must be finite")
            if sp.t <= last_t:
                return Refusal(
                    ErrorCode.BAD_REQUEST, f"setpoint times must increase (got {sp.t:.6f} s after {last_t:.6f} s)"
                )
            refusal = (
                self._outside_limits(sp, previous)
                or self._inside_keep_out(sp, previous)
                or self._implausible(sp, previous, since, span)
            )
            if refusal:
                return refusal
            last_t, previous, since, span = sp.t, sp, sp.t, self.dt
        while len(self.buffer) > kept:
            self.buffer.pop()
        self.buffer.extend(setpoints)
        return None

    def _outside_limits(self, sp: SetpointSI, previous: SetpointSI | None) -> Refusal | None:
        """A setpoint beyond a joint's position or velocity limit (one encoder count of slack:
        the host's values arrive rounded to counts). Past a position limit, a setpoint no
        farther out than ``previous`` (the setpoint before it, or the reference followed now)
        is taken: an arm that a stop left beyond its limit may be brought back inside."""
        slack = self.rad_per_count
        allowed = slack if previous is None else np.maximum(self._past_limits(previous.q), 0.0) + slack
        out = self._past_limits(sp.q) > allowed
        fast = np.abs(sp.dq) > self.velocity_limits * (1 + 1e-6) + slack
        if (out | fast).any():
            j = int(np.argmax(out | fast))
            name = self.params.joints[j].name
            if fast[j]:
                return Refusal(
                    ErrorCode.BAD_REQUEST,
                    f"setpoint at t = {sp.t:.3f} s: {name} at {sp.dq[j]:+.3f} rad/s, limit {self.velocity_limits[j]:g} rad/s",
                )
            return Refusal(
                ErrorCode.BAD_REQUEST,
                f"setpoint at t = {sp.t:.3f} s: {name} at {sp.q[j]:+.4f} rad, allowed [{self.lower[j]:g}, {self.upper[j]:g}]"
                + (" (or no farther out than the arm is)" if previous is not None and allowed[j] > slack[j] else ""),
            )
        return None

    def _keep_out_depths(self, q: np.ndarray) -> np.ndarray:
        """[m] (K,) how deep the tool point and the elbow lie in each keep-out at pose q."""
        geometry = self.params.geometry
        if not self.keep_outs or not isinstance(geometry, ArmGeometry):
            return np.zeros(0)
        return keepouts.depths(self.keep_outs, geometry, q)

    def _inside_keep_out(self, sp: SetpointSI, previous: SetpointSI | None) -> Refusal | None:
        """A setpoint whose tool point or elbow lies inside a keep-out, deeper than
        ``previous`` (the setpoint before it, or the reference followed now) did by more
        than KEEP_OUT_ROUNDING: an arm a stop left inside one may be brought out."""
        if not self.keep_outs:
            return None
        before = np.zeros(len(self.keep_outs)) if previous is None else self._keep_out_depths(previous.q)
        depth = self._keep_out_depths(sp.q)
        bad = depth > np.maximum(before, 0.0) + KEEP_OUT_ROUNDING
        if not bad.any():
            return None
        k = int(np.argmax(bad))
        return Refusal(
            ErrorCode.BAD_REQUEST,
            f"setpoint at t = {sp.t:.3f} s: keep-out: {self.keep_outs[k].describe(depth[k])}",
        )

    def _past_limits(self, q: np.ndarray) -> np.ndarray:
        """How far (n,) [rad] each joint of pose q lies past its position limit (<= 0: inside)."""
        return np.maximum(self.lower - q, q - self.upper)

    def _implausible(self, sp: SetpointSI, previous: SetpointSI | None, since: float, span: float) -> Refusal | None:
        """A setpoint the device cannot mean to follow: due too far ahead of its present or
        too far behind it (wrap-safe: ``sp.t`` is on the unwrapped clock), a feedforward
        beyond the supply, or a jump from ``previous`` (the setpoint before it, or the
        reference the device follows), from the time ``since`` [s] and over ``span`` [s] at
        least, faster than the velocity limit or a change of speed faster than the
        acceleration limit allows (with their margins, and two encoder counts of slack: the
        values arrive rounded to counts)."""
        lead = sp.t - self.time
        if lead > SETPOINT_HORIZON_S or lead < -SETPOINT_LATE_S:
            where = f"{lead:.3f} s ahead" if lead > 0 else f"{-lead:.3f} s in the past"
            return Refusal(
                ErrorCode.BAD_REQUEST,
                f"setpoint due {where}: allowed from {SETPOINT_LATE_S:g} s behind to {SETPOINT_HORIZON_S:g} s ahead",
            )
        if (np.abs(sp.u_ff) > self.supply + 1e-3).any():
            return Refusal(
                ErrorCode.BAD_REQUEST,
                f"setpoint feedforward {np.round(sp.u_ff, 3).tolist()} V beyond the {self.supply:g} V supply",
            )
        if previous is None:
            return None
        dt = max(sp.t - since, span)
        slack = 2 * self.rad_per_count / dt
        speed = np.abs(sp.q - previous.q) / dt
        accel = np.abs(sp.dq - previous.dq) / dt
        fast = speed > self.velocity_limits * VELOCITY_MARGIN + slack
        sudden = accel > self.accel_limits * ACCELERATION_MARGIN + slack
        if fast.any():
            j = int(np.argmax(fast))
            return Refusal(
                ErrorCode.BAD_REQUEST,
                f"setpoint at t = {sp.t:.3f} s implies {self.params.joints[j].name} at {speed[j]:.2f} rad/s "
                f"from the one before, limit {self.velocity_limits[j]:g} rad/s",
            )
        if sudden.any():
            j = int(np.argmax(sudden))
            return Refusal(
                ErrorCode.BAD_REQUEST,
                f"setpoint at t = {sp.t:.3f} s changes {self.params.joints[j].name}'s speed at {accel[j]:.1f} rad/s^2, "
                f"limit {self.accel_limits[j]:g} rad/s^2",
            )
        return None

    # ------------------------------------------------------------------ frames (device_handle)

    def handle(self, message: P.Message) -> P.Message:
        """The reply to one valid frame (STATE, HELLO_REPLY or ERROR), same seq; every frame
        feeds the watchdog."""
        self.frame_received()
        kind, seq, body = message.type, message.seq, message.body
        try:
            refusal = None
            if kind == P.MsgType.HELLO:
                version = body[0] if body else 0
                if version != P.PROTOCOL_VERSION:
                    return self._error(
                        seq, ErrorCode.BAD_VERSION, f"device speaks protocol {P.PROTOCOL_VERSION}, host {version}"
                    )
                return P.Message(P.MsgType.HELLO_REPLY, seq, self.hello_body())
            if kind == P.MsgType.ENABLE:
                refusal = self.enable(*P.unpack_enable(body))
            elif kind == P.MsgType.DISABLE:
                self.disable()
            elif kind == P.MsgType.ESTOP:
                self.emergency_stop("emergency stop requested by the host")
            elif kind == P.MsgType.STOP:
                self.protective_stop("protective stop requested by the host")
            elif kind == P.MsgType.RESET:
                refusal = self.reset(P.unpack_reset(body))
            elif kind == P.MsgType.HOLD_MODEL:
                refusal = self.set_hold_model(*P.unpack_hold_model(body))
            elif kind == P.MsgType.GAINS:
                refusal = self.set_gains(*P.unpack_gains(body))
            elif kind == P.MsgType.VOLTAGES:
                millivolts = P.unpack_voltages(body)
                if len(millivolts) != self.n:
                    return self.refuse(
                        seq, ErrorCode.BAD_REQUEST, f"VOLTAGES for {len(millivolts)} joints; the device has {self.n}"
                    )
                refusal = self.set_voltages(np.array(millivolts, dtype=float) / 1000.0)
            elif kind in (P.MsgType.SETPOINTS, P.MsgType.REPLAN):
                frame = P.unpack_setpoints(body)
                if frame and len(frame[0].position) != self.n:  # before any arithmetic: numpy would broadcast
                    return self.refuse(
                        seq,
                        ErrorCode.BAD_REQUEST,
                        f"{kind.name} for {len(frame[0].position)} joints; the device has {self.n}",
                    )
                setpoints = [
                    SetpointSI(
                        self._device_time(sp.time_us),
                        np.array(sp.position) / self.counts_per_rad,
                        np.array(sp.speed) / self.counts_per_rad,
                        np.array(sp.feedforward_mv) / 1000.0,
                    )
                    for sp in frame
                ]
                refusal = self.add_setpoints(setpoints, replace=kind == P.MsgType.REPLAN)
            elif kind != P.MsgType.HEARTBEAT:
                return self._error(seq, ErrorCode.BAD_REQUEST, f"the device does not take {kind.name}")
            if refusal:
                return self.refuse(seq, refusal.code, refusal.text)
        except (P.ProtocolError, ValueError, IndexError) as exc:
            return self._error(seq, ErrorCode.BAD_FRAME, str(exc))
        return P.Message(P.MsgType.STATE, seq, self.state_body(seq))

    def refuse(self, seq: int, code: ErrorCode, text: str) -> P.Message:
        """An ERROR reply without acting (also for a RESET or ENABLE older than an emergency stop)."""
        self.refused += 1
        return self._error(seq, code, text)

    def _error(self, seq: int, code: ErrorCode, text: str) -> P.Message:
        return P.Message(P.MsgType.ERROR, seq, P.pack_error(code, text))

    def state_body(self, seq: int) -> bytes:
        """STATE: the last reading in counts and counts/s, the applied voltages in mV."""
        q, dq = self.measured()
        return P.State(
            time_us=int(round(self.reading_time * 1e6)),
            flags=int(self.flags),
            buffer_level=len(self.buffer),
            corrupt_frames=self.corrupt,
            acked_seq=seq,
            epoch=self.epoch,
            position=tuple(int(v) for v in np.round(q * self.counts_per_rad)),
            speed=tuple(int(v) for v in np.round(dq * self.counts_per_rad)),
            voltage_mv=tuple(int(v) for v in np.round(np.clip(self.applied, -32.767, 32.767) * 1000)),
        ).pack()

    def hello_body(self) -> bytes:
        return P.Hello(
            P.PROTOCOL_VERSION,
            self.n,
            int(self.rate),
            self.capacity,
            tuple(j.encoder_resolution for j in self.params.joints),
            int(self.supply * 1000),
            self.hold_model,
            self.gains_id,
        ).pack()

    def _device_time(self, time_us: int) -> float:
        """[s] of a setpoint's u32 time on the device's unwrapped clock: the instant nearest
        the present with those low 32 bits (the wire's time wraps after 71 min)."""
        now = int(round(self.time * 1e6))
        offset = (time_us - now + 2**31) % 2**32 - 2**31
        return (now + offset) * 1e-6

    # ------------------------------------------------------------------ the 1 kHz cycle

    @property
    def reading_time(self) -> float:
        """Device time [s] of the last encoder reading (the start of the last tick)."""
        return max(self.ticks - 1, 0) * self.dt

    def tick(self, counts) -> np.ndarray:
        """One control period: the encoders' ``counts`` (n,) at its start in, the voltages [V]
        (n,) for the drives over the period out (clamped to the supply; zero with the drives
        off). A voltage commanded now acts from the next tick on."""
        reading = self._reading(counts)
        alpha = self.dt / (self.params.control.derivative_filter_time_constant + self.dt)
        self._speed += alpha * ((reading - self._previous) / self.dt - self._speed)
        self._previous = reading
        self._loop = None
        u = self._control_voltage(reading) if self.enabled else np.zeros(self.n)
        if not (np.isfinite(u).all() and np.isfinite(self._speed).all()):
            self._fault(Flag.FAULT, "fault: a non-finite value in the control loop")
            u = np.zeros(self.n)
        elif self.enabled and self._runs_away(reading, u):
            u = np.zeros(self.n)
        clamped = np.clip(u, -self.supply, self.supply)
        self.flags = (self.flags | Flag.SATURATED) if (clamped != u).any() else (self.flags & ~Flag.SATURATED)
        self.applied = clamped
        self.ticks += 1
        return clamped.copy()

    def _control_voltage(self, reading: np.ndarray) -> np.ndarray:
        """The voltage of enabled drives this tick: stopping, holding, or the mode's own."""
        if self.flags & Flag.STOPPED:
            return self._hold_voltage(reading)
        u = np.zeros(self.n)
        if not self.flags & Flag.STOPPING:
            silent = (self.ticks - self.last_frame_tick) * self.dt
            if silent > self.watchdog[Mode.DIRECT if self.mode == Mode.DIRECT else Mode.STREAMING] and self._guarded():
                self._watchdog_trip(silent)
                if not self.enabled:
                    return np.zeros(self.n)
            elif self.mode == Mode.DIRECT:
                u = self.voltage_command.copy()
            elif self.mode == Mode.FREE_DRIVE:
                u = self.gravity_voltage(reading)
            else:
                u = self._streaming_voltage(reading)
            self._check_limits(reading)
        if self.flags & Flag.STOPPING:
            return self._stopping_voltage(reading)
        return u

    def _guarded(self) -> bool:
        """Whether host silence matters now: always, except to a streaming device idly holding."""
        if self.mode != Mode.STREAMING:
            return True
        if self._last_setpoint is None:
            return bool(self.buffer)
        return bool(self.buffer) or np.abs(self._last_setpoint.dq).max() > AT_REST

    def _watchdog_trip(self, silent: float) -> None:
        cause = f"watchdog: no valid frame from the host for {silent * 1e3:.0f} ms"
        if self.mode == Mode.DIRECT:  # nobody is closing the loop: drives off at once
            self.flags |= Flag.WATCHDOG
            self._cut(cause)
        else:  # the device still controls: stop under control and hold
            self.protective_stop(cause)
            self.flags |= Flag.WATCHDOG

    def _streaming_voltage(self, reading: np.ndarray) -> np.ndarray:
        """The PID on the buffer's reference; idle (nothing queued, the last setpoint at
        rest), a hold that learns its gravity's error (:meth:`_learn_hold`)."""
        t = self.time
        while self.buffer and self.buffer[0].t <= t:
            self._last_setpoint = self.buffer.popleft()
        target = self._target(t)
        if target is None:  # stopping after an underrun
            return np.zeros(self.n)
        idle = not self.buffer and np.abs(target.dq).max() <= AT_REST
        if not idle:
            self._release_hold()
            model = target.u_ff + self._fade()
            self._loop = (target.q, model)
            u, _ = self.pid.update(target.q, reading, model, target.dq)
            return u
        u = self._holding(target, reading)
        return u

    def _target(self, t: float) -> SetpointSI | None:
        """The reference at device time t: between the last reached and the next setpoint.

        A dry buffer after a setpoint at rest holds it (the normal end of a stream);
        after a moving one it is an underrun: protective stop.
        """
        previous = self._last_setpoint
        assert previous is not None  # ENABLE and RESET set it before streaming runs
        upcoming = self.buffer[0] if self.buffer else None
        if upcoming is None:
            if np.abs(previous.dq).max() > AT_REST:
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
        """A protective stop for a joint past its position limit by more than its allowance,
        one inside that could no longer stop before its limit at its acceleration limit, or
        one faster than VELOCITY_MARGIN x its velocity limit — in every mode, whatever the
        host commands. The allowance is none, but for a joint enabled past its limit (where a
        stop left it): there it may rest and move back inside, the allowance shrinking with
        every step in (LIMIT_SLACK of give), and not move out."""
        speed = self._speed
        past = self._past_limits(reading)
        self._overtravel = np.where(past > 0, np.minimum(self._overtravel, past + LIMIT_SLACK), 0.0)
        beyond = past > self._overtravel
        ahead = reading + speed * np.abs(speed) / (2 * self.accel_limits)  # where a stop now would end
        braking = (past <= 0) & ((ahead < self.lower) | (ahead > self.upper))
        fast = np.abs(speed) > self.velocity_limits * VELOCITY_MARGIN
        if not (beyond | braking | fast).any():
            self._check_keep_outs(reading, ahead)
            return
        j = int(np.argmax(beyond | braking | fast))
        name, allowed = self.params.joints[j].name, f"allowed [{self.lower[j]:g}, {self.upper[j]:g}]"
        if beyond[j]:
            cause = f"joint {name} reached its limit: {reading[j]:+.3f} rad, {allowed}"
        elif braking[j]:
            cause = f"joint {name} would pass its limit: at {reading[j]:+.3f} rad and {speed[j]:+.2f} rad/s it stops at {ahead[j]:+.3f} rad, {allowed}"
        else:
            cause = f"joint {name} moved at {speed[j]:+.2f} rad/s, limit {self.velocity_limits[j]:g} rad/s"
        self.protective_stop(cause)
        self.flags |= Flag.LIMIT

    def _check_keep_outs(self, reading: np.ndarray, ahead: np.ndarray) -> None:
        """A protective stop for the tool point or the elbow inside a keep-out deeper than
        its allowance, or outside one it would enter before a stop now could end (at the
        pose ``ahead``): in every mode, whatever the host commands. Enabled inside one, a
        point may rest there and come out, the allowance shrinking as it does
        (KEEP_OUT_SLACK of give), and not go deeper."""
        if not self.keep_outs:
            return
        depth = self._keep_out_depths(reading)
        self._keep_out_allowance = np.where(
            depth > 0, np.minimum(self._keep_out_allowance, depth + KEEP_OUT_SLACK), 0.0
        )
        beyond = depth > self._keep_out_allowance
        entering = (depth <= 0) & (self._keep_out_depths(ahead) > 0)
        if not (beyond | entering).any():
            return
        k = int(np.argmax(beyond | entering))
        name = self.keep_outs[k].name
        if beyond[k]:
            cause = f"keep-out: {self.keep_outs[k].describe(depth[k])}"
        else:
            cause = f"keep-out: the {name} would be entered before the arm could stop"
        self.protective_stop(cause)
        self.flags |= Flag.LIMIT

    def _allow_overtravel(self, q: np.ndarray) -> None:
        """Drives enabled (or a hold resumed) at pose q [rad]: a joint past its limit, by up to
        LIMIT_OVERTRAVEL, may stay there and come back inside (:meth:`_check_limits`); a
        point inside a keep-out may come out of it (:meth:`_check_keep_outs`)."""
        past = self._past_limits(q)
        self._overtravel = np.where((past > 0) & (past <= LIMIT_OVERTRAVEL), past + LIMIT_SLACK, 0.0)
        depth = self._keep_out_depths(q)
        self._keep_out_allowance = np.where(depth > 0, depth + KEEP_OUT_SLACK, 0.0)

    def _stopping_voltage(self, reading: np.ndarray) -> np.ndarray:
        """Track a deceleration to rest at the acceleration limits, hold its end until the arm
        is at rest, then latch the hold of the pose where the arm came to rest."""
        assert self._stop_plan is not None  # set by protective_stop while STOPPING
        t0, q0, v0 = self._stop_plan
        tau = self.time - t0
        t_stop = np.abs(v0) / self.accel_limits
        a = -np.sign(v0) * self.accel_limits
        tt = np.minimum(tau, t_stop)
        q_ref = q0 + v0 * tt + 0.5 * a * tt**2
        if tau >= t_stop.max():
            self._rest_window.append(reading)
            window = np.array(self._rest_window)
            at_rest = len(window) == self._rest_window.maxlen and np.ptp(window, axis=0).max() <= REST_MOTION
            if at_rest or tau >= t_stop.max() + SETTLE_TIMEOUT:
                # hold where the arm came to rest, on the model's gravity alone: the tracking
                # history in the integral would push it away from there
                self._hold = self._hold_at(reading)
                self._stop_plan = None
                self._rest_window.clear()
                self.pid.forget_integral()
                self._forget_hold()
                self.flags = (self.flags | Flag.STOPPED) & ~Flag.STOPPING
                return self._hold_voltage(reading)
        decelerating = tau < t_stop
        dq_ref, ddq_ref = np.where(decelerating, v0 + a * tt, 0.0), np.where(decelerating, a, 0.0)
        model = self.stopping_voltage(q_ref, dq_ref, ddq_ref) + self._fade()
        self._loop = (q_ref, model)
        u, _ = self.pid.update(q_ref, reading, model, dq_ref)
        return u

    def _hold_voltage(self, reading: np.ndarray) -> np.ndarray:
        hold = self._hold
        assert hold is not None  # set when a protective stop latches
        return self._holding(hold, reading)
