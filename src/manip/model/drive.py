"""Brushed DC gear-motor: the forward model, its inverse, and identification from tests.

Motor model at the gearbox output (eq. 3.18-3.20, 5.1-5.13; joint-side values, parameters.md §6):

    I ddphi = k_phi (u - c_phi dphi) / R - b dphi - T sign(dphi) + M_load

with u [V], dphi [rad/s] the drive speed, M_load [N m] the load torque acting on the
drive. Between drive and joint a gear ``gear_ratio`` N (1 for manip3): joint speed =
dphi / N, joint torque = N x drive torque. All public methods take joint-side values.

>>> from manip.model.params import load_params
>>> p3 = Drive(load_params("manip3").joints[2].drive)
>>> round(p3.steady_speed(24.0), 2)       # P3 at 24 V, no load [rad/s]
13.84
>>> float(p3.voltage(0.0, 0.0))           # at rest, no load: no voltage needed
0.0
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from manip.errors import InputError
from manip.model.dynamics.gravity import GravityModel
from manip.model.params import DriveParams
from manip.model.schema import Node, ParameterError, read_yaml


def _sign(v, smooth_width: float | None):
    return np.sign(v) if smooth_width is None else np.tanh(np.asarray(v) / smooth_width)


@dataclass(frozen=True)
class Drive:
    """One drive, built from :class:`~manip.model.params.DriveParams`; vectorises over numpy arrays."""

    params: DriveParams

    @classmethod
    def of_joints(cls, drives: Sequence[DriveParams]) -> Drive:
        """One Drive over several joints' drives: each parameter an (n,) array, so every method
        takes and returns (n,) arrays, one entry per joint (the device's holds and stops).

        >>> from manip.model.params import load_params
        >>> drives = Drive.of_joints([j.drive for j in load_params("manip3").joints])
        >>> drives.voltage(np.array([1.0, 1.0, 1.0]), 0.0).round(2).tolist()  # R / k_phi [V per N m]
        [0.75, 0.75, 6.85]
        """
        fields = ("k_phi", "c_phi", "resistance", "viscous", "coulomb", "rotor_inertia", "gear_ratio")
        stacked: dict[str, Any] = {f: np.array([getattr(d, f) for d in drives], dtype=float) for f in fields}
        return cls(DriveParams(name="+".join(d.name for d in drives), **stacked))

    def electrical_torque(self, u, joint_speed):
        """k_phi (u - c_phi dphi) / R at the joint [N m] (eq. 3.18-3.20, back-EMF included)."""
        p = self.params
        speed = np.asarray(joint_speed) * p.gear_ratio
        return p.gear_ratio * p.k_phi * (np.asarray(u) - p.c_phi * speed) / p.resistance

    def friction_torque(self, joint_speed, smooth_width: float | None = None):
        """The drive's own b dphi + T sign(dphi), at the joint [N m]."""
        p = self.params
        speed = np.asarray(joint_speed) * p.gear_ratio
        return p.gear_ratio * (p.viscous * speed + p.coulomb * _sign(speed, smooth_width))

    def acceleration(self, u, joint_speed, load=0.0, smooth_width: float | None = None):
        """Joint acceleration [rad/s^2] of the drive alone under voltage u [V] and a load torque [N m].

        ``load`` acts on the joint (positive along the joint); the rotor inertia is the
        only inertia here — the arm's own inertia enters through the plant's dynamics.
        """
        p = self.params
        if p.rotor_inertia <= 0:
            raise InputError(f"drive {p.name} has no rotor inertia: its acceleration is undefined")
        torque = self.electrical_torque(u, joint_speed) - self.friction_torque(joint_speed, smooth_width) + load
        return torque / (p.rotor_inertia * p.gear_ratio**2)

    def voltage(self, torque, joint_speed, joint_acceleration=0.0, friction: bool = True, rotor: bool = True):
        """The inverse model: voltage [V] for the drive to deliver ``torque`` [N m] to the joint.

        u = R/k_phi (I ddphi + b dphi + T sign(dphi) + M) + c_phi dphi, with the exact sign
        (feedforward); ``friction=False`` leaves out b and T, ``rotor=False`` the rotor
        inertia (when the caller's torque already holds them).
        """
        p = self.params
        speed = np.asarray(joint_speed) * p.gear_ratio
        accel = np.asarray(joint_acceleration) * p.gear_ratio
        drive_torque = np.asarray(torque) / p.gear_ratio + (p.rotor_inertia * accel if rotor else 0.0)
        if friction:
            drive_torque = drive_torque + p.viscous * speed + p.coulomb * np.sign(speed)
        return p.resistance / p.k_phi * drive_torque + p.c_phi * speed

    def steady_speed(self, u: float, load: float = 0.0) -> float:
        """Joint speed [rad/s] where the drive settles under a constant voltage u [V] and load.

        Solves k_phi (u - c_phi dphi)/R = b dphi + T sign(dphi) - load; 0 when the torque at
        rest cannot overcome the Coulomb friction.
        """
        p = self.params
        drive_load = load / p.gear_ratio
        at_rest = p.k_phi * u / p.resistance + drive_load
        if abs(at_rest) <= p.coulomb:
            return 0.0
        slope = p.k_phi * p.c_phi / p.resistance + p.viscous
        return (at_rest - math.copysign(p.coulomb, at_rest)) / slope / p.gear_ratio


# --------------------------------------------------------------------------- identification


@dataclass(frozen=True)
class StallRow:
    current: float  #: [A]
    torque: float  #: [N m] = press [kg] g lever


@dataclass(frozen=True)
class NoLoadRow:
    speed: float  #: [rad/s]
    current: float  #: [A]
    voltage: float  #: [V]


@dataclass(frozen=True)
class MotorTests:
    """Raw measurements of one drive (the format of thesis/motor_tests_p1p2.yaml)."""

    source: str
    stall: tuple[StallRow, ...]
    no_load: tuple[NoLoadRow, ...]
    resistance: float  #: [ohm]


@dataclass(frozen=True)
class DriveEstimate:
    """Identified drive constants, SI units, with what they were computed from."""

    k_phi: float  #: [N m/A] mean of torque/current over the stall rows (Table 4)
    c_phi: float  #: [V s/rad] mean of (U - R I)/speed over the no-load rows (Table 6)
    b: float  #: [N m s/rad] viscous friction
    T: float  #: [N m] Coulomb friction
    method: str  #: how b and T were found: "least squares" or "pairwise"
    residual_rms: float  #: [N m] of k_phi I - (b speed + T) over the no-load rows
    pairs: tuple[tuple[float, float], ...] = ()  #: speeds [rad/s] of the pairs used

    def as_dict(self) -> dict:
        return {"k_phi": self.k_phi, "c_phi": self.c_phi, "b": self.b, "T": self.T}


def read_motor_tests(path: str | Path) -> MotorTests:
    """Read and validate a motor-test file; :class:`~manip.model.params.ParameterError` on bad input."""
    path = Path(path)
    if not os.path.lexists(path):
        raise ParameterError(path, "", "no such file")
    data, _ = read_yaml(path, "motor test file")
    top = Node(data, "", str(path), {})
    stall = top.child("stall_test")
    lever = stall.number(stall.raw("lever_m"), "lever_m", positive=True)
    gravity = stall.number(stall.raw("gravity_m_s2"), "gravity_m_s2", positive=True)
    stall_rows = []
    for i, raw in enumerate(stall.list("rows")):
        row = stall.item("rows", i, raw)
        current = row.number(row.raw("current_A"), "current_A", positive=True)
        press = row.number(row.raw("press_g"), "press_g", positive=True)
        row.done()
        stall_rows.append(StallRow(current, press / 1000.0 * gravity * lever))
    if "thesis_result" in stall.data:
        stall.raw("thesis_result")
    stall.done()
    runs = top.child("no_load_runs")
    resistance = runs.number(runs.raw("resistance_ohm"), "resistance_ohm", positive=True)
    no_load = []
    for i, raw in enumerate(runs.list("rows")):
        row = runs.item("rows", i, raw)
        no_load.append(
            NoLoadRow(
                speed=row.number(row.raw("speed_rad_s"), "speed_rad_s", positive=True),
                current=row.number(row.raw("current_A"), "current_A", positive=True),
                voltage=row.number(row.raw("voltage_V"), "voltage_V", positive=True),
            )
        )
        row.done()
    if "thesis_result" in runs.data:
        runs.raw("thesis_result")
    runs.done()
    for optional in ("steady_speed_check", "rotor_inertia"):  # documented in the format, not used here
        if optional in top.data:
            top.raw(optional)
    top.done()
    if not stall_rows:
        raise stall.error("rows", "k_phi needs at least 1 stall row, got 0")
    if len(no_load) < 2:
        raise runs.error("rows", f"b and T are 2 unknowns: at least 2 no-load rows are needed, got {len(no_load)}")
    if len({r.speed for r in no_load}) < 2:
        raise runs.error("rows", "b and T need no-load rows at 2 or more different speeds")
    return MotorTests(str(path), tuple(stall_rows), tuple(no_load), resistance)


def identify(
    tests: MotorTests,
    pairs: Sequence[tuple[float, float]] | None = None,
    k_phi: float | None = None,
) -> DriveEstimate:
    """k_phi, c_phi, and b, T from raw tests (thesis section 5.1).

    b and T from the no-load balance k_phi I = b speed + T: by least squares over all
    rows, or — with ``pairs`` of row speeds [rad/s] — by the thesis's pairwise method
    (solve each pair exactly, average). ``k_phi`` overrides the stall-test value used
    for the no-load torques (the thesis used its rounded 0.905).
    """
    kphi_stall = float(np.mean([r.torque / r.current for r in tests.stall]))
    c_phi = float(np.mean([(r.voltage - tests.resistance * r.current) / r.speed for r in tests.no_load]))
    kphi = kphi_stall if k_phi is None else float(k_phi)
    speeds = np.array([r.speed for r in tests.no_load])
    torques = kphi * np.array([r.current for r in tests.no_load])
    if pairs:
        by_speed = {r.speed: r for r in tests.no_load}
        bs, Ts = [], []
        for s1, s2 in pairs:
            missing = [s for s in (s1, s2) if s not in by_speed]
            if missing:
                raise InputError(f"no no-load row at {missing[0]} rad/s in {tests.source}; speeds: {sorted(by_speed)}")
            if s1 == s2:
                raise InputError(f"a pair needs two different speeds, got {s1} twice")
            r1, r2 = by_speed[s1], by_speed[s2]
            b = kphi * (r1.current - r2.current) / (r1.speed - r2.speed)
            bs.append(b)
            Ts.append(kphi * r1.current - b * r1.speed)
        b, T, method = float(np.mean(bs)), float(np.mean(Ts)), "pairwise"
    else:
        A = np.column_stack([speeds, np.ones_like(speeds)])
        (b, T), *_ = np.linalg.lstsq(A, torques, rcond=None)
        b, T, method = float(b), float(T), "least squares"
    residual = torques - (b * speeds + T)
    return DriveEstimate(
        k_phi=kphi_stall,
        c_phi=c_phi,
        b=b,
        T=T,
        method=method,
        residual_rms=float(np.sqrt(np.mean(residual**2))),
        pairs=tuple((float(a), float(c)) for a, c in (pairs or ())),
    )


#: Table 7: steady no-load speeds of the P1/P2 drives [rad/s] by voltage [V], measured and
#: the thesis's model.
THESIS_TABLE_7 = {
    "voltage": (14.0, 18.0, 22.0, 26.0, 28.0),
    "measured": (11.0, 14.5, 17.9, 21.3, 23.2),
    "model": (11.2, 14.6, 18.0, 21.3, 23.0),
}


def volts_per_newton_metre(params) -> np.ndarray:
    """[V/(N m)] (n,) the drive voltage that holds a joint torque at rest (eq. 5.13, no
    friction, no rotor): what a device's hold turns its gravity torque into."""
    drives = Drive.of_joints([j.drive for j in params.joints])
    return drives.voltage(np.ones(params.n_joints), 0.0, friction=False, rotor=False)


class HoldingVoltage:
    """The voltage [V] (n,) that carries the arm's weight at rest at q [rad] (n,), as the
    device computes it: its built-in gravity model (the parameter file's) through the inverse
    drive model. A host's twin of the device's own number, for feedforward and checks."""

    def __init__(self, params, gravity=None):
        self.gravity = gravity or GravityModel.from_params(params)
        self.volts_per_newton_metre = volts_per_newton_metre(params)

    def __call__(self, q) -> np.ndarray:
        return self.gravity.torque(np.asarray(q, dtype=float)) * self.volts_per_newton_metre
