"""The device emulator: the simulated arm behind a serial port, in real time, as a firmware would.

``manip emulator`` opens a pseudo-terminal (its path is the first line printed) or a
given serial port, and runs a :class:`~manip.arm.simulated.SimulatedDevice` at its control
rate, paced by absolute deadlines: frames are read and answered between ticks. This module
is the link (``firmware/core/link.c`` and the host build's ``main.c``): bytes, frames, the
emergency stop first; the device answers each frame itself (:meth:`Device.handle`).
"""

from __future__ import annotations

import os
import select
import signal
import sys
import time
import tty
from dataclasses import dataclass

from manip.arm import protocol as P
from manip.arm.constants import BAUD_RATE, WATCHDOG_DIRECT_S, WATCHDOG_STREAMING_S
from manip.arm.simulated import SimulatedDevice
from manip.model.params import RobotParams
from manip.sim.plant import Mismatch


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
        self._running = True

    def handle(self, message: P.Message) -> P.Message:
        """The device's reply to one valid frame (:meth:`Device.handle`), counted."""
        self.counters.frames += 1
        reply = self.device.handle(message)
        self.counters.refused = self.device.refused
        return reply

    def service(self) -> None:
        """Read what has arrived and act on every complete frame, an emergency stop first.

        Input is never dropped because output is blocked: a reply the host does not take in
        time (it does not read, or it is gone) is dropped and counted, and the next frame is
        handled all the same."""
        while True:
            ready, _, _ = select.select([self.fd], [], [], 0)
            if not ready:
                return
            try:
                data = os.read(self.fd, 4096)
            except BlockingIOError:
                return
            except OSError:  # the other end closed the port
                return
            if not data:
                return
            for message, refusal in self._emergency_first(self.decoder.feed(data)):
                reply = P.encode(refusal or self.handle(message))
                try:
                    os.write(self.fd, reply)
                except OSError:
                    self.counters.dropped_replies += 1
            self.counters.corrupt = self.device.corrupt = self.decoder.corrupt

    def _emergency_first(self, messages: list[P.Message]) -> list[tuple[P.Message, P.Message | None]]:
        """The frames of one chunk in the order to act on them, each with its refusal (None:
        act on it): an emergency stop before all the rest; a RESET or ENABLE sent before it
        (older than the stop) is refused, not acted on after it."""
        stops = [i for i, m in enumerate(messages) if m.type == P.MsgType.ESTOP]
        if not stops:
            return [(m, None) for m in messages]
        last = stops[-1]
        ordered: list[tuple[P.Message, P.Message | None]] = [(messages[i], None) for i in stops]
        for i, m in enumerate(messages):
            if m.type == P.MsgType.ESTOP:
                continue
            refusal = None
            if i < last and m.type in (P.MsgType.RESET, P.MsgType.ENABLE):
                self.device.frame_received()
                refusal = self.device.refuse(
                    m.seq, P.ErrorCode.LATCHED, f"{m.type.name} sent before an emergency stop: not acted on"
                )
                self.counters.refused = self.device.refused
            ordered.append((m, refusal))
        return ordered

    def run(self, duration: float | None = None) -> None:
        """Tick in real time until stopped (SIGTERM/SIGINT) or ``duration`` [s] elapsed."""
        dt = self.device.dt
        start = time.perf_counter()
        k = 0
        while self._running:
            self.service()
            self.device.tick()
            k += 1
            deadline = start + k * dt
            now = time.perf_counter()
            if now > deadline + dt:
                self.counters.late_ticks += 1
                continue  # behind: catch up without sleeping, answering frames between ticks
            if duration is not None and now - start >= duration:
                break
            # until the next tick, answer frames as soon as they arrive; no spinning to meet the
            # deadline to the microsecond: the device's time is its tick count whatever the wall
            # clock says, and a spin took a third of a core from the host on a loaded machine
            while (remaining := deadline - time.perf_counter()) > 0:
                ready, _, _ = select.select([self.fd], [], [], remaining)
                if ready:
                    self.service()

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
    from manip.model.params import load_params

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
