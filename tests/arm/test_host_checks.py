"""The host trusts no reply (issue 27, 2): a device that answers with a STATE of another joint
count, a short one, positions no arm can have, or an ENABLE that puts the arm elsewhere than
it just said, is named as the fault it is, and nothing moves on its word.

The lying device is a few lines on a real pseudo-terminal (a real device cannot be made to
lie); the arm whose ENABLE reply jumps is the simulated arm with its reply altered."""

from __future__ import annotations

import dataclasses
import os
import threading
import tty

import numpy as np
import pytest

from manip.arm import protocol as P
from manip.arm.base import ArmLinkError, ArmRefused
from manip.arm.protocol import Flag, Mode, MsgType
from manip.arm.serial_arm import SerialArm
from manip.arm.simulated import SimArm
from manip.motion.trajectory import rest_to_rest
from manip.run.runner import Runner, RunOptions

COUNTS = 63488


def _state_body(n: int = 3, position=(0, 0, 0), cut: int = 0) -> bytes:
    body = P.State(1000, int(Flag.ENABLED | Flag.STREAMING), 0, 0, 0, 7, tuple(position)[:n], (0,) * n, (0,) * n).pack()
    return body[: len(body) - cut] if cut else body


class LyingDevice:
    """Answers HELLO as manip3's device does, and every other request with ``state``."""

    def __init__(self, state: bytes):
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.port = os.ttyname(slave)
        self._slave = slave
        self.state = state
        self._stop = False
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        decoder = P.Decoder()
        hello = P.Hello(P.PROTOCOL_VERSION, 3, 1000, 2000, (COUNTS,) * 3, 24000).pack()
        while not self._stop:
            try:
                data = os.read(self.master, 4096)
            except OSError:
                return
            for message in decoder.feed(data):
                kind, body = (
                    (MsgType.HELLO_REPLY, hello) if message.type == MsgType.HELLO else (MsgType.STATE, self.state)
                )
                os.write(self.master, P.encode(P.Message(kind, message.seq, body)))

    def close(self) -> None:
        self._stop = True
        os.close(self._slave)
        os.close(self.master)


@pytest.mark.parametrize(
    "state, says",
    [
        (_state_body(n=2), "STATE has 2 joints, its HELLO said 3 (protocol error)"),
        (_state_body(cut=4), "a malformed STATE from the device (protocol error"),
        (_state_body(position=(2**31 - 1, 0, 0)), "reports the column at 2147483647 counts"),
    ],
    ids=["joint count", "short", "wild position"],
)
def test_a_reply_no_device_of_this_arm_could_send_is_a_named_protocol_error(robot, state, says):
    device = LyingDevice(state)
    try:
        arm = SerialArm(device.port, robot.params, timeout=0.2)
        with pytest.raises(ArmLinkError, match=says.replace("(", r"\(").replace(")", r"\)")):
            arm.connect()
        assert not arm.link.is_open  # released
    finally:
        device.close()


class JumpingEncoder(SimArm):
    """A simulated arm whose ENABLE reply puts the elbow ``jump`` rad from where it is (a
    device that lies, or a reading corrupted on its way)."""

    jump = 2.5

    def enable(self, mode: Mode = Mode.STREAMING):
        state = super().enable(mode)
        return dataclasses.replace(state, q=state.q + [0.0, 0.0, self.jump])


@pytest.mark.parametrize("mode", [Mode.STREAMING, Mode.DIRECT])
def test_a_pose_that_jumps_at_enable_is_refused_before_anything_is_sent(robot, mode):
    """The ENABLE reply put the elbow 2.5 rad from where the state just read had it (past its
    limit): the runner streamed the whole plan from the old pose and stopped only on the
    tracking error (on a real arm, a snap back at full voltage). Now nothing is sent, the
    arm is held, and the message names the joint and both readings."""
    with JumpingEncoder(robot.params, q0=[0.0, 0.3, -1.0]) as arm:
        start = arm.read_state().q
        plan = rest_to_rest([start, start + [0.2, 0.1, 0.1]], 1.0)
        with pytest.raises(ArmRefused, match=r"reported the elbow at \+1\.5000 rad on ENABLE, -1\.0000 rad"):
            Runner(arm, robot, RunOptions(mode=mode)).run(plan)
        state = arm.read_state()
        assert state.enabled and state.flags & (Flag.STOPPING | Flag.STOPPED)
        assert np.abs(arm.device.motors.dq).max() < 0.5  # no snap towards the plan


def test_a_small_settle_at_enable_still_runs(robot):
    """An arm that settles by a few counts between the state read and ENABLE runs as planned."""
    JumpingEncoder.jump = 0.002
    try:
        with JumpingEncoder(robot.params) as arm:
            start = arm.read_state().q
            result = Runner(arm, robot, RunOptions()).run(rest_to_rest([start, start + 0.1], 1.0))
        assert result.completed, result.cause
    finally:
        JumpingEncoder.jump = 2.5
