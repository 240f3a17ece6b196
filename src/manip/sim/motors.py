"""The simulated arm as a device's drives and encoders see it: voltages in, counts out.

The Python twin of ``firmware/sim/plant.c`` (the plant behind the firmware's sim builds):
the device never touches the plant, it reads :meth:`SimulatedMotors.counts` at the start
of a tick and hands back the voltages, which :meth:`SimulatedMotors.advance` holds over
the period. ``SimArm`` and the emulator wire the two together
(:class:`manip.arm.simulated.SimulatedDevice`), as ``motors_sim.c`` and the host build do.
"""

from __future__ import annotations

import numpy as np

from manip.errors import InputError
from manip.sim import device_kernel, plant_kernels
from manip.sim.plant import Plant


class SimulatedMotors:
    """The plant's physical state (q, dq) [rad, rad/s] (n,), advanced by the compiled RK4.

    ``substeps``: RK4 steps per :meth:`advance`. ``external_torque`` [N m] (n,): a hand on
    the arm, held until changed.
    """

    def __init__(self, plant: Plant, q0, substeps: int = 2):
        self.plant = plant
        self._terms = plant_kernels.TermsAddress(plant.terms)
        self.q = plant_kernels.as_array(np.array(q0, dtype=float))
        self.dq = np.zeros_like(self.q)
        self.substeps = substeps
        self.external_torque = np.zeros_like(self.q)
        n = len(self.q)
        if plant.mismatch.encoder_scale and len(plant.mismatch.encoder_scale) != n:
            raise InputError(f"encoder scales for {len(plant.mismatch.encoder_scale)} joints; the arm has {n}")
        # the wiring (Mismatch's faults): each drive's sign, each encoder's counts per rad
        self._motor_signs = plant_kernels.as_array(plant.mismatch.motor_signs(n))
        self._counts_per_rad = plant_kernels.as_array(plant.mismatch.count_scales(n) / plant.resolution)
        self._work = np.zeros_like(self.q)  #: the compiled loop's voltages on the drives
        self.advance(np.zeros_like(self.q), 0.0)  # load the compiled kernels before any clock runs

    def advance(self, volts: np.ndarray, dt: float) -> None:
        """Hold ``volts`` [V] (n,) on the drives for ``dt`` [s]."""
        p = self.plant
        u = plant_kernels.as_array(volts * self._motor_signs)
        plant_kernels.advance(self._terms, self.q, self.dq, u, self.external_torque, dt, self.substeps, p.theta, p.P)

    def run_with_device(self, tick, memory, counts, volts, dt: float, periods: int) -> None:
        """``periods`` periods of ``dt`` [s] with a device's C core in the loop, compiled
        (:func:`manip.sim.device_kernel.run_periods`): each reads :meth:`counts` into the core's
        ``counts``, ticks it (``tick``, a :class:`~manip.sim.device_kernel.TickAddress`, on its
        ``memory``) and holds its ``volts`` for the period, as :meth:`advance` does."""
        if periods <= 0:
            return
        p = self.plant
        device_kernel.run_periods(
            tick,
            memory,
            counts,
            volts,
            self._counts_per_rad,
            self._motor_signs,
            self._terms,
            self.q,
            self.dq,
            self._work,
            self.external_torque,
            dt,
            self.substeps,
            p.theta,
            p.P,
            periods,
        )

    def counts(self) -> np.ndarray:
        """What the encoders read (n,) int64: the position in whole counts."""
        return np.round(self.q * self._counts_per_rad).astype(np.int64)
