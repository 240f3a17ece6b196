"""The device emulator: the simulated arm behind a serial port, in real time, as a firmware would.

``manip emulator`` opens a pseudo-terminal (its path is the first line printed) or a
given serial port, and runs a :class:`~manip.arm.device.Device` at its control rate,
paced by absolute deadlines: frames are read and answered between ticks.
"""

from __future__ import annotations

import os
import select
import signal
import sys
import time
import tty
from dataclasses import dataclass

import numpy as np

from manip.arm import protocol as P
from manip.arm.device import Device, SetpointSI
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
    """Serves one :class:`Device` on a file descriptor (a pty master or a serial port)."""

    def __init__(self, params: RobotParams, fd: int, device: Device | None = None):
        self.params = params
        self.fd = fd
        self.device = device or Device(params)
        self.decoder = P.Decoder()
        self.counters = Counters()
        self.counts = np.array([j.encoder_resolution for j in params.joints])
        self.scale = self.counts / (2 * np.pi)  # counts per rad
        self._running = True

    # ------------------------------------------------------------------ encoding

    def state_body(self, seq: int) -> bytes:
        d = self.device
        q, dq = d.measured()
        return P.State(
            time_us=int(round(d.reading_time * 1e6)),
            flags=int(d.flags),
            buffer_level=len(d.buffer),
            corrupt_frames=self.decoder.corrupt,
            acked_seq=seq,
            epoch=d.epoch,
            position=tuple(int(v) for v in np.round(q * self.scale)),
            speed=tuple(int(v) for v in np.round(dq * self.scale)),
            voltage_mv=tuple(int(v) for v in np.round(np.clip(d.applied, -32.767, 32.767) * 1000)),
        ).pack()

    def hello_body(self) -> bytes:
        return P.Hello(
            P.PROTOCOL_VERSION,
            self.params.n_joints,
            int(self.device.rate),
            self.device.capacity,
            tuple(int(c) for c in self.counts),
            int(self.device.supply * 1000),
        ).pack()

    # ------------------------------------------------------------------ handling

    def handle(self, message: P.Message) -> P.Message:
        """The reply to one valid frame (STATE, HELLO_REPLY or ERROR), same seq."""
        d = self.device
        d.frame_received()
        self.counters.frames += 1
        kind, seq, body = message.type, message.seq, message.body
        try:
            refusal = None
            if kind == P.MsgType.HELLO:
                version = body[0] if body else 0
                if version != P.PROTOCOL_VERSION:
                    return self._error(
                        seq, P.ErrorCode.BAD_VERSION, f"device speaks protocol {P.PROTOCOL_VERSION}, host {version}"
                    )
                return P.Message(P.MsgType.HELLO_REPLY, seq, self.hello_body())
            if kind == P.MsgType.ENABLE:
                refusal = d.enable(*P.unpack_enable(body))
            elif kind == P.MsgType.DISABLE:
                d.disable()
            elif kind == P.MsgType.ESTOP:
                d.emergency_stop("emergency stop requested by the host")
            elif kind == P.MsgType.STOP:
                d.protective_stop("protective stop requested by the host")
            elif kind == P.MsgType.RESET:
                refusal = d.reset(P.unpack_reset(body))
            elif kind == P.MsgType.VOLTAGES:
                millivolts = P.unpack_voltages(body)
                if len(millivolts) != d.n:
                    return self._refused(
                        seq, P.ErrorCode.BAD_REQUEST, f"VOLTAGES for {len(millivolts)} joints; the device has {d.n}"
                    )
                refusal = d.set_voltages(np.array(millivolts, dtype=float) / 1000.0)
            elif kind in (P.MsgType.SETPOINTS, P.MsgType.REPLAN):
                frame = P.unpack_setpoints(body)
                if (
                    frame and len(frame[0].position) != d.n
                ):  # before any arithmetic: numpy would broadcast one joint to all
                    return self._refused(
                        seq,
                        P.ErrorCode.BAD_REQUEST,
                        f"{kind.name} for {len(frame[0].position)} joints; the device has {d.n}",
                    )
                setpoints = [
                    SetpointSI(
                        self._device_time(sp.time_us),
                        np.array(sp.position) / self.scale,
                        np.array(sp.speed) / self.scale,
                        np.array(sp.feedforward_mv) / 1000.0,
                    )
                    for sp in frame
                ]
                refusal = d.add_setpoints(setpoints, replace=kind == P.MsgType.REPLAN)
            elif kind != P.MsgType.HEARTBEAT:
                return self._error(seq, P.ErrorCode.BAD_REQUEST, f"the device does not take {kind.name}")
            if refusal:
                return self._refused(seq, refusal.code, refusal.text)
        except (P.ProtocolError, ValueError, IndexError) as exc:
            return self._error(seq, P.ErrorCode.BAD_FRAME, str(exc))
        return P.Message(P.MsgType.STATE, seq, self.state_body(seq))

    def _device_time(self, time_us: int) -> float:
        """[s] of a setpoint's u32 time on the device's unwrapped clock: the instant nearest
        the present with those low 32 bits (the wire's time wraps after 71 min)."""
        now = int(round(self.device.time * 1e6))
        offset = (time_us - now + 2**31) % 2**32 - 2**31
        return (now + offset) * 1e-6

    def _error(self, seq: int, code: P.ErrorCode, text: str) -> P.Message:
        return P.Message(P.MsgType.ERROR, seq, P.pack_error(code, text))

    def _refused(self, seq: int, code: P.ErrorCode, text: str) -> P.Message:
        self.counters.refused += 1
        return self._error(seq, code, text)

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
            self.counters.corrupt = self.decoder.corrupt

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
                refusal = self._refused(
                    m.seq, P.ErrorCode.LATCHED, f"{m.type.name} sent before an emergency stop: not acted on"
                )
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
            while True:  # until the next tick, answer frames as soon as they arrive
                remaining = deadline - time.perf_counter()
                if remaining <= 0:
                    break
                ready, _, _ = select.select([self.fd], [], [], max(remaining - 0.0002, 0.0))
                if ready:
                    self.service()
                elif remaining < 0.0003:
                    while time.perf_counter() < deadline:
                        pass
                    break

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


