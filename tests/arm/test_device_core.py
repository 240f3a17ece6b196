"""The firmware's core, the one device, against what a broken or hostile host sends (issue 27,
1.2; the Python device that the core was once compared with in lockstep is gone, issue 36).

Random requests, valid and invalid — right and wrong epochs, times in the past, far ahead and
around the 32-bit wrap, counts and joint counts out of range, speeds past the limit, hold
models and gains out of bounds, a device's own message types — on the simulated arm, in
ticks: every reply answers its request, and the device's invariants hold after every
request and every tick. Then the cases the lockstep comparison held the two devices to, on
the core alone: a joint left past its limit, holds on a heavier or lighter arm, gains a host
sets.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest

from manip.arm import protocol as P
from manip.arm.protocol import ErrorCode, Flag, Mode, MsgType
from manip.constants import FIRMWARE_BUFFER_CAPACITY
from manip.model.dynamics.gravity import GravityModel
from manip.model.params import load_params
from manip.motion.trajectory import rest_to_rest
from manip.sim.plant import Mismatch

from .framed import FramedDevice

PARAMS = load_params("manip3")
N = PARAMS.n_joints
COUNTS_PER_RAD = np.array([j.encoder_resolution for j in PARAMS.joints]) / (2 * np.pi)
SUPPLY = PARAMS.control.supply_voltage
SEQUENCES, STEPS = 60, 40
PARAMS_GAINS = np.array([[j.pid.kp, j.pid.ki, j.pid.kd] for j in PARAMS.joints])


class Hostile:
    """The core on a simulated arm, fed random requests; ``broken`` collects what went wrong."""

    def __init__(self, rng: np.random.Generator, start_ticks: int, q0=(0.0, 0.6, -0.5), mismatch=Mismatch()):
        self.rng = rng
        self.d = FramedDevice(PARAMS, q0=q0, mismatch=mismatch)
        self.d.core.set_ticks(start_ticks)
        self.built_in_gravity = GravityModel.from_params(PARAMS)
        self.built_in_gains = PARAMS_GAINS
        self.seq = 0
        self.broken: list[str] = []

    def tick(self, count: int) -> None:
        for _ in range(count):
            volts = self.d.tick()
            flags = self.d.flags
            if not (np.isfinite(volts).all() and np.abs(volts).max() <= SUPPLY):
                self.broken.append(f"tick {self.d.ticks}: voltages {volts} beyond the supply")
            if not flags & Flag.ENABLED and np.abs(volts).max() > 0:
                self.broken.append(f"tick {self.d.ticks}: {volts} V with the drives off ({flags!r})")
            if flags & (Flag.ESTOP | Flag.FAULT) and flags & Flag.ENABLED:
                self.broken.append(f"tick {self.d.ticks}: {flags!r}: a cut stop with the drives on")

    def request(self, kind: MsgType, body: bytes) -> None:
        self.seq = (self.seq + 1) & 0xFFFF
        before = self.d.buffered
        reply = self.d.handle(P.Message(kind, self.seq, body))
        what = f"{kind.name} {body.hex()[:40]}"
        if reply.seq != self.seq:
            self.broken.append(f"{what}: reply to seq {reply.seq}, not {self.seq}")
        if reply.type == MsgType.ERROR:
            code = reply.body[0]
            if code not in {int(c) for c in ErrorCode}:
                self.broken.append(f"{what}: unknown error code {code}")
            if kind in (MsgType.SETPOINTS, MsgType.REPLAN) and self.d.buffered != before:
                self.broken.append(f"{what}: a refused frame changed the buffer {before} -> {self.d.buffered}")
        elif reply.type == MsgType.STATE:
            s = P.State.unpack(reply.body)
            if s.buffer_level > FIRMWARE_BUFFER_CAPACITY or s.epoch != self.d.epoch:
                self.broken.append(f"{what}: STATE {s}")
            if kind == MsgType.ESTOP and (not s.flags & Flag.ESTOP or s.flags & Flag.ENABLED):
                self.broken.append(f"{what}: ESTOP answered {Flag(s.flags)!r}")
        elif not (kind == MsgType.HELLO and reply.type == MsgType.HELLO_REPLY):
            self.broken.append(f"{what}: answered {reply.type.name}")

    # ------------------------------------------------------------------ random requests

    def random_request(self) -> tuple[MsgType, bytes]:
        rng, d = self.rng, self.d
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
        rng, built_in = self.rng, self.built_in_gravity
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
        gains = self.built_in_gains * rng.uniform(0.3, 3.0, (N, 3))
        if kind > 0.9:
            gains[int(rng.integers(0, N)), int(rng.integers(0, 3))] = rng.choice([np.nan, -1.0, 1e5])
        elif kind > 0.85:
            gains = gains[:1]
        gains_id = int(rng.integers(0, 0x10000)) if kind > 0.8 else P.gains_id(gains.tolist())
        return P.pack_gains(gains_id, gains.tolist())

    def random_setpoints(self) -> bytes:

        rng, d = self.rng, self.d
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


def run_sequence(seed: int) -> list[str]:
    rng = np.random.default_rng(seed)
    near_wrap = rng.random() < 0.25  # a clock that starts 0.3 s before the 32-bit wrap
    start = (2**32 - 300_000) // 1000 if near_wrap else int(rng.integers(0, 10**6))
    hostile = Hostile(rng, start)
    for _ in range(STEPS):
        hostile.request(*hostile.random_request())
        hostile.tick(int(rng.choice([1, 5, 20, 100])))
    return hostile.broken


@pytest.mark.slow
def test_the_core_keeps_its_invariants_under_random_requests():
    broken = {}
    for seed in range(SEQUENCES):
        found = run_sequence(seed)
        if found:
            broken[seed] = found
    summary = "; ".join(f"sequence {s}: {found[0]} (+{len(found) - 1})" for s, found in broken.items())
    assert not broken, f"{len(broken)} of {SEQUENCES} sequences broke an invariant: {summary}"


def _setpoints(d: FramedDevice, times_s, q_rows):
    """Setpoints at rest speeds with the weight's feedforward (the device's own gravity model)."""
    from .framed import SetpointSI

    return [SetpointSI(d.time + t, np.asarray(q), np.zeros(N), d.gravity_voltage(q)) for t, q in zip(times_s, q_rows)]


def _past_the_limit(joint: int) -> FramedDevice:
    """The core enabled (streaming) with ``joint`` 0.04 rad past its upper limit, as a stop may
    leave it, held there 0.3 s."""
    q0 = np.array([0.0, 0.6, -0.5])
    q0[joint] = PARAMS.upper_limits[joint] + 0.04
    d = FramedDevice(PARAMS, q0=q0)
    assert d.enable(Mode.STREAMING) is None
    for _ in range(300):
        d.tick()
    return d


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_a_joint_left_past_its_limit_comes_back_inside_and_never_goes_farther(joint):
    """Issue 24, 6: a stop leaves a joint up to 0.05 rad past its limit, and every ENABLE then
    stopped again. Enabled 0.04 rad past its upper limit the joint holds there; setpoints
    farther out are refused; setpoints back inside are taken and the arm comes in; and pushed
    farther out by a hand, it trips LIMIT — and once farther past its limit than any stop
    overshoots and still going, the device cuts its drives (a runaway)."""
    d = _past_the_limit(joint)
    assert not d.flags.latched, d.cause  # it holds where it was, past the limit
    start = d.measured()[0]
    farther = start.copy()
    farther[joint] += 0.02
    assert d.add_setpoints(_setpoints(d, [0.5], [farther])) is not None and d.buffered == 0  # refused
    inside = start.copy()
    inside[joint] = PARAMS.upper_limits[joint] - 0.3  # the elbow's PID alone needs an error that beats its friction
    plan = rest_to_rest([start, inside], 1.0, 200.0)
    assert d.add_setpoints(_setpoints(d, 0.05 + plan.t, plan.q)) is None and d.buffered == len(plan.t)
    for _ in range(16):
        for _ in range(100):
            d.tick()
        d.frame_received()  # the host is there
    assert not d.flags.latched, d.cause
    assert d.motors.q[joint] < PARAMS.upper_limits[joint] - 0.05  # inside again

    pushed = _past_the_limit(joint)
    # [N m] outward, more than the stiffened hold gives within its slack
    pushed.motors.external_torque[joint] = (15.0, 15.0, 3.0)[joint]
    causes = []
    for _ in range(100):
        for _ in range(10):
            pushed.tick()
        pushed.frame_received()
        if pushed.flags.latched and pushed.cause not in causes:
            causes.append(pushed.cause)
    assert pushed.flags & Flag.LIMIT and "reached its limit" in causes[0]
    assert pushed.flags & Flag.RUNAWAY and "runs away" in causes[-1]


def test_the_core_runs_its_loops_on_the_gains_a_host_sets():
    """GAINS (protocol 5): taken at an idle hold, named in HELLO, and the loops run a step of
    the reference on them, not on the built-in ones."""

    def step_response(gains) -> np.ndarray:
        d = FramedDevice(PARAMS, q0=(0.0, 0.6, -0.5))
        d.enable(Mode.STREAMING)
        for _ in range(50):
            d.tick()
        if gains is not None:
            assert d.set_gains(P.gains_id(gains.tolist()), gains.tolist()) is None
            assert d.hello().gains == P.gains_id(gains.tolist())
        q0, _ = d.measured()
        steps = [q0 + [0.0, 0.004 * k, 0.0] for k in range(6)]
        assert d.add_setpoints(_setpoints(d, 0.02 + 0.01 * np.arange(6), steps)) is None
        return np.array([d.tick() for _ in range(60)])

    built_in = step_response(None)
    tuned = step_response(PARAMS_GAINS * [[2.5, 1.0, 1.0]])
    assert np.abs(tuned[:, 1] - built_in[:, 1]).max() > 0.05  # the shoulder's Kp x2.5 shows


# ---------------------------------------------------------------------------- gains and hold models (issue 40, 2)


def _gains(kp_scale=1.0) -> np.ndarray:
    return PARAMS_GAINS * [[kp_scale, 1.0, 1.0]]


def test_a_gain_has_a_floor_as_well_as_a_ceiling():
    """GAINS with Kp = 1e-9 was taken everywhere (the shoulder then fell 0.45 rad): the core
    refuses Kp below GAINS_KP_MIN x its built-in one, and so does the host's check of a profile."""
    from manip.arm.profile import gains_problem
    from manip.constants import GAINS_KP_MIN

    d = FramedDevice(PARAMS, q0=(0.0, 0.6, -0.5))
    d.enable(Mode.STREAMING)
    tiny = PARAMS_GAINS.copy()
    tiny[:, 0] = 1e-9
    refusal = d.set_gains(P.gains_id(tiny.tolist()), tiny.tolist())
    assert refusal is not None and refusal.code == ErrorCode.BAD_REQUEST and "GAINS_KP_MIN" in refusal.text
    assert gains_problem(tiny, PARAMS) is not None
    floor = _gains(GAINS_KP_MIN * 1.001)  # just above: the bound itself rounds as float32 does
    assert d.set_gains(P.gains_id(floor.tolist()), floor.tolist()) is None
    assert gains_problem(floor, PARAMS) is None


