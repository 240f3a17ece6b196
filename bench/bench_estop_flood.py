"""An emergency stop behind a flood, on every device (issue 27 §1.6).

Two cases, each over the device's real pseudo-terminal:

- flood: N HEARTBEATs and an ESTOP written at once, as fast as the terminal takes them; the
  time from the end of the write to the first reply that shows the stop latched;
- stalled reader: HEARTBEATs at 1 kHz for S s while the host reads nothing (its replies back
  up), then an ESTOP: whether it can be written at all, and when it shows.

    .venv/bin/python bench/bench_estop_flood.py                 # the Python emulator, the host build
    .venv/bin/python bench/bench_estop_flood.py --qemu          # and the firmware under QEMU
    .venv/bin/python bench/bench_estop_flood.py --flood 8000 --stall 3
"""

from __future__ import annotations

import argparse
import os
import select
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import serial

from manip.arm import protocol as P

MANIP = str(Path(sys.executable).with_name("manip"))
STOP_SEQ = 65000


class DeviceMissing(RuntimeError):
    """The device's command did not start (a firmware not built here): what it said."""


class Device:
    """One device started as a user starts it (`manip emulator ...`), its port opened."""

    def __init__(self, command: list[str]):
        self.errors = tempfile.TemporaryFile("w+")  # a file, not a pipe: a full pipe would block the device
        self.process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=self.errors, text=True)
        path = self.process.stdout.readline().strip()
        if not path.startswith("/dev/"):
            self.process.wait()
            self.errors.seek(0)
            raise DeviceMissing(self.errors.read().strip().splitlines()[-1:] or ["it printed no port"])
        time.sleep(2.0)  # QEMU's terminal notices a host only by polling
        self.port = serial.Serial(path, 1_000_000, timeout=0)
        self.fd = self.port.fileno()
        self.decoder = P.Decoder()

    def write(self, data: bytes, timeout: float) -> int:
        """Writes as much of ``data`` as the terminal takes within ``timeout`` [s]: bytes written."""
        written, end = 0, time.perf_counter() + timeout
        while written < len(data) and time.perf_counter() < end:
            select.select([], [self.fd], [], 0.05)
            try:
                written += os.write(self.fd, data[written:])
            except BlockingIOError:
                pass
        return written

    def stopped_within(self, timeout: float) -> float | None:
        """Seconds until a reply shows the stop (its own, or a STATE with ESTOP latched); None:
        none did. Asks with a HEARTBEAT whenever the line falls silent and nothing showed it,
        as a host retries: a device whose replies backed up drops some (its stop's, and an
        ask sent while the backlog still came), and answers the next."""
        start = time.perf_counter()
        while time.perf_counter() - start < timeout:
            for m in self.decoder.feed(self.port.read(1 << 20)):
                if m.seq == STOP_SEQ or (m.type == P.MsgType.STATE and P.State.unpack(m.body).flags & P.Flag.ESTOP):
                    return time.perf_counter() - start
            if not select.select([self.fd], [], [], 0.05)[0]:
                self.write(P.encode(P.Message(P.MsgType.HEARTBEAT, STOP_SEQ - 1)), 1.0)  # its reply was dropped?
        return None

    def close(self) -> None:
        self.port.close()
        self.process.terminate()
        self.process.wait()
        self.errors.close()


def flood(command: list[str], n: int) -> tuple[float, float | None]:
    device = Device(command)
    try:
        frames = b"".join(P.encode(P.Message(P.MsgType.HEARTBEAT, 1 + i % 60000)) for i in range(n))
        start = time.perf_counter()
        device.write(frames + P.encode(P.Message(P.MsgType.ESTOP, STOP_SEQ)), 10.0)
        return time.perf_counter() - start, device.stopped_within(5.0)
    finally:
        device.close()


def stalled(command: list[str], seconds: float) -> tuple[int, float | None]:
    device = Device(command)
    try:
        end = time.perf_counter() + seconds
        k = 0
        while time.perf_counter() < end:
            k += 1
            with_room = select.select([], [device.fd], [], 0)[1]
            if with_room:
                try:
                    os.write(device.fd, P.encode(P.Message(P.MsgType.HEARTBEAT, 1 + k % 60000)))
                except BlockingIOError:
                    pass
            time.sleep(0.001)
        stop = P.encode(P.Message(P.MsgType.ESTOP, STOP_SEQ))
        written = device.write(stop, 5.0)
        return written, (device.stopped_within(5.0) if written == len(stop) else None)
    finally:
        device.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--flood", type=int, default=3000, help="frames ahead of the stop (default 3000)")
    parser.add_argument("--stall", type=float, default=1.0, help="[s] the host reads nothing (default 1)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--qemu", action="store_true", help="the firmware under QEMU too")
    args, _ = parser.parse_known_args()  # run_all.py passes its own arguments on
    devices = {"manip emulator": [MANIP, "emulator"], "firmware host build": [MANIP, "emulator", "--firmware", "host"]}
    if args.qemu:
        devices["firmware under QEMU"] = [MANIP, "emulator", "--firmware"]
    ms = lambda t: "never (5 s)" if t is None else f"{t * 1e3:.1f} ms"  # noqa: E731
    for name, command in devices.items():
        try:
            runs = [flood(command, args.flood) for _ in range(args.repeats)]
        except DeviceMissing as missing:
            print(f"{name:<20} skipped: {missing.args[0][0]}")
            continue
        acted = [t for _, t in runs if t is not None]
        print(
            f"{name:<20} flood of {args.flood}: written in {ms(statistics.median(w for w, _ in runs))}, "
            f"the stop showed {ms(statistics.median(acted)) if acted else ms(None)} after "
            f"(median of {args.repeats}; {len(runs) - len(acted)} never)"
        )
        written, showed = stalled(command, args.stall)
        print(
            f"{'':<20} reader stalled {args.stall:g} s: ESTOP {written} of 7 bytes written, showed {ms(showed)} after"
        )


if __name__ == "__main__":
    main()
