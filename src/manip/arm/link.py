"""The host's one link to a device over a serial line (docs/protocol.md), for every robot:
the arm (:class:`~manip.arm.serial_arm.SerialArm`) and the plants
(:class:`~manip.arm.plant_link.PlantLink`) speak through a :class:`SerialLink`.

Every request waits for the reply with its sequence number, with a timeout on every read
and a bounded number of retries (a long frame, or a link that has been slow, waits
longer); garbage on the line is skipped (the decoder resynchronises on the next frame
delimiter); replies to older, retried requests are dropped. A vanished port or a silent
device raises :class:`~manip.errors.ArmLinkError`, an ERROR reply
:class:`~manip.errors.ArmRefused` with the device's words and code (:func:`checked_reply`;
a code this host does not know, from a newer firmware, is kept as None, never an error of
its own).
"""

from __future__ import annotations

import time
from collections import deque

import serial

from manip.arm import protocol as P
from manip.constants import BAUD_RATE
from manip.errors import ArmLinkError, ArmRefused

#: [s] a request's reply may take longer by this for every byte of its frame: a device takes
#: a long frame in over several ticks, and QEMU's emulated UART moves a byte per 75 us, more
#: on a loaded machine (a full SETPOINTS frame: 37-60 ms; at 1 Mbaud, 5 ms). Retrying a long
#: frame too soon only queues it twice.
REPLY_TIME_PER_BYTE = 400e-6
ROUND_TRIPS_KEPT = 50
MAX_REPLY_WAIT = 1.0  #: [s] the longest wait for one reply, however slow the link has been


class SerialLink:
    """The line to the device on ``port``: ``timeout`` [s] for a reply (and for the device
    to take a frame's bytes), ``retries`` more tries when none came."""

    def __init__(self, port: str, timeout: float = 0.05, retries: int = 3, baudrate: int = BAUD_RATE):
        self.port_name = port
        self.timeout = timeout
        self.retries = retries
        self.baudrate = baudrate
        self._port: serial.Serial | None = None
        self._decoder = P.Decoder()
        self.retried = 0  #: requests sent again for a reply that did not come in time
        self.write_timeouts = 0  #: frames the device did not take in time
        #: [s] the last round trips: a link that is slow all the time (QEMU's UART on a loaded
        #: machine) waits twice the slowest of them before it retries
        self._round_trips: deque[float] = deque(maxlen=ROUND_TRIPS_KEPT)

    @property
    def is_open(self) -> bool:
        return self._port is not None

    def open(self) -> None:
        """Open the port, what was waiting on it dropped."""
        try:
            self._port = serial.Serial(
                self.port_name, baudrate=self.baudrate, timeout=self.timeout, write_timeout=self.timeout
            )
        except (serial.SerialException, OSError) as exc:
            raise ArmLinkError(f"cannot open {self.port_name}: {exc}") from None
        self._port.reset_input_buffer()

    def close(self) -> None:
        """Close the port (the device is left as it is)."""
        if self._port is None:
            return
        try:
            self._port.close()
        except (serial.SerialException, OSError):
            pass
        self._port = None

    def exchange(self, message: P.Message) -> P.Message:
        """Send ``message`` and return the reply that carries its sequence number."""
        if self._port is None:
            raise ArmLinkError(f"{self.port_name} is not open")
        frame = P.encode(message)
        slow_link = min(2 * max(self._round_trips, default=0.0), MAX_REPLY_WAIT)
        waited = max(self.timeout + REPLY_TIME_PER_BYTE * len(frame), slow_link)
        for attempt in range(self.retries + 1):
            if attempt:
                self.retried += 1
            try:
                sent = time.perf_counter()
                self._port.write(frame)
                reply = self._await(message.seq, waited)
                if reply is not None and not attempt:
                    self._round_trips.append(time.perf_counter() - sent)
            except serial.SerialTimeoutException:
                # the device did not take the bytes in time (a busy emulator, a full USB buffer):
                # retried like a lost reply, after a delimiter that ends any part already sent
                frame = P.DELIMITER + frame.lstrip(P.DELIMITER)
                self.write_timeouts += 1
                continue
            except (serial.SerialException, OSError) as exc:
                raise ArmLinkError(f"{self.port_name}: {exc}") from None
            if reply is not None:
                return reply
        raise ArmLinkError(
            f"no reply from {self.port_name} to {message.type.name} after {self.retries + 1} tries of "
            f"{waited * 1e3:.0f} ms (device off, emulator stopped, or wrong port)"
        )

    def _await(self, seq: int, timeout: float) -> P.Message | None:
        deadline = time.perf_counter() + timeout
        port = self._port
        assert port is not None  # exchange checked it
        while True:
            data = port.read(port.in_waiting or 1)
            for message in self._decoder.feed(data):
                if message.seq == seq:
                    return message  # replies to older (retried) requests are dropped
            if time.perf_counter() >= deadline:
                return None


def checked_reply(kind: P.MsgType, reply: P.Message, expect: P.MsgType, where: str, who: str = "the arm") -> P.Message:
    """``reply`` to a ``kind`` request if it is of type ``expect``; an ERROR raises
    :class:`ArmRefused` ("``who`` refused KIND: the device's words"), another type
    :class:`ArmLinkError`."""
    if reply.type == P.MsgType.ERROR:
        code, text = P.unpack_error(reply.body)
        raise ArmRefused(f"{who} refused {kind.name}: {text}", error_code(code))
    if reply.type != expect:
        raise ArmLinkError(f"{where}: expected {expect.name} in reply to {kind.name}, got {reply.type.name}")
    return reply


def error_code(code: int) -> P.ErrorCode | None:
    """The device's error code, None for one this host does not know (a newer firmware)."""
    try:
        return P.ErrorCode(code)
    except ValueError:
        return None
