"""The device emulator: the simulated arm behind a serial port, in real time, as a firmware would.

``manip emulator`` opens a pseudo-terminal (its path is the first line printed) or a
given serial port, and runs a :class:`~manip.arm.simulated.SimulatedDevice` (the firmware's
C core on the simulated arm) at its control rate, paced by absolute deadlines: frames are
read and answered between ticks. This module is the link (``firmware/core/link.c`` and the
host build's ``main.c``): bytes, frames, the emergency stop first; the device answers each
frame itself.
"""

from __future__ import annotations

import os
import select
import signal
import sys
import time
import tty
from collections import deque
from dataclasses import dataclass

from manip.arm import protocol as P
from manip.arm.simulated import SimulatedDevice
from manip.constants import BAUD_RATE, WATCHDOG_DIRECT_S, WATCHDOG_STREAMING_S
from manip.model.params import RobotParams, load_params
from manip.sim.plant import Mismatch

#: frames acted on between two looks at the port for emergency stops: behind a flood, a
#: stop waits for at most these (each well under 0.1 ms)
FRAMES_PER_LOOK = 16
#: frames received and not yet acted on, at most: past it a flood's frames are lost (counted
#: as corrupt, as a firmware's receive ring overruns), its emergency stops never
PENDING_LIMIT = 8192
#: [s] the longest the emulator sleeps when no frame arrives: it then runs the ticks owed (a
#: host cannot tell: every frame runs the ticks owed before it is answered)
IDLE_WAIT_S = 0.05


@dataclass
class Counters:
    frames: int = 0
    corrupt: int = 0
    refused: int = 0
    late_ticks: int = 0  #: ticks run more than a period behind the wall clock (emulator stalls)
    dropped_replies: int = 0  #: replies the host did not take (it did not read, or it was gone)


class Emulator:
    """Serves one :class:`SimulatedDevice` on a file descriptor (a pty master or a serial port)."""

    def __init__(self, params: RobotParams, fd: int, device: SimulatedDevice | None = None):
        self.params = params
        self.fd = fd
        self.device = device or SimulatedDevice(params)
        self.decoder = P.Decoder()
        self.counters = Counters()
        #: frames received and not yet acted on (still encoded), each with the count of
        #: emergency stops acted on before it arrived
        self.pending: deque[tuple[bytes, int]] = deque()
        self.emergency_stops = 0
        self._running = True

    def handle(self, message: P.Message) -> P.Message:
        """The device's reply to one valid frame (:meth:`Device.handle`), counted."""
        self.counters.frames += 1
        reply = self.device.handle(message)
        self.counters.refused = self.device.refused
        return reply

    def service(self) -> None:
        """Act on what has arrived: every emergency stop at once, however many frames lie
        ahead of it; then the others in order, looking for new input (and its emergency
        stops) again every :data:`FRAMES_PER_LOOK` frames.

        Input is never dropped because output is blocked: a reply the host does not take in
        time (it does not read, or it is gone) is dropped and counted, and the next frame is
        handled all the same."""
        self.take(self._read())
        while self.pending:
            for _ in range(min(FRAMES_PER_LOOK, len(self.pending))):
                self._act(*self.pending.popleft())
            self.take(self._read())

    def _read(self) -> bytes:
        """All the port holds now (nothing if it is closed)."""
        chunks = []
        while True:
            try:
                data = os.read(self.fd, 65536)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # the other end closed the port
                break
            if not data:
                break
            chunks.append(data)
        return b"".join(chunks)

    def take(self, data: bytes) -> None:
        """The link's watcher (``link.c``'s ``watch``): an emergency stop in ``data`` acts now,
        before any frame that arrived ahead of it is decoded; every other frame is queued
        (:attr:`pending`) with the count of emergency stops acted on before it arrived."""
        for raw in self.decoder.frames(data):
            if P.may_be(raw, P.MsgType.ESTOP):
                message = self.decoder.decode(raw)
                if message is None:
                    continue
                if message.type == P.MsgType.ESTOP:
                    self._send(self.handle(message))
                    self.emergency_stops += 1
                    continue
            if len(self.pending) < PENDING_LIMIT:
                self.pending.append((raw, self.emergency_stops))
            else:  # an overrun, as a firmware's full receive ring: the frame is lost, and counted
                self.decoder.corrupt += 1
        self.counters.corrupt = self.device.corrupt = self.decoder.corrupt

    def _act(self, raw: bytes, stops_before: int) -> None:
        """One queued frame: decoded, and answered; a RESET or ENABLE that arrived before an
        emergency stop acted (older than the stop) is refused, not acted on after it."""
        message = self.decoder.decode(raw)
        self.counters.corrupt = self.device.corrupt = self.decoder.corrupt
        if message is None:
            return
        if stops_before < self.emergency_stops and message.type in (P.MsgType.RESET, P.MsgType.ENABLE):
            reply = self.device.refuse(
                message.seq, P.ErrorCode.LATCHED, f"{message.type.name} sent before an emergency stop: not acted on"
            )
            self.counters.refused = self.device.refused
        else:
            reply = self.handle(message)
        self._send(reply)

    def _send(self, reply: P.Message) -> None:
        try:
            os.write(self.fd, P.encode(reply))
        except OSError:
            self.counters.dropped_replies += 1

    def run(self, duration: float | None = None) -> None:
        """Tick in real time until stopped (SIGTERM/SIGINT) or ``duration`` [s] elapsed.

        The device's clock is its tick count, kept up with the wall clock: whenever a frame
        arrives the ticks owed up to now run first, then the frame is answered (the device
        time it sees is the present's). With no frame arriving the loop wakes every
        IDLE_WAIT_S and runs the ticks owed in one go: the same ticks, the same plant, without
        a thousand wake-ups a second (an idle emulator cost 17 % of a core woken per tick)."""
        dt = self.device.dt
        expected = round(IDLE_WAIT_S / dt) + 1  # the most ticks a wake-up owes when the loop keeps up
        start = time.perf_counter()
        k = 0
        while self._running:
            now = time.perf_counter()
            owed = int((now - start) / dt) - k
            if owed > expected:
                self.counters.late_ticks += owed - expected  # a stall of the emulator itself
            self.device.run(max(owed, 0))
            k += max(owed, 0)
            self.service()
            if duration is not None and now - start >= duration:
                break
            select.select([self.fd], [], [], IDLE_WAIT_S)

    def stop(self, *_):
        self._running = False


