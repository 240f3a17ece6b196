"""The device trusts nothing (issue 13, the device's part): limits, counts, stale and blocked frames.

Each test drives the device as a host would — through :class:`SimulatedDevice` or the emulator's own
frame handling over a real pseudo-terminal — with input a broken or hostile host could send.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys

import numpy as np
import pytest

from manip.arm import protocol as P
from manip.arm.emulator import Emulator, open_pty
from manip.arm.protocol import ErrorCode, Flag, Mode
from manip.constants import VELOCITY_MARGIN

from .framed import FramedDevice as SimulatedDevice
from .framed import SetpointSI

#: [rad] how far past its position limit a joint may get when a host drives it there with
#: the full supply in direct mode (measured here, docs/protocol.md quotes it)
LIMIT_OVERSHOOT = 0.05


def setpoint(t, q, dq=(0.0, 0.0, 0.0)):
    return SetpointSI(t, np.array(q, dtype=float), np.array(dq, dtype=float), np.zeros(len(q)))


def streaming_device(robot) -> SimulatedDevice:
    d = SimulatedDevice(robot.params)
    d.enable(Mode.STREAMING)
    return d


def test_setpoints_beyond_a_position_or_velocity_limit_are_refused(robot):
    d = streaming_device(robot)
    refusal = d.add_setpoints([setpoint(0.1, [0.0, 0.0, 3.5])])  # the elbow's limit is 2.6
    assert refusal.code == ErrorCode.BAD_REQUEST and "elbow" in refusal.text and "position limit" in refusal.text
    refusal = d.add_setpoints([setpoint(0.1, [0.0, 0.0, 0.0], [0.0, 0.0, 4.0])])  # 3 rad/s at most
    assert refusal.code == ErrorCode.BAD_REQUEST and "elbow" in refusal.text and "rad/s" in refusal.text
    assert not d.buffered


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_full_supply_in_direct_mode_stops_before_the_limit_and_holds(robot, joint):
    d = SimulatedDevice(robot.params, q0=[0.0, 0.3, -0.3])
    d.enable(Mode.DIRECT)
    u = d.gravity_voltage(d.measured()[0])
    u[joint] = robot.params.control.supply_voltage
    top_speed = 0.0
    for _ in range(6000):
        d.frame_received()
        if not d.flags.latched:
            d.set_voltages(u)
        d.tick()
        top_speed = max(top_speed, abs(d.motors.dq[joint]))
        overshoot = d.motors.q[joint] - robot.params.upper_limits[joint]
        assert overshoot <= LIMIT_OVERSHOOT, f"{robot.joint_names[joint]} passed its limit by {overshoot:.3f} rad"
    assert d.flags & Flag.LIMIT and d.flags & Flag.STOPPED and d.enabled  # stopped, and held
    assert top_speed <= robot.params.velocity_limits[joint] * VELOCITY_MARGIN * 1.1
    assert abs(d.motors.dq[joint]) < 0.01


@pytest.mark.parametrize("n", [0, 1, 2])
def test_a_frame_for_another_joint_count_is_refused(robot, n):
    """One joint's setpoint used to move all three (numpy broadcast its value)."""
    emulator = Emulator(robot.params, fd=-1, device=streaming_device(robot))
    body = P.pack_setpoints([P.Setpoint(100_000, (5000,) * n, (0,) * n, (0,) * n)]) if n else bytes([1, 0, 0, 0, 0, 0])
    reply = emulator.handle(P.Message(P.MsgType.SETPOINTS, 9, body))
    assert reply.type == P.MsgType.ERROR and P.unpack_error(reply.body)[0] == ErrorCode.BAD_REQUEST
    assert "joint count" in P.unpack_error(reply.body)[1] and not emulator.device.buffered
    emulator.device.enable(Mode.DIRECT)
    reply = emulator.handle(P.Message(P.MsgType.VOLTAGES, 10, P.pack_voltages([1000] * n)))
    assert reply.type == P.MsgType.ERROR and P.unpack_error(reply.body)[0] == ErrorCode.BAD_REQUEST
    weight = emulator.device.gravity_voltage(emulator.device.measured()[0])  # what ENABLE direct applies
    assert np.allclose(emulator.device.tick(), weight, atol=1e-4)


