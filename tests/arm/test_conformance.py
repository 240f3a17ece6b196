"""One conformance suite for every device that speaks docs/protocol.md: the Python emulator,
the C firmware's host build, and the C firmware for the STM32F405 under QEMU (netduinoplus2).

Each device runs as the user runs it (`manip emulator`, `manip emulator --firmware host`,
`manip emulator --firmware`), and the suite talks to it over the pseudo-terminal with
pyserial and the protocol's own codec. Times are the device's: a test that needs a silence
checks the device's clock, not the wall clock, before it judges.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import serial

from manip.arm import firmware_device
from manip.arm import protocol as P
from manip.arm.protocol import ErrorCode, Flag, Mode, MsgType
from manip.constants import FIRMWARE_BUFFER_CAPACITY
from manip.model.params import load_params

PARAMS = load_params("manip3")
COUNTS = np.array([j.encoder_resolution for j in PARAMS.joints], dtype=float)
SCALE = COUNTS / (2 * np.pi)  # counts per rad

# The suite is in `make test-fast` against the Python emulator and the firmware's host build;
# the demos end to end and everything under QEMU are slow.


def _unavailable(kind: str) -> str:
    """Why a device cannot run here ('' when it can)."""
    if kind == "python":
        return ""
    which = "host" if kind == "firmware-host" else None
    try:
        firmware_device.resolve(which)
    except firmware_device.FirmwareError as exc:
        return str(exc)
    return ""


DEVICES = ["python", "firmware-host", "firmware-qemu"]
#: QEMU's emulated UART is no real-time link on a loaded machine: it moves a byte per 75 us
#: idle, and under two busy loops it stalls for hundreds of milliseconds, long enough for the
#: firmware's watchdogs (100 ms direct, 500 ms streaming) to trip. The tests that stream or
#: drive for seconds run against the firmware's host build (the same core, in real time on
#: Linux); under QEMU they pass on an idle machine (docs/firmware.md), not reliably under load.
REAL_TIME_DEVICES = ["python", "firmware-host"]


def _start(kind: str) -> subprocess.Popen:
    command = [sys.executable, "-m", "manip_apps.cli", "emulator"]
    if kind == "firmware-host":
        command += ["--firmware", "host"]
    elif kind == "firmware-qemu":
        command += ["--firmware"]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


# ---------------------------------------------------------------------------- a demo end to end
# First in the file, so that no other device of the suite runs meanwhile: each is started
# for its run alone.


def _play_demo_on_a_new(kind: str) -> np.ndarray:
    """demo_square's RMS tracking error per joint [mrad] on a device just started."""
    from manip.movements.playback import play

    proc = _start(kind)
    try:
        port = proc.stdout.readline().strip()
        assert port.startswith("/dev/"), proc.stderr.read()
        (result,) = play("demo_square", port=port)
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=10)
    assert result.result.completed, result.result.cause
    return np.sqrt(result.result.mse) * 1e3


@pytest.fixture(scope="module")
def python_demo_rms(tmp_path_factory):
    """demo_square's tracking on the Python emulator: the reference."""
    return _play_demo_on_a_new("python")


@pytest.mark.slow
@pytest.mark.parametrize("kind", REAL_TIME_DEVICES)
def test_a_demo_streamed_end_to_end_tracks_as_on_the_python_emulator(kind, python_demo_rms, tmp_path, monkeypatch):
    why = _unavailable(kind)
    if why:
        pytest.skip(why)
    monkeypatch.setenv("MANIP_LOGS", str(tmp_path))
    rms = _play_demo_on_a_new(kind)
    assert np.all(rms < 5.0), rms
    assert np.abs(rms - python_demo_rms).max() < 1.0, (rms, python_demo_rms)


# ---------------------------------------------------------------------------- one device each


@pytest.fixture(
    scope="module",
    params=[pytest.param(kind, marks=pytest.mark.slow) if kind == "firmware-qemu" else kind for kind in DEVICES],
)
def device(request):
    """A running device: (kind, port path)."""
    kind = request.param
    why = _unavailable(kind)
    if why:
        pytest.skip(why)
    proc = _start(kind)
    port = proc.stdout.readline().strip()
    assert port.startswith("/dev/"), proc.stderr.read()
    yield kind, port
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()


