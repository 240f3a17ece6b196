"""The gravity torque in closed form: what the arm's device computes to hold a pose.

The device (the firmware's core, ``firmware/core/device.c``) holds the arm with its drives on after
every protective stop, and at every ENABLE, so it needs G(q) (eq. 3.16.3) without a
dynamics library. For the arms manip knows, every joint that gravity loads turns about a
horizontal axis, and those joints form a planar chain: joint k's absolute angle from
hanging down is phi_k = q_first + ... + q_k. The potential energy is then

    V = g sum_i m_i z_i,  z_i = sum_{k<i} -L_k cos(phi_k) + x_i sin(phi_i) + z_i0 cos(phi_i)

with (x_i, z_i0) link i's centre of gravity in its own frame at q = 0 and L_k the distance
to the next joint, and each term of G is one sine and one cosine:

    w_k   = a_k sin(phi_k) + b_k cos(phi_k),
    a_k   = g (-m_k z_k0 + L_k sum_{i>k} m_i),  b_k = g m_k x_k       [N m]
    tau_j = sum_{k >= j} w_k

Two coefficients per loaded joint: four numbers for manip3, the ones a firmware gets in its
generated header. The column (joint 1, about the vertical) carries no gravity torque.

>>> from manip.model.params import load_params
>>> gravity = GravityModel.from_params(load_params("manip3"))
>>> gravity.torque([0.0, 0.0, 0.0]).round(4).tolist()     # the off-axis COGs, parameters.md §11
[0.0, 0.1232, 0.1846]
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from manip.errors import InputError
from manip.model.params import ArmGeometry, RobotParams, SingleLinkGeometry


@dataclass(frozen=True)
class GravityModel:
    """G(q) of a planar chain of horizontal-axis joints.

    ``joints``: the indices of the loaded joints, in chain order; ``sin``, ``cos``: their
    coefficients a_k, b_k [N m] (module docstring); ``n``: the robot's joint count.
    """

    n: int
    joints: tuple[int, ...]
    sin: tuple[float, ...]
    cos: tuple[float, ...]

    @classmethod
    def from_params(cls, params: RobotParams) -> GravityModel:
        """The model of a parameter file (the device's model: nominal, never the plant's truth)."""
        g = params.gravity
        geometry = params.geometry
        joints: tuple[int, ...]
        lengths: tuple[float, ...]
        if isinstance(geometry, ArmGeometry):
            joints, lengths = (1, 2), (geometry.L2, geometry.L3)
        elif isinstance(geometry, SingleLinkGeometry):
            joints, lengths = (0,), (geometry.length,)
        else:  # pragma: no cover - the loader accepts only the kinds above
            raise InputError(f"no gravity model for robot kind {params.kind!r}")
        links = [params.links[j] for j in joints]
        sin, cos = [], []
        for k, link in enumerate(links):
            outboard = sum(other.mass for other in links[k + 1 :])
            x, _, z = link.com
            sin.append(g * (-link.mass * z + lengths[k] * outboard))
            cos.append(g * link.mass * x)
        return cls(params.n_joints, joints, tuple(sin), tuple(cos))

    def torque(self, q) -> np.ndarray:
        """G(q) (n,) [N m] for q (n,) [rad]: the joint torques that hold the arm still."""
        out = np.zeros(self.n)
        phi = 0.0
        terms = []
        for k, j in enumerate(self.joints):
            phi += float(q[j])
            terms.append(self.sin[k] * math.sin(phi) + self.cos[k] * math.cos(phi))
        total = 0.0
        for k in range(len(self.joints) - 1, -1, -1):  # tau_j = sum of w_k for k >= j
            total += terms[k]
            out[self.joints[k]] = total
        return out

    def fitted(self, torque, poses: int = 200, seed: int = 0) -> tuple[GravityModel, float]:
        """The model of this one's chain that fits ``torque`` best: a function of q (N, n)
        [rad] giving the holding torques (N, n) [N m] of another model of the same arm (an
        identified one), least squares over ``poses`` random poses in [-pi, pi). Returns it
        and the worst residual [N m]: near zero when ``torque`` is such a chain too."""
        q = np.random.default_rng(seed).uniform(-np.pi, np.pi, (poses, self.n))
        tau = np.asarray(torque(q), dtype=float)
        phi = np.cumsum(q[:, list(self.joints)], axis=1)
        m = len(self.joints)
        rows, rhs = [], []
        for k, j in enumerate(self.joints):  # tau_j = sum_{i >= k} a_i sin(phi_i) + b_i cos(phi_i)
            block = np.zeros((poses, 2 * m))
            block[:, 2 * k : 2 * m : 2] = np.sin(phi[:, k:])
            block[:, 2 * k + 1 : 2 * m : 2] = np.cos(phi[:, k:])
            rows.append(block)
            rhs.append(tau[:, j])
        design, target = np.vstack(rows), np.concatenate(rhs)
        coefficients = np.linalg.lstsq(design, target, rcond=None)[0]
        residual = float(np.abs(design @ coefficients - target).max())
        fit = GravityModel(
            self.n, self.joints, tuple(map(float, coefficients[0::2])), tuple(map(float, coefficients[1::2]))
        )
        return fit, residual
