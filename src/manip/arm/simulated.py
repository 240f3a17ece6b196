"""The simulated arm: the firmware's device wired to simulated motors, and ``SimArm`` around it.

:class:`SimulatedDevice` is what the firmware's sim builds are — the device's C core
(``firmware/core/device.c`` in this process, :class:`~manip.arm.core.CoreDevice`) and the
simulated plant (:class:`~manip.sim.motors.SimulatedMotors`, the compiled float64 plant), one
tick at a time. The emulator serves one behind a serial port; :class:`SimArm` runs one
in-process behind the :class:`~manip.arm.base.Arm` interface, speaking the protocol's frames
to it as a serial host would (without the bytes): the device catches up with the arm's clock
on every call (one tick per control period), so with a :class:`SimulatedClock` a movement runs
as fast as the computer allows, and with the wall clock in real time.

Wiring faults, a heavier arm, a cable: all in the plant and its sensors (:class:`Mismatch`),
where a real arm has them; the device is the firmware's, the parameter file's.
"""

from __future__ import annotations

import math
import os

import numpy as np

from manip.arm import protocol as P
from manip.arm.base import KEEP_GAINS, KEEP_HOLD_MODEL, ArmRefused, Clock, SimulatedClock
from manip.arm.core import CoreDevice, CoreSimulator
from manip.arm.protocol import Flag, Mode
from manip.arm.protocol_arm import ProtocolArm
from manip.constants import FIRMWARE_BUFFER_CAPACITY, WATCHDOG_DIRECT_S, WATCHDOG_RANGE, WATCHDOG_STREAMING_S
from manip.errors import InputError
from manip.model.dynamics.gravity import GravityModel
from manip.model.params import RobotParams
from manip.model.world import load_world
from manip.sim import device_kernel
from manip.sim.motors import SimulatedMotors
from manip.sim.plant import Mismatch, Plant

#: [s] longest stretch of wall-clock time a real-time SimArm catches up in one go
STALL_LIMIT = 0.25


class SimulatedDevice(CoreSimulator):
    """The device's C core of ``params`` wired to :class:`SimulatedMotors` starting at rest at
    ``q0`` [rad] (default zero) on the plant of ``params`` under ``mismatch``: each :meth:`tick`
    reads the motors' encoders, lets the device decide, and holds its voltages on the motors
    for one period (as ``motors_sim.c`` and the host build's loop do). ``watchdog_direct``,
    ``watchdog_streaming`` [s] and ``buffer_capacity`` (at most the firmware's 256): the
    device's options."""

    def __init__(
        self,
        params: RobotParams,
        q0=None,
        mismatch: Mismatch = Mismatch(),
        watchdog_direct: float = WATCHDOG_DIRECT_S,
        watchdog_streaming: float = WATCHDOG_STREAMING_S,
        buffer_capacity: int = FIRMWARE_BUFFER_CAPACITY,
    ):
        for name, seconds in (("watchdog_direct", watchdog_direct), ("watchdog_streaming", watchdog_streaming)):
            if not (math.isfinite(seconds) and WATCHDOG_RANGE[0] <= seconds <= WATCHDOG_RANGE[1]):
                raise InputError(f"{name} must be {WATCHDOG_RANGE[0]:g} to {WATCHDOG_RANGE[1]:g} s, got {seconds!r}")
        if not (isinstance(buffer_capacity, int) and 1 <= buffer_capacity <= FIRMWARE_BUFFER_CAPACITY):
            raise InputError(
                f"buffer_capacity must be 1 to {FIRMWARE_BUFFER_CAPACITY} setpoints, got {buffer_capacity!r}"
            )
        self.params = params
        self.rate = params.control.rate
        self.dt = 1.0 / self.rate
        self.motors = SimulatedMotors(Plant.build(params, mismatch), np.zeros(params.n_joints) if q0 is None else q0)
        epoch = int.from_bytes(os.urandom(2), "little")  # a random start, as a chip's
        # the device keeps out of the world the arm stands in: the user's, where there is one
        self.core = CoreDevice(self.motors.counts(), epoch, params, load_world(params))
        self.core.configure(watchdog_direct, watchdog_streaming, buffer_capacity, self.rate)
        self._tick_address = device_kernel.TickAddress(self.core.lib.fw_device_tick)

    def tick(self) -> np.ndarray:
        """One period: the encoders read, the device's voltages [V] (n,) held on the motors."""
        volts = self.core.tick(self.motors.counts())
        self.motors.advance(volts, self.dt)
        return volts

    def run(self, periods: int) -> None:
        """``periods`` periods as :meth:`tick` runs them, in one compiled loop (about 3 us a
        period against 17 us one call at a time): a clock's catching up, an idle emulator's
        wake-up."""
        core = self.core
        self.motors.run_with_device(
            self._tick_address, core.memory, core.counts_array, core.volts_array, self.dt, periods
        )

    def handle(self, message: P.Message) -> P.Message:
        """The device's reply to one valid frame."""
        reply = self.core.handle(message)
        if reply.type == P.MsgType.ERROR:
            self.refused += 1
        return reply

    def enable(self, mode: Mode = Mode.STREAMING) -> None:
        """A simulator's own start: drives on in ``mode``, holding where the arm is."""
        code = self.core.enable(mode)
        if code:
            raise ArmRefused(f"the simulated device refused ENABLE (error {P.ErrorCode(code).name})", P.ErrorCode(code))


