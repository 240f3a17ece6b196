"""A host for device-level tests: the firmware's core on the simulated arm
(:class:`~manip.arm.simulated.SimulatedDevice`), commanded in frames, one tick at a time.

The tests of stops, holds and refusals drive the device tick by tick and send it commands
between ticks, as a host's frames arrive between a chip's ticks. :class:`FramedDevice` gives
them that in a few words: each command is the protocol's frame, its refusal the device's ERROR
(a :class:`Refusal`), its state the device's STATE. Nothing here decides anything the device
decides: it is a host, not a device.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from manip.arm import protocol as P
from manip.arm.protocol import Mode, MsgType
from manip.arm.protocol_arm import setpoint_of
from manip.arm.simulated import SimulatedDevice
from manip.model.drive import HoldingVoltage


@dataclass(frozen=True)
class Refusal:
    code: P.ErrorCode
    text: str


@dataclass
class SetpointSI:
    t: float  #: device time [s]
    q: np.ndarray  #: [rad]
    dq: np.ndarray  #: [rad/s]
    u_ff: np.ndarray  #: [V]


class FramedDevice(SimulatedDevice):
    """A :class:`SimulatedDevice` with a host's commands, each one frame."""

    def __init__(self, params, *args, **kwargs):
        super().__init__(params, *args, **kwargs)
        self.n = params.n_joints
        self.scale = np.array([j.encoder_resolution for j in params.joints], dtype=float) / (2 * np.pi)
        self.gravity_voltage = HoldingVoltage(params)  # the device's built-in model, for feedforward
        self.volts_per_newton_metre = self.gravity_voltage.volts_per_newton_metre
        self.applied = np.zeros(self.n)
        self._seq = 0

    # ------------------------------------------------------------------ the wire

    def send(self, kind: MsgType, body: bytes = b"") -> Refusal | None:
        self._seq = (self._seq + 1) & 0xFFFF
        reply = self.handle(P.Message(kind, self._seq, body))
        if reply.type == MsgType.ERROR:
            code, text = P.unpack_error(reply.body)
            return Refusal(P.ErrorCode(code), text)
        return None

    def state(self) -> P.State:
        self._seq = (self._seq + 1) & 0xFFFF
        return P.State.unpack(self.handle(P.Message(MsgType.HEARTBEAT, self._seq)).body)

    def tick(self) -> np.ndarray:
        self.applied = super().tick()
        return self.applied.copy()

    # ------------------------------------------------------------------ commands

    def frame_received(self) -> None:
        """The host is there: a HEARTBEAT."""
        self.send(MsgType.HEARTBEAT)

    def enable(self, mode: Mode = Mode.STREAMING, epoch: int | None = None) -> Refusal | None:  # type: ignore[override]
        return self.send(MsgType.ENABLE, P.pack_enable(mode, self.epoch if epoch is None else epoch))

    def disable(self) -> None:
        self.send(MsgType.DISABLE)

    def emergency_stop(self) -> None:
        self.send(MsgType.ESTOP)

    def protective_stop(self, cause: str = "") -> None:
        self.send(MsgType.STOP)

    def reset(self, epoch: int | None = None) -> Refusal | None:
        return self.send(MsgType.RESET, P.pack_reset(self.epoch if epoch is None else epoch))

    def set_voltages(self, u) -> Refusal | None:
        return self.send(
            MsgType.VOLTAGES, P.pack_voltages([int(v) for v in np.round(np.clip(u, -32.767, 32.767) * 1000)])
        )

    def add_setpoints(self, setpoints: list[SetpointSI], replace: bool = False) -> Refusal | None:
        """In frames of 14, as a serial host sends them; the first refusal, or None."""
        kind = MsgType.REPLAN if replace else MsgType.SETPOINTS
        for k in range(0, len(setpoints), 14):
            rows = [setpoint_of(sp.t, sp.q, sp.dq, sp.u_ff, self.scale) for sp in setpoints[k : k + 14]]
            refusal = self.send(kind, P.pack_setpoints(rows))
            if refusal:
                return refusal
            kind = MsgType.SETPOINTS
        return None

    def set_hold_model(self, model_id: int, sin, cos) -> Refusal | None:
        return self.send(MsgType.HOLD_MODEL, P.pack_hold_model(model_id, sin, cos))

    def set_gains(self, gains_id: int, gains=None) -> Refusal | None:
        return self.send(MsgType.GAINS, P.pack_gains(gains_id, gains) if gains is not None else P.pack_gains(gains_id))

    # ------------------------------------------------------------------ what a host reads

    @property
    def buffered(self) -> int:
        return self.core.buffered

    def hello(self) -> P.Hello:
        self._seq = (self._seq + 1) & 0xFFFF
        return P.Hello.unpack(self.handle(P.Message(MsgType.HELLO, self._seq, bytes([P.PROTOCOL_VERSION]))).body)

    @property
    def hold_model(self) -> int:
        return self.hello().hold_model

    def measured(self) -> tuple[np.ndarray, np.ndarray]:
        """What the encoders read at the last tick: q [rad], dq [rad/s] (n,)."""
        s = self.state()
        return np.array(s.position) / self.scale, np.array(s.speed) / self.scale