def test_one_rounding_rule_for_the_bounds_on_the_device_and_the_host():
    """The firmware took a value within 3 float32 ulps past a bound that the Python device
    refused: now both judge the value as the wire carries it (float32) against bounds computed
    in float32. A Kp exactly at the floor is taken by both, the float32 below refused by both
    (the ceiling's gains no loop takes: see the stability test)."""
    from manip.arm.profile import gains_problem
    from manip.constants import GAINS_KP_MIN

    for j in range(N):
        at = np.float32(GAINS_KP_MIN) * np.float32(PARAMS_GAINS[j, 0])
        for kp, taken in ((float(at), True), (float(np.nextafter(at, np.float32(-np.inf))), False)):
            gains = PARAMS_GAINS.copy()
            gains[j, 0] = kp
            gains[j, 1] = 0.0  # Ki and Kd within their bounds whatever Kp is
            gains[j, 2] = 0.0
            d = FramedDevice(PARAMS)  # drives off: still
            device_took = d.set_gains(P.gains_id(gains.tolist()), gains.tolist()) is None
            host_took = gains_problem(gains, PARAMS) is None
            assert device_took == host_took == taken, (j, kp, device_took, host_took)


def test_a_change_of_gains_at_a_hold_with_a_large_error_is_refused_not_a_jump():
    """GAINS id 0 at an idle hold with a large pose error sent every joint to +24 V (the column
    moved 0.87 rad): new gains that would step a holding voltage by more than GAINS_STEP_V are
    refused until the hold has settled; then taken."""
    d = FramedDevice(PARAMS, q0=(0.3, 0.6, -0.5))
    weak = _gains(0.11)
    assert d.set_gains(P.gains_id(weak.tolist()), weak.tolist()) is None  # drives off: taken
    d.enable(Mode.STREAMING)
    d.motors.external_torque[:] = [4.0, 0.0, 0.0]  # a hand holds the column away from its hold
    for _ in range(500):
        d.frame_received()
        d.tick()
    refusal = d.set_gains(0)
    assert refusal is not None and "step" in refusal.text, refusal
    before = d.applied.copy()
    d.motors.external_torque[:] = 0.0  # the hand lets go: the hold comes back and settles
    for _ in range(4000):
        d.frame_received()
        d.tick()
    assert d.set_gains(0) is None
    after = d.tick()
    assert np.abs(after).max() < 24.0 and np.abs(before).max() < 24.0


