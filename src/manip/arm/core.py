"""The firmware's C device in this process: ``firmware/core/device.c`` through ctypes.

The host build's ``libmanipfw.so`` carries the same core the microcontroller runs, for the
parameter file it was generated from (``firmware/generated/manip_config.h``, manip3). A
:class:`CoreDevice` is one such device, in memory this module allocates: :meth:`tick` is one
1 kHz control period (encoder counts in, voltages out, ``device_tick``), :meth:`handle`
answers one decoded frame (``device_handle``) — the same shape as the chip's main loop, so a
simulator drives it as the chip's interrupts do, on any clock.
"""

from __future__ import annotations

import ctypes
import fcntl
import hashlib
import os
import subprocess
from functools import cache
from pathlib import Path

import numpy as np
import platformdirs

from manip.arm import firmware_codegen
from manip.arm import protocol as P
from manip.arm.firmware_device import FIRMWARE_DIR, HOST_LIBRARY, FirmwareError
from manip.arm.protocol import Flag, Mode
from manip.files import write_atomically
from manip.model.params import RobotParams

#: bytes of a reply record: type u8, seq u16, length u16, body
_REPLY_CAPACITY = 5 + P.MAX_FRAME


def library(params: RobotParams | None = None, world=None, header: str | None = None) -> ctypes.CDLL:
    """The core configured for ``params`` in ``world`` (its keep-outs; default: the shipped
    world) — None: manip3 as shipped, the checkout's ``firmware/generated/``, built by ``make
    firmware``, which ``make test`` and ``make run`` call. Another configuration's core (another
    parameter file, a user's world) is built once, with the machine's C compiler, into a
    folder of its own (``firmware/build/host-configs/<digest>/``), again whenever the
    firmware's sources change. ``header``: a configuration's own text instead (a plant's,
    :mod:`manip.arm.plant_config`)."""
    if header is None and params is not None:
        header = firmware_codegen.config_header(params, world)
    if header is not None and header == _shipped_header():
        header = None
    return _load(header)


@cache
def _shipped_header() -> str:
    try:
        return (FIRMWARE_DIR / "generated" / firmware_codegen.HEADER_NAME).read_text()
    except OSError:
        return ""


@cache
def _load(header: str | None) -> ctypes.CDLL:
    path = _build(header)
    lib = ctypes.CDLL(str(path))
    lib.fw_device_size.restype = ctypes.c_size_t
    lib.fw_device_handle.restype = ctypes.c_size_t
    lib.fw_device_handle_begin.restype = ctypes.c_size_t
    lib.fw_device_handle_continue.restype = ctypes.c_size_t
    lib.fw_device_refuse.restype = ctypes.c_size_t
    lib.fw_device_flags.restype = ctypes.c_uint16
    lib.fw_device_cause.restype = ctypes.c_char_p
    lib.fw_device_ticks.restype = ctypes.c_uint32
    lib.fw_device_enable.restype = ctypes.c_int
    lib.fw_device_configure.restype = ctypes.c_int
    lib.fw_device_capacity.restype = ctypes.c_uint16
    lib.fw_device_epoch.restype = ctypes.c_uint16
    lib.fw_device_buffered.restype = ctypes.c_uint16
    return lib


def _build(header: str | None) -> Path:
    """The core's library for the configuration ``header`` (the text of manip_config.h; None:
    the checkout's generated one), made with the machine's C compiler when it is missing or
    older than the firmware's sources (make decides: a tenth of a second when nothing changed)."""
    if header is None:
        folder, config_dir = HOST_LIBRARY.parent, FIRMWARE_DIR / "generated"
    else:
        folder = _configs_folder() / hashlib.sha256(header.encode()).hexdigest()[:16]
        config_dir = folder
    library_path = folder / "libmanipfw.so"
    if header is None and _fresh(library_path, config_dir):
        return library_path  # no make to start: the checkout's library, newer than its sources
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / ".lock", "w") as lock:  # one build at a time, across processes (the suite's workers)
        fcntl.flock(lock, fcntl.LOCK_EX)
        if header is not None:
            config = folder / firmware_codegen.HEADER_NAME
            if not config.is_file() or config.read_text() != header:  # an unchanged header keeps its date for make
                write_atomically(config, header)
        make = ["make", "-s", "-C", str(FIRMWARE_DIR), "host-library", f"CONFIG_DIR={config_dir}", f"HOST_OUT={folder}"]
        try:
            built = subprocess.run(make, capture_output=True, text=True, timeout=300)
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise FirmwareError(f"could not build the device's core ({exc}): {COMPILER_HINT}") from None
        if built.returncode != 0:
            raise FirmwareError(
                f"building the device's core failed: {(built.stderr or built.stdout).strip()[:400]} ({COMPILER_HINT})"
            )
    return library_path


