"""The simulated arm: the device wired to simulated motors, and ``SimArm`` around it.

:class:`SimulatedDevice` is what the firmware's sim builds are — the device's core
(:class:`~manip.arm.device.Device`, the twin of ``device.c``) and the simulated plant
(:class:`~manip.sim.motors.SimulatedMotors`, the twin of ``sim/plant.c``), one tick at a
time. The emulator serves one behind a serial port; :class:`SimArm` runs one in-process
behind the :class:`~manip.arm.base.Arm` interface: the device catches up with the arm's
clock on every call (one tick per control period), so with a :class:`SimulatedClock` a
movement runs as fast as the computer allows, and with the wall clock in real time.
"""

from __future__ import annotations

import numpy as np

from manip.arm.base import (
    KEEP_GAINS,
    KEEP_HOLD_MODEL,
    Arm,
    ArmRefused,
    ArmState,
    Clock,
    SimulatedClock,
    gains_fields,
    hold_model_fields,
)
from manip.arm.device import Device, Refusal, SetpointSI
from manip.arm.protocol import Flag, Mode
from manip.model.dynamics.gravity import GravityModel
from manip.model.params import RobotParams
from manip.sim.motors import SimulatedMotors
from manip.sim.plant import Mismatch, Plant

#: [s] longest stretch of wall-clock time a real-time SimArm catches up in one go
STALL_LIMIT = 0.25


class SimulatedDevice(Device):
    """A :class:`Device` wired to :class:`SimulatedMotors` starting at rest at ``q0`` [rad]
    (default zero) on the plant of ``params`` under ``mismatch``: each :meth:`tick` reads
    the motors' encoders, lets the device decide, and holds its voltages on the motors for
    one period (as ``motors_sim.c`` and the host build's loop do)."""

    def __init__(self, params: RobotParams, q0=None, mismatch: Mismatch = Mismatch(), **device_options):
        self.motors = SimulatedMotors(Plant.build(params, mismatch), np.zeros(params.n_joints) if q0 is None else q0)
        super().__init__(params, counts=self.motors.counts(), **device_options)

    def tick(self, counts=None) -> np.ndarray:
        """One period; ``counts``: what the encoders read (default: the motors' own)."""
        volts = super().tick(self.motors.counts() if counts is None else counts)
        self.motors.advance(volts, self.dt)
        return volts


class SimArm(Arm):
    """``stall_limit`` [s]: in real time, the simulated device runs only when this process
    calls it, so when the whole process is frozen (the machine stalls it, a thread holds the
    GIL) the device cannot run either. After a freeze longer than this its clock skips the
    rest, as if the world had waited (default 0.25 s in real time, below the streaming
    look-ahead; none with a simulated clock). A separate device, the emulator or a real
    arm, runs on: that is where host stalls are tested. ``frozen`` [s] sums the skips.

    ``hold_model``: the gravity model its device is to hold with (an arm profile's), set at
    connect; None: the parameter file's; ``"device"`` (the default): left as the device has it.
    ``gains`` (n, 3): the PID gains its device's loops are to run with, the same way.

    ``held``: the arm starts with its drives on, holding ``q0`` (streaming mode, idle). The
    simulated plant's Coulomb friction is smoothed, so unlike a real arm resting on its
    friction, an unpowered simulated arm creeps under its own weight.
    """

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
        **device_options,
    ):
        self.params = params
        self.clock = clock or (Clock() if realtime else SimulatedClock())
        self.device = SimulatedDevice(params, q0=q0, mismatch=mismatch, **device_options)
        self.buffer_capacity = self.device.capacity
        if held:
            self.device.enable(Mode.STREAMING)
        self._epoch = self.device.epoch
        simulated = isinstance(self.clock, SimulatedClock)
        self.stall_limit = stall_limit if stall_limit is not None else (None if simulated else STALL_LIMIT)
        self.frozen = 0.0
        self._t0 = self.clock.now()
        self._connected = False
        self.hold_model = hold_model
        self.gains = gains

    @property
    def description(self) -> str:
        return "simulated arm"

    def connect(self) -> None:
        self._t0 = self.clock.now() - self.device.time
        self._connected = True
        if self.hold_model != KEEP_HOLD_MODEL:
            self.set_hold_model(self.hold_model)
        if not isinstance(self.gains, str):
            self.set_gains(self.gains)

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
        steps = int((target - device.time) * device.rate + 1e-9)
        for _ in range(max(steps, 0)):
            device.tick()
        device.frame_received()  # every call is a frame from the host

    def _state(self) -> ArmState:
        d = self.device
        q, dq = d.measured()
        self._epoch = d.epoch  # what a host last read, quoted by RESET and ENABLE as on the wire
        return ArmState(d.reading_time, q, dq, d.applied.copy(), d.flags, len(d.buffer), d.cause, d.epoch)

    def read_state(self) -> ArmState:
        self._catch_up()
        return self._state()

    def _check(self, refusal: Refusal | None) -> None:
        if refusal:
            raise ArmRefused(refusal.text, refusal.code)

    def enable(self, mode: Mode = Mode.STREAMING) -> ArmState:
        self._catch_up()
        self._check(self.device.enable(mode, self._epoch))
        return self._state()

    def disable(self) -> ArmState:
        self._catch_up()
        self.device.disable()
        return self._state()

    def command_voltages(self, u) -> np.ndarray:
        return self.drive(u)[0]

    def drive(self, u) -> tuple[np.ndarray, ArmState]:
        """The voltages applied, and the state the device replies with (as on the wire)."""
        self._catch_up()
        self._check(self.device.set_voltages(np.asarray(u, dtype=float)))
        return np.clip(self.device.voltage_command, -self.device.supply, self.device.supply), self._state()

    def send_setpoints(self, times, q, dq, u_ff, replace: bool = False) -> ArmState:
        self._catch_up()
        setpoints = [
            SetpointSI(float(t), np.array(a), np.array(b), np.array(c)) for t, a, b, c in zip(times, q, dq, u_ff)
        ]
        self._check(self.device.add_setpoints(setpoints, replace))
        return self._state()

    def set_hold_model(self, gravity) -> ArmState:
        self._catch_up()
        self._check(self.device.set_hold_model(*hold_model_fields(gravity)))
        self.hold_model = gravity
        return self._state()

    def set_gains(self, gains) -> ArmState:
        self._catch_up()
        self._check(self.device.set_gains(*gains_fields(gains)))
        self.gains = gains
        return self._state()

    def emergency_stop(self) -> ArmState:
        self._catch_up()
        self.device.emergency_stop()
        return self._state()

    def protective_stop(self) -> ArmState:
        self._catch_up()
        self.device.protective_stop("protective stop requested by the host")
        return self._state()

    def reset(self) -> ArmState:
        self._catch_up()
        self._check(self.device.reset(self._epoch))
        return self._state()

    def push(self, torque) -> None:
        """A hand on the simulated arm: an external joint torque [N m] (n,) held until changed."""
        self.device.motors.external_torque[:] = np.asarray(torque, dtype=float)

    @property
    def true_q(self) -> np.ndarray:
        """The plant's exact joint positions [rad] (a simulator's privilege, for tests)."""
        return self.device.motors.q.copy()


__all__ = ["SimArm", "SimulatedDevice", "Flag", "Mode"]
