"""A plant behind the arm's serial protocol (docs/protocol.md, "Plants"): the device side.

:class:`PlantDevice` answers the same frames as the arm's device and keeps the same rules,
on a plant: the host closes the loop in **direct mode** only (the plant has no setpoints);
the **joints of the protocol are the measured joints** in the file's order, the passive ones
measured and never driven; the one input travels in the actuated joint's VOLTAGES field as a
share of the input's limit, :data:`FULL_SCALE` standing for the whole limit (HELLO's supply
field says so); positions travel in counts of each sensor (HELLO's counts per revolution;
per metre for a prismatic joint; :data:`IMU_COUNTS` for an IMU's angle).

The device trusts nothing: a VOLTAGES frame with another count of joints, a non-zero value
on a passive joint or beyond full scale is refused. Stops: the emergency stop, a silent host
(its watchdog) and a fault cut the drive; a protective stop (STOP, a joint beyond its
limits) decelerates the actuated joint and holds it, the drive on. ``lockstep``: the device
advances one period per VOLTAGES frame (a clock of its own: tests under load, and
simulations faster than real time); otherwise one per :meth:`tick` of the emulator's loop.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from manip.arm import protocol as P
from manip.arm.constants import VELOCITY_MARGIN, WATCHDOG_DIRECT_S
from manip.plants.model import Plant
from manip.plants.params import PlantJoint
from manip.plants.simulate import Sensor, _rk4

FULL_SCALE = 30000  #: the VOLTAGES value that stands for the input's whole limit
#: [s] of wall-clock silence after which a lockstep device takes its host for gone (a lockstep
#: host may be slow, beside other work, but not this slow)
LOCKSTEP_HOST_GONE_S = 2.0
IMU_COUNTS = 1 << 22  #: counts per revolution an IMU's angle travels in
STILL = 1e-3  #: [rad/s or m/s] a stopping actuated joint slower than this is held
ErrorCode = P.ErrorCode
Flag = P.Flag


def counts_per_unit(joint: PlantJoint) -> int:
    """Counts per revolution (revolute) or per metre (prismatic) of a joint's sensor."""
    sensor = joint.sensor
    assert sensor is not None
    if sensor.kind == "imu":
        return IMU_COUNTS
    per = 2 * math.pi if joint.type == "revolute" else 1.0
    return int(round(per / sensor.step))


def rest_pose(plant: Plant) -> np.ndarray:
    """Where a plant powers up: its pendulum hanging at rest, or upright where the pendulum
    cannot hang (a balancing robot stands on its stand until the loop takes it)."""
    z = np.zeros(plant.nz)
    limits = plant.params.passive.limits
    if limits is not None and not limits[0] <= 0.0 <= limits[1]:
        z[plant.passive_index] = plant.upright
    return z


