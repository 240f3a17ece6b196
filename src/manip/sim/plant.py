"""The plant: the arm as it "really" is, which the controller's model need not match."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from manip.errors import InputError
from manip.model.dynamics import lagrange
from manip.model.params import FrictionSet, RobotParams
from manip.sim import plant_kernels


@dataclass(frozen=True)
class Mismatch:
    """How the plant differs from the nominal parameter file (1.0 and 0.0: not at all).

    ``mass`` scales every link mass, ``inertia`` every link inertia tensor and rotor
    inertia, ``friction`` the plant's viscous and Coulomb friction; ``cable_spring``
    [N m/rad] pulls the column (joint 1) back towards ``cable_rest`` [rad] — the stiff
    cable the thesis blames for its joint-1 result.

    And the wiring faults a new arm may have (what ``manip bringup`` must find):
    ``reversed_motors``, the joints (indexes) whose motor leads are swapped, and
    ``encoder_scale`` (n,) or empty (all 1), each joint's encoder counts per radian over the
    file's: -1 a reversed encoder, 2 one that counts twice as many.
    """

    mass: float = 1.0
    inertia: float = 1.0
    friction: float = 1.0
    cable_spring: float = 0.0
    cable_rest: float = 0.0
    reversed_motors: tuple[int, ...] = ()
    encoder_scale: tuple[float, ...] = ()

    def __post_init__(self):
        for name in ("mass", "inertia", "friction", "cable_spring", "cable_rest"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise InputError(f"mismatch {name} must be finite, got {value!r}")
        for name in ("mass", "inertia"):
            if getattr(self, name) <= 0:
                raise InputError(f"mismatch {name} scale must be > 0, got {getattr(self, name)!r}")
        if self.friction < 0 or self.cable_spring < 0:
            raise InputError("mismatch friction scale and cable spring must be >= 0")
        if not all(isinstance(j, int) and j >= 0 for j in self.reversed_motors):
            raise InputError(f"reversed motors are joint indexes, got {self.reversed_motors!r}")
        if not all(math.isfinite(k) and k != 0 for k in self.encoder_scale):
            raise InputError(f"encoder scales must be finite and not zero, got {self.encoder_scale!r}")

    @property
    def miswired(self) -> bool:
        """Whether the arm has a wiring fault: a hold closed on it may run away."""
        return bool(self.reversed_motors) or any(k != 1.0 for k in self.encoder_scale)

    def motor_signs(self, n: int) -> np.ndarray:
        """+1 per joint, -1 where the motor's leads are swapped (n,)."""
        return np.array([-1.0 if j in self.reversed_motors else 1.0 for j in range(n)])

    def count_scales(self, n: int) -> np.ndarray:
        """The encoders' counts per radian over the file's (n,)."""
        return np.asarray(self.encoder_scale, dtype=float) if self.encoder_scale else np.ones(n)

    def describe(self) -> str:
        parts = [f"mass x{self.mass:g}", f"inertia x{self.inertia:g}", f"friction x{self.friction:g}"]
        if self.cable_spring:
            parts.append(f"cable spring {self.cable_spring:g} N m/rad on joint 1")
        parts += [f"joint {j + 1}'s motor reversed" for j in self.reversed_motors]
        parts += [f"joint {j + 1}'s encoder x{k:g}" for j, k in enumerate(self.encoder_scale) if k != 1.0]
        return ", ".join(parts)


def _scaled(inertia: tuple[float, float, float, float, float, float], k: float):
    """The six inertia terms [kg m^2] times k."""
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    return (ixx * k, iyy * k, izz * k, ixy * k, ixz * k, iyz * k)


def true_params(params: RobotParams, mismatch: Mismatch) -> RobotParams:
    """The nominal parameters with the mismatch's masses and inertias applied."""
    links = tuple(
        dataclasses.replace(link, mass=link.mass * mismatch.mass, inertia=_scaled(link.inertia, mismatch.inertia))
        for link in params.links
    )
    return dataclasses.replace(params, links=links)


@dataclass(frozen=True)
class Plant:
    """Everything the compiled kernels need about one plant.

    ``theta``: the parameter vector of the generated dynamics kernel; ``P``: the (8, n)
    constants of :mod:`manip.sim.plant_kernels`; ``resolution`` (n,) [rad per encoder count].
    """

    params: RobotParams  # the plant's own ("true") parameters
    mismatch: Mismatch
    friction: FrictionSet
    terms: object  # the compiled kernel function
    theta: np.ndarray
    P: np.ndarray
    resolution: np.ndarray

    @classmethod
    def build(cls, params: RobotParams, mismatch: Mismatch = Mismatch(), friction: str | None = None) -> Plant:
        """The plant of a nominal parameter file under ``mismatch``; ``friction``: a set name
        (default: the file's ``friction.plant_set``, the drives' own identified b and T)."""
        truth = true_params(params, mismatch)
        chosen = params.friction(friction)
        module = lagrange.load_kernel(params.kind)
        n = params.n_joints
        P = np.zeros((plant_kernels.N_ROWS, n))
        for i, joint in enumerate(params.joints):
            d = joint.drive
            P[plant_kernels.ROW_MOTOR_GAIN, i] = d.gear_ratio * d.k_phi / d.resistance
            P[plant_kernels.ROW_EMF_DAMPING, i] = d.gear_ratio**2 * d.k_phi * d.c_phi / d.resistance
            P[plant_kernels.ROW_ARMATURE, i] = d.rotor_inertia * d.gear_ratio**2 * mismatch.inertia
        P[plant_kernels.ROW_VISCOUS] = np.asarray(chosen.viscous) * mismatch.friction
        P[plant_kernels.ROW_COULOMB] = np.asarray(chosen.coulomb) * mismatch.friction
        P[plant_kernels.ROW_SPRING, 0] = mismatch.cable_spring
        P[plant_kernels.ROW_SPRING_REST, 0] = mismatch.cable_rest
        P[plant_kernels.ROW_SIGN_WIDTH] = params.smooth_sign_width
        resolution = np.array([2 * math.pi / j.encoder_resolution for j in params.joints])
        theta = lagrange.parameter_vector(truth, module.PARAMETERS)
        return cls(truth, mismatch, chosen, module.terms, theta, P, resolution)

    @property
    def n_joints(self) -> int:
        return self.P.shape[1]

    def acceleration(self, q, dq, u, tau_ext=None) -> np.ndarray:
        """ddq (n,) [rad/s^2] at state (q, dq) under voltages u [V] (and external torques [N m])."""
        q, dq, u = (plant_kernels.as_array(a) for a in (q, dq, u))
        ext = np.zeros(self.n_joints) if tau_ext is None else plant_kernels.as_array(tau_ext)
        out = np.empty(self.n_joints)
        plant_kernels.acceleration(self.terms, q, dq, u, ext, self.theta, self.P, out)
        return out