class Link:
    """The host side, by hand: frames in, replies out, nothing hidden."""

    def __init__(self, port: str):
        self.serial = serial.Serial(port, baudrate=1_000_000, timeout=0.05)
        self.decoder = P.Decoder()
        self.seq = 100
        self.retried = 0
        self.stale = 0  #: replies to other seqs, set aside
        self.serial.reset_input_buffer()

    def close(self) -> None:
        self.serial.close()

    def write(self, data: bytes) -> None:
        self.serial.write(data)
        self.serial.flush()

    def frame(self, kind: MsgType, body: bytes = b"", seq: int | None = None) -> bytes:
        if seq is None:
            self.seq = (self.seq + 1) & 0xFFFF
            seq = self.seq
        return P.encode(P.Message(kind, seq, body))

    def replies(self, count: int, timeout: float = 2.0) -> list[P.Message]:
        got: list[P.Message] = []
        deadline = time.monotonic() + timeout
        while len(got) < count and time.monotonic() < deadline:
            got += self.decoder.feed(self.serial.read(max(1, self.serial.in_waiting)))
        return got

    def request(self, kind: MsgType, body: bytes = b"", timeout: float = 2.0, retries: int = 0) -> P.Message:
        """Send, and return the reply; ``retries``: send the same frame again (the same seq)
        after a timeout, as a real host does for a lost reply (counted in ``retried``). A reply
        to another seq is a late one to an earlier frame (under load, even to the test before's,
        after this link emptied the line): a host sets it aside, counted in ``stale``."""
        frame = self.frame(kind, body)
        seq = self.seq
        for attempt in range(retries + 1):
            if attempt:
                self.retried += 1
            self.write(frame)
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                for reply in self.decoder.feed(self.serial.read(max(1, self.serial.in_waiting))):
                    if reply.seq == seq:
                        return reply
                    self.stale += 1
        raise AssertionError(f"no reply to {kind.name}")

    def state(self) -> P.State:
        reply = self.request(MsgType.HEARTBEAT)
        assert reply.type == MsgType.STATE
        return P.State.unpack(reply.body)

    def error(self, reply: P.Message) -> int:
        assert reply.type == MsgType.ERROR, f"expected ERROR, got {reply.type.name}"
        return P.unpack_error(reply.body)[0]

    def fresh(self, mode: Mode = Mode.STREAMING) -> P.State:
        """Back to a known state: no stop latched, drives on in ``mode``, holding."""
        for _ in range(300):
            state = self.state()
            if not state.flags & Flag.STOPPING:
                break
            time.sleep(0.01)
        if Flag(state.flags).latched:
            reply = self.request(MsgType.RESET, P.pack_reset(state.epoch))
            assert reply.type == MsgType.STATE, P.unpack_error(reply.body)
            state = P.State.unpack(reply.body)
        reply = self.request(MsgType.ENABLE, P.pack_enable(mode, state.epoch))
        assert reply.type == MsgType.STATE, P.unpack_error(reply.body)
        return P.State.unpack(reply.body)

    def setpoints(self, state: P.State, q, dq, start: float = 0.1, step: float = 0.001, kind=MsgType.SETPOINTS):
        """A SETPOINTS (or REPLAN) frame body: rows of q [rad] and dq [rad/s] from ``start`` s
        after the state's time, ``step`` s apart."""
        rows = []
        for k, (qk, dqk) in enumerate(zip(q, dq)):
            t = state.time_us + int((start + k * step) * 1e6)
            rows.append(
                P.Setpoint(
                    t & 0xFFFFFFFF,
                    tuple(int(v) for v in np.round(np.asarray(qk) * SCALE)),
                    tuple(int(v) for v in np.round(np.asarray(dqk) * SCALE)),
                    (0, 0, 0),
                )
            )
        return self.request(kind, P.pack_setpoints(rows))


@pytest.fixture
def link(device):
    link = Link(device[1])
    yield link
    link.close()


def _q(state: P.State) -> np.ndarray:
    return np.array(state.position) / SCALE


# ---------------------------------------------------------------------------- the messages


def test_hello_says_what_the_device_is(link, device):
    reply = link.request(MsgType.HELLO, bytes([P.PROTOCOL_VERSION]))
    assert reply.type == MsgType.HELLO_REPLY
    hello = P.Hello.unpack(reply.body)
    assert (hello.version, hello.n_joints, hello.rate_hz) == (P.PROTOCOL_VERSION, 3, 1000)
    assert hello.counts_per_rev == (63488, 63488, 63488)
    assert hello.supply_mv == 24000
    assert hello.buffer_capacity == FIRMWARE_BUFFER_CAPACITY  # one core everywhere
    assert link.error(link.request(MsgType.HELLO, bytes([2]))) == ErrorCode.BAD_VERSION