def test_a_hold_model_is_judged_coefficient_by_coefficient():
    """A HOLD_MODEL with the elbow's weight flipped, or zeroed, was taken (the window was an
    absolute 1.05 N m around every coefficient): each coefficient is now judged by its own size;
    an arm 15 % heavier or 40 % lighter is still taken, by the core and by the host's check."""
    from manip.arm.profile import hold_model_problem

    built_in = GravityModel.from_params(PARAMS)

    def model(sin, cos) -> GravityModel:
        return GravityModel(built_in.n, built_in.joints, tuple(sin), tuple(cos))

    flipped = model([built_in.sin[0], -built_in.sin[1]], built_in.cos)
    zeroed = model([built_in.sin[0], 0.0], built_in.cos)
    heavier = model([1.15 * v for v in built_in.sin], [1.15 * v for v in built_in.cos])
    lighter = model([0.6 * v for v in built_in.sin], [0.6 * v for v in built_in.cos])
    for candidate, taken in ((flipped, False), (zeroed, False), (heavier, True), (lighter, True)):
        d = FramedDevice(PARAMS)
        refusal = d.set_hold_model(P.hold_model_id(candidate.sin, candidate.cos), candidate.sin, candidate.cos)
        assert (refusal is None) == taken, (candidate, refusal)
        assert (hold_model_problem(candidate, built_in) is None) == taken