def _configs_folder() -> Path:
    """Where the cores of other configurations are built: beside the firmware's own build, or
    (an installed package not writable by this user) in the user's cache."""
    build = FIRMWARE_DIR / "build"
    if os.access(build if build.exists() else FIRMWARE_DIR, os.W_OK):
        return build / "host-configs"
    return Path(platformdirs.user_cache_dir("manip")) / "firmware" / "host-configs"


def _fresh(library_path: Path, config_dir: Path) -> bool:
    """Whether the library exists and is newer than every source it is made of."""
    try:
        built = library_path.stat().st_mtime
        sources = [*FIRMWARE_DIR.glob("core/*"), FIRMWARE_DIR / "targets" / "host" / "api.c", *config_dir.glob("*.h")]
        return all(path.stat().st_mtime <= built for path in sources)
    except OSError:
        return False


#: what a machine without the firmware's host toolchain needs
COMPILER_HINT = (
    "the simulated arm runs the firmware's C core, built with the machine's C compiler: install gcc and make "
    "(Debian: apt-get install gcc make)"
)


class CoreDevice:
    """One C device of the robot ``params`` (None: manip3) in ``world`` (default: the shipped
    one), or of the configuration ``header`` (a plant's), at power-up: drives off, the epoch at
    ``epoch``, the encoders reading ``counts`` (n,)."""

    def __init__(self, counts, epoch: int = 0, params: RobotParams | None = None, world=None, header=None):
        self.lib = lib = library(params, world, header)
        self._memory = ctypes.create_string_buffer(lib.fw_device_size())
        self._handle = ctypes.cast(self._memory, ctypes.c_void_p)
        self.n = len(counts)
        self._counts = (ctypes.c_int32 * self.n)(*(int(c) for c in counts))
        self._volts = (ctypes.c_float * self.n)()
        #: the device's memory, its tick's counts (int32) and volts (float32), as numpy arrays
        #: over the same bytes (what :meth:`tick` and a compiled loop, manip.sim.device_kernel, use)
        self.memory = np.frombuffer(memoryview(self._memory).cast("B"), dtype=np.uint8)
        self.counts_array = np.ctypeslib.as_array(self._counts)
        self.volts_array = np.ctypeslib.as_array(self._volts)
        self._reply = ctypes.create_string_buffer(_REPLY_CAPACITY)
        self._tick = lib.fw_device_tick
        lib.fw_device_init(self._handle, ctypes.c_uint16(epoch & 0xFFFF), self._counts)

    def tick(self, counts) -> np.ndarray:
        """One control period on the encoders' ``counts`` (n,): the drives' voltages [V] (n,)."""
        self.counts_array[:] = counts
        self._tick(self._handle, self._counts, self._volts)
        return self.volts_array.astype(float)

    def handle(self, message: P.Message) -> P.Message:
        """The device's reply to one valid frame."""
        body = bytes(message.body)
        self.lib.fw_device_handle(self._handle, int(message.type), message.seq & 0xFFFF, body, len(body), self._reply)
        return self._reply_message()

    def handle_in_parts(self, message: P.Message, between=None) -> tuple[P.Message, int]:
        """The reply to one valid frame as a chip's link has the core give it — a SETPOINTS
        frame's setpoints checked a few a tick (``device_handle_continue``) — and how many
        parts after the first it took; ``between()`` is called before each of them (a tick,
        an emergency stop: what may come while a chip checks)."""
        body = bytes(message.body)
        args = (self._handle, int(message.type), message.seq & 0xFFFF, body, len(body), self._reply)
        parts = 0
        ready = self.lib.fw_device_handle_begin(*args)
        while not ready:
            if between is not None:
                between()
            parts += 1
            ready = self.lib.fw_device_handle_continue(*args)
        return self._reply_message(), parts

    def enable(self, mode: Mode = Mode.STREAMING) -> int:
        """A simulator's own start: drives on in ``mode`` (0, or the refusal's error code)."""
        return int(self.lib.fw_device_enable(self._handle, int(mode)))

    @property
    def flags(self) -> Flag:
        return Flag(self.lib.fw_device_flags(self._handle))

    @property
    def cause(self) -> str:
        """Why the last stop happened, in the device's words."""
        return (self.lib.fw_device_cause(self._handle) or b"").decode()

    @property
    def ticks(self) -> int:
        return int(self.lib.fw_device_ticks(self._handle))

    def set_ticks(self, ticks: int) -> None:
        """Move the device's clock (a run that starts just before the 32-bit microsecond wrap)."""
        self.lib.fw_device_set_ticks(self._handle, ctypes.c_uint32(ticks))

    def configure(self, watchdog_direct: float, watchdog_streaming: float, capacity: int, rate: float) -> None:
        """A simulator's device options: the watchdogs [s] and the setpoints the buffer takes
        (at most the firmware's BUFFER_CAPACITY)."""
        done = self.lib.fw_device_configure(
            self._handle,
            ctypes.c_uint32(max(int(round(watchdog_direct * rate)), 1)),
            ctypes.c_uint32(max(int(round(watchdog_streaming * rate)), 1)),
            ctypes.c_uint16(capacity),
        )
        if done != 0:
            raise FirmwareError(f"the device takes at most {self.capacity} setpoints and watchdogs of a tick or more")

    @property
    def capacity(self) -> int:
        return int(self.lib.fw_device_capacity(self._handle))

    @property
    def epoch(self) -> int:
        return int(self.lib.fw_device_epoch(self._handle))

    @property
    def buffered(self) -> int:
        """Setpoints queued."""
        return int(self.lib.fw_device_buffered(self._handle))

    def host_gone(self) -> None:
        """The host is silent by another clock than the device's (a lockstep simulator's wall
        clock): the watchdog's stop, as the device's own watchdog would."""
        self.lib.fw_device_host_gone(self._handle)

    def set_corrupt(self, count: int) -> None:
        """The link's count of dropped frames, which STATE reports."""
        self.lib.fw_device_set_corrupt(self._handle, ctypes.c_uint16(count & 0xFFFF))

    def _reply_message(self) -> P.Message:
        """The reply record the core wrote (type u8, seq u16, length u16, body) as a message."""
        raw = self._reply.raw
        length = int.from_bytes(raw[3:5], "little")
        return P.Message(P.MsgType(raw[0]), int.from_bytes(raw[1:3], "little"), raw[5 : 5 + length])

    def refuse(self, seq: int, code: P.ErrorCode, text: str) -> P.Message:
        """An ERROR reply without acting (a RESET or ENABLE older than an emergency stop)."""
        self.lib.fw_device_refuse(self._handle, seq & 0xFFFF, int(code), text.encode()[: P.MAX_ERROR_TEXT], self._reply)
        return self._reply_message()

    def stopping_voltage(self, q, dq, ddq) -> np.ndarray:
        """[V] (n,) the device feeds forward to move at dq [rad/s], accelerating at ddq
        [rad/s^2], at q [rad] (its weight, rotor inertia, friction and back-EMF: a stop's)."""
        row = ctypes.c_float * self.n
        u = row()
        self.lib.fw_device_stopping_voltage(self._handle, row(*q), row(*dq), row(*ddq), u)
        return np.array(u[:], dtype=float)