class PlantDevice:
    """The device of one plant (its true plant ``plant``, which may differ from the file)."""

    def __init__(
        self,
        plant: Plant,
        z0=None,
        *,
        lockstep: bool = False,
        watchdog: float = WATCHDOG_DIRECT_S,
        seed: int = 0,
        wall_clock: Callable[[], float] = time.monotonic,
    ):
        """``wall_clock`` [s]: what a lockstep device's host-gone check reads (tests give a fake)."""
        self.plant = plant
        self.wall_clock = wall_clock
        self.last_frame_wall = wall_clock()
        p = plant.params
        self.rate = p.rate
        self.dt = 1.0 / p.rate
        self.substeps = max(1, math.ceil(self.dt / 1e-3 - 1e-9))
        self.h = self.dt / self.substeps
        self.lockstep = lockstep
        self.watchdog = watchdog
        rng = np.random.default_rng(seed)
        self.joints = [j for j in p.joints if j.sensor is not None]
        self.n = len(self.joints)
        self.sensors = [Sensor(j.sensor, rng, self.h) for j in self.joints]  # type: ignore[arg-type]
        self.counts = [counts_per_unit(j) for j in self.joints]
        names = [j.name for j in p.joints]
        self.rows = [names.index(j.name) for j in self.joints]
        self.actuated = (
            next(i for i, j in enumerate(self.joints) if j.actuated) if any(j.actuated for j in self.joints) else None
        )
        self.z = rest_pose(plant) if z0 is None else np.asarray(z0, dtype=float).copy()
        self.zd = np.zeros(plant.nz)
        self.time = 0.0
        self.last_frame = 0.0
        self.flags = Flag(0)
        self.mode_direct = False
        self.command = 0.0  #: the input the host asked for [its unit]
        self.applied = 0.0
        self.epoch = int(rng.integers(0, 1 << 16))
        self.refused = 0
        self.corrupt = 0
        self.hold_at: float | None = None  #: the actuated joint's position a protective stop holds
        self.cause = ""
        self._push_sensors()
        self.reading = self.previous = self._readings()  #: the sensors at the last period's end, and before

    # ------------------------------------------------------------------ frames

    def frame_received(self) -> None:
        self.last_frame = self.time
        self.last_frame_wall = self.wall_clock()

    def handle(self, message: P.Message) -> P.Message:
        self.frame_received()
        kind, seq, body = message.type, message.seq, message.body
        try:
            if kind == P.MsgType.HELLO:
                version = body[0] if body else 0
                if version != P.PROTOCOL_VERSION:
                    return self._error(
                        seq, ErrorCode.BAD_VERSION, f"device speaks protocol {P.PROTOCOL_VERSION}, host {version}"
                    )
                hello = P.Hello(P.PROTOCOL_VERSION, self.n, int(self.rate), 0, tuple(self.counts), FULL_SCALE)
                return P.Message(P.MsgType.HELLO_REPLY, seq, hello.pack())
            if kind == P.MsgType.ENABLE:
                mode, epoch = P.unpack_enable(body)
                if mode != P.Mode.DIRECT:
                    return self.refuse(
                        seq,
                        ErrorCode.BAD_REQUEST,
                        f"a plant runs in direct mode only, not {mode.name}: the host closes the loop",
                    )
                if epoch != self.epoch:
                    return self.refuse(seq, ErrorCode.STALE, f"ENABLE for epoch {epoch}; the device is at {self.epoch}")
                if self.flags & P.LATCHED_FLAGS:
                    return self.refuse(seq, ErrorCode.LATCHED, f"a stop is latched ({self.cause}): RESET first")
                self.mode_direct = True
                self.flags |= Flag.ENABLED
                self.command = 0.0
            elif kind == P.MsgType.DISABLE:
                self._cut("disabled by the host", Flag(0))
                self.epoch = (self.epoch + 1) & 0xFFFF
            elif kind == P.MsgType.ESTOP:
                self._cut("emergency stop requested by the host", Flag.ESTOP)
            elif kind == P.MsgType.STOP:
                self.protective_stop("protective stop requested by the host")
            elif kind == P.MsgType.RESET:
                epoch = P.unpack_reset(body)
                if epoch != self.epoch:
                    return self.refuse(seq, ErrorCode.STALE, f"RESET for epoch {epoch}; the device is at {self.epoch}")
                self.flags &= ~(P.LATCHED_FLAGS | Flag.LIMIT | Flag.SATURATED | Flag.ENABLED)
                self.mode_direct, self.hold_at, self.command, self.cause = False, None, 0.0, ""
                self.epoch = (self.epoch + 1) & 0xFFFF
            elif kind == P.MsgType.VOLTAGES:
                refusal = self._set_input(P.unpack_voltages(body))
                if refusal:
                    return self.refuse(seq, ErrorCode(refusal[0]), refusal[1])
                if self.lockstep:
                    self._advance()
            elif kind != P.MsgType.HEARTBEAT:
                return self._error(seq, ErrorCode.BAD_REQUEST, f"a plant's device does not take {kind.name}")
        except (P.ProtocolError, ValueError, IndexError) as exc:
            return self._error(seq, ErrorCode.BAD_FRAME, str(exc))
        return P.Message(P.MsgType.STATE, seq, self.state_body(seq))

    def _set_input(self, values: tuple[int, ...]) -> tuple[int, str] | None:
        if len(values) != self.n:
            return ErrorCode.BAD_REQUEST, f"VOLTAGES for {len(values)} joints; the device measures {self.n}"
        for j, v in zip(self.joints, values):
            if not j.actuated and v != 0:
                return ErrorCode.BAD_REQUEST, f"{j.name} is passive: it is measured, never driven (got {v})"
        if self.actuated is None:
            return ErrorCode.BAD_REQUEST, "no measured joint is driven"
        value = values[self.actuated]
        if abs(value) > FULL_SCALE:
            return ErrorCode.BAD_REQUEST, f"input {value} beyond full scale +-{FULL_SCALE}"
        if self.flags & P.LATCHED_FLAGS:
            return ErrorCode.LATCHED, f"a stop is latched ({self.cause}): RESET first"
        if not self.mode_direct:
            return ErrorCode.NOT_ENABLED, "not enabled: ENABLE direct mode first"
        self.command = value / FULL_SCALE * self.plant.params.input.limit
        return None

    def refuse(self, seq: int, code: ErrorCode, text: str) -> P.Message:
        self.refused += 1
        return self._error(seq, code, text)

    def _error(self, seq: int, code: ErrorCode, text: str) -> P.Message:
        return P.Message(P.MsgType.ERROR, seq, P.pack_error(code, text))

    def state_body(self, seq: int) -> bytes:
        now = self.reading
        speed = (now - self.previous) / self.dt
        per = np.array(self.counts, dtype=float) / np.array(
            [2 * math.pi if j.type == "revolute" else 1.0 for j in self.joints]
        )
        limit = self.plant.params.input.limit
        volts = [0] * self.n
        if self.actuated is not None:
            volts[self.actuated] = int(round(self.applied / limit * FULL_SCALE))
        return P.State(
            time_us=int(round(self.time * 1e6)),
            flags=int(self.flags),
            buffer_level=0,
            corrupt_frames=self.corrupt,
            acked_seq=seq,
            epoch=self.epoch,
            position=tuple(int(v) for v in np.round(now * per)),
            speed=tuple(int(v) for v in np.round(speed * per)),
            voltage_mv=tuple(volts),
        ).pack()

    # ------------------------------------------------------------------ stops

    def _cut(self, cause: str, flag: Flag) -> None:
        self.flags = (self.flags | flag) & ~(Flag.ENABLED | Flag.STOPPING | Flag.STOPPED)
        self.mode_direct, self.hold_at, self.command = False, None, 0.0
        self.cause = cause

    def emergency_stop(self, cause: str = "emergency stop") -> None:
        self._cut(cause, Flag.ESTOP)

    def protective_stop(self, cause: str) -> None:
        """Decelerate the actuated joint and hold it, the drive on (a latched stop)."""
        if self.flags & (Flag.ESTOP | Flag.WATCHDOG | Flag.FAULT):
            return
        self.flags = (self.flags | Flag.STOPPING) & ~Flag.ENABLED
        self.mode_direct = False
        self.cause = cause
        self.hold_at = None

    def _stop_input(self) -> float:
        """The input that brings the actuated joint to rest and then holds it there: a PD on
        its reading, gains from the model (a closed loop at a tenth of the sample rate)."""
        p = self.plant.params
        joint = p.joint(p.input.joint)
        i = self.plant.params.joints.index(joint)
        q, v = self.plant.q_of(self.z)[i], self.plant.q_of(self.zd)[i]
        if self.flags & Flag.STOPPING and abs(v) < STILL:
            self.flags = (self.flags & ~Flag.STOPPING) | Flag.STOPPED
        if self.hold_at is None and self.flags & Flag.STOPPED:
            self.hold_at = q
        inertia = float(self.plant.mass(self.z)[self.plant.actuated_coordinate, self.plant.actuated_coordinate])
        w = 2 * math.pi * self.rate / 10
        target = q if self.hold_at is None else self.hold_at
        force = inertia * (w * w * (target - q) - 2 * w * v)
        return force / p.input.gain

    # ------------------------------------------------------------------ the period

    def tick(self) -> None:
        """One period of the emulator's loop. In lockstep frames advance the device, so its own
        clock never sees a host that is gone: there the emulator's loop checks the wall clock,
        and LOCKSTEP_HOST_GONE_S of silence in direct mode cuts the drive (a killed experiment
        left a pendulum's drive on at two thirds of full scale, indefinitely)."""
        if not self.lockstep:
            self._advance()
        elif self.mode_direct and self.wall_clock() - self.last_frame_wall > LOCKSTEP_HOST_GONE_S:
            silent = self.wall_clock() - self.last_frame_wall
            self._cut(f"lockstep: no frame for {silent:.1f} s of wall time: the host is gone", Flag.WATCHDOG)

    def _advance(self) -> None:
        p = self.plant.params
        if self.mode_direct and self.time - self.last_frame > self.watchdog:
            self._cut(f"no frame for {self.time - self.last_frame:.3f} s in direct mode", Flag.WATCHDOG)
        if self.flags & (Flag.STOPPING | Flag.STOPPED):
            u = self._stop_input()
        elif self.mode_direct:
            u = self.command
        else:
            u = 0.0
        if not math.isfinite(u):
            self._cut("the input is not a number", Flag.FAULT)
            u = 0.0
        if abs(u) > p.input.limit:
            self.flags |= Flag.SATURATED
            u = math.copysign(p.input.limit, u)
        self.applied = u
        self.previous = self.reading
        for _ in range(self.substeps):
            self.z, self.zd = _rk4(self.plant, self.z, self.zd, u, self.h)
            self._push_sensors()
        self.time += self.dt
        self.reading = self._readings()  # once per period: every frame until the next reports it
        if not np.isfinite(self.z).all():
            self._cut("the plant's state is not a number", Flag.FAULT)
        self._check_limits()

    def _check_limits(self) -> None:
        """A coordinate beyond its limits, the actuated one already when it could not brake
        before them (its stopping distance at the input's full braking, friction not counted),
        or faster than :data:`~manip.arm.constants.VELOCITY_MARGIN` x its limit: a protective stop."""
        if self.flags & Flag.LIMIT:
            return
        p = self.plant.params
        a = self.plant.actuated_coordinate
        inertia = float(self.plant.mass(self.z)[a, a])
        braking = p.input.gain * (p.input.limit - p.input.dead_zone) / inertia
        for k, name in enumerate(self.plant.coordinates):
            joint = p.joint(name)
            x, v = self.z[k], self.zd[k]
            ahead = x + math.copysign(v * v / (2 * braking), v) if k == a else x
            lim = joint.limits
            if lim is not None and not (lim[0] <= x <= lim[1] and lim[0] <= ahead <= lim[1]):
                self.flags |= Flag.LIMIT
                self.protective_stop(f"{name} at {x:.3f} ({ahead:.3f} braking), limits [{lim[0]:g}, {lim[1]:g}]")
            elif abs(v) > VELOCITY_MARGIN * joint.velocity_limit:
                self.flags |= Flag.LIMIT
                self.protective_stop(
                    f"{name} at {v:.3f}/s, beyond {VELOCITY_MARGIN:g} x its limit {joint.velocity_limit:g}"
                )

    def _push_sensors(self) -> None:
        q = self.plant.q_of(self.z)
        for s, row in zip(self.sensors, self.rows):
            s.push(float(q[row]))

    def _readings(self) -> np.ndarray:
        return np.array([s.read() for s in self.sensors])


