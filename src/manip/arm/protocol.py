"""The serial protocol between manip and the arm's microcontroller (docs/protocol.md).

A frame on the wire is ``COBS(payload + crc16) + b"\\x00"``; the payload is
``type (u8) | seq (u16) | body``, little-endian, and the CRC is CRC-16/CCITT-FALSE
(poly 0x1021, init 0xFFFF; ``binascii.crc_hqx``) over the payload, sent little-endian.
Joint positions travel as encoder counts (i32), speeds as counts/s (i32), voltages as
millivolts (i16), times as device microseconds (u32).

>>> frame = encode(Message(MsgType.HEARTBEAT, seq=7))
>>> frame.hex(" ")
'03 02 07 03 6b 3b 00'
>>> Decoder().feed(frame)[0]
Message(type=<MsgType.HEARTBEAT: 2>, seq=7, body=b'')
"""

from __future__ import annotations

import binascii
import enum
import struct
from dataclasses import dataclass, field

from cobs import cobs

from manip.constants import MAX_ERROR_TEXT, MAX_FRAME
from manip.constants import PROTOCOL_VERSION as PROTOCOL_VERSION
from manip.errors import ProtocolError as ProtocolError

DELIMITER = b"\x00"


# The enums below are the protocol's one definition: firmware/generated/manip_protocol.h is
# written from them (manip.arm.firmware_codegen), with the C names of C_PREFIX.


class MsgType(enum.IntEnum):
    # host -> device
    HELLO = 0x01
    HEARTBEAT = 0x02
    ENABLE = 0x03
    DISABLE = 0x04
    ESTOP = 0x05
    STOP = 0x06
    RESET = 0x07
    HOLD_MODEL = 0x08  # the gravity model the device holds and stops with (protocol 4)
    GAINS = 0x09  # the PID gains the device's loops run with (protocol 5)
    VOLTAGES = 0x10
    SETPOINTS = 0x11
    REPLAN = 0x12  # SETPOINTS that replace the queue from their first time on
    # device -> host
    HELLO_REPLY = 0x81
    STATE = 0x82
    ERROR = 0x83


class Mode(enum.IntEnum):
    DIRECT = 0  # the host closes the loop and sends voltages every cycle
    STREAMING = 1  # the device runs the PID loops from buffered setpoints
    FREE_DRIVE = 2  # the device carries the arm's weight (its gravity model); a hand guides it


class Flag(enum.IntFlag):
    """Status flags of the device (u16 in STATE)."""

    ENABLED = 1 << 0
    STREAMING = 1 << 1
    WATCHDOG = 1 << 2  # no valid frame in time (direct mode: drives cut; otherwise a protective stop)
    ESTOP = 1 << 3  # emergency stop latched (category 0): drives cut
    STOPPING = 1 << 4  # protective stop: decelerating (category 2)
    STOPPED = 1 << 5  # protective stop latched: holding the pose, drives on (unless DISABLE cut them)
    LIMIT = 1 << 6  # a joint reached its position limit, or the tool point or the elbow a keep-out
    UNDERRUN = 1 << 7  # the setpoint buffer ran dry
    SATURATED = 1 << 8  # a voltage was clamped to the supply
    FAULT = 1 << 9  # a device fault (NaN in the loop, encoder error): drives cut
    FREE_DRIVE = 1 << 10  # in free-drive mode: the device carries the arm's weight
    RUNAWAY = 1 << 11  # with FAULT: a joint moved away from where the device drove it: drives cut

    @property
    def latched(self) -> bool:
        """True when a stop holds and only RESET clears it."""
        return bool(self & LATCHED_FLAGS)


class ErrorCode(enum.IntEnum):
    BAD_FRAME = 1
    BAD_VERSION = 2
    NOT_ENABLED = 3
    LATCHED = 4
    BUFFER_FULL = 5
    BAD_REQUEST = 6
    STALE = 7  # a RESET or ENABLE for an older epoch: a stop or DISABLE came since


#: the C name of each enum's members: MSG_HELLO, MODE_DIRECT, FLAG_ENABLED, ERR_BAD_FRAME
C_PREFIX = {"MsgType": "MSG", "Mode": "MODE", "Flag": "FLAG", "ErrorCode": "ERR"}

