"""The two devices as twins: the Python device (manip.arm.device) and the firmware's C core
(through ctypes on the host build) fed the same random requests — valid and invalid: right
and wrong epochs, times in the past, far ahead and around the 32-bit wrap, counts and joint
counts out of range, speeds past the limit — and the same encoder counts, in lockstep on a
clock of ticks. Every reply must agree in type, error code, flags, buffer level and epoch,
and the drives' voltages to float precision (issue 27, 1.2).

A conformance suite checks what docs/protocol.md says; this finds what neither the document
nor the suite thought of.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest

from manip.arm import core, firmware_device
from manip.arm import protocol as P
from manip.arm.constants import FIRMWARE_BUFFER_CAPACITY
from manip.arm.device import Device
from manip.arm.protocol import Mode, MsgType
from manip.model.params import load_params
from manip.sim.motors import SimulatedMotors
from manip.sim.plant import Mismatch, Plant

PARAMS = load_params("manip3")
N = PARAMS.n_joints
COUNTS_PER_RAD = np.array([j.encoder_resolution for j in PARAMS.joints]) / (2 * np.pi)
SEQUENCES, STEPS = 60, 40
VOLTS_TOLERANCE = 0.02  # [V] float32 against float64 through the PID and the gravity model


@pytest.fixture(scope="module")
def c_device():
    if not firmware_device.HOST_LIBRARY.is_file():
        pytest.skip(f"{firmware_device.HOST_LIBRARY} is not built: run `make firmware`")
    return core.library()


class Twins:
    """Both devices on one simulated arm (driven by the Python device's voltages): the same
    counts reach both at every tick."""

    def __init__(self, lib, rng: np.random.Generator, start_ticks: int, q0=(0.0, 0.6, -0.5), mismatch=Mismatch()):
        self.lib, self.rng = lib, rng
        self.motors = SimulatedMotors(Plant.build(PARAMS, mismatch), q0)
        counts = self.motors.counts()
        epoch = int(rng.integers(0, 0x10000))
        self.py = Device(PARAMS, counts=counts, buffer_capacity=FIRMWARE_BUFFER_CAPACITY)
        self.py.epoch = epoch
        self.py.ticks = start_ticks
        self.c = core.CoreDevice(counts, epoch)
        self.c.set_ticks(start_ticks)
        self.seq = 0
        self.divergences: list[str] = []

    # ------------------------------------------------------------------ lockstep

    def tick(self, count: int) -> None:
        for _ in range(count):
            counts = self.motors.counts()
            volts_py = self.py.tick(counts)
            volts_c = self.c.tick(counts)
            if np.abs(volts_c - volts_py).max() > VOLTS_TOLERANCE:
                self.diverged(f"tick {self.py.ticks}: volts {volts_py.round(3)} vs {volts_c.round(3)}")
            flags_c = int(self.c.flags)
            if int(self.py.flags) != flags_c:
                self.diverged(f"tick {self.py.ticks}: flags {self.py.flags!r} vs {P.Flag(flags_c)!r}")
            self.motors.advance(volts_py, self.py.dt)

    def request(self, kind: MsgType, body: bytes) -> None:
        self.seq = (self.seq + 1) & 0xFFFF
        reply_py = self.py.handle(P.Message(kind, self.seq, body))
        reply_c = self.c.handle(P.Message(kind, self.seq, body))
        kind_c, body_c = int(reply_c.type), reply_c.body
        what = f"{kind.name} {body.hex()[:40]}"
        if reply_py.type != kind_c:
            detail = P.unpack_error(reply_py.body)[1] if reply_py.type == MsgType.ERROR else ""
            c_detail = body_c[1:].decode(errors="replace") if kind_c == MsgType.ERROR else ""
            self.diverged(f"{what}: {reply_py.type.name} {detail!r} vs {P.MsgType(kind_c).name} {c_detail!r}")
        elif reply_py.type == MsgType.ERROR and reply_py.body[0] != body_c[0]:
            self.diverged(f"{what}: error {P.ErrorCode(reply_py.body[0]).name} vs {P.ErrorCode(body_c[0]).name}")
        elif reply_py.type == MsgType.STATE:
            a, b = P.State.unpack(reply_py.body), P.State.unpack(body_c)
            same = (a.time_us, a.flags, a.buffer_level, a.acked_seq, a.epoch, a.position) == (
                b.time_us,
                b.flags,
                b.buffer_level,
                b.acked_seq,
                b.epoch,
                b.position,
            )
            if not same:
                self.diverged(f"{what}: STATE {a} vs {b}")
        elif reply_py.type == MsgType.HELLO_REPLY and reply_py.body != body_c:
            self.diverged(f"{what}: HELLO_REPLY {reply_py.body.hex()} vs {body_c.hex()}")

    def diverged(self, text: str) -> None:
        self.divergences.append(text)

    # ------------------------------------------------------------------ random requests

    def random_request(self) -> tuple[MsgType, bytes]:
        rng, d = self.rng, self.py
        epoch = d.epoch if rng.random() < 0.8 else int(rng.integers(0, 0x10000))
        roll = rng.random()
        if roll < 0.05:
            return MsgType.HELLO, bytes([P.PROTOCOL_VERSION if rng.random() < 0.7 else int(rng.integers(0, 9))])
        if roll < 0.12:
            return MsgType.HEARTBEAT, b""
        if roll < 0.25:
            mode = int(rng.choice([0, 1, 1, 2]))
            return MsgType.ENABLE, P.pack_enable(Mode(mode), epoch)
        if roll < 0.28:
            return MsgType.DISABLE, b""
        if roll < 0.33:
            return MsgType.STOP, b""
        if roll < 0.36:
            return MsgType.ESTOP, bytes(int(rng.integers(0, 5)))
        if roll < 0.46:
            return MsgType.RESET, P.pack_reset(epoch)
        if roll < 0.58:
            n = N if rng.random() < 0.9 else int(rng.integers(0, 6))
            scale = rng.choice([500, 5000, 32000])
            return MsgType.VOLTAGES, P.pack_voltages([int(v) for v in rng.integers(-scale, scale, n)])
        if roll < 0.94:
            return (MsgType.REPLAN if rng.random() < 0.2 else MsgType.SETPOINTS), self.random_setpoints()
        if roll < 0.955:
            return MsgType.HOLD_MODEL, self.random_hold_model()
        if roll < 0.97:
            return MsgType.GAINS, self.random_gains()
        return MsgType(int(rng.choice([0x81, 0x82, 0x83]))), b""  # a device's own types, sent to it

    def random_hold_model(self) -> bytes:
        """A HOLD_MODEL: mostly a plausible one (the built-in scaled by 0.8-1.3) or the
        built-in back; now and then one too far off, NaN, or for another count of joints."""
        rng, built_in = self.rng, self.py._built_in_gravity
        kind = rng.random()
        if kind < 0.25:
            return P.pack_hold_model(0)
        scale = rng.uniform(0.8, 1.3, 2 * len(built_in.sin))
        sin, cos = np.array(built_in.sin) * scale[0::2], np.array(built_in.cos) * scale[1::2]
        if kind > 0.9:
            sin[int(rng.integers(0, len(sin)))] = rng.choice([np.nan, 10.0, -10.0])
        elif kind > 0.85:
            sin, cos = sin[:1], cos[:1]
        return P.pack_hold_model(int(rng.integers(0, 0x10000)) if kind > 0.8 else P.hold_model_id(sin, cos), sin, cos)

    def random_gains(self) -> bytes:
        """A GAINS: mostly plausible ones (the built-in times 0.3-3) or the built-in back; now
        and then a gain out of bounds, NaN, negative, or for another count of joints."""
        rng = self.rng
        kind = rng.random()
        if kind < 0.25:
            return P.pack_gains(0)
        gains = self.py._built_in_gains * rng.uniform(0.3, 3.0, (N, 3))
        if kind > 0.9:
            gains[int(rng.integers(0, N)), int(rng.integers(0, 3))] = rng.choice([np.nan, -1.0, 1e5])
        elif kind > 0.85:
            gains = gains[:1]
        gains_id = int(rng.integers(0, 0x10000)) if kind > 0.8 else P.gains_id(gains.tolist())
        return P.pack_gains(gains_id, gains.tolist())

    def random_setpoints(self) -> bytes:

        rng, d = self.rng, self.py
        n = N if rng.random() < 0.93 else int(rng.integers(1, 6))
        count = int(rng.integers(0, 8))
        now_us = int(round(d.time * 1e6))
        when = rng.random()
        if when < 0.7:
            start = now_us + int(rng.integers(1_000, 300_000))  # the near future, as a host sends
        elif when < 0.8:
            start = now_us - int(rng.integers(0, 10**7))  # the past
        elif when < 0.9:
            start = now_us + int(rng.integers(2**30, 2**32))  # far ahead, or past by the wrap
        else:
            start = now_us + int(rng.integers(10**6, 10**8))  # seconds to minutes ahead
        step = int(rng.choice([1_000, 5_000, 20_000, 0]))
        q0, _ = d.measured()
        rows = []
        for k in range(count):
            q = q0[:n] if n <= N else np.concatenate([q0, np.zeros(n - N)])
            spread = rng.choice([0.0, 0.02, 0.5, 3.5])
            q = q + rng.normal(0.0, spread, n)
            speed = rng.normal(0.0, rng.choice([0.0, 0.5, 4.0]), n)
            ff = rng.normal(0.0, rng.choice([0.0, 2000.0, 30000.0]), n)
            rows.append(
                P.Setpoint(
                    (start + k * step) & 0xFFFFFFFF,
                    tuple(int(v) for v in np.round(q * COUNTS_PER_RAD[0])),
                    tuple(int(v) for v in np.round(speed * COUNTS_PER_RAD[0])),
                    tuple(int(v) for v in np.clip(ff, -32767, 32767)),
                )
            )
        if not rows:
            return struct.pack("<BB", 0, 0)
        return P.pack_setpoints(rows)


def run_sequence(lib, seed: int) -> list[str]:
    rng = np.random.default_rng(seed)
    near_wrap = rng.random() < 0.25  # a clock that starts 0.3 s before the 32-bit wrap
    start = (2**32 - 300_000) // 1000 if near_wrap else int(rng.integers(0, 10**6))
    twins = Twins(lib, rng, start)
    for _ in range(STEPS):
        twins.request(*twins.random_request())
        twins.tick(int(rng.choice([1, 5, 20, 100])))
    return twins.divergences


def test_the_python_device_and_the_c_core_agree_on_random_requests(c_device):
    diverged = {}
    for seed in range(SEQUENCES):
        found = run_sequence(c_device, seed)
        if found:
            diverged[seed] = found
    summary = "; ".join(f"sequence {s}: {found[0]} (+{len(found) - 1})" for s, found in diverged.items())
    assert not diverged, f"{len(diverged)} of {SEQUENCES} sequences diverge: {summary}"


def _setpoints_body(twins: Twins, times_s, q_rows) -> bytes:
    """SETPOINTS at rest speeds with the weight's feedforward (the device's own gravity model)."""
    now_us = int(round(twins.py.time * 1e6))
    rows = []
    for t, q in zip(times_s, q_rows):
        rows.append(
            P.Setpoint(
                (now_us + int(round(t * 1e6))) & 0xFFFFFFFF,
                tuple(int(v) for v in np.round(np.asarray(q) * COUNTS_PER_RAD)),
                (0, 0, 0),
                tuple(int(v) for v in np.round(twins.py.gravity_voltage(np.asarray(q)) * 1000)),
            )
        )
    return P.pack_setpoints(rows)


def _past_the_limit(lib, joint: int) -> Twins:
    """Both devices enabled (streaming) with ``joint`` 0.04 rad past its upper limit, as a stop
    may leave it, held there 0.3 s."""
    q0 = np.array([0.0, 0.6, -0.5])
    q0[joint] = PARAMS.upper_limits[joint] + 0.04
    twins = Twins(lib, np.random.default_rng(joint), 1000, q0)
    twins.request(MsgType.ENABLE, P.pack_enable(Mode.STREAMING, twins.py.epoch))
    twins.tick(300)
    return twins


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_a_joint_left_past_its_limit_comes_back_inside_and_never_goes_farther(c_device, joint):
    """Issue 24, 6: a stop leaves a joint up to 0.05 rad past its limit, and every ENABLE then
    stopped again. Both devices, in lockstep: enabled 0.04 rad past its upper limit the joint
    holds there; setpoints farther out are refused; setpoints back inside are taken and the
    arm comes in; and pushed farther out by a hand, it trips LIMIT."""
    from manip.motion.trajectory import rest_to_rest

    twins = _past_the_limit(c_device, joint)
    assert not twins.py.flags.latched, twins.py.cause  # it holds where it was, past the limit
    start = twins.py.measured()[0]
    farther = start.copy()
    farther[joint] += 0.02
    twins.request(MsgType.SETPOINTS, _setpoints_body(twins, [0.5], [farther]))
    assert len(twins.py.buffer) == 0  # refused: farther out
    inside = start.copy()
    inside[joint] = PARAMS.upper_limits[joint] - 0.3  # the elbow's PID alone needs an error that beats its friction
    plan = rest_to_rest([start, inside], 1.0, 50.0)
    for k in range(0, len(plan.t), 14):
        twins.request(MsgType.SETPOINTS, _setpoints_body(twins, 0.05 + plan.t[k : k + 14], plan.q[k : k + 14]))
    assert len(twins.py.buffer) == len(plan.t)  # taken: back inside
    for _ in range(16):
        twins.tick(100)
        twins.request(MsgType.HEARTBEAT, b"")  # the host is there
    assert not twins.py.flags.latched, twins.py.cause
    assert twins.motors.q[joint] < PARAMS.upper_limits[joint] - 0.05  # inside again
    assert twins.divergences == [], twins.divergences[:3]

    pushed = _past_the_limit(c_device, joint)
    # [N m] outward, more than the stiffened hold gives within its slack (the column's and
    # shoulder's drives hold 9 N m there: the stiffening's 5 and the correction's 4)
    pushed.motors.external_torque[joint] = (15.0, 15.0, 3.0)[joint]
    causes = []
    for _ in range(100):
        pushed.tick(10)
        pushed.request(MsgType.HEARTBEAT, b"")
        if pushed.py.flags.latched and pushed.py.cause not in causes:
            causes.append(pushed.py.cause)
    assert pushed.py.flags & P.Flag.LIMIT and "reached its limit" in causes[0]
    # a stop's deceleration does not outpull that hand: once the joint is farther past its
    # limit than any stop overshoots and still going out, the device cuts its drives
    assert pushed.py.flags & P.Flag.RUNAWAY and "past its limit and still moving out" in causes[-1]
    assert pushed.divergences == [], pushed.divergences[:3]


@pytest.mark.parametrize("profile", [False, True], ids=["built-in model", "identified model"])
@pytest.mark.parametrize("mass", [1.15, 0.85])
def test_both_devices_hold_a_heavier_or_lighter_arm_alike(c_device, mass, profile):
    """Issue 24, 3 and 4 on both devices, in lockstep: on a plant 15 % heavier (lighter) than
    their model, ENABLE's hold and then a host STOP's hold settle within 2 s and move less
    than 2 mrad over the next 10 s; with the arm's true gravity as their HOLD_MODEL (what a
    profile sends), less than 0.5 mrad. The two devices' voltages equal to float precision
    all along (the correction each integrates included)."""
    from manip.model.dynamics.gravity import GravityModel

    twins = Twins(c_device, np.random.default_rng(7), 1000, (0.3, 1.05, -0.7), Mismatch(mass=mass))
    bound = 2e-3
    if profile:  # the masses scale every coefficient: the true model of this plant
        built_in = GravityModel.from_params(PARAMS)
        sin, cos = (tuple(mass * v for v in c) for c in (built_in.sin, built_in.cos))
        twins.request(MsgType.HOLD_MODEL, P.pack_hold_model(P.hold_model_id(sin, cos), sin, cos))
        assert twins.py.hold_model == P.hold_model_id(sin, cos)
        bound = 0.5e-3
    twins.request(MsgType.ENABLE, P.pack_enable(Mode.STREAMING, twins.py.epoch))
    for phase in ("enable", "host stop"):
        if phase == "host stop":
            twins.request(MsgType.STOP, b"")
        worst = np.zeros(N)
        for second in range(12):
            if second == 2:
                settled = twins.motors.q.copy()
            for _ in range(10):
                twins.tick(100)
                twins.request(MsgType.HEARTBEAT, b"")
                if second >= 2:
                    worst = np.maximum(worst, np.abs(twins.motors.q - settled))
        assert (worst <= bound).all(), f"{phase}: the hold moved {worst * 1e3} mrad after its first 2 s"
    assert twins.py.flags & P.Flag.STOPPED and twins.py.enabled
    assert twins.divergences == [], twins.divergences[:3]


def test_both_devices_run_their_loops_on_the_gains_a_host_sets(c_device):
    """GAINS (protocol 5): taken at an idle hold by both devices, which then run a step of the
    reference on them alike (voltages within float precision), and not on the built-in ones."""

    def step_response(gains) -> np.ndarray:
        twins = Twins(c_device, np.random.default_rng(5), 1000)
        twins.request(MsgType.ENABLE, P.pack_enable(Mode.STREAMING, twins.py.epoch))
        twins.tick(50)
        if gains is not None:
            twins.request(MsgType.GAINS, P.pack_gains(P.gains_id(gains.tolist()), gains.tolist()))
            assert twins.py.gains_id == P.gains_id(gains.tolist())
        q0, _ = twins.py.measured()
        now_us = int(round(twins.py.time * 1e6))
        rows = [
            P.Setpoint(
                now_us + 20_000 + 10_000 * k,
                tuple(int(v) for v in np.round((q0 + [0.0, 0.004 * k, 0.0]) * COUNTS_PER_RAD[0])),
                (0, 0, 0),
                (0, 0, 0),
            )
            for k in range(6)
        ]
        twins.request(MsgType.SETPOINTS, P.pack_setpoints(rows))
        volts = []
        for _ in range(60):
            twins.tick(1)
            volts.append(twins.py.applied.copy())
        assert not twins.divergences, twins.divergences[:3]
        return np.array(volts)

    built_in = step_response(None)
    stiffer = PARAMS_GAINS * [[2.5, 1.0, 1.0]]
    tuned = step_response(stiffer)
    assert np.abs(tuned[:, 1] - built_in[:, 1]).max() > 0.05  # the shoulder's Kp x2.5 shows


PARAMS_GAINS = np.array([[j.pid.kp, j.pid.ki, j.pid.kd] for j in PARAMS.joints])