class SimArm(ProtocolArm):
    """The simulated arm, in this process: its device is the firmware's core.

    ``stall_limit`` [s]: in real time, the simulated device runs only when this process calls
    it, so when the whole process is frozen (the machine stalls it, a thread holds the GIL)
    the device cannot run either. After a freeze longer than this its clock skips the rest,
    as if the world had waited (default 0.25 s in real time, below the streaming look-ahead;
    none with a simulated clock). A separate device, the emulator or a real arm, runs on: that
    is where host stalls are tested. ``frozen`` [s] sums the skips.

    ``hold_model``: the gravity model its device is to hold with (an arm profile's), set at
    connect; None: the parameter file's; ``"device"`` (the default): left as the device has it.
    ``gains`` (n, 3): the PID gains its device's loops are to run with, the same way.

    ``held``: the arm starts with its drives on, holding ``q0`` (streaming mode, idle). The
    simulated plant's Coulomb friction is smoothed, so unlike a real arm resting on its
    friction, an unpowered simulated arm creeps under its own weight. ``device_options``:
    the :class:`SimulatedDevice`'s (watchdogs, buffer capacity).
    """

    min_buffer_capacity = 1  # a test's deliberately small buffer (buffer_capacity=10) is its own choice

    def __init__(
        self,
        params: RobotParams,
        q0=None,
        mismatch: Mismatch = Mismatch(),
        realtime: bool = False,
        clock: Clock | None = None,
        stall_limit: float | None = None,
        held: bool = True,
        hold_model: GravityModel | None | str = KEEP_HOLD_MODEL,
        gains=KEEP_GAINS,
        measured_on: dict | None = None,
        **device_options,
    ):
        super().__init__(params, hold_model=hold_model, gains=gains, measured_on=measured_on)
        self.clock = clock or (Clock() if realtime else SimulatedClock())
        self.device = SimulatedDevice(params, q0=q0, mismatch=mismatch, **device_options)
        self.buffer_capacity = self.device.capacity
        if held:
            self.device.enable(Mode.STREAMING)
        simulated = isinstance(self.clock, SimulatedClock)
        self.stall_limit = stall_limit if stall_limit is not None else (None if simulated else STALL_LIMIT)
        self.frozen = 0.0
        self._t0 = self.clock.now()
        self._connected = False

    @property
    def description(self) -> str:
        return "simulated arm"

    def connect(self) -> None:
        self._t0 = self.clock.now() - self.device.time
        self._connected = True
        self._handshake()

    def close(self) -> None:
        if self._connected:
            self.park()
        self._connected = False

    def _catch_up(self) -> None:
        """Run the device's ticks up to the clock's present."""
        if not self._connected:
            raise ArmRefused("the simulated arm is not connected: use it as a context manager or call connect()")
        target = self.clock.now() - self._t0
        device = self.device
        lag = target - device.time
        if self.stall_limit is not None and lag > self.stall_limit:
            skipped = lag - self.stall_limit
            self._t0 += skipped
            self.frozen += skipped
            target -= skipped
        device.run(int((target - device.time) * device.rate + 1e-9))

    def _exchange(self, message: P.Message) -> P.Message:
        self._catch_up()
        return self.device.handle(message)  # every call is a frame from the host

    def _cause(self, flags: Flag) -> str:
        return self.device.cause if flags.latched else ""

    def push(self, torque) -> None:
        """A hand on the simulated arm: an external joint torque [N m] (n,) held until changed."""
        self.device.motors.external_torque[:] = np.asarray(torque, dtype=float)

    @property
    def true_q(self) -> np.ndarray:
        """The plant's exact joint positions [rad] (a simulator's privilege, for tests)."""
        return self.device.motors.q.copy()

    @property
    def true_dq(self) -> np.ndarray:
        """The plant's exact joint speeds [rad/s] (a simulator's privilege, for tests)."""
        return self.device.motors.dq.copy()


__all__ = ["SimArm", "SimulatedDevice", "Flag", "Mode"]