def test_an_emergency_stop_is_never_lost_behind_replies_the_host_does_not_read(robot):
    master, slave_path = open_pty()
    host = os.open(slave_path, os.O_RDWR | os.O_NOCTTY)
    try:
        device = SimulatedDevice(robot.params)
        device.enable(Mode.DIRECT)
        emulator = Emulator(robot.params, master, device)
        heartbeat = P.encode(P.Message(P.MsgType.HEARTBEAT, 1))
        for _ in range(20000):  # the host writes and never reads, until its replies back up
            os.write(host, heartbeat)
            emulator.service()
            if emulator.counters.dropped_replies:
                break
        assert emulator.counters.dropped_replies > 0
        os.write(host, heartbeat + P.encode(P.Message(P.MsgType.ESTOP, 2)))
        emulator.service()
        assert device.flags & Flag.ESTOP and not device.enabled
    finally:
        os.close(host)
        os.close(master)


@contextlib.contextmanager
def emulator_on_a_pty(robot, device=None):
    """(emulator, the host's end of its pseudo-terminal, non-blocking)."""
    master, slave_path = open_pty()
    host = os.open(slave_path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        yield Emulator(robot.params, master, device or SimulatedDevice(robot.params)), host
    finally:
        os.close(host)
        os.close(master)


def replies(host) -> list[P.Message]:
    data = b""
    with contextlib.suppress(BlockingIOError):
        while chunk := os.read(host, 65536):
            data += chunk
    return P.Decoder().feed(data)


def test_an_enable_sent_before_an_emergency_stop_is_not_acted_on_after_it(robot):
    with emulator_on_a_pty(robot) as (emulator, host):
        enable = P.Message(P.MsgType.ENABLE, 1, P.pack_enable(Mode.STREAMING, emulator.device.epoch))
        os.write(host, P.encode(enable) + P.encode(P.Message(P.MsgType.ESTOP, 2)))
        emulator.service()
        first, second = replies(host)
    assert first.seq == 2 and first.type == P.MsgType.STATE  # the stop, first
    assert second.seq == 1 and P.unpack_error(second.body)[0] == ErrorCode.LATCHED
    assert emulator.device.flags & Flag.ESTOP and not emulator.device.enabled


@pytest.mark.parametrize("body", [b"", b"\x01\x02\x03", bytes(range(1, 40))])
def test_an_emergency_stop_acts_before_every_frame_of_a_flood_ahead_of_it(robot, body):
    """Issue 27 §1.6: 3000 frames, then an ESTOP of any body, in the port at once: the stop
    acts before any of them is handled, and its reply is the first the host reads."""
    device = SimulatedDevice(robot.params)
    device.enable(Mode.STREAMING)
    with emulator_on_a_pty(robot, device) as (emulator, host):
        flood = b"".join(P.encode(P.Message(P.MsgType.HEARTBEAT, 1 + i)) for i in range(3000))
        emulator.take(flood + P.encode(P.Message(P.MsgType.ESTOP, 9999, body)))
        assert emulator.counters.frames == 1 and device.flags & Flag.ESTOP and not device.enabled
        assert len(emulator.pending) == 3000
        emulator.service()
        assert emulator.counters.frames == 3001 and not emulator.pending
        assert replies(host)[0].seq == 9999


def test_an_emergency_stop_that_arrives_while_a_flood_is_handled_waits_for_a_few_frames(robot):
    """The link looks at the port again every FRAMES_PER_LOOK frames it acts on: a stop written
    while the 100th frame of a flood is being handled acts before the 100 + FRAMES_PER_LOOK th."""
    from manip.arm.emulator import FRAMES_PER_LOOK

    with emulator_on_a_pty(robot) as (emulator, host):
        handle = emulator.handle
        at_stop = []

        def handle_and_stop_at_the_100th(message):
            if message.type == P.MsgType.ESTOP:
                at_stop.append(emulator.counters.frames)
            elif emulator.counters.frames == 100:
                os.write(host, P.encode(P.Message(P.MsgType.ESTOP, 9999)))
            return handle(message)

        emulator.handle = handle_and_stop_at_the_100th
        emulator.take(b"".join(P.encode(P.Message(P.MsgType.HEARTBEAT, 1 + i)) for i in range(1000)))
        emulator.service()
    assert at_stop and 100 < at_stop[0] <= 101 + FRAMES_PER_LOOK, at_stop
    assert emulator.counters.frames == 1001


def test_an_error_frame_from_the_host_is_answered_not_echoed(robot):
    """The device takes no ERROR frames: it says so (BAD_REQUEST), as the firmware does."""
    with emulator_on_a_pty(robot) as (emulator, host):
        os.write(host, P.encode(P.Message(P.MsgType.ERROR, 5, b"\x01x")))
        emulator.service()
        (reply,) = replies(host)
    assert reply.type == P.MsgType.ERROR and P.unpack_error(reply.body)[0] == P.ErrorCode.BAD_REQUEST


def test_setpoint_times_are_read_across_the_wrap_of_the_devices_microseconds(robot):
    """The wire's u32 time wraps after 71 min: a setpoint just after the wrap is in the
    device's near future, not 71 minutes in its past."""
    d = SimulatedDevice(robot.params)
    d.enable(Mode.STREAMING)
    d.core.set_ticks((2**32 - 500) // 1000)  # 0.5 ms before the wrap, in whole ticks
    now_us = int(round(d.time * 1e6))
    assert d.add_setpoints([setpoint(((now_us + 10_000) & 0xFFFFFFFF) * 1e-6, [0.0, 0.0, 0.0])]) is None
    assert d.buffered == 1
    for _ in range(20):
        d.frame_received()
        d.tick()
    assert d.buffered == 0 and not d.flags.latched  # reached in 10 ms, across the wrap


def _reply(emulator, kind, seq, body=b""):
    reply = emulator.handle(P.Message(kind, seq, body))
    if reply.type == P.MsgType.ERROR:
        return P.unpack_error(reply.body)
    return P.State.unpack(reply.body)


def test_a_replayed_reset_and_enable_after_a_new_emergency_stop_are_refused(robot):
    """RESET and ENABLE quote the device's epoch (stops and DISABLEs counted): frames recorded
    before the latest stop, replayed after it, are refused as STALE and the drives stay off."""
    emulator = Emulator(robot.params, fd=-1, device=SimulatedDevice(robot.params))
    epoch = _reply(emulator, P.MsgType.HEARTBEAT, 1).epoch
    _reply(emulator, P.MsgType.ESTOP, 2)
    epoch = _reply(emulator, P.MsgType.HEARTBEAT, 3).epoch
    recorded = [
        P.Message(P.MsgType.RESET, 4, P.pack_reset(epoch)),
        P.Message(P.MsgType.ENABLE, 5, P.pack_enable(Mode.STREAMING, epoch)),
    ]
    for message in recorded:  # the host's own recovery: accepted
        assert isinstance(_reply(emulator, message.type, message.seq, message.body), P.State)
    assert emulator.device.enabled
    _reply(emulator, P.MsgType.ESTOP, 6)  # a new emergency stop
    code, text = _reply(emulator, recorded[0].type, recorded[0].seq, recorded[0].body)  # the old RESET, byte for byte
    assert code == ErrorCode.STALE and "epoch" in text
    assert (
        _reply(emulator, recorded[1].type, recorded[1].seq, recorded[1].body)[0] == ErrorCode.LATCHED
    )  # still latched
    _reply(emulator, P.MsgType.RESET, 7, P.pack_reset(emulator.device.epoch))  # a fresh RESET: drives stay off
    assert _reply(emulator, recorded[1].type, recorded[1].seq, recorded[1].body)[0] == ErrorCode.STALE  # the old ENABLE
    assert not emulator.device.enabled


def test_a_replayed_enable_after_a_disable_is_refused(robot):
    emulator = Emulator(robot.params, fd=-1, device=SimulatedDevice(robot.params))
    epoch = _reply(emulator, P.MsgType.HEARTBEAT, 1).epoch
    enable = P.pack_enable(Mode.DIRECT, epoch)
    assert isinstance(_reply(emulator, P.MsgType.ENABLE, 2, enable), P.State)
    state = _reply(emulator, P.MsgType.DISABLE, 3)
    assert state.epoch == (epoch + 1) & 0xFFFF
    assert _reply(emulator, P.MsgType.ENABLE, 4, enable)[0] == ErrorCode.STALE and not emulator.device.enabled
    assert isinstance(_reply(emulator, P.MsgType.ENABLE, 5, P.pack_enable(Mode.DIRECT, state.epoch)), P.State)


@pytest.mark.parametrize("body", [b"", bytes([1]), bytes([1, 2, 3, 4])])
def test_an_enable_or_reset_without_its_epoch_is_refused(robot, body):
    emulator = Emulator(robot.params, fd=-1, device=SimulatedDevice(robot.params))
    for kind in (P.MsgType.ENABLE, P.MsgType.RESET):
        code, _ = _reply(emulator, kind, 1, body)
        assert code == ErrorCode.BAD_FRAME
    assert not emulator.device.enabled


def test_the_epoch_starts_anywhere_at_power_up(robot):
    """A frame recorded before a power cycle cannot match the new epoch but by 1 chance in 65536."""
    assert len({SimulatedDevice(robot.params).epoch for _ in range(8)}) > 1


def test_the_serial_arm_quotes_the_epoch_it_read(robot, emulator):
    from manip.arm.serial_arm import SerialArm

    port, _ = emulator
    with SerialArm(port, robot.params) as arm:
        arm.emergency_stop()
        state = arm.reset()
        assert not state.stopped
        assert arm.enable(Mode.STREAMING).enabled


def test_disable_during_a_protective_stop_cuts_the_voltage(robot):
    d = SimulatedDevice(robot.params, q0=[0.0, 1.0, -0.5])
    d.enable(Mode.STREAMING)
    d.protective_stop("host")
    d.tick()
    d.disable()
    d.tick()
    assert (d.applied == 0).all() and not d.enabled and d.flags & Flag.STOPPED  # off, still latched


def test_a_full_buffer_answers_buffer_full(robot):
    d = SimulatedDevice(robot.params, buffer_capacity=10)
    d.enable(Mode.STREAMING)
    assert d.add_setpoints([setpoint(0.1 + 0.001 * k, [0.0, 0.0, 0.0]) for k in range(10)]) is None
    assert d.add_setpoints([setpoint(0.2, [0.0, 0.0, 0.0])]).code == ErrorCode.BUFFER_FULL


@pytest.mark.parametrize("value", ["nan", "inf", "-1", "0", "1e9"])
def test_watchdog_options_are_range_checked(value):
    out = subprocess.run(
        [sys.executable, "-m", "manip_apps.cli", "emulator", "--watchdog-direct", value, "--duration", "0.1"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and "watchdog-direct" in out.stderr and "Traceback" not in out.stderr


def test_the_device_refuses_a_watchdog_it_cannot_honour(robot):
    for value in (float("nan"), float("inf"), 0.0, 100.0):
        with pytest.raises(ValueError, match="watchdog_direct"):
            SimulatedDevice(robot.params, watchdog_direct=value)


def test_a_refusal_reaches_the_host_with_its_code(robot, emulator):
    """Code branches on the device's error code, never on its words."""
    from manip.arm.base import ArmRefused
    from manip.arm.serial_arm import SerialArm
    from manip.arm.simulated import SimArm

    port, _ = emulator
    with SerialArm(port, robot.params) as arm:
        arm.emergency_stop()
        with pytest.raises(ArmRefused) as info:
            arm.enable(Mode.STREAMING)
        assert info.value.code is ErrorCode.LATCHED
        arm.reset()
    with SimArm(robot.params, buffer_capacity=10) as sim:
        times = sim.read_state().time + 0.1 + 0.001 * np.arange(11)
        with pytest.raises(ArmRefused) as info:
            sim.send_setpoints(times, np.zeros((11, 3)), np.zeros((11, 3)), np.zeros((11, 3)))
        assert info.value.code is ErrorCode.BUFFER_FULL


def test_a_flood_past_the_receive_limit_loses_frames_counted_but_never_an_emergency_stop(robot):
    from manip.arm.emulator import PENDING_LIMIT

    with emulator_on_a_pty(robot) as (emulator, host):
        heartbeat = P.encode(P.Message(P.MsgType.HEARTBEAT, 1))
        emulator.take(heartbeat * (PENDING_LIMIT + 10) + P.encode(P.Message(P.MsgType.ESTOP, 2)))
        assert len(emulator.pending) == PENDING_LIMIT and emulator.counters.corrupt == 10
        assert emulator.device.flags & Flag.ESTOP
