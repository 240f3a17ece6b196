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

from dataclasses import dataclass

import numpy as np

from ..kinematics import dh_frames
from ..params import ArmGeometry, DHRow, RobotParams


@dataclass(frozen=True)
class DHLink:
    """Inertial parameters of one link expressed in its DH frame."""

    mass: float  #: [kg]
    com: np.ndarray  #: (3,) centre of gravity from the DH frame's origin [m]
    inertia: np.ndarray  #: (3, 3) about the centre of gravity, DH axes [kg m^2]


def links_in_dh_frames(params: RobotParams) -> tuple[DHLink, ...]:
    """Move each link's COG and inertia from its proximal joint frame into its DH frame.

    Both frames are fixed to the same link, so the transform between them is constant;
    it is taken at q = 0, where every proximal frame has the base's axes and sits at
    (0, 0, 0), (0, 0, L1) and (0, 0, L1 - L2).
    """
    g = params.geometry
    if not isinstance(g, ArmGeometry):
        raise ValueError(f"the DH model is defined for the rrr_arm kind; {params.name} is {params.kind}")
    proximal_origins = (np.zeros(3), np.array([0.0, 0.0, g.L1]), np.array([0.0, 0.0, g.L1 - g.L2]))
    links = []
    for link, origin, T_dh in zip(params.links, proximal_origins, dh_frames(params.dh, np.zeros(3))):
        R, o = T_dh[:3, :3], T_dh[:3, 3]
        com_world = origin + np.asarray(link.com)
        links.append(DHLink(link.mass, R.T @ (com_world - o), R.T @ link.inertia_matrix @ R))
    return tuple(links)


class NewtonEulerDH:
    """Inverse dynamics by recursive Newton-Euler on a DH table (no Pinocchio)."""

    def __init__(self, rows: tuple[DHRow, ...], links: tuple[DHLink, ...], gravity: float):
        self.rows = rows
        self.links = links
        self.gravity = gravity
        self._pstar = [np.array([r.a, r.d * np.sin(r.alpha), r.d * np.cos(r.alpha)]) for r in rows]
        self._ca = [np.cos(r.alpha) for r in rows]
        self._sa = [np.sin(r.alpha) for r in rows]

    @classmethod
    def from_params(cls, params: RobotParams) -> NewtonEulerDH:
        return cls(params.dh, links_in_dh_frames(params), params.gravity)

    def _rotation(self, i: int, q_i: float) -> np.ndarray:
        """R_i (3, 3): frame i's axes in frame i-1 (the rotation of the DH transform)."""
        theta = q_i + self.rows[i].theta_offset
        ct, st, ca, sa = np.cos(theta), np.sin(theta), self._ca[i], self._sa[i]
        return np.array([[ct, -st * ca, st * sa], [st, ct * ca, -ct * sa], [0.0, sa, ca]])

    def tau(self, q, dq, ddq) -> np.ndarray:
        """Joint torques [N m], (n,) for (n,) inputs or (N, n) for (N, n)."""
        q, dq, ddq = (np.asarray(a, dtype=float) for a in (q, dq, ddq))
        if q.ndim == 2:
            return np.array([self.tau(*state) for state in zip(q, dq, ddq)])
        n = len(self.rows)
        z0 = np.array([0.0, 0.0, 1.0])
        w = np.zeros(3)
        dw = np.zeros(3)
        dv = np.array([0.0, 0.0, self.gravity])  # the base accelerates up: gravity on every link
        Rs, forces, moments = [], [], []
        for i in range(n):
            R = self._rotation(i, q[i])
            Rt = R.T
            pstar, link = self._pstar[i], self.links[i]
            w_new = Rt @ (w + z0 * dq[i])
            dw = Rt @ (dw + z0 * ddq[i] + np.cross(w, z0 * dq[i]))
            w = w_new
            dv = np.cross(dw, pstar) + np.cross(w, np.cross(w, pstar)) + Rt @ dv
            dv_com = np.cross(dw, link.com) + np.cross(w, np.cross(w, link.com)) + dv
            Iw = link.inertia @ w
            Rs.append(R)
            forces.append(link.mass * dv_com)
            moments.append(link.inertia @ dw + np.cross(w, Iw))
        tau = np.empty(n)
        f = np.zeros(3)
        nm = np.zeros(3)
        for i in reversed(range(n)):
            pstar, link = self._pstar[i], self.links[i]
            if i == n - 1:
                nm = np.cross(pstar + link.com, forces[i]) + moments[i]
                f = forces[i]
            else:
                R_next = Rs[i + 1]
                nm = R_next @ (nm + np.cross(R_next.T @ pstar, f)) + np.cross(pstar + link.com, forces[i]) + moments[i]
                f = R_next @ f + forces[i]
            tau[i] = nm @ (Rs[i].T @ z0)
        return tau
