"""Arms behind one interface: the simulated one and the serial-linked one, opened by
:func:`open_arm` at a place (:class:`Simulated`, :class:`Port`), the one factory every command
and app uses."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from manip.arm.serial_arm import SerialArm
from manip.arm.simulated import SimArm
from manip.errors import InputError
from manip.sim.plant import Mismatch


@dataclass(frozen=True)
class Simulated:
    """The simulated arm, in this process: the firmware's core (the host build's library) on
    the simulated plant. ``realtime``: paced by the wall clock (False: as fast as it computes,
    on its own clock); ``mismatch``: the plant against its file (:class:`manip.sim.Mismatch`;
    None: the file's own); ``q0`` (n,) [rad]: the start pose (None: zero); ``held``: its drives
    on and holding at the start (False: off, as a new arm powers up); ``stall_limit`` [s]: how
    long its clock may wait for a host (:class:`~manip.arm.simulated.SimArm`)."""

    realtime: bool = True
    mismatch: Mismatch | None = None
    q0: Sequence[float] | None = None
    held: bool = True
    stall_limit: float | None = None


@dataclass(frozen=True)
class Port:
    """An arm behind a serial port (``path``): a real one, the emulator's pseudo-terminal, the
    firmware under QEMU. It is what it is: nothing of its plant is chosen here."""

    path: str


Place = Simulated | Port


def place_of(port: str | None, **simulated) -> Place:
    """:class:`Port` when ``port`` names one, else :class:`Simulated` with ``simulated``'s
    options; those options with a port are refused (they shape the simulated arm alone)."""
    if not port:
        return Simulated(**simulated)
    shaped = {k: v for k, v in simulated.items() if v != getattr(Simulated(), k)}
    shaped.pop("realtime", None)  # a real arm's time is real: the flag only says what it already is
    if shaped:
        raise InputError(
            f"the arm on {port} is what it is: {', '.join(sorted(shaped))} shape the simulated arm "
            "(a plant mismatch, a start pose, its drives off at the start)"
        )
    return Port(port)


def open_arm(
    params,
    place: Place | str | None = None,
    *,
    hold_model="device",
    gains="device",
    measured_on: dict | None = None,
):
    """The arm of ``params`` at ``place``: a :class:`Port` (or its path), else the simulated
    arm (:class:`Simulated`, default: in real time, the file's plant, held at zero).

    What every place takes: ``hold_model``, the gravity model its device is to hold with
    (:meth:`manip.arm.profile.ArmProfile.hold_model`), sent at connect; None: the device's
    built-in one; ``"device"``: the device's as it is. ``gains`` (n, 3): the PID gains its
    loops are to run with (an arm profile's), the same way. ``measured_on``: the device an arm
    profile was measured on; another one is refused at connect
    (:func:`manip.arm.profile.arm_settings` gives all three). Use it as a context manager (it
    connects and closes)."""
    if isinstance(place, str):
        place = Port(place) if place else Simulated()
    if isinstance(place, Port):
        return SerialArm(place.path, params, hold_model=hold_model, gains=gains, measured_on=measured_on)
    place = place or Simulated()
    return SimArm(
        params,
        q0=place.q0,
        mismatch=place.mismatch or Mismatch(),
        realtime=place.realtime,
        hold_model=hold_model,
        stall_limit=place.stall_limit,
        held=place.held,
        gains=gains,
        measured_on=measured_on,
    )


__all__ = ["Place", "Port", "SerialArm", "SimArm", "Simulated", "open_arm", "place_of"]
