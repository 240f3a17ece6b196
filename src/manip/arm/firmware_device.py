"""The C firmware (``firmware/``) as a device on this machine: the simulated-arm build under
QEMU (``qemu-system-arm -M netduinoplus2``), or the host build, behind a pseudo-terminal.

``manip emulator --firmware`` runs one and prints the terminal's path as its first line,
exactly as the Python emulator does, so every host command works against it unchanged.

QEMU's pty backend notices a host only by polling (once a second) and drops what it sends
until then, and it counts every close of the terminal as the host going away. This
module therefore keeps the terminal's other end open itself for as long as the device
runs: a host can then connect at once, and as often as it likes.
"""

from __future__ import annotations

import os
import re
import secrets
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import termios
import time
import tty
from pathlib import Path

from manip.arm import protocol as P
from manip.arm.firmware_codegen import plant_source
from manip.errors import FirmwareError as FirmwareError
from manip.files import write_atomically
from manip.model.params import load_params

#: the firmware folder: the repository's, linked into the package (a wheel carries the core's
#: sources and its host library, built for its platform; the STM32 builds only a checkout makes)
FIRMWARE_DIR = Path(__file__).resolve().parent.parent / "firmware"
SIM_ELF = FIRMWARE_DIR / "build" / "stm32f405-sim" / "manip-fw-sim.elf"
REAL_ELF = FIRMWARE_DIR / "build" / "stm32f405" / "manip-fw.elf"
HOST_BINARY = FIRMWARE_DIR / "build" / "host" / "manip-fw-host"
HOST_LIBRARY = FIRMWARE_DIR / "build" / "host" / "libmanipfw.so"
QEMU = "qemu-system-arm"
QEMU_MACHINE = "netduinoplus2"
#: where the chip support reads its random seed (the last 16 bytes of SRAM: stm32f405.ld)
SEED_ADDRESS = 0x2001FFF0
START_TIMEOUT = 10.0  #: [s] for QEMU to say which terminal it took
#: QEMU runs on the host's clock unless asked for -icount (to measure the tick): under
#: -icount a sleeping core takes its UART interrupts up to a tick late, and a full
#: SETPOINTS frame then takes 150-200 ms to arrive, too slow for the direct-mode watchdog


def qemu_available() -> bool:
    return shutil.which(QEMU) is not None


def resolve(which: str | None) -> tuple[str, Path]:
    """The kind ("qemu" or "host") and file of a firmware: None or "sim" for the simulated-arm
    build under QEMU, "host" for the host build, or the path of an ELF."""
    if which in (None, "", "sim"):
        kind, path = "qemu", SIM_ELF
    elif which == "host":
        kind, path = "host", HOST_BINARY
    else:
        kind, path = "qemu", Path(which)
    if not path.is_file():
        raise FirmwareError(f"no firmware at {path}: build it with `make firmware` (docs/firmware.md)")
    if kind == "qemu" and not qemu_available():
        raise FirmwareError(f"{QEMU} is not installed: `sh scripts/ensure-firmware-tools.sh` installs it (as root)")
    return kind, path


IDENTITY = re.compile(rb"manip-firmware-identity: robot=([^\s\x00]+) protocol=(\d+)")


def identity(path: Path) -> tuple[str, int]:
    """(robot, protocol version) a firmware's binary (an ELF, the host build) says it was built
    for: its ``device_identity`` string (``firmware/core/device.c``)."""
    try:
        found = IDENTITY.search(Path(path).read_bytes())
    except OSError as exc:
        raise FirmwareError(f"cannot read the firmware {path}: {exc.strerror}") from None
    if found is None:
        raise FirmwareError(f"{path} says nothing of what it is: not a manip firmware, or one older than its identity")
    return found.group(1).decode(errors="replace"), int(found.group(2))


