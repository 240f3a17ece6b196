"""``ProtocolArm``: the host side of docs/protocol.md, whatever carries the frames.

One class turns the arm's commands into frames and the device's replies into
:class:`~manip.arm.base.ArmState`: the handshake (HELLO checked against the parameter file),
counts to radians, the 32-bit device clock unwrapped, the epoch every RESET and ENABLE quotes,
a refusal raised as :class:`~manip.arm.base.ArmRefused` with the device's words. Its
subclasses only carry frames: :class:`~manip.arm.serial_arm.SerialArm` over a serial line
(timeouts, retries), :class:`~manip.arm.simulated.SimArm` to the firmware's core in this
process.
"""

from __future__ import annotations

import abc

import numpy as np

from manip.arm import protocol as P
from manip.arm.base import (
    KEEP_GAINS,
    KEEP_HOLD_MODEL,
    Arm,
    ArmLinkError,
    ArmRefused,
    ArmState,
    gains_fields,
    hold_model_fields,
)
from manip.arm.link import checked_reply
from manip.arm.profile import device_changes
from manip.errors import InputError
from manip.model.dynamics.gravity import GravityModel
from manip.model.params import RobotParams

#: the smallest setpoint buffer a device may report: a second of look-ahead at 20 ms spacing
MIN_BUFFER_CAPACITY = 50
#: [s] how long a host asks again for GAINS that the device refuses until its hold has settled
GAINS_SETTLE_WAIT_S = 3.0