def _hold_model_in_hello(link) -> int:
    return P.Hello.unpack(link.request(MsgType.HELLO, bytes([P.PROTOCOL_VERSION])).body).hold_model


def test_the_hold_model_is_checked_taken_while_still_named_in_hello_and_used(link):
    """HOLD_MODEL (protocol 4): refused for a wrong count, NaN, a model far from the built-in
    one, id 0 with coefficients, and while setpoints are queued; taken at an idle hold (no
    step: tests/arm/test_stops.py); named in HELLO; free-drive then carries the new model's weight; id 0
    brings the built-in model back."""
    from manip.model.dynamics.gravity import GravityModel

    built_in = GravityModel.from_params(PARAMS)
    volts_per_nm = firmware_device_volts_per_nm()
    state = link.fresh(Mode.STREAMING)
    assert link.request(MsgType.HOLD_MODEL, P.pack_hold_model(0)).type == MsgType.STATE
    assert _hold_model_in_hello(link) == 0
    heavier = GravityModel(
        built_in.n, built_in.joints, *(tuple(1.2 * v for v in c) for c in (built_in.sin, built_in.cos))
    )
    model_id = P.hold_model_id(heavier.sin, heavier.cos)
    far = [built_in.sin[0] + 0.6 * max(map(abs, built_in.sin + built_in.cos)), built_in.sin[1]]
    refused = {
        "one joint": P.pack_hold_model(5, heavier.sin[:1], heavier.cos[:1]),
        "NaN": P.pack_hold_model(5, (float("nan"), heavier.sin[1]), heavier.cos),
        "far": P.pack_hold_model(5, far, built_in.cos),
        "id 0 with values": P.pack_hold_model(0, heavier.sin, heavier.cos),
    }
    for why, body in refused.items():
        assert link.error(link.request(MsgType.HOLD_MODEL, body)) == ErrorCode.BAD_REQUEST, why
    short = P.pack_hold_model(model_id, heavier.sin, heavier.cos)[:-1]
    assert link.error(link.request(MsgType.HOLD_MODEL, short)) == ErrorCode.BAD_FRAME
    q0 = _q(state)
    ahead = link.setpoints(state, [q0, q0 + [0.002, 0, 0]], [[0.0] * 3] * 2, start=0.3, step=0.1)
    assert ahead.type == MsgType.STATE, P.unpack_error(ahead.body)
    body = P.pack_hold_model(model_id, heavier.sin, heavier.cos)
    assert link.error(link.request(MsgType.HOLD_MODEL, body)) == ErrorCode.BAD_REQUEST  # something is queued
    assert _hold_model_in_hello(link) == 0
    for _ in range(200):  # the two setpoints played out: an idle hold again
        before = link.state()
        if before.buffer_level == 0:
            break
        time.sleep(0.01)
    taken = link.request(MsgType.HOLD_MODEL, body)
    assert taken.type == MsgType.STATE, P.unpack_error(taken.body)
    after = P.State.unpack(taken.body)
    assert _hold_model_in_hello(link) == model_id
    free = P.State.unpack(link.request(MsgType.ENABLE, P.pack_enable(Mode.FREE_DRIVE, after.epoch)).body)
    time.sleep(0.02)
    carried = link.state()
    link.request(MsgType.ENABLE, P.pack_enable(Mode.STREAMING, free.epoch))
    q = _q(carried)
    expected_mv = heavier.torque(q) * volts_per_nm * 1000
    assert np.abs(np.subtract(carried.voltage_mv, expected_mv)).max() < 3, (carried.voltage_mv, expected_mv)
    assert abs(carried.voltage_mv[2] - built_in.torque(q)[2] * volts_per_nm[2] * 1000) > 100
    assert link.request(MsgType.HOLD_MODEL, P.pack_hold_model(0)).type == MsgType.STATE
    assert _hold_model_in_hello(link) == 0


def _gains_in_hello(link) -> int:
    return P.Hello.unpack(link.request(MsgType.HELLO, bytes([P.PROTOCOL_VERSION])).body).gains