def scaled(params, mass: float = 1.0, friction: float = 1.0):
    """``params`` with every link's mass and inertia x ``mass`` and every joint's friction x
    ``friction``: a plant that is not its file (the emulator's mismatch)."""
    import dataclasses

    links = tuple(
        dataclasses.replace(lk, mass=lk.mass * mass, inertia=tuple(v * mass for v in lk.inertia)) for lk in params.links
    )
    joints = tuple(
        dataclasses.replace(
            j,
            friction=dataclasses.replace(
                j.friction,
                viscous=j.friction.viscous * friction,
                coulomb=j.friction.coulomb * friction,
                static=j.friction.static * friction,
            ),
        )
        for j in params.joints
    )
    return dataclasses.replace(params, links=links, joints=joints)


def serve(
    name: str,
    *,
    port: str | None = None,
    baudrate: int = 1_000_000,
    lockstep: bool = False,
    watchdog: float = WATCHDOG_DIRECT_S,
    duration: float | None = None,
    mass: float = 1.0,
    friction: float = 1.0,
) -> int:
    """``manip emulator --robot PLANT``: the plant's device behind a new pseudo-terminal (its
    path the first line on stdout) or ``port``, in real time (or lockstep), until a signal or
    ``duration`` [s] of wall time."""
    import signal
    import sys

    from manip.arm.emulator import Emulator, open_pty

    model = Plant.load(name)
    plant = Plant(scaled(model.params, mass, friction)) if (mass, friction) != (1.0, 1.0) else model
    if port:
        import serial

        link = serial.Serial(port, baudrate=baudrate, timeout=0)
        fd, path, keep = link.fileno(), port, link
    else:
        fd, path = open_pty()
        keep = None
    device = PlantDevice(plant, lockstep=lockstep, watchdog=watchdog)
    emulator = Emulator(None, fd, device)  # type: ignore[arg-type]
    signal.signal(signal.SIGTERM, emulator.stop)
    signal.signal(signal.SIGINT, emulator.stop)
    print(path, flush=True)
    clock = "lockstep: a period per VOLTAGES frame" if lockstep else "real time"
    print(
        f"manip emulator: {model.name} on {path}, {device.rate:g} Hz ({clock}), watchdog {watchdog * 1e3:.0f} ms, "
        f"mass x{mass:g}, friction x{friction:g}; Ctrl-C to stop",
        file=sys.stderr,
        flush=True,
    )
    try:
        emulator.run(duration)
    finally:
        c = emulator.counters
        print(f"manip emulator: {c.frames} frames, {c.corrupt} corrupt dropped, {c.refused} refused", file=sys.stderr)
        del keep
    return 0
