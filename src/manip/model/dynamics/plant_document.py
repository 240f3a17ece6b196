"""Each document's own equations of motion, as it states them (fact sheets 000, 001, 003), in
its own symbols, to hold Pinocchio's model against.

- the rotary pendulum's eq. 2.19 (van den Berg): ``M q'' + C q' + G = tau`` with the rod's
  inertia only about the arm's axis (no transverse term ``J_x1 sin^2 beta`` in ``M11``);
- the cart pendulum's state equations 3.1 (Feedback manual), with ``J`` about the whole
  system's centre of mass, ``l``, ``mu`` and ``a`` of eq. 3.2, in the manual's angle ``x2``
  (counter-clockwise from upright: ``x2 = theta - pi``);
- the ECP Model 505's eqs. 7.1-9/10 (the EE 468 handout, seed 002): the sliding rod's ``x``
  and the pendulum's ``theta`` (0 upright), ``J_o(x)`` of eq. 7.1-6;
- the two-wheeled robot's eqs. 2.1-2.2 (= A.5-A.6, Hellman & Sunnerman) and its numeric
  linearisation eq. 4.1, state ``(x, x', psi, psi')`` with ``psi = theta - pi``.

Each takes its constants from the plant file (links, joints, ``document_model``) so the
comparison is of the equations, not of the numbers. SI units throughout.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from manip.model.plant_params import PlantParams

# --------------------------------------------------------------------------- rotary, eq. 2.19


@dataclasses.dataclass(frozen=True)
class RotaryConstants:
    """The report's symbols (sheet 001 §3) from a plant file."""

    J_z0: float  #: arm inertia about the vertical axis [kg m^2]
    m1: float  #: [kg]
    l0: float  #: [m]
    l1: float  #: [m]
    J_x1: float  #: rod inertia about its COM, about the arm's axis [kg m^2]
    d: float  #: C0 + K_t K_b / R_a [N m s/rad]
    C1: float  #: [N m s/rad]
    f: float  #: K_t K_u / R_a [N m per input unit]
    g: float

    @classmethod
    def of(cls, p: PlantParams) -> RotaryConstants:
        arm, rod = p.links
        arm_joint, rod_joint = p.joints
        r2 = arm.com[0] ** 2 + arm.com[1] ** 2
        l1 = math.dist(rod.com, (0.0, 0.0, 0.0))
        return cls(
            J_z0=arm.inertia[2] + arm.mass * r2 + arm_joint.armature,
            m1=rod.mass,
            l0=math.dist(rod_joint.origin, (0.0, 0.0, 0.0)),
            l1=l1,
            J_x1=rod.inertia[0],
            d=arm_joint.friction.viscous + p.input.back_emf,
            C1=rod_joint.friction.viscous,
            f=p.input.gain,
            g=p.gravity,
        )


def rotary_eq_2_19(c: RotaryConstants, q, qd, u: float) -> np.ndarray:
    """``q''`` (2,) of eq. 2.19 without the Coulomb term, ``q = (alpha, beta)``."""
    _, beta = q
    ad, bd = qd
    s, co, s2 = math.sin(beta), math.cos(beta), math.sin(2 * beta)
    M = np.array(
        [
            [c.J_z0 + c.m1 * c.l0**2 + c.m1 * c.l1**2 * s**2, c.m1 * c.l0 * c.l1 * co],
            [c.m1 * c.l0 * c.l1 * co, c.J_x1 + c.m1 * c.l1**2],
        ]
    )
    C = np.array(
        [
            [c.d + 0.5 * c.m1 * c.l1**2 * bd * s2, 0.5 * c.m1 * c.l1**2 * ad * s2 - c.m1 * c.l0 * c.l1 * bd * s],
            [-0.5 * c.m1 * c.l1**2 * ad * s2, c.C1],
        ]
    )
    G = np.array([0.0, c.m1 * c.g * c.l1 * s])
    tau = np.array([c.f * u, 0.0])
    return np.linalg.solve(M, tau - C @ np.array([ad, bd]) - G)