#: the flags of a latched stop: only RESET clears them (Flag.latched)
LATCHED_FLAGS = Flag.WATCHDOG | Flag.ESTOP | Flag.STOPPED | Flag.STOPPING | Flag.FAULT


@dataclass(frozen=True)
class Message:
    type: MsgType
    seq: int = 0
    body: bytes = b""


def crc16(data: bytes) -> int:
    return binascii.crc_hqx(data, 0xFFFF)


def encode(message: Message) -> bytes:
    """The bytes of one frame, delimiter included."""
    payload = struct.pack("<BH", int(message.type), message.seq & 0xFFFF) + message.body
    payload += struct.pack("<H", crc16(payload))
    if len(payload) > MAX_FRAME:
        raise ProtocolError(f"frame of {len(payload)} bytes exceeds the {MAX_FRAME}-byte limit")
    return cobs.encode(payload) + DELIMITER


def decode_frame(raw: bytes) -> Message:
    """One frame without its delimiter; raises :class:`ProtocolError` if it is corrupt."""
    if not raw:
        raise ProtocolError("empty frame")
    if len(raw) > MAX_FRAME + 3:
        raise ProtocolError(f"frame of {len(raw)} bytes exceeds the limit")
    try:
        payload = cobs.decode(raw)
    except cobs.DecodeError as exc:
        raise ProtocolError(f"bad COBS: {exc}") from None
    if len(payload) < 5:
        raise ProtocolError(f"frame of {len(payload)} bytes is shorter than type + seq + CRC")
    (crc,) = struct.unpack_from("<H", payload, len(payload) - 2)
    if crc16(payload[:-2]) != crc:
        raise ProtocolError("CRC mismatch")
    kind, seq = struct.unpack_from("<BH", payload)
    try:
        msg_type = MsgType(kind)
    except ValueError:
        raise ProtocolError(f"unknown message type 0x{kind:02x}") from None
    return Message(msg_type, seq, bytes(payload[3:-2]))


@dataclass
class Decoder:
    """Splits a byte stream into messages; drops (and counts) corrupt frames, resyncs on 0x00."""

    buffer: bytearray = field(default_factory=bytearray)
    corrupt: int = 0
    last_error: str = ""

    def feed(self, data: bytes) -> list[Message]:
        """The valid messages completed by ``data``, in order."""
        return [m for raw in self.frames(data) if (m := self.decode(raw)) is not None]

    def frames(self, data: bytes) -> list[bytes]:
        """The frames ``data`` completes, still encoded and without their delimiters (for a
        link that looks at each before it decodes it: :func:`may_be`)."""
        self.buffer += data
        end = self.buffer.rfind(0)
        complete = b""
        if end >= 0:
            complete = bytes(self.buffer[:end])
            del self.buffer[: end + 1]
        if len(self.buffer) > MAX_FRAME + 3:  # garbage with no delimiter: drop it
            self.buffer.clear()
            self.corrupt += 1
            self.last_error = "oversized frame"
        return [raw for raw in complete.split(DELIMITER) if raw]  # empty: back-to-back delimiters (a resync)

    def decode(self, raw: bytes) -> Message | None:
        """One frame of :meth:`frames`, or None when it is corrupt (counted)."""
        try:
            return decode_frame(raw)
        except ProtocolError as exc:
            self.corrupt += 1
            self.last_error = str(exc)
            return None


def may_be(raw: bytes, kind: MsgType) -> bool:
    """Whether an encoded frame (COBS, no delimiter) can be of type ``kind``, from its first two
    bytes: COBS's first byte counts to the payload's first zero, so from 2 on the second byte
    is the payload's first, the type. Cheap enough to look at every frame of a flood."""
    return len(raw) > 1 and raw[0] >= 2 and raw[1] == kind


# --------------------------------------------------------------------------- bodies