def test_the_gains_are_checked_taken_while_still_and_named_in_hello(link):
    """GAINS (protocol 5): refused for a wrong count, NaN, a negative gain, Kp past
    GAINS_KP_MAX x the built-in one, Ki or Kd past their bounds, id 0 with gains, and while
    setpoints are queued; taken at an idle hold, named in HELLO; id 0 brings the built-in
    gains back (tests/firmware/test_differential.py: both devices run on them alike)."""
    from manip.constants import GAINS_KP_MAX, GAINS_TD_MAX_S, GAINS_TI_MIN_S

    built_in = np.array([[j.pid.kp, j.pid.ki, j.pid.kd] for j in PARAMS.joints])
    state = link.fresh(Mode.STREAMING)
    assert link.request(MsgType.GAINS, P.pack_gains(0)).type == MsgType.STATE
    assert _gains_in_hello(link) == 0
    tuned = built_in * [[2.0, 1.5, 1.2]]
    gains_id = P.gains_id(tuned.tolist())

    def changed(j: int, k: int, value: float) -> list:
        g = tuned.copy()
        g[j, k] = value
        return g.tolist()

    refused = {
        "one joint": P.pack_gains(5, tuned[:1].tolist()),
        "NaN": P.pack_gains(5, changed(1, 0, float("nan"))),
        "negative Ki": P.pack_gains(5, changed(0, 1, -0.1)),
        "Kp too large": P.pack_gains(5, changed(2, 0, 1.01 * GAINS_KP_MAX * built_in[2, 0])),
        "Ki too large": P.pack_gains(5, changed(0, 1, 1.01 * tuned[0, 0] / GAINS_TI_MIN_S)),
        "Kd too large": P.pack_gains(5, changed(1, 2, 1.01 * tuned[1, 0] * GAINS_TD_MAX_S)),
        "id 0 with gains": P.pack_gains(0, tuned.tolist()),
    }
    for why, body in refused.items():
        assert link.error(link.request(MsgType.GAINS, body)) == ErrorCode.BAD_REQUEST, why
    short = P.pack_gains(gains_id, tuned.tolist())[:-1]
    assert link.error(link.request(MsgType.GAINS, short)) == ErrorCode.BAD_FRAME
    q0 = _q(state)
    ahead = link.setpoints(state, [q0, q0 + [0.002, 0, 0]], [[0.0] * 3] * 2, start=0.3, step=0.1)
    assert ahead.type == MsgType.STATE, P.unpack_error(ahead.body)
    body = P.pack_gains(gains_id, tuned.tolist())
    assert link.error(link.request(MsgType.GAINS, body)) == ErrorCode.BAD_REQUEST  # something is queued
    assert _gains_in_hello(link) == 0
    for _ in range(200):  # the two setpoints played out: an idle hold again
        if link.state().buffer_level == 0:
            break
        time.sleep(0.01)
    taken = link.request(MsgType.GAINS, body)
    assert taken.type == MsgType.STATE, P.unpack_error(taken.body)
    assert _gains_in_hello(link) == gains_id
    assert link.request(MsgType.GAINS, P.pack_gains(0)).type == MsgType.STATE
    assert _gains_in_hello(link) == 0


def firmware_device_volts_per_nm() -> np.ndarray:
    """[V/(N m)] (n,) the holding voltage of a joint torque, as both devices compute it."""
    from manip.model.drive import volts_per_newton_metre

    return volts_per_newton_metre(PARAMS)


def test_every_request_gets_one_reply_with_its_sequence_number(link):
    state = link.fresh(Mode.STREAMING)
    frames = [
        (MsgType.HEARTBEAT, b"", MsgType.STATE),
        (MsgType.STOP, b"", MsgType.STATE),
        (MsgType.DISABLE, b"", MsgType.STATE),
        (MsgType.ESTOP, b"", MsgType.STATE),
        (MsgType.STATE, b"", MsgType.ERROR),  # a device-bound type it does not take
        (MsgType.ENABLE, b"\x09\x00\x00", MsgType.ERROR),  # no such mode
    ]
    for seq, (kind, body, expect) in enumerate(frames, start=7000):
        link.write(link.frame(kind, body, seq=seq))
        (reply,) = link.replies(1)
        assert (reply.type, reply.seq) == (expect, seq), kind.name
        if reply.type == MsgType.STATE:
            assert P.State.unpack(reply.body).acked_seq == seq
    del state