def mismatched_host_binary(mismatch, params=None) -> Path:
    """The host build with its simulated arm under ``mismatch`` (masses, inertias, friction,
    a cable spring, the wiring faults: :class:`manip.sim.Mismatch`): plant_model.c generated for that arm and built beside the others, a folder
    per mismatch (build/host-plants/<digest>/), again whenever the firmware's sources change. The device's own model stays the parameter file's."""
    import hashlib

    source = plant_source(params or load_params("manip3"), mismatch)
    folder = FIRMWARE_DIR / "build" / "host-plants" / hashlib.sha256(source.encode()).hexdigest()[:16]
    binary = folder / "manip-fw-host"

    folder.mkdir(parents=True, exist_ok=True)
    plant = folder / "plant_model.c"
    if not plant.is_file() or plant.read_text() != source:  # an unchanged plant keeps its date for make
        write_atomically(plant, source)
    # make every time: it rebuilds what the firmware's core changed since (a build kept for this
    # plant alone spoke the protocol of its day), and takes a tenth of a second when nothing did
    make = [
        "make",
        "-s",
        "-C",
        str(FIRMWARE_DIR),
        "host-device",
        f"PLANT_MODEL={folder / 'plant_model.c'}",
        f"HOST_OUT={folder}",
    ]
    try:
        built = subprocess.run(make, capture_output=True, text=True, timeout=300)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise FirmwareError(f"could not build the mismatched host build: {exc}") from None
    if built.returncode != 0 or not binary.is_file():
        raise FirmwareError(
            f"building the mismatched host build failed: {(built.stderr or built.stdout).strip()[:500]}"
        )
    return binary


def qemu_command(
    elf: Path, console: Path | None = None, icount: int | None = None, seed: int | None = None
) -> list[str]:
    """The QEMU command line of a simulated-arm ELF: USART1 on a new pty, USART2 (the
    firmware's console) to ``console``; ``icount``: deterministic instruction timing,
    -icount shift=N (each instruction 2^N ns), for measuring the tick."""
    seed = secrets.randbits(32) if seed is None else seed
    command = [QEMU, "-M", QEMU_MACHINE, "-accel", "tcg,thread=single", "-nographic", "-monitor", "none"]
    command += ["-kernel", str(elf)]
    command += ["-serial", "pty", "-serial", f"file:{console}" if console else "null"]
    command += ["-device", f"loader,addr={SEED_ADDRESS:#x},data={seed:#x},data-len=4"]
    if icount is not None:
        command += ["-icount", f"shift={icount},sleep=on"]
    return command