@dataclass(frozen=True)
class Hello:
    """HELLO_REPLY body: what the device is."""

    version: int
    n_joints: int
    rate_hz: int
    buffer_capacity: int
    counts_per_rev: tuple[int, ...]
    supply_mv: int
    hold_model: int = 0  #: the gravity model it holds with: 0 its built-in one, else a HOLD_MODEL's id
    gains: int = 0  #: the PID gains its loops run with: 0 its built-in ones, else a GAINS's id

    def pack(self) -> bytes:
        return struct.pack(
            f"<BBHHH{self.n_joints}IHH",
            self.version,
            self.n_joints,
            self.rate_hz,
            self.buffer_capacity,
            self.supply_mv,
            *self.counts_per_rev,
            self.hold_model,
            self.gains,
        )

    @classmethod
    def unpack(cls, body: bytes) -> Hello:
        _check_length(body, 8, "HELLO_REPLY")
        version, n, rate, capacity, supply = struct.unpack_from("<BBHHH", body)
        _check_length(body, 8 + 4 * n + 4, "HELLO_REPLY")
        counts = struct.unpack_from(f"<{n}I", body, 8)
        hold_model, gains = struct.unpack_from("<HH", body, 8 + 4 * n)
        return cls(version, n, rate, capacity, counts, supply, hold_model, gains)


@dataclass(frozen=True)
class State:
    """STATE body: device time [us], flags, buffer level, corrupt frames, acked seq, epoch,
    then per joint counts, counts/s, applied mV."""

    time_us: int
    flags: int
    buffer_level: int
    corrupt_frames: int
    acked_seq: int
    epoch: int  #: stops and DISABLEs since power-up, from a random start (u16): RESET and ENABLE quote it
    position: tuple[int, ...]
    speed: tuple[int, ...]
    voltage_mv: tuple[int, ...]

    def pack(self) -> bytes:
        n = len(self.position)
        return struct.pack(
            f"<IHHHHHB{n}i{n}i{n}h",
            self.time_us & 0xFFFFFFFF,
            self.flags,
            self.buffer_level,
            self.corrupt_frames & 0xFFFF,
            self.acked_seq & 0xFFFF,
            self.epoch & 0xFFFF,
            n,
            *self.position,
            *self.speed,
            *self.voltage_mv,
        )

    @classmethod
    def unpack(cls, body: bytes) -> State:
        _check_length(body, 15, "STATE")
        t, flags, level, corrupt, acked, epoch, n = struct.unpack_from("<IHHHHHB", body)
        _check_length(body, 15 + 10 * n, "STATE", exact=True)
        values = struct.unpack_from(f"<{n}i{n}i{n}h", body, 15)
        return cls(t, flags, level, corrupt, acked, epoch, values[:n], values[n : 2 * n], values[2 * n :])


def pack_enable(mode: Mode, epoch: int) -> bytes:
    """ENABLE body: the mode (u8) and the epoch the host last read (u16)."""
    return struct.pack("<BH", int(mode), epoch & 0xFFFF)


def unpack_enable(body: bytes) -> tuple[Mode, int]:
    _check_length(body, 3, "ENABLE", exact=True)
    mode, epoch = struct.unpack_from("<BH", body)
    return Mode(mode), epoch


def pack_reset(epoch: int) -> bytes:
    """RESET body: the epoch of the stop the host acknowledges (u16)."""
    return struct.pack("<H", epoch & 0xFFFF)


def unpack_reset(body: bytes) -> int:
    _check_length(body, 2, "RESET", exact=True)
    return struct.unpack_from("<H", body)[0]


def pack_hold_model(model_id: int, sin=(), cos=()) -> bytes:
    """HOLD_MODEL body: the model's id (u16), its count of loaded joints (u8), then per loaded
    joint in chain order its gravity coefficients a_k, b_k [N m] (f32 each;
    :class:`manip.model.dynamics.gravity.GravityModel`). Id 0 with no coefficients brings
    back the device's built-in model."""
    if len(sin) != len(cos):
        raise ProtocolError(f"HOLD_MODEL needs as many sin as cos coefficients, got {len(sin)} and {len(cos)}")
    pairs = [v for a, b in zip(sin, cos) for v in (a, b)]
    return struct.pack(f"<HB{len(pairs)}f", model_id & 0xFFFF, len(sin), *pairs)


def hold_model_id(sin, cos) -> int:
    """The id a host gives a hold model: the CRC of its coefficients as sent (f32), never 0
    (the built-in model's), so that equal models have equal ids and a HELLO tells whether a
    device already holds with one."""
    return crc16(pack_hold_model(0, sin, cos)[2:]) or 1