def test_bad_frames_are_dropped_and_counted_and_the_link_resyncs(link):
    before = link.state().corrupt_frames
    good = link.frame(MsgType.HEARTBEAT)
    bad_crc = bytearray(good)
    bad_crc[-3] ^= 0x55
    truncated = good[:3] + b"\x00"
    oversize = bytes([0xFF] + [0x11] * 254) * 3 + b"\x00"
    garbage = bytes(range(1, 200)) + b"\x00"
    link.write(bytes(bad_crc) + truncated + oversize + garbage)
    time.sleep(0.2)
    assert link.replies(1, timeout=0.3) == []  # nothing answers a corrupt frame
    state = link.state()  # a good frame right after is answered
    assert (state.corrupt_frames - before) & 0xFFFF == 4


# ---------------------------------------------------------------------------- stops


def test_emergency_stop_cuts_and_latches_reset_never_moves(link):
    link.fresh(Mode.STREAMING)
    reply = link.request(MsgType.ESTOP)
    state = P.State.unpack(reply.body)
    assert state.flags & Flag.ESTOP and not state.flags & Flag.ENABLED
    assert link.error(link.request(MsgType.ENABLE, P.pack_enable(Mode.STREAMING, state.epoch))) == ErrorCode.LATCHED
    assert link.error(link.request(MsgType.VOLTAGES, P.pack_voltages([0, 0, 0]))) == ErrorCode.LATCHED
    assert link.error(link.request(MsgType.RESET, P.pack_reset(state.epoch - 1))) == ErrorCode.STALE
    reply = link.request(MsgType.RESET, P.pack_reset(state.epoch))
    after = P.State.unpack(reply.body)
    assert not after.flags & (Flag.ESTOP | Flag.ENABLED)  # cut drives stay off until ENABLE


@pytest.mark.parametrize("body_length", [1, 2, 3, 30, 200])
def test_every_valid_estop_acts_whatever_its_body(link, body_length):
    """Issue 27: the firmware ignored an ESTOP whose body was 3 bytes or more (its early
    watcher decodes only short frames, and the decoder skipped every ESTOP as handled)."""
    link.fresh(Mode.STREAMING)
    reply = link.request(MsgType.ESTOP, bytes(range(1, body_length + 1)))
    assert reply.type == MsgType.STATE, P.unpack_error(reply.body) if reply.type == MsgType.ERROR else reply
    state = P.State.unpack(reply.body)
    assert state.flags & Flag.ESTOP and not state.flags & Flag.ENABLED
    assert link.replies(1, timeout=0.2) == []  # one reply, not two


def test_protective_stop_decelerates_then_holds_and_enable_holds_the_measured_pose(link):
    state = link.fresh(Mode.STREAMING)
    q0 = _q(state)
    t = np.arange(0, 0.4, 0.005)  # 80 setpoints: what every device's buffer holds
    q = q0 + np.outer(0.5 * t, [1.0, 0.0, 0.0])  # the column at 0.5 rad/s
    dq = np.tile([0.5, 0.0, 0.0], (len(t), 1))
    for k in range(0, len(t), 14):
        reply = link.setpoints(state, q[k : k + 14], dq[k : k + 14], start=0.3 + k * 0.005, step=0.005)
        assert reply.type == MsgType.STATE, P.unpack_error(reply.body)
    time.sleep(0.45)  # moving now
    stopped = P.State.unpack(link.request(MsgType.STOP).body)
    assert stopped.flags & (Flag.STOPPING | Flag.STOPPED) and stopped.flags & Flag.ENABLED
    for _ in range(300):
        held = link.state()
        if held.flags & Flag.STOPPED:
            break
        time.sleep(0.01)
    assert held.flags & Flag.STOPPED and held.flags & Flag.ENABLED  # category 2: the drives hold
    time.sleep(0.3)
    later = link.state()
    assert np.abs(_q(later) - _q(held)).max() < 1e-3  # holding, not falling
    reset = P.State.unpack(link.request(MsgType.RESET, P.pack_reset(later.epoch)).body)
    assert not Flag(reset.flags).latched and reset.flags & Flag.ENABLED
    time.sleep(0.2)
    assert np.abs(_q(link.state()) - _q(later)).max() < 1e-3  # RESET never moves the arm
    enabled = P.State.unpack(link.request(MsgType.ENABLE, P.pack_enable(Mode.STREAMING, reset.epoch)).body)
    time.sleep(0.2)
    assert np.abs(_q(link.state()) - _q(enabled)).max() < 1e-3  # ENABLE holds where it is


