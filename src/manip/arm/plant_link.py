"""The host side of a plant behind the serial protocol: :class:`PlantLink` checks the device is
the plant of its file (HELLO: the measured joints, their counts, the rate), enables direct mode
and closes the loop, one VOLTAGES frame per sample; :func:`run_through` runs a controller of
:mod:`manip.control.plants` through it and returns the readings as a run.

The line is the arm's :class:`~manip.arm.link.SerialLink`: every request waits for its
reply, retried when none came; an ERROR reply raises :class:`~manip.errors.ArmRefused` with
the device's words, a silent or vanished port :class:`~manip.errors.ArmLinkError`. Leaving
(:meth:`close`, or an exception inside ``with``) stops the plant: an emergency stop, which
for a plant cuts the drive. A run the device stopped says why (``run["cause"]``).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from manip.arm import protocol as P
from manip.arm.base import ArmLinkError, ArmRefused, describe_stop
from manip.arm.link import SerialLink, checked_reply
from manip.arm.plant_config import FULL_SCALE, counts_per_si, counts_per_unit, measured_joints
from manip.constants import BAUD_RATE
from manip.model.plant import PlantModel


class PlantLink:
    """``plant`` (the file's model) behind ``port``; positions in the file's units.
    ``timeout`` [s]: the wait for a reply before it is asked again, ``retries`` times."""

    def __init__(
        self, plant: PlantModel, port: str, *, timeout: float = 0.5, retries: int = 3, baudrate: int = BAUD_RATE
    ):
        self.plant = plant
        self.port_name = port
        self.link = SerialLink(port, timeout, retries, baudrate)
        self.link.open()
        self._seq = 0
        self.joints = measured_joints(plant.params)
        self.per_unit = np.array([counts_per_si(j) for j in self.joints])
        self.actuated = next(i for i, j in enumerate(self.joints) if j.actuated)
        self.epoch = 0
        try:
            self._handshake()
        except BaseException:
            self.link.close()  # nothing half-open
            raise

    def __enter__(self) -> PlantLink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _handshake(self) -> None:
        hello = P.Hello.unpack(self._request(P.MsgType.HELLO, bytes([P.PROTOCOL_VERSION]), P.MsgType.HELLO_REPLY).body)
        expected = tuple(counts_per_unit(j) for j in self.joints)
        p = self.plant.params
        if (
            hello.n_joints != len(self.joints)
            or tuple(hello.counts_per_rev) != expected
            or hello.rate_hz != int(p.rate)
        ):
            raise ArmLinkError(
                f"{self.port_name} is not {p.name}: it measures {hello.n_joints} joints at {hello.counts_per_rev} counts, "
                f"{hello.rate_hz} Hz; {p.name} measures {len(expected)} ({', '.join(j.name for j in self.joints)}) at "
                f"{expected}, {p.rate:g} Hz"
            )
        if hello.supply_mv != FULL_SCALE:
            raise ArmLinkError(
                f"{self.port_name}: the input's full scale is {hello.supply_mv}, not a plant's {FULL_SCALE}"
            )
        self.state = P.State.unpack(self._request(P.MsgType.HEARTBEAT).body)
        self.epoch = self.state.epoch

    def _request(self, kind: P.MsgType, body: bytes = b"", expect: P.MsgType = P.MsgType.STATE) -> P.Message:
        self._seq = (self._seq + 1) & 0xFFFF
        reply = self.link.exchange(P.Message(kind, self._seq, body))
        return checked_reply(kind, reply, expect, self.port_name, "the plant")

    def _state(self, reply: P.Message) -> P.State:
        self.state = P.State.unpack(reply.body)
        self.epoch = self.state.epoch
        return self.state

    def enable(self) -> P.State:
        return self._state(self._request(P.MsgType.ENABLE, P.pack_enable(P.Mode.DIRECT, self.epoch)))

    def reset(self) -> P.State:
        return self._state(self._request(P.MsgType.RESET, P.pack_reset(self.epoch)))

    def emergency_stop(self) -> P.State:
        return self._state(self._request(P.MsgType.ESTOP))

    def protective_stop(self) -> P.State:
        return self._state(self._request(P.MsgType.STOP))

    def heartbeat(self) -> P.State:
        return self._state(self._request(P.MsgType.HEARTBEAT))

    def drive(self, u: float) -> P.State:
        """Send the input ``u`` [its unit], clipped to its limit; the reply's state."""
        limit = self.plant.params.input.limit
        if not math.isfinite(u):
            raise ValueError(f"the input is {u!r}")
        values = [0] * len(self.joints)
        values[self.actuated] = int(round(max(-1.0, min(1.0, u / limit)) * FULL_SCALE))
        return self._state(self._request(P.MsgType.VOLTAGES, P.pack_voltages(values)))

    def readings(self, state: P.State | None = None) -> dict[str, float]:
        """The measured joints' positions [rad or m] of ``state`` (default the last)."""
        s = self.state if state is None else state
        return {j.name: c / k for j, c, k in zip(self.joints, s.position, self.per_unit)}

    def close(self) -> None:
        """Leave the plant stopped: an emergency stop (its drive cut), then the port closed."""
        if not self.link.is_open:
            return
        try:
            self._request(P.MsgType.ESTOP)
        except (ArmLinkError, ArmRefused):
            pass
        self.release()

    def release(self) -> None:
        """Close the port and leave the device as it is (``manip reset``'s way out: a held
        stop holds on, a cut drive stays off)."""
        self.link.close()


def run_through(link: PlantLink, controller, duration: float, mode_of=None, pace: bool = False) -> dict[str, Any]:
    """Close ``controller`` (``controller(t, readings) -> u``) over ``link`` for ``duration`` [s]
    of device time; ``pace``: wait for the device's clock between samples (a real-time
    emulator), else send at once (a lockstep one advances a period per frame). Returns device
    times [s], readings (N, joints), inputs, flags and the controller's mode per sample, and
    ``cause``: why the device stopped the run ('' when it ran its duration), from the flags of
    the state that latched it; ``final_flags``: the flags of the last reply."""
    period = 1.0 / link.plant.params.rate
    rows_t: list[float] = []
    rows_y: list[list[float]] = []
    rows_u: list[float] = []
    rows_f: list[int] = []
    rows_m: list[int] = []
    state = link.enable()
    start_us, duration_us = state.time_us, round(duration * 1e6)
    t = 0.0
    # time in whole microseconds: a float sum of periods left one sample more or less
    while state.time_us - start_us < duration_us:
        reading = link.readings(state)
        limit = link.plant.params.input.limit
        u = max(-limit, min(limit, float(controller(t, reading))))  # what the link sends
        if rows_t and rows_t[-1] == t:  # the device's clock did not move (a lockstep one's first
            for rows in (rows_t, rows_y, rows_u, rows_f, rows_m):  # frame, at times): one sample
                rows.pop()  # a device period, the newer in its place
        rows_t.append(t)
        rows_y.append([reading[j.name] for j in link.joints])
        rows_u.append(u)
        rows_f.append(state.flags)
        rows_m.append(mode_of() if mode_of else 0)
        if pace:
            wait_until_us = state.time_us + round(period * 1e6)
            while True:
                state = link.drive(u)
                if state.time_us >= wait_until_us:
                    break
                time.sleep(period / 4)
        else:
            state = link.drive(u)
        t = (state.time_us - start_us) / 1e6
        if state.flags & P.LATCHED_FLAGS:
            break
    cause = describe_stop(P.Flag(state.flags), keep_outs=False) if state.flags & P.LATCHED_FLAGS else ""
    if cause:
        cause = f"the device stopped the run at t = {t:.3f} s ({_flag_names(state.flags)}): {cause}"
    return {
        "cause": cause,
        "final_flags": state.flags,
        "t": np.array(rows_t),
        "readings": np.array(rows_y),
        "u": np.array(rows_u),
        "flags": np.array(rows_f),
        "mode": np.array(rows_m),
    }


def _flag_names(flags: int) -> str:
    return "|".join(f.name or "" for f in P.Flag if f & flags)