def test_gains_are_bounded_by_what_the_loop_can_take_not_by_a_flat_factor():
    """Issue 40, 2: GAINS within the flat bounds (Kp 299x the built-in, Ki = Kp / 0.0101 s,
    Kd = Kp x 0.0499 s) made the idle hold chatter from -24 V to +24 V. The device (and the
    host, for a profile) takes gains only if each joint's loop, on the device's drive model at
    1 kHz, stays stable with every gain doubled and one encoder count moves a holding voltage
    by at most GAINS_COUNT_V; the built-in gains pass, and the two judge alike."""
    from manip.arm.profile import gains_problem
    from manip.control.stability import loop_matrix, shifted_characteristic, stable

    wild = PARAMS_GAINS.copy()
    wild[:, 0] *= 299
    wild[:, 1] = wild[:, 0] / 0.0101
    wild[:, 2] = wild[:, 0] * 0.0499
    d = FramedDevice(PARAMS, q0=(0.0, 0.6, -0.5))
    d.enable(Mode.STREAMING)
    refusal = d.set_gains(P.gains_id(wild.tolist()), wild.tolist())
    assert refusal is not None and refusal.code == ErrorCode.BAD_REQUEST and "stable" in refusal.text
    assert gains_problem(wild, PARAMS) is not None
    assert gains_problem(PARAMS_GAINS, PARAMS) is None
    assert d.set_gains(P.gains_id((PARAMS_GAINS * 1.2).tolist()), (PARAMS_GAINS * 1.2).tolist()) is None

    # the test is exact in single precision: it agrees with the eigenvalues of the loop's
    # matrix, its slow poles within 1e-3 of the circle, holding and tracking, with and without Ki
    from manip.control.stability import JointLoop

    rng = np.random.default_rng(7)
    for trial in range(600):
        joint = PARAMS.joints[trial % N]
        loop = JointLoop.of(PARAMS, trial % N)
        kp = joint.pid.kp * 10 ** rng.uniform(-1, 2.5)
        ki = 0.0 if trial % 5 == 0 else kp * 10 ** rng.uniform(-3, 2)
        kd = kp * 10 ** rng.uniform(-4, -1.3)
        hold = (8.0, True) if trial % 2 else (1.0, False)
        A = loop_matrix(loop, kp, ki, kd, *hold)
        radius = np.abs(np.linalg.eigvals(A)).max()
        if ki == 0.0 and not hold[1]:  # the integral's state, a root at 1, leaves the loop
            radius = np.sort(np.abs(np.linalg.eigvals(A)))[-2] if np.isclose(radius, 1.0) else radius
        assert stable(shifted_characteristic(loop, kp, ki, kd, *hold)) == (radius < 1.0), (
            kp,
            ki,
            kd,
            hold,
        )

    # the device and the host take the same gains, drawn within the flat bounds
    disagreements = []
    for _ in range(300):
        gains = PARAMS_GAINS.copy()
        gains[:, 0] *= 10 ** rng.uniform(-0.9, 2.4, N)
        gains[:, 1] = gains[:, 0] / 10 ** rng.uniform(np.log10(0.0101), 3, N)
        gains[:, 2] = gains[:, 0] * 10 ** rng.uniform(-4, np.log10(0.0499), N)
        device_took = FramedDevice(PARAMS).set_gains(P.gains_id(gains.tolist()), gains.tolist()) is None
        host_took = gains_problem(gains, PARAMS) is None
        if device_took != host_took:
            disagreements.append(gains)
    assert not disagreements, disagreements[:2]