class FirmwareDevice:
    """A running firmware behind a pseudo-terminal: ``port`` is the path a host opens.

    A context manager; :meth:`stop` ends it (SIGTERM, then SIGKILL).
    """

    def __init__(
        self,
        which: str | None = None,
        console: Path | None = None,
        icount: int | None = None,
        mismatch=None,
        robot: str | None = None,
    ):
        """``mismatch``: the host build's simulated arm differs from its file so (None: not);
        ``robot``: the arm the user expects, refused when the firmware says it is another's
        (None: the firmware's own, its :func:`identity`)."""
        self.kind, self.path = resolve(which)
        self.robot, self.protocol = identity(self.path)
        if robot is not None and robot != self.robot:
            raise FirmwareError(
                f"the firmware {self.path} is built for {self.robot} (its own identity), not {robot}: "
                f"generate and build it for {robot} (`manip firmware config --robot {robot} --out FOLDER`, "
                "docs/firmware.md), or leave out --robot"
            )
        if mismatch is not None:
            if self.kind != "host":
                raise FirmwareError(
                    "a mismatched arm runs in the firmware's host build (--firmware host), not under QEMU"
                )

            self.path = mismatched_host_binary(mismatch, load_params(self.robot))
        self.console = console
        self.icount = icount
        self.process: subprocess.Popen | None = None
        self.port = ""
        self._held: int | None = None

    def __enter__(self) -> FirmwareDevice:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def start(self) -> str:
        if self.kind == "host":
            # a session of its own: a Ctrl-C at the terminal reaches this process, which stops the
            # firmware itself, and never the firmware first (it then read as ended by itself)
            self.process = subprocess.Popen(
                [str(self.path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
            )
            assert self.process.stdout is not None
            self.port = self.process.stdout.readline().strip()
        else:
            self.process = subprocess.Popen(
                qemu_command(self.path, self.console, self.icount),
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
                start_new_session=True,
            )
            self.port = self._qemu_port()
        if not self.port.startswith("/dev/"):
            output = self._output()
            self.stop()
            raise FirmwareError(f"the firmware did not start ({self.path}): {output or 'no output'}")
        # keep the terminal open from this side: QEMU then never sees the host go away
        self._held = os.open(self.port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(self._held)
        if self.kind == "qemu" and not self._answers():
            self.stop()
            raise FirmwareError(f"the firmware under QEMU did not answer within {START_TIMEOUT:g} s")
        return self.port

    def _answers(self) -> bool:
        """Whether the device answers a HEARTBEAT: QEMU's pty backend notices a connection only
        at its next poll (once a second, later on a loaded machine) and drops replies until then."""
        assert self._held is not None
        decoder = P.Decoder()
        deadline = time.monotonic() + START_TIMEOUT
        seq = 0xFF00
        while time.monotonic() < deadline and self.alive():
            seq += 1
            os.write(self._held, P.encode(P.Message(P.MsgType.HEARTBEAT, seq)))
            waited = time.monotonic() + 0.2
            while time.monotonic() < waited:
                ready, _, _ = select.select([self._held], [], [], 0.02)
                if not ready:
                    continue
                try:
                    data = os.read(self._held, 4096)
                except BlockingIOError:
                    continue
                if any(m.type == P.MsgType.STATE for m in decoder.feed(data)):
                    termios.tcflush(self._held, termios.TCIOFLUSH)  # no stray reply for the host
                    return True
        return False

    def _qemu_port(self) -> str:
        assert self.process is not None and self.process.stdout is not None
        deadline = time.monotonic() + START_TIMEOUT
        while time.monotonic() < deadline:
            line = self.process.stdout.readline()
            if not line:
                break
            found = re.search(r"char device redirected to (/dev/pts/\d+)", line)
            if found:
                return found.group(1)
        return ""

    def _output(self) -> str:
        if self.process is None:
            return ""
        try:
            out, err = self.process.communicate(timeout=2)
        except subprocess.TimeoutExpired:
            return ""
        return " ".join(text.strip() for text in (out, err) if text)[:500]

    def alive(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def stop(self) -> None:
        if self._held is not None:
            os.close(self._held)
            self._held = None
        if self.process is None:
            return
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=5)
        for stream in (self.process.stdout, self.process.stderr):
            if stream is not None:
                stream.close()
        self.process = None


def serve(
    which: str | None,
    duration: float | None = None,
    console: Path | None = None,
    icount: int | None = None,
    mismatch=None,
    robot: str | None = None,
) -> int:
    """``manip emulator --firmware [ELF|host]``: run ``which`` (:func:`resolve`), its terminal's
    path the first line on stdout, until a signal or ``duration`` [s]; under QEMU, ``console``
    gets the firmware's console (default: a file in the temporary folder) and ``icount``
    sets QEMU's -icount shift; ``mismatch``: the host build's arm differs from its file so;
    ``robot``: the arm the user expects, refused when the firmware says it is another's
    (None: the firmware's own)."""
    if console is None:
        console = Path(tempfile.gettempdir()) / f"manip-firmware-console-{os.getpid()}.txt"
    try:
        device = FirmwareDevice(which, console=console, icount=icount, mismatch=mismatch, robot=robot)
    except FirmwareError as exc:
        print(f"manip emulator: {exc}", file=sys.stderr)
        return 1
    stopping = {"now": False}

    def end(*_):
        stopping["now"] = True

    signal.signal(signal.SIGTERM, end)
    signal.signal(signal.SIGINT, end)
    try:
        port = device.start()
    except FirmwareError as exc:
        print(f"manip emulator: {exc}", file=sys.stderr)
        return 1
    print(port, flush=True)
    where = "the host build" if device.kind == "host" else f"QEMU {QEMU_MACHINE} (console: {console})"
    if mismatch is not None:
        where += f", its arm {mismatch.describe()}"
    print(
        f"manip emulator: the firmware {device.path.name} ({device.robot}, protocol {device.protocol}) on {port}, "
        f"in {where}; Ctrl-C to stop",
        file=sys.stderr,
    )
    try:
        start = time.monotonic()
        while not stopping["now"] and device.alive():
            if duration is not None and time.monotonic() - start >= duration:
                break
            time.sleep(0.05)
        ended_by_itself = not device.alive()
    finally:
        device.stop()
    if ended_by_itself:
        print("manip emulator: the firmware ended by itself", file=sys.stderr)
        return 1
    return 0