class CoreSimulator:
    """What a simulator that runs a :class:`CoreDevice` (``self.core``, ticking every ``self.dt``
    [s]) shows its link and its host, whatever the plant: the device's clock, flags, cause and
    epoch, the link's count of corrupt frames, and refusals counted (``self.refused``)."""

    core: CoreDevice
    dt: float
    refused: int = 0  #: commands refused with an ERROR reply
    _corrupt: int = 0

    @property
    def time(self) -> float:
        """Device time [s] since power-up: the start of the next tick."""
        return self.core.ticks * self.dt

    @property
    def ticks(self) -> int:
        return self.core.ticks

    @property
    def capacity(self) -> int:
        return self.core.capacity

    @property
    def flags(self) -> Flag:
        return self.core.flags

    @property
    def cause(self) -> str:
        """Why the last stop happened, in the device's words."""
        return self.core.cause

    @property
    def enabled(self) -> bool:
        return bool(self.core.flags & Flag.ENABLED)

    @property
    def epoch(self) -> int:
        return self.core.epoch

    @property
    def corrupt(self) -> int:
        """The link's count of dropped frames, reported in STATE (the link sets it)."""
        return self._corrupt

    @corrupt.setter
    def corrupt(self, count: int) -> None:
        self._corrupt = count
        self.core.set_corrupt(count)

    def refuse(self, seq: int, code: P.ErrorCode, text: str) -> P.Message:
        """An ERROR reply without acting (a RESET or ENABLE older than an emergency stop)."""
        self.refused += 1
        return self.core.refuse(seq, code, text)