def rotary_document_rod(p: PlantParams) -> PlantParams:
    """The plant with the rod as eq. 2.19 has it: inertia about the arm's axis only (it breaks
    the triangle inequality: no rigid body is like that, sheet 002's overall section)."""
    arm, rod = p.links
    rod = dataclasses.replace(rod, inertia=(rod.inertia[0], 0.0, 0.0, 0.0, 0.0, 0.0))
    joints = tuple(
        dataclasses.replace(j, friction=dataclasses.replace(j.friction, coulomb=0.0, static=0.0)) for j in p.joints
    )
    return dataclasses.replace(p, links=(arm, rod), joints=joints)


# --------------------------------------------------------------------------- cart, eq. 3.1


@dataclasses.dataclass(frozen=True)
class CartConstants:
    """Eq. 3.1's symbols: ``J`` about the system's COM, ``l`` pivot to that COM, ``mu``, ``a``."""

    M_tot: float  #: m_c + m_p [kg]
    J: float  #: [kg m^2]
    l: float  # noqa: E741 (the manual's symbol) [m]
    f_p: float  #: [N m s/rad]
    g: float

    @property
    def mu(self) -> float:
        return self.M_tot * self.l

    @property
    def a(self) -> float:
        return self.l**2 + self.J / self.M_tot

    @classmethod
    def printed(cls, p: PlantParams) -> CartConstants:
        """As Figure 3-11 prints them (``document_model``)."""
        k = p.constant
        return cls(k("m_c") + k("m_p"), k("J"), k("l"), k("f_p"), p.gravity)

    @classmethod
    def of_links(cls, p: PlantParams) -> CartConstants:
        """What the file's links imply: ``l = m_p d / M``, ``J = J_p - M l^2`` (eq. 3.10)."""
        cart, pend = p.links
        M = cart.mass + pend.mass
        d = math.dist(pend.com, (0.0, 0.0, 0.0))
        J_p = pend.inertia[1] + pend.mass * d**2
        lever = pend.mass * d / M
        return cls(M, J_p - M * lever**2, lever, p.joints[1].friction.viscous, p.gravity)


def cart_eq_3_1(c: CartConstants, x2: float, x4: float, F: float) -> tuple[float, float]:
    """``(x3', x4')`` of eq. 3.1 with the cart's friction ``T_c`` already in ``F`` [N]."""
    s, co = math.sin(x2), math.cos(x2)
    den = c.J + c.mu * c.l * s**2
    push = F - c.mu * x4**2 * s
    x3d = (c.a * push + c.l * co * (c.mu * c.g * s - c.f_p * x4)) / den
    x4d = (c.l * co * push + c.mu * c.g * s - c.f_p * x4) / den
    return x3d, x4d


# --------------------------------------------------------------------------- two-wheeled, eqs. 2.1-2.2 and 4.1


@dataclasses.dataclass(frozen=True)
class CartPoleConstants:
    """Eq. 2.1-2.2's symbols (sheet 003 §3): ``M`` cart, ``m`` body, ``I`` about its COM."""

    M: float
    m: float
    I: float  # noqa: E741 (the thesis's symbol)
    l: float  # noqa: E741 (the thesis's symbol)
    f: float
    g: float

    @classmethod
    def of(cls, p: PlantParams) -> CartPoleConstants:
        cart, body = p.links[:2]
        return cls(
            cart.mass,
            body.mass,
            body.inertia[1],
            math.dist(body.com, (0.0, 0.0, 0.0)),
            p.joints[0].friction.viscous,
            p.gravity,
        )

    @property
    def p(self) -> float:
        """``p = I (M + m) + M m l^2`` (eq. 2.8)."""
        return self.I * (self.M + self.m) + self.M * self.m * self.l**2


def cartpole_eq_2_1(c: CartPoleConstants, theta: float, theta_d: float, x_d: float, F: float) -> tuple[float, float]:
    """``(x'', theta'')`` of eqs. 2.1-2.2 (A.5-A.6), ``theta`` from hanging down."""
    s, co = math.sin(theta), math.cos(theta)
    A = np.array([[c.M + c.m, c.m * c.l * co], [c.m * c.l * co, c.I + c.m * c.l**2]])
    b = np.array([F - c.f * x_d + c.m * c.l * theta_d**2 * s, -c.m * c.g * c.l * s])
    xdd, tdd = np.linalg.solve(A, b)
    return float(xdd), float(tdd)