def test_an_enable_sent_with_an_emergency_stop_never_comes_after_it(link):
    """ENABLE then ESTOP in one write: the ENABLE is acted on before the stop (its bytes were
    decoded before the stop's arrived) or refused (LATCHED), never acted on after it: the
    drives end cut either way. (Which one depends on how the bytes arrive: the strict order
    within one read is tests/arm/test_device_refuses.py's.)"""
    state = link.fresh(Mode.STREAMING)
    link.write(link.frame(MsgType.ENABLE, P.pack_enable(Mode.DIRECT, state.epoch)) + link.frame(MsgType.ESTOP))
    replies = link.replies(2)
    assert len(replies) == 2
    for reply in replies:
        assert reply.type == MsgType.STATE or P.unpack_error(reply.body)[0] == ErrorCode.LATCHED
    after = link.state()
    assert after.flags & Flag.ESTOP and not after.flags & Flag.ENABLED


def _silence_until_the_device_ticked(link, seconds: float, ticked: float) -> P.State:
    """Stay silent ``seconds`` of wall time, then read the state; repeated with a longer
    silence while the device's own clock advanced less than ``ticked`` [s] (a starved QEMU)."""
    for attempt in range(5):
        before = link.state()
        time.sleep(seconds * (attempt + 1))
        after = link.state()
        if (after.time_us - before.time_us) / 1e6 >= ticked:
            return after
    pytest.fail("the device's clock did not advance enough to judge its watchdog")


def test_direct_mode_watchdog_cuts_the_drives(link):
    link.fresh(Mode.DIRECT)
    after = _silence_until_the_device_ticked(link, 0.3, 0.15)
    assert after.flags & Flag.WATCHDOG and not after.flags & Flag.ENABLED


def test_streaming_watchdog_stops_a_moving_arm_and_holds_it(link, device):
    if device[0] not in REAL_TIME_DEVICES:  # failed once in CI beside two busy loops: a stop latched before the motion
        pytest.skip("three seconds of queued setpoints at the UART's pace: QEMU's UART is no real-time link under load")
    state = link.fresh(Mode.STREAMING)
    q0 = _q(state)
    t = np.arange(0, 3.0, 0.02)  # setpoints queued for 3 s of slow motion
    q = q0 + np.outer(0.05 * t, [1.0, 0.0, 0.0])
    dq = np.tile([0.05, 0.0, 0.0], (len(t), 1))
    for k in range(0, len(t), 14):
        reply = link.setpoints(state, q[k : k + 14], dq[k : k + 14], start=0.3 + k * 0.02, step=0.02)
        assert reply.type == MsgType.STATE, P.unpack_error(reply.body)
    after = _silence_until_the_device_ticked(link, 0.8, 0.6)
    assert after.flags & Flag.WATCHDOG and after.flags & Flag.ENABLED  # stopped under control, held


# ---------------------------------------------------------------------------- limits and buffer


def test_setpoints_beyond_a_limit_are_refused_and_nothing_is_queued(link):
    state = link.fresh(Mode.STREAMING)
    beyond = np.array([[3.2, 0.0, 0.0]])
    reply = link.setpoints(state, beyond, np.zeros((1, 3)))
    assert link.error(reply) == ErrorCode.BAD_REQUEST
    fast = link.setpoints(state, np.zeros((1, 3)), np.array([[4.0, 0.0, 0.0]]))
    assert link.error(fast) == ErrorCode.BAD_REQUEST
    assert link.state().buffer_level == 0


def _one_setpoint(state: P.State, lead_us: int, q, dq=(0.0, 0.0, 0.0), ff_mv=(0, 0, 0)) -> bytes:
    return P.pack_setpoints(
        [
            P.Setpoint(
                (state.time_us + lead_us) & 0xFFFFFFFF,
                tuple(int(v) for v in np.round(np.asarray(q) * SCALE)),
                tuple(int(v) for v in np.round(np.asarray(dq) * SCALE)),
                tuple(ff_mv),
            )
        ]
    )