def unpack_hold_model(body: bytes) -> tuple[int, tuple[float, ...], tuple[float, ...]]:
    _check_length(body, 3, "HOLD_MODEL")
    model_id, count = struct.unpack_from("<HB", body)
    _check_length(body, 3 + 8 * count, "HOLD_MODEL", exact=True)
    values = struct.unpack_from(f"<{2 * count}f", body, 3)
    return model_id, values[0::2], values[1::2]


def pack_gains(gains_id: int, gains=()) -> bytes:
    """GAINS body: the gains' id (u16), the joint count (u8), then per joint Kp [V/rad], Ki
    [V/(rad s)], Kd [V s/rad] (f32 each). Id 0 with no joints brings back the built-in gains."""
    values = [float(v) for row in gains for v in row]
    return struct.pack(f"<HB{len(values)}f", gains_id & 0xFFFF, len(gains), *values)


def gains_id(gains) -> int:
    """The id a host gives a set of gains: the CRC of the gains as sent (f32), never 0 (the
    built-in gains'), so that a HELLO tells whether a device already runs with them."""
    return crc16(pack_gains(0, gains)[2:]) or 1


def unpack_gains(body: bytes) -> tuple[int, tuple[tuple[float, float, float], ...]]:
    _check_length(body, 3, "GAINS")
    gains_id_, count = struct.unpack_from("<HB", body)
    _check_length(body, 3 + 12 * count, "GAINS", exact=True)
    values = struct.unpack_from(f"<{3 * count}f", body, 3)
    return gains_id_, tuple(tuple(values[3 * j : 3 * j + 3]) for j in range(count))  # type: ignore[misc]


def pack_voltages(millivolts) -> bytes:
    return struct.pack(f"<B{len(millivolts)}h", len(millivolts), *millivolts)


def unpack_voltages(body: bytes) -> tuple[int, ...]:
    _check_length(body, 1, "VOLTAGES")
    n = body[0]
    _check_length(body, 1 + 2 * n, "VOLTAGES", exact=True)
    return struct.unpack_from(f"<{n}h", body, 1)


@dataclass(frozen=True)
class Setpoint:
    """One time-stamped setpoint: device time [us], counts, counts/s, feedforward mV."""

    time_us: int
    position: tuple[int, ...]
    speed: tuple[int, ...]
    feedforward_mv: tuple[int, ...]


def pack_setpoints(setpoints: list[Setpoint]) -> bytes:
    if not setpoints:
        return struct.pack("<BB", 0, 0)
    n = len(setpoints[0].position)
    out = [struct.pack("<BB", len(setpoints), n)]
    for sp in setpoints:
        out.append(struct.pack(f"<I{n}i{n}i{n}h", sp.time_us & 0xFFFFFFFF, *sp.position, *sp.speed, *sp.feedforward_mv))
    return b"".join(out)


def unpack_setpoints(body: bytes) -> list[Setpoint]:
    _check_length(body, 2, "SETPOINTS")
    count, n = body[0], body[1]
    size = 4 + 10 * n
    _check_length(body, 2 + count * size, "SETPOINTS", exact=True)
    result = []
    for k in range(count):
        values = struct.unpack_from(f"<I{n}i{n}i{n}h", body, 2 + k * size)
        result.append(Setpoint(values[0], values[1 : 1 + n], values[1 + n : 1 + 2 * n], values[1 + 2 * n :]))
    return result


def pack_error(code: ErrorCode, text: str) -> bytes:
    return struct.pack("<B", int(code)) + text.encode("utf-8")[:MAX_ERROR_TEXT]


def unpack_error(body: bytes) -> tuple[int, str]:
    _check_length(body, 1, "ERROR")
    return body[0], body[1:].decode("utf-8", errors="replace")


def _check_length(body: bytes, needed: int, what: str, exact: bool = False) -> None:
    if len(body) < needed or (exact and len(body) != needed):
        raise ProtocolError(
            f"{what} body of {len(body)} bytes, expected {'exactly ' if exact else 'at least '}{needed}"
        )
