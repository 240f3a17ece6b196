"""Recursive Newton-Euler inverse dynamics on the standard DH table (thesis section 3.3).

Our own numpy implementation, independent of Pinocchio: the link parameters of the
parameter file (given in the proximal joint frames of parameters.md §4) are moved into
the DH frames (frame i at the distal end of link i, joint i turning about z_{i-1}), then
the classic two-pass recursion runs in link coordinates:

forward, i = 1..n (R_i rotates frame i into frame i-1, p*_i = [a_i, d_i sin alpha_i, d_i cos alpha_i]):
    w_i   = R_i^T (w_{i-1} + z0 dq_i)
    dw_i  = R_i^T (dw_{i-1} + z0 ddq_i + w_{i-1} x z0 dq_i)
    dv_i  = dw_i x p*_i + w_i x (w_i x p*_i) + R_i^T dv_{i-1}      (dv_0 = +g z: gravity)
    F_i   = m_i (dw_i x r_i + w_i x (w_i x r_i) + dv_i),   N_i = I_i dw_i + w_i x I_i w_i
backward, i = n..1:
    f_i   = R_{i+1} f_{i+1} + F_i
    n_i   = R_{i+1} (n_{i+1} + (R_{i+1}^T p*_i) x f_{i+1}) + (p*_i + r_i) x F_i + N_i
    tau_i = n_i . (R_i^T z0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from manip.errors import InputError
from manip.model.kinematics import dh_frames
from manip.model.params import ArmGeometry, DHRow, RobotParams


@dataclass(frozen=True)
class DHLink:
    """Inertial parameters of one link expressed in its DH frame."""

    mass: float  #: [kg]
    com: tuple[float, float, float]  #: centre of gravity from the DH frame's origin [m]
    inertia: np.ndarray  #: (3, 3) about the centre of gravity, DH axes [kg m^2]


def links_in_dh_frames(params: RobotParams) -> tuple[DHLink, ...]:
    """Move each link's COG and inertia from its proximal joint frame into its DH frame.

    Both frames are fixed to the same link, so the transform between them is constant;
    it is taken at q = 0, where every proximal frame has the base's axes and sits at
    (0, 0, 0), (0, 0, L1) and (0, 0, L1 - L2).
    """
    g = params.geometry
    if not isinstance(g, ArmGeometry):
        raise InputError(f"the DH model is defined for the rrr_arm kind; {params.name} is {params.kind}")
    proximal_origins = (np.zeros(3), np.array([0.0, 0.0, g.L1]), np.array([0.0, 0.0, g.L1 - g.L2]))
    links = []
    for link, origin, T_dh in zip(params.links, proximal_origins, dh_frames(params.dh, np.zeros(3))):
        R, o = T_dh[:3, :3], T_dh[:3, 3]
        com_world = origin + np.asarray(link.com)
        links.append(DHLink(link.mass, tuple((R.T @ (com_world - o)).tolist()), R.T @ link.inertia_matrix @ R))
    return tuple(links)


Vec = tuple  # (x, y, z), each a float or an (N,) array: one state or N at once


def _cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _add(*vs: Vec) -> Vec:
    return tuple(sum(parts) for parts in zip(*vs))


def _scale(k, v: Vec) -> Vec:
    return (k * v[0], k * v[1], k * v[2])


def _matvec(M: tuple, v: Vec) -> Vec:
    """A constant 3x3 matrix (rows of floats) times v."""
    return tuple(row[0] * v[0] + row[1] * v[1] + row[2] * v[2] for row in M)


class _Rotation:
    """R_i of the DH transform for angle theta (scalars or (N,) arrays), and R v, R^T v."""

    def __init__(self, theta, ca: float, sa: float):
        trig = math if isinstance(theta, float) else np
        self.ct, self.st, self.ca, self.sa = trig.cos(theta), trig.sin(theta), ca, sa

    def apply(self, v: Vec) -> Vec:  # R v
        ct, st, ca, sa = self.ct, self.st, self.ca, self.sa
        return (
            ct * v[0] - st * ca * v[1] + st * sa * v[2],
            st * v[0] + ct * ca * v[1] - ct * sa * v[2],
            sa * v[1] + ca * v[2],
        )

    def apply_transpose(self, v: Vec) -> Vec:  # R^T v
        ct, st, ca, sa = self.ct, self.st, self.ca, self.sa
        return (
            ct * v[0] + st * v[1],
            -st * ca * v[0] + ct * ca * v[1] + sa * v[2],
            st * sa * v[0] - ct * sa * v[1] + ca * v[2],
        )


class NewtonEulerDH:
    """Inverse dynamics by recursive Newton-Euler on a DH table (no Pinocchio).

    Works on vectors held as three (N,) component arrays, so one state and a whole
    trajectory take the same code.
    """

    def __init__(self, rows: tuple[DHRow, ...], links: tuple[DHLink, ...], gravity: float):
        self.rows = rows
        self.links = links
        self.gravity = gravity
        self._pstar = [(r.a, r.d * math.sin(r.alpha), r.d * math.cos(r.alpha)) for r in rows]
        self._trig = [(math.cos(r.alpha), math.sin(r.alpha)) for r in rows]
        self._inertia = [tuple(map(tuple, link.inertia.tolist())) for link in links]

    @classmethod
    def from_params(cls, params: RobotParams) -> NewtonEulerDH:
        return cls(params.dh, links_in_dh_frames(params), params.gravity)

    def tau(self, q, dq, ddq) -> np.ndarray:
        """Joint torques [N m], (n,) for (n,) inputs or (N, n) for (N, n)."""
        q, dq, ddq = (np.asarray(a, dtype=float) for a in (q, dq, ddq))
        single = q.ndim == 1
        n_links = len(self.rows)
        if single:  # columns as Python floats: ten times faster than size-1 arrays
            qc, dqc, ddqc = q.tolist(), dq.tolist(), ddq.tolist()
            zeros: float | np.ndarray = 0.0
        else:  # columns as (N,) arrays
            qc, dqc, ddqc = list(q.T), list(dq.T), list(ddq.T)
            zeros = np.zeros(q.shape[0])
        w: Vec = (zeros, zeros, zeros)
        dw: Vec = (zeros, zeros, zeros)
        dv: Vec = (zeros, zeros, zeros + self.gravity)  # the base accelerates up: gravity on every link
        rotations, forces, moments = [], [], []
        with np.errstate(invalid="ignore", over="ignore"):  # non-finite input is reported by the caller
            for i in range(n_links):
                R = _Rotation(qc[i] + self.rows[i].theta_offset, *self._trig[i])
                pstar, link = self._pstar[i], self.links[i]
                qd, qdd = dqc[i], ddqc[i]
                # z0 dq = (0, 0, qd); w x (z0 qd) = (w_y qd, -w_x qd, 0)
                w_new = R.apply_transpose((w[0], w[1], w[2] + qd))
                dw = R.apply_transpose((dw[0] + w[1] * qd, dw[1] - w[0] * qd, dw[2] + qdd))
                w = w_new
                dv = _add(_cross(dw, pstar), _cross(w, _cross(w, pstar)), R.apply_transpose(dv))
                dv_com = _add(_cross(dw, link.com), _cross(w, _cross(w, link.com)), dv)
                rotations.append(R)
                forces.append(_scale(link.mass, dv_com))
                inertia = self._inertia[i]
                moments.append(_add(_matvec(inertia, dw), _cross(w, _matvec(inertia, w))))
            tau = [zeros] * n_links
            f: Vec = (zeros, zeros, zeros)
            nm: Vec = (zeros, zeros, zeros)
            for i in reversed(range(n_links)):
                pstar, link = self._pstar[i], self.links[i]
                arm = _add(pstar, link.com)
                if i == n_links - 1:
                    nm = _add(_cross(arm, forces[i]), moments[i])
                    f = forces[i]
                else:
                    R_next = rotations[i + 1]
                    inner = _add(nm, _cross(R_next.apply_transpose(pstar), f))
                    nm = _add(R_next.apply(inner), _cross(arm, forces[i]), moments[i])
                    f = _add(R_next.apply(f), forces[i])
                tau[i] = _dot(nm, rotations[i].apply_transpose((0.0, 0.0, 1.0)))  # joint i turns about z_{i-1}
        return np.array(tau) if single else np.column_stack(tau)


def _dot(a: Vec, b: Vec):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