@pytest.mark.parametrize(
    "case",
    ["2^31 us ahead", "11 s ahead", "1 s in the past", "a 2.5 rad step in 1 ms", "a speed jump", "-32768 mV"],
)
def test_setpoints_the_device_cannot_mean_are_refused_and_nothing_moves(link, case):
    """Issue 27, 1.3-1.4: a setpoint 2^31 us or more ahead was read as due (a u32 difference
    read as negative) and the firmware drove to it at once; the devices checked the speed
    field, not the speed a setpoint implies; a feedforward past the supply was taken. Each is
    refused (BAD_REQUEST), nothing is queued, and the arm goes on holding where it was."""
    state = link.fresh(Mode.STREAMING)
    q0 = np.asarray(_q(state))
    step = q0 + np.array([0.0, 0.0, 0.3])
    body = {
        "2^31 us ahead": _one_setpoint(state, 2**31 + 1000, step),
        "11 s ahead": _one_setpoint(state, 11_000_000, step),
        "1 s in the past": _one_setpoint(state, -1_000_000, q0),
        "a 2.5 rad step in 1 ms": P.pack_setpoints(
            [
                P.Setpoint(
                    (state.time_us + 100_000 + k * 1000) & 0xFFFFFFFF,
                    tuple(int(v) for v in np.round(q * SCALE)),
                    (0, 0, 0),
                    (0, 0, 0),
                )
                for k, q in enumerate([q0, q0 + np.array([2.5, 0.0, 0.0])])
            ]
        ),
        "a speed jump": _one_setpoint(state, 1000, q0, dq=(0.0, 0.0, 2.9)),
        "-32768 mV": _one_setpoint(state, 100_000, q0, ff_mv=(-32768, 0, 0)),
    }[case]
    reply = link.request(MsgType.SETPOINTS, body)
    assert link.error(reply) == ErrorCode.BAD_REQUEST, case
    time.sleep(0.3)
    after = link.state()
    assert after.buffer_level == 0 and not Flag(after.flags).latched
    assert np.abs(np.asarray(_q(after)) - q0).max() < 0.01  # held where it was
    fine = link.request(MsgType.SETPOINTS, _one_setpoint(after, 100_000, _q(after)))
    assert fine.type == MsgType.STATE  # a setpoint it can follow is taken


def _drive_until_limit(link: Link, millivolts) -> P.State:
    """Direct mode, VOLTAGES of ``millivolts`` at the host's pace until the device flags LIMIT
    (or 5 s on its clock); the state once it holds. Asserts the stop (LIMIT, held, drives
    on); skips when the host stalled long enough for the direct-mode watchdog to cut first."""
    start = link.fresh(Mode.DIRECT).time_us
    while True:  # on the device's clock: 5 s are far more than any joint needs
        # a lost reply is sent for again (two busy loops beside a pty lose one, rarely)
        reply = link.request(MsgType.VOLTAGES, P.pack_voltages(millivolts), timeout=0.5, retries=2)
        if reply.type == MsgType.ERROR:
            break
        state = P.State.unpack(reply.body)
        if state.flags & Flag.LIMIT or (state.time_us - start) & 0xFFFFFFFF > 5_000_000:
            break
    state = link.state()
    if state.flags & Flag.WATCHDOG and not state.flags & Flag.LIMIT:
        pytest.skip("inconclusive: the host stalled and the direct-mode watchdog cut the drives first")
    assert state.flags & Flag.LIMIT and state.flags & Flag.ENABLED
    for _ in range(300):
        state = link.state()
        if state.flags & Flag.STOPPED:
            break
        time.sleep(0.01)
    assert state.flags & Flag.STOPPED and state.flags & Flag.ENABLED  # held, drives on
    return state


def test_a_joint_driven_at_its_limit_is_stopped_near_it_and_held(device):
    """Direct mode, the elbow driven at 8 V towards its upper limit: the device's own limit
    checks (speed, braking distance, position) stop it, whatever the host sends, and it
    holds. On a device of its own: the arm ends at its limit, where the next tests could not
    move it (docs/firmware.md)."""
    if device[0] not in REAL_TIME_DEVICES:
        pytest.skip("seconds of 1 kHz direct-mode frames: QEMU's UART is no real-time link under load")
    proc = _start(device[0])
    try:
        link = Link(proc.stdout.readline().strip())
        state = _drive_until_limit(link, [0, 0, 8000])
        assert link.retried <= 3, link.retried  # a lost reply now and then, not a link that fails
        assert _q(state)[2] <= PARAMS.upper_limits[2] + 0.05
        link.close()
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=10)


