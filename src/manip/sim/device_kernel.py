"""The device and the simulated arm ticking together in one compiled loop.

A period of the simulated arm is three steps: the encoders read the plant (counts), the
device's C core decides the voltages (``fw_device_tick``), the plant integrates under them
(:mod:`manip.sim.plant_kernels`' RK4). From Python each costs a call, about 35 us a period
in all; here, one call runs any number of periods (about 3 us each): what ``SimArm`` does to
catch up with its clock, and what an idle emulator does every 50 ms
(:meth:`manip.sim.motors.SimulatedMotors.run_with_device`).

The core's tick is taken as a declared function type (:data:`DEVICE_TICK`, its address read
once from the ctypes function of the library in use), so the loop is compiled once for every
configuration's library and found again in numba's on-disk cache by every process.
"""

from __future__ import annotations

import ctypes

import numpy as np
from numba import float32, float64, int32, int64, njit, types, uint8, void
from numba.core.types.function_type import WrapperAddressProtocol

from manip.sim import plant_kernels as pk

_VEC = float64[::1]
#: ``fw_device_tick(device, counts, volts)`` of a core's library: int32 counts in, float32 volts out
DEVICE_TICK = types.FunctionType(void(types.voidptr, types.voidptr, types.voidptr))


class TickAddress(WrapperAddressProtocol):
    """The address of a library's ``fw_device_tick``, as the compiled loop takes it."""

    _numba_type_ = DEVICE_TICK

    def __init__(self, function: ctypes._NamedFuncPointer):
        self.function = function  # keeps the library's function alive
        self._address = int(ctypes.cast(function, ctypes.c_void_p).value or 0)

    def __wrapper_address__(self) -> int:
        return self._address

    def signature(self):
        return DEVICE_TICK.signature


@njit(
    void(
        DEVICE_TICK,
        uint8[::1],
        int32[::1],
        float32[::1],
        _VEC,
        _VEC,
        pk.TERMS,
        _VEC,
        _VEC,
        _VEC,
        _VEC,
        float64,
        int64,
        _VEC,
        float64[:, ::1],
        int64,
    ),
    cache=True,
    nogil=True,
)
def run_periods(
    tick, device, counts, volts, counts_per_rad, motor_signs, terms, q, dq, u, tau_ext, dt, substeps, theta, P, periods
):
    """``periods`` control periods of ``dt`` [s]: the encoders' counts of q (rounded, as
    :meth:`SimulatedMotors.counts`), the device's tick on them, its voltages (wired with
    ``motor_signs``) held on the plant over ``substeps`` RK4 steps. ``device`` is the core's
    memory, ``counts``/``volts`` its tick's arrays; q, dq advance in place, ``u`` is work space."""
    n = q.shape[0]
    vec, mat = pk.work_arrays(n)
    h = dt / substeps
    for _ in range(periods):
        for i in range(n):
            counts[i] = np.int32(np.round(q[i] * counts_per_rad[i]))
        tick(device.ctypes, counts.ctypes, volts.ctypes)
        for i in range(n):
            u[i] = np.float64(volts[i]) * motor_signs[i]
        for _ in range(substeps):
            pk._rk4_into(terms, q, dq, u, tau_ext, h, theta, P, vec, mat)
