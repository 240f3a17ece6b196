"""Arms behind one interface: the simulated one and the serial-linked one, opened by
:func:`open_arm`, the one factory every command and app uses."""

from __future__ import annotations

from manip.arm.serial_arm import SerialArm
from manip.arm.simulated import SimArm
from manip.errors import InputError
from manip.sim.plant import Mismatch


def open_arm(
    params,
    port: str | None = None,
    realtime: bool = True,
    mismatch=None,
    q0=None,
    hold_model="device",
    stall_limit: float | None = None,
    held: bool = True,
    gains="device",
    measured_on: dict | None = None,
):
    """The serial arm on ``port``, else the simulated arm (in real time, or as fast as it can),
    starting held at ``q0`` [rad] (default zero) on a plant under ``mismatch``
    (:class:`manip.sim.Mismatch`; default none). A real arm is what it is: ``mismatch`` and
    ``q0`` with a ``port`` are refused. ``hold_model``: the gravity model its device is to
    hold with (:meth:`manip.arm.profile.ArmProfile.hold_model`), sent at connect; None: the
    device's built-in one; ``"device"``: the device's as it is. ``gains`` (n, 3): the PID
    gains its loops are to run with (an arm profile's), the same way. ``measured_on``: the
    device an arm profile was measured on; another one is refused at connect
    (:func:`manip.arm.profile.arm_settings` gives all three). ``stall_limit`` [s]: the
    simulated arm's (:class:`~manip.arm.simulated.SimArm`); ``held=False``: the simulated arm
    starts with its drives off, as a new arm powers up. Use it as a context manager (it
    connects and closes)."""
    if port:
        if mismatch is not None or q0 is not None or not held:
            raise InputError(
                f"the arm on {port} is what it is: a plant mismatch, a start pose or its drives off at the "
                "start shape the simulated arm"
            )
        return SerialArm(port, params, hold_model=hold_model, gains=gains, measured_on=measured_on)

    return SimArm(
        params,
        q0=q0,
        mismatch=mismatch or Mismatch(),
        realtime=realtime,
        hold_model=hold_model,
        stall_limit=stall_limit,
        held=held,
        gains=gains,
        measured_on=measured_on,
    )
