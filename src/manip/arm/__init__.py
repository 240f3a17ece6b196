"""Arms behind one interface: the simulated one and the serial-linked one."""

from __future__ import annotations


def open_arm(params, port: str | None = None, realtime: bool = True):
    """The serial arm on ``port``, else the simulated arm (in real time, or as fast as it can)."""
    if port:
        from manip.arm.serial_arm import SerialArm

        return SerialArm(port, params)
    from manip.arm.simulated import SimArm

    return SimArm(params, realtime=realtime)