def main(args) -> int:
    from manip.model.params import load_params

    params = load_params(args.robot)
    mismatch = Mismatch(mass=args.mass, friction=args.friction, cable_spring=args.cable_spring)
    if args.port:
        import serial

        port = serial.Serial(args.port, baudrate=args.baudrate, timeout=0)
        fd, path, keep = port.fileno(), args.port, port
    else:
        fd, path = open_pty()
        keep = None
    device = Device(
        params, mismatch=mismatch, watchdog_direct=args.watchdog_direct, watchdog_streaming=args.watchdog_streaming
    )
    # the simulated arm starts held, as SimArm does: its plant's smoothed friction would let an
    # unpowered arm creep, where a real one rests (a firmware powers up with its drives off)
    device.enable(P.Mode.STREAMING)
    emulator = Emulator(params, fd, device)
    signal.signal(signal.SIGTERM, emulator.stop)  # before the path is out: a host may signal at once
    signal.signal(signal.SIGINT, emulator.stop)
    print(path, flush=True)
    print(
        f"manip emulator: {params.name} on {path}, {device.rate:g} Hz, watchdog {args.watchdog_direct * 1e3:.0f} ms direct / "
        f"{args.watchdog_streaming * 1e3:.0f} ms streaming; Ctrl-C to stop",
        file=sys.stderr,
        flush=True,
    )
    try:
        emulator.run(args.duration)
    finally:
        c = emulator.counters
        print(
            f"manip emulator: {c.frames} frames, {c.corrupt} corrupt dropped, {c.refused} refused, "
            f"{c.dropped_replies} replies dropped, {c.late_ticks} late ticks",
            file=sys.stderr,
        )
        del keep
    return 0