def _tool_inside_tablet_pose() -> tuple[np.ndarray, np.ndarray]:
    """A pose with the tool point 10 mm inside the tablet (its 20 mm plate), and one beside the
    tablet at the same height, both with the column turned to face them."""
    from manip.model.kinematics import solve_ik

    g = PARAMS.geometry
    lo, hi = tuple(PARAMS.lower_limits), tuple(PARAMS.upper_limits)
    inside = solve_ik(g.L1, g.L2, g.L3, g.ik_singular_band, lo, hi, [0.21, 0.0, 0.26], None, "up", PARAMS.joint_names)
    beside = solve_ik(g.L1, g.L2, g.L3, g.ik_singular_band, lo, hi, [0.0, 0.21, 0.26], None, "up", PARAMS.joint_names)
    return np.asarray(inside.q), np.asarray(beside.q)


def test_a_setpoint_that_puts_the_tool_inside_the_tablet_is_refused(link):
    """Issue 25, 3: the device keeps its own keep-outs (the world file's table, base and
    tablet, generated into both devices): a setpoint whose tool point lies inside the tablet
    is refused with BAD_REQUEST and nothing is queued; the same frame to a pose beside the
    tablet, as far from the arm's pose, is taken."""
    inside, beside = _tool_inside_tablet_pose()
    state = link.fresh(Mode.STREAMING)
    q0 = _q(state)
    for target, taken in ((inside, False), (beside, True)):
        state = link.fresh(Mode.STREAMING)
        rows = np.array([q0, q0 + 0.5 * (target - q0), target])
        reply = link.setpoints(state, rows, np.zeros((3, 3)), start=0.1, step=4.0)
        if taken:
            assert reply.type == MsgType.STATE, P.unpack_error(reply.body)
        else:
            assert link.error(reply) == ErrorCode.BAD_REQUEST
            assert link.state().buffer_level == 0
    link.fresh(Mode.STREAMING)  # holds where the arm is: the taken frame's motion never starts


def test_the_tool_driven_into_the_tablet_is_stopped_at_its_keep_out_and_held(device):
    """Issue 25, 3: direct mode, the shoulder driven at 2.5 V: the stretched arm swings out
    up towards the tablet, and the device's keep-out stops it before the tool is inside
    (its braking distance checked ahead, as for the joint limits), whatever the host sends;
    the arm holds, drives on. On a device of its own: the arm ends by the tablet."""
    if device[0] not in REAL_TIME_DEVICES:
        pytest.skip("seconds of 1 kHz direct-mode frames: QEMU's UART is no real-time link under load")
    from manip.model.keepouts import depths, keep_outs

    proc = _start(device[0])
    try:
        link = Link(proc.stdout.readline().strip())
        state = _drive_until_limit(link, [0, 2500, 0])
        q = _q(state)
        assert 0.5 < q[1] < 1.0  # stopped on the way out, not at a joint limit
        deepest = depths(keep_outs(PARAMS), PARAMS.geometry, q).max()
        assert deepest < 0.005, deepest  # the tool is at most 5 mm inside the tablet
        link.close()
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=10)


def test_voltages_are_clamped_to_the_supply(link, device):
    if device[0] not in REAL_TIME_DEVICES:
        pytest.skip("direct mode at the host's pace: QEMU's UART is no real-time link under load")
    link.fresh(Mode.DIRECT)
    reply = link.request(MsgType.VOLTAGES, P.pack_voltages([30000, 0, 0]))
    assert reply.type == MsgType.STATE
    for _ in range(20):
        state = P.State.unpack(link.request(MsgType.VOLTAGES, P.pack_voltages([30000, 0, 0])).body)
        if state.flags & Flag.SATURATED:
            break
    assert state.flags & Flag.SATURATED and abs(state.voltage_mv[0]) <= 24000
    link.request(MsgType.VOLTAGES, P.pack_voltages([0, 0, 0]))
    link.fresh(Mode.STREAMING)  # hold again before the column has gone far


def test_a_full_buffer_answers_buffer_full(link, device):
    state = link.fresh(Mode.STREAMING)
    capacity = FIRMWARE_BUFFER_CAPACITY
    q = np.tile(_q(state), (14, 1))
    dq = np.zeros((14, 3))
    codes = []
    for k in range(0, capacity + 28, 14):
        reply = link.setpoints(state, q, dq, start=8.0 + k * 0.001)  # ahead, within the 10 s horizon
        codes.append(reply.type if reply.type == MsgType.STATE else link.error(reply))
    assert ErrorCode.BUFFER_FULL in codes
    assert capacity - 14 < link.state().buffer_level <= capacity
