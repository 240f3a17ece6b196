"""``SerialArm``: an arm behind a serial line speaking manip's protocol (docs/protocol.md).

Every request waits for the reply with its sequence number, with a timeout on every
read and a bounded number of retries; garbage on the line is skipped (the decoder
resynchronises on the next frame delimiter); a vanished port or a silent device raises
:class:`~manip.arm.base.ArmLinkError`. What the frames mean is :class:`ProtocolArm`'s.
"""

from __future__ import annotations

import time
from collections import deque

import serial

from manip.arm import protocol as P
from manip.arm.base import KEEP_GAINS, KEEP_HOLD_MODEL, ArmLinkError, Clock
from manip.arm.constants import BAUD_RATE
from manip.arm.protocol_arm import MIN_BUFFER_CAPACITY, ProtocolArm
from manip.model.dynamics.gravity import GravityModel
from manip.model.params import RobotParams, load_params

#: [s] a request's reply may take longer by this for every byte of its frame: a device takes
#: a long frame in over several ticks, and QEMU's emulated UART moves a byte per 75 us, more
#: on a loaded machine (a full SETPOINTS frame: 37-60 ms; at 1 Mbaud, 5 ms). Retrying a long
#: frame too soon only queues it twice.
REPLY_TIME_PER_BYTE = 400e-6
ROUND_TRIPS_KEPT = 50
MAX_REPLY_WAIT = 1.0  #: [s] the longest wait for one reply, however slow the link has been

__all__ = ["SerialArm", "MIN_BUFFER_CAPACITY"]


class SerialArm(ProtocolArm):
    def __init__(
        self,
        port: str,
        params: RobotParams | None = None,
        timeout: float = 0.05,
        retries: int = 3,
        baudrate: int = BAUD_RATE,
        hold_model: GravityModel | None | str = KEEP_HOLD_MODEL,
        gains=KEEP_GAINS,
        measured_on: dict | None = None,
    ):
        """``hold_model``, ``gains``: what the device is to hold and run with; ``measured_on``:
        the device an arm profile was measured on (:class:`ProtocolArm`)."""
        super().__init__(params or load_params("manip3"), hold_model=hold_model, gains=gains, measured_on=measured_on)
        self.port_name = port
        self.timeout = timeout
        self.retries = retries
        self.baudrate = baudrate
        self.clock = Clock()
        self._port: serial.Serial | None = None
        self._decoder = P.Decoder()
        self.retried = 0
        self.write_timeouts = 0
        #: [s] the last round trips: a link that is slow all the time (QEMU's UART on a loaded
        #: machine) waits twice the slowest of them before it retries
        self._round_trips: deque[float] = deque(maxlen=ROUND_TRIPS_KEPT)

    @property
    def description(self) -> str:
        return f"serial arm on {self.port_name}"

    @property
    def where(self) -> str:
        return self.port_name

    # ------------------------------------------------------------------ link

    def connect(self) -> None:
        try:
            self._port = serial.Serial(
                self.port_name, baudrate=self.baudrate, timeout=self.timeout, write_timeout=self.timeout
            )
        except (serial.SerialException, OSError) as exc:
            raise ArmLinkError(f"cannot open {self.port_name}: {exc}") from None
        self._port.reset_input_buffer()
        try:
            self._handshake()
        except BaseException:
            self._release()  # nothing half-open: a refused or broken device leaves the port free
            raise

    def close(self) -> None:
        if self._port is None:
            return
        self.park()
        self._release()

    def _release(self) -> None:
        if self._port is None:
            return
        try:
            self._port.close()
        except (serial.SerialException, OSError):
            pass
        self._port = None

    def _exchange(self, message: P.Message) -> P.Message:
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
        assert port is not None  # _exchange checked it
        while True:
            waiting = port.in_waiting
            data = port.read(waiting or 1)
            for message in self._decoder.feed(data):
                if message.seq == seq:
                    return message  # replies to older (retried) requests are dropped
            if time.perf_counter() >= deadline:
                return None