class ProtocolArm(Arm):
    """An arm whose device speaks docs/protocol.md. ``hold_model``: the gravity model the
    device is to hold with (an arm profile's), sent at connect unless the device's HELLO says
    it holds with it already; None: its built-in one; ``"device"`` (KEEP_HOLD_MODEL):
    whichever it holds with. ``gains`` (n, 3): the PID gains its loops are to run with, the
    same way (KEEP_GAINS: whichever they run with). ``measured_on``: the HELLO fields of the
    device an arm profile was measured on (:func:`manip.arm.profile.device_fields`): another
    device is refused at connect, before anything is sent to it (None: any device of the
    parameter file's arm)."""

    max_setpoints = (P.MAX_FRAME - 7) // (4 + 10 * 3)  # per SETPOINTS frame for 3 joints: 14
    min_buffer_capacity = MIN_BUFFER_CAPACITY  #: the smallest buffer a device of this kind may report

    def __init__(
        self,
        params: RobotParams,
        hold_model: GravityModel | None | str = KEEP_HOLD_MODEL,
        gains=KEEP_GAINS,
        measured_on: dict | None = None,
    ):
        self.params = params
        self.measured_on = measured_on
        self._seq = 0
        self._scale = np.array([j.encoder_resolution for j in params.joints], dtype=float) / (2 * np.pi)
        self._supply = params.control.supply_voltage
        self._time_high = 0
        self._last_us = 0
        self._epoch = 0  # the device's epoch as last read (every STATE carries it)
        self.hello: P.Hello | None = None
        self.hold_model = hold_model
        self.gains = gains

    @property
    def where(self) -> str:
        """Where the device is, for messages: its port, or "the simulated arm"."""
        return self.description

    @abc.abstractmethod
    def _exchange(self, message: P.Message) -> P.Message | None:
        """One frame to the device and its reply (None: none came, the caller gives up)."""

    def _request(self, kind: P.MsgType, body: bytes = b"", expect: P.MsgType = P.MsgType.STATE) -> P.Message:
        self._seq = (self._seq + 1) & 0xFFFF
        reply = self._exchange(P.Message(kind, self._seq, body))
        if reply is None:
            raise ArmLinkError(f"no reply from {self.where} to {kind.name}")
        return checked_reply(kind, reply, expect, self.where)

    # ------------------------------------------------------------------ handshake

    def read_hello(self) -> P.Hello:
        """What the device says it is, and the hold model and gains it runs with now."""
        reply = self._request(P.MsgType.HELLO, bytes([P.PROTOCOL_VERSION]), expect=P.MsgType.HELLO_REPLY)
        try:
            return P.Hello.unpack(reply.body)
        except P.ProtocolError as exc:
            raise ArmLinkError(f"{self.where}: a malformed HELLO_REPLY (protocol error: {exc})") from None

    def _handshake(self) -> None:
        """HELLO checked against the parameter file, the first STATE, the hold model, the gains."""
        hello = self.read_hello()
        if hello.n_joints != self.params.n_joints:
            raise ArmLinkError(
                f"the device on {self.where} has {hello.n_joints} joints, {self.params.name} has {self.params.n_joints}"
            )
        expected = tuple(j.encoder_resolution for j in self.params.joints)
        mismatch = ""
        if hello.rate_hz != int(self.params.control.rate):
            mismatch = f"runs at {hello.rate_hz} Hz, {self.params.name} at {self.params.control.rate:g} Hz"
        elif tuple(hello.counts_per_rev) != expected:
            mismatch = f"counts {list(hello.counts_per_rev)} per revolution, {self.params.name} {list(expected)}"
        elif not 0 < hello.supply_mv <= 32767:
            mismatch = f"reports a supply of {hello.supply_mv} mV"
        elif hello.buffer_capacity < self.min_buffer_capacity:
            mismatch = f"buffers {hello.buffer_capacity} setpoints (a stream needs {self.min_buffer_capacity} at least)"
        if mismatch:
            raise ArmLinkError(f"the device on {self.where} {mismatch}: is it the arm of this parameter file?")
        if self.measured_on is not None:
            changed = device_changes(self.measured_on, hello)
            if changed:
                raise ArmLinkError(
                    f"the arm profile was measured on another device than the one on {self.where} "
                    f"({'; '.join(changed)}): run manip bringup on this arm, or choose --profile none"
                )
        self.hello = hello
        self.max_setpoints = (P.MAX_FRAME - 7) // (4 + 10 * hello.n_joints)
        self.buffer_capacity = hello.buffer_capacity
        self._scale = np.array(hello.counts_per_rev, dtype=float) / (2 * np.pi)
        self._supply = hello.supply_mv / 1000.0
        self.read_state()  # learns the epoch a first RESET or ENABLE must quote
        # what a profile asks of the device, sent unless HELLO names it already
        if self.hold_model != KEEP_HOLD_MODEL and hello.hold_model != hold_model_fields(self.hold_model)[0]:
            self._at_connect(self.set_hold_model, self.hold_model, "gravity model; --profile none holds with")
        if not isinstance(self.gains, str) and hello.gains != gains_fields(self.gains)[0]:
            self._at_connect(self.set_gains, self.gains, "gains; --profile none runs")

    @staticmethod
    def _at_connect(send, value, what: str) -> None:
        try:
            send(value)
        except ArmRefused as exc:
            raise ArmRefused(f"{exc} (the arm profile's {what} the device's own)", exc.code) from None

    # ------------------------------------------------------------------ state

    def _state(self, reply: P.Message) -> ArmState:
        """The arm's state from a STATE reply, checked: its length, its joint count (HELLO's)
        and positions that are a pose of this arm (within 2 pi of its limits); anything else
        is a protocol error of the device, an :class:`ArmLinkError` naming it."""
        try:
            s = P.State.unpack(reply.body)
        except P.ProtocolError as exc:
            raise ArmLinkError(f"{self.where}: a malformed STATE from the device (protocol error: {exc})") from None
        n = self.params.n_joints
        if len(s.position) != n:
            raise ArmLinkError(
                f"{self.where}: the device's STATE has {len(s.position)} joints, its HELLO said {n} (protocol error)"
            )
        q = np.array(s.position) / self._scale
        lower, upper = self.params.lower_limits, self.params.upper_limits
        wild = (q < lower - 2 * np.pi) | (q > upper + 2 * np.pi)
        if wild.any():
            j = int(np.argmax(wild))
            raise ArmLinkError(
                f"{self.where}: the device reports the {self.params.joint_names[j]} at {s.position[j]} counts "
                f"({q[j]:.1f} rad): no pose of this arm (limits [{lower[j]:g}, {upper[j]:g}] rad); its encoder "
                "counts or the link are wrong"
            )
        if s.time_us < self._last_us:  # the device's u32 microseconds wrapped
            self._time_high += 1 << 32
        self._last_us = s.time_us
        flags = P.Flag(s.flags)
        self._epoch = s.epoch
        return ArmState(
            (self._time_high + s.time_us) * 1e-6,
            q,
            np.array(s.speed) / self._scale,
            np.array(s.voltage_mv) / 1000.0,
            flags,
            s.buffer_level,
            self._cause(flags),
            s.epoch,
        )

    def _cause(self, flags: P.Flag) -> str:
        """The device's own words for a latched stop, where it gives them beside STATE ('': the
        flags say it, :attr:`ArmState.stop_cause`)."""
        return ""

    # ------------------------------------------------------------------ commands

    def read_state(self) -> ArmState:
        return self._state(self._request(P.MsgType.HEARTBEAT))

    def enable(self, mode: P.Mode = P.Mode.STREAMING) -> ArmState:
        return self._state(self._request(P.MsgType.ENABLE, P.pack_enable(mode, self._epoch)))

    def disable(self) -> ArmState:
        return self._state(self._request(P.MsgType.DISABLE))

    def command_voltages(self, u) -> np.ndarray:
        return self.drive(u)[0]

    def drive(self, u) -> tuple[np.ndarray, ArmState]:
        u = np.asarray(u, dtype=float)
        if u.shape != (self.params.n_joints,) or not np.isfinite(u).all():
            raise InputError(f"voltages must be {self.params.n_joints} finite numbers, got {u.tolist()}")
        # sent as asked (within the wire's range): the device clamps to its supply and says so (SATURATED)
        sent = np.clip(u, -32.767, 32.767)
        reply = self._request(P.MsgType.VOLTAGES, P.pack_voltages([int(v) for v in np.round(sent * 1000)]))
        return np.clip(u, -self._supply, self._supply), self._state(reply)

    def send_setpoints(self, times, q, dq, u_ff, replace: bool = False) -> ArmState:
        """In frames of :attr:`max_setpoints` (the first a REPLAN when ``replace``): a refused
        frame raises, the frames before it stay queued."""
        times, q, dq, u_ff = (np.asarray(a, dtype=float) for a in (times, q, dq, u_ff))
        state = None
        for k in range(0, max(len(times), 1), self.max_setpoints):
            rows = slice(k, k + self.max_setpoints)
            state = self._send_frame(times[rows], q[rows], dq[rows], u_ff[rows], replace and k == 0)
        assert state is not None
        return state

    def _send_frame(self, times, q, dq, u_ff, replace: bool) -> ArmState:
        if not all(np.isfinite(a).all() for a in (times, q, dq, u_ff)):
            raise InputError("setpoints must be finite numbers: a NaN or an infinity reached the host's last check")
        setpoints = [setpoint_of(t, a, b, c, self._scale) for t, a, b, c in zip(times, q, dq, u_ff)]
        kind = P.MsgType.REPLAN if replace else P.MsgType.SETPOINTS
        return self._state(self._request(kind, P.pack_setpoints(setpoints)))

    def set_hold_model(self, gravity) -> ArmState:
        body = P.pack_hold_model(*hold_model_fields(gravity))
        state = self._state(self._request(P.MsgType.HOLD_MODEL, body))
        self.hold_model = gravity
        return state

    def set_gains(self, gains) -> ArmState:
        """GAINS; a device that refuses them until its hold has settled (the change would step
        a holding voltage) is asked again for up to GAINS_SETTLE_WAIT_S of its clock."""
        body = P.pack_gains(*gains_fields(gains))
        deadline = self.clock.now() + GAINS_SETTLE_WAIT_S
        while True:
            try:
                state = self._state(self._request(P.MsgType.GAINS, body))
                break
            except ArmRefused as exc:
                if "settled" not in str(exc) or self.clock.now() >= deadline:
                    raise
                self.clock.sleep_until(self.clock.now() + 0.05)
        self.gains = gains
        return state

    def emergency_stop(self) -> ArmState:
        return self._state(self._request(P.MsgType.ESTOP))

    def protective_stop(self) -> ArmState:
        return self._state(self._request(P.MsgType.STOP))

    def reset(self) -> ArmState:
        return self._state(self._request(P.MsgType.RESET, P.pack_reset(self._epoch)))


def setpoint_of(t: float, q, dq, u_ff, counts_per_rad) -> P.Setpoint:
    """A setpoint in SI units — device time [s], q [rad], dq [rad/s], u_ff [V] (n,) — as the wire
    carries it: microseconds (u32, wrapping), counts and counts/s at ``counts_per_rad`` (n,), mV
    within the i16 range."""
    return P.Setpoint(
        int(round(t * 1e6)) & 0xFFFFFFFF,
        tuple(int(v) for v in np.round(np.asarray(q, dtype=float) * counts_per_rad)),
        tuple(int(v) for v in np.round(np.asarray(dq, dtype=float) * counts_per_rad)),
        tuple(int(v) for v in np.round(np.clip(u_ff, -32.767, 32.767) * 1000)),
    )