@pytest.mark.parametrize("mismatch", [Mismatch(), Mismatch(mass=1.15, friction=0.7)], ids=["nominal", "heavy"])
def test_gains_the_device_takes_hold_the_arm_without_chatter(mismatch):
    """The largest Kp the rule takes on each joint (the built-in Ki and Kd scaled alike) holds
    the arm quietly, on a nominal arm and on a heavier, slicker one: no voltage saturates."""
    from manip.arm.profile import gains_problem

    scale = 1.0
    while gains_problem(PARAMS_GAINS * (scale * 1.1), PARAMS) is None and scale < 300:
        scale *= 1.1
    assert scale > 1.5  # room for a tuner
    gains = PARAMS_GAINS * scale
    d = FramedDevice(PARAMS, q0=(0.3, 0.6, -0.5), mismatch=mismatch)
    assert d.set_gains(P.gains_id(gains.tolist()), gains.tolist()) is None
    d.enable(Mode.STREAMING)
    volts = np.array([d.tick() for _ in range(3000)])
    assert np.abs(volts).max() < 0.5 * PARAMS.control.supply_voltage
    assert np.ptp(volts[-1000:], axis=0).max() < 1.0  # settled: no limit cycle


def _frame(d: FramedDevice, setpoints) -> P.Message:
    from manip.arm.protocol_arm import setpoint_of

    rows = [setpoint_of(sp.t, sp.q, sp.dq, sp.u_ff, d.scale) for sp in setpoints]
    return P.Message(MsgType.SETPOINTS, 900, P.pack_setpoints(rows))


def _a_full_frame(d: FramedDevice, last_q=None):
    q0 = np.array([0.0, 0.6, -0.5])
    rows = [q0 + 1e-4 * k for k in range(14)]
    if last_q is not None:
        rows[-1] = last_q
    return _frame(d, _setpoints(d, 0.05 + 0.005 * np.arange(14), rows))


def test_a_chip_checks_a_full_frame_over_ticks_with_the_same_answer():
    """Issue 36: the worst tick was one that checked a full SETPOINTS frame's 14 setpoints
    (29k instructions, over the 20 % budget at 1.5 cycles an instruction). A chip's link has
    the core check them SETPOINTS_CHECKED_PER_TICK (5) a tick: the reply comes two ticks
    later, the same as the core's in one go; a refused frame queues nothing, whichever part
    finds what is wrong."""
    q0 = np.array([0.0, 0.6, -0.5])
    beyond = q0.copy()
    beyond[1] = PARAMS.upper_limits[1] + 0.1
    for last_q, expect in ((None, MsgType.STATE), (beyond, MsgType.ERROR)):
        at_once, in_parts = FramedDevice(PARAMS, q0=q0), FramedDevice(PARAMS, q0=q0)
        for d in (at_once, in_parts):
            assert d.enable(Mode.STREAMING) is None
        one = at_once.core.handle(_a_full_frame(at_once, last_q))
        parted, parts = in_parts.core.handle_in_parts(_a_full_frame(in_parts, last_q), between=in_parts.tick)
        assert parts == 2 and one.type == parted.type == expect
        assert at_once.buffered == in_parts.buffered == (14 if expect == MsgType.STATE else 0)
        if expect == MsgType.ERROR:
            assert P.unpack_error(one.body) == P.unpack_error(parted.body)
            assert "beyond its position limit" in P.unpack_error(parted.body)[1]


def test_a_stop_while_a_chip_checks_a_frame_refuses_the_frame():
    """What comes between a frame's parts acts: an emergency stop (the link's watcher acts on
    it at once) latches, and the frame is then refused as setpoints after a stop are."""
    d = FramedDevice(PARAMS, q0=np.array([0.0, 0.6, -0.5]))
    assert d.enable(Mode.STREAMING) is None
    reply, parts = d.core.handle_in_parts(_a_full_frame(d), between=d.emergency_stop)
    assert parts == 2 and reply.type == MsgType.ERROR
    code, text = P.unpack_error(reply.body)
    assert code == ErrorCode.LATCHED and "a stop is latched" in text
    assert d.buffered == 0 and Flag(d.state().flags) & Flag.ESTOP