def cartpole_eq_2_7(c: CartPoleConstants) -> tuple[np.ndarray, np.ndarray]:
    """``A``, ``B`` of eqs. 2.5-2.8, state ``(x, x', psi, psi')``."""
    p, I, M, m, l, f, g = c.p, c.I, c.M, c.m, c.l, c.f, c.g  # noqa: E741
    A = np.array(
        [
            [0, 1, 0, 0],
            [0, -(I + m * l**2) * f / p, m**2 * g * l**2 / p, 0],
            [0, 0, 0, 1],
            [0, -m * l * f / p, m * g * l * (M + m) / p, 0],
        ]
    )
    B = np.array([[0.0], [(I + m * l**2) / p], [0.0], [m * l / p]])
    return A, B


def printed_eq_4_1(p: PlantParams) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 4.1 as printed (``document_model``), state ``(x, x', psi, psi')``."""
    k = p.constant
    A = np.array([[0, 1, 0, 0], [0, k("A22"), k("A23"), 0], [0, 0, 0, 1], [0, k("A42"), k("A43"), 0]], dtype=float)
    B = np.array([[0.0], [k("B2")], [0.0], [k("B4")]])
    return A, B


def to_thesis_order(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """manip's state ``(x, theta, x', theta')`` reordered to the thesis's ``(x, x', psi, psi')``."""
    order = [0, 2, 1, 3]
    return A[np.ix_(order, order)], B[order]


# --------------------------------------------------------------------------- ECP 505, eqs. 7.1-9/10


@dataclasses.dataclass(frozen=True)
class ECP505Constants:
    """The handout's symbols (Table 7.1-1, eqs. 7.1-1 to 7.1-4, 7.2-13) from a plant file's
    ``document_model``: ``m1``, ``m2`` [kg], ``l_o``, ``l_c``, ``l_w2`` [m] (``l_c`` and
    ``l_w2`` signed, positive towards the sliding rod), ``J_star`` = J* [kg m^2] (eq. 7.1-17)."""

    m1: float
    m2: float
    l_o: float
    l_c: float
    l_w2: float
    J_star: float

    @classmethod
    def of(cls, p: PlantParams, balance_weights: bool = True) -> ECP505Constants:
        """``balance_weights=False``: with m_w2 removed (§7.3.2's hanging test)."""
        k = p.constant
        m_w2 = k("m_w2") if balance_weights else 0.0
        m1, m2 = k("m_1o") + k("m_w1"), k("m_2o") + m_w2  # eqs. 7.1-1, 7.1-2
        l_w2 = -(k("t_plus_half_l_b") + k("l_t"))  # eq. 7.1-3
        l_c = (m_w2 * l_w2 + k("m_2o") * k("l_co")) / m2  # eq. 7.2-13
        J_star = k("J_o_star") + m_w2 * l_w2**2  # eqs. 7.1-4, 7.1-17: J_oe - m1 l_o^2
        return cls(m1, m2, k("l_o"), l_c, l_w2, J_star)

    @property
    def J_oe(self) -> float:
        """The moment of inertia about the pivot at x = 0 (eq. 7.1-4)."""
        return self.J_star + self.m1 * self.l_o**2


def ecp505_eqs_7_1_9_10(c: ECP505Constants, g: float, x, theta, xd, thetad, xdd, thetadd) -> tuple[float, float]:
    """The force F on the sliding rod (eq. 7.1-9) and the torque about the pivot (eq. 7.1-10,
    zero in the handout: nothing drives the pendulum) that the motion takes [N, N m]."""
    J_o = c.J_star + c.m1 * x**2 + c.m1 * c.l_o**2  # eq. 7.1-6, with J_1 + J_2 + m_2 l_c^2 = J* (eq. 7.2-5)
    m1, l_o = c.m1, c.l_o
    force = m1 * xdd + m1 * l_o * thetadd - m1 * x * thetad**2 - m1 * g * math.sin(theta)
    torque = (
        m1 * l_o * xdd
        + J_o * thetadd
        + 2 * m1 * x * xd * thetad
        - (m1 * l_o + c.m2 * c.l_c) * g * math.sin(theta)
        - m1 * g * x * math.cos(theta)
    )
    return float(force), float(torque)