def open_pty() -> tuple[int, str]:
    """A pseudo-terminal in raw mode: (master fd, path of the slave for the host)."""
    master, slave = os.openpty()
    tty.setraw(slave)
    tty.setraw(master)
    path = os.ttyname(slave)
    os.set_blocking(master, False)
    return master, path


@dataclass(frozen=True)
class EmulatorOptions:
    """What ``manip emulator`` serves: the robot (a name or a parameter file), the plant's
    mismatch, where (``port``: a serial port; None: a new pseudo-terminal), the device's
    watchdogs [s], and for how long [s] (None: until a signal)."""

    robot: str = "manip3"
    mismatch: Mismatch = Mismatch()
    port: str | None = None
    baudrate: int = BAUD_RATE
    watchdog_direct: float = WATCHDOG_DIRECT_S
    watchdog_streaming: float = WATCHDOG_STREAMING_S
    duration: float | None = None


def serve(options: EmulatorOptions) -> int:
    """Run the emulator in real time, its terminal's path the first line on stdout, until a
    signal (SIGTERM, SIGINT) or ``options.duration``; its counters on stderr at the end."""
    params = load_params(options.robot)
    if options.port:
        import serial

        port = serial.Serial(options.port, baudrate=options.baudrate, timeout=0)
        fd, path, keep = port.fileno(), options.port, port
    else:
        fd, path = open_pty()
        keep = None
    device = SimulatedDevice(
        params,
        mismatch=options.mismatch,
        watchdog_direct=options.watchdog_direct,
        watchdog_streaming=options.watchdog_streaming,
    )
    # the simulated arm starts held, as SimArm does: its plant's smoothed friction would let an
    # unpowered arm creep, where a real one rests (a firmware powers up with its drives off);
    # a miswired one with its drives off, as a firmware: a hold on it may run away
    if not options.mismatch.miswired:
        device.enable(P.Mode.STREAMING)
    emulator = Emulator(params, fd, device)
    signal.signal(signal.SIGTERM, emulator.stop)  # before the path is out: a host may signal at once
    signal.signal(signal.SIGINT, emulator.stop)
    print(path, flush=True)
    print(
        f"manip emulator: {params.name} on {path}, {device.rate:g} Hz, watchdog "
        f"{options.watchdog_direct * 1e3:.0f} ms direct / {options.watchdog_streaming * 1e3:.0f} ms streaming; Ctrl-C to stop",
        file=sys.stderr,
        flush=True,
    )
    try:
        emulator.run(options.duration)
    finally:
        c = emulator.counters
        print(
            f"manip emulator: {c.frames} frames, {c.corrupt} corrupt dropped, {c.refused} refused, "
            f"{c.dropped_replies} replies dropped, {c.late_ticks} late ticks",
            file=sys.stderr,
        )
        del keep
    return 0
