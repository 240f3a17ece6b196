"""Whether a joint's PID loop is stable at the device's rate: the bound on the gains a host may set.

The device's loop on one joint (:class:`JointLoop`), linearised about a hold (docs/protocol.md,
GAINS): the drive and the rotor as the device's own model has them (the stopping
feedforward's, eq. 5.13 — the links' inertia left out, so the loop gain is its highest), held
over each period T (zero-order hold, exact); the PID of ``firmware/core/pid.c`` on the
encoder's reading, its derivative on the measured speed filtered over the speed filter's time,
its integral plus the hold's learning (stiffened Kp / ``HOLD_INTEGRAL_TIME_S``), the hold's
stiffening on Kp. Five states a period: position, speed, integral, filtered speed, the last
reading.

Stable with a margin: the loop must stay stable with every gain doubled (``GAINS_MARGIN``),
the tracking loop and the hold's stiffened one alike: every root of its characteristic
polynomial strictly inside the unit circle. Its slow poles lie within 1e-3 of the circle (the
integrals, a rotor the back-EMF barely damps), so no estimate of the radius will do: the
polynomial about z = 1 in closed form (:func:`shifted_characteristic`), mapped to the left
half-plane and judged by Routh-Hurwitz (:func:`stable`), in single precision, as the device
judges it (``stiffening_taken`` in device.c).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from manip.constants import GAINS_COUNT_V, GAINS_MARGIN, HOLD_INTEGRAL_TIME_S, HOLD_STIFFENING


@dataclass(frozen=True)
class JointLoop:
    """One joint's loop as the device has it: its drive (manip_config.h's DRIVE_*: ohm_per_k
    [V/(N m)], rotor [kg m^2], gear, emf [V s/rad], viscous [N m s/rad], motor side), the
    period [s], the speed filter's time [s], the hold's integral time [s] and one encoder
    count [rad]."""

    ohm_per_k: float
    rotor: float
    gear: float
    emf: float
    viscous: float
    period: float
    speed_filter_s: float
    hold_integral_time_s: float
    count: float

    @classmethod
    def of(cls, params, j: int) -> JointLoop:
        """Joint ``j``'s loop on the device of ``params`` (a :class:`RobotParams`)."""
        joint = params.joints[j]
        d = joint.drive
        return cls(
            ohm_per_k=d.resistance / d.k_phi,
            rotor=d.rotor_inertia,
            gear=d.gear_ratio,
            emf=d.c_phi,
            viscous=d.viscous,
            period=1.0 / params.control.rate,
            speed_filter_s=params.control.derivative_filter_time_constant,
            hold_integral_time_s=HOLD_INTEGRAL_TIME_S,
            count=2 * math.pi / joint.encoder_resolution,
        )


def loop_matrix(loop: JointLoop, kp: float, ki: float, kd: float, stiffening: float = 1.0, hold: bool = False):
    """The closed loop's matrix (5, 5) over one period: x_{k+1} = A x_k for x = (q, dq,
    integral, filtered speed, last reading), about a hold at 0: what :func:`shifted_characteristic`
    is the characteristic polynomial of (the tests hold the two to each other's eigenvalues).
    ``stiffening`` multiplies Kp (the hold's); ``hold``: the hold's learning integral too."""
    a = 1.0 / (loop.ohm_per_k * loop.rotor * loop.gear)  # [rad/s^2 per V]
    b = (loop.ohm_per_k * loop.viscous + loop.emf) * loop.gear * a  # [1/s]
    T = loop.period
    decay = math.exp(-b * T)
    first = (1.0 - decay) / b if b > 0 else T  # the integral of exp(-b t) over the period
    second = (T - first) / b if b > 0 else 0.5 * T * T
    kp_loop = kp * stiffening
    ki_loop = ki + (kp_loop / loop.hold_integral_time_s if hold else 0.0)
    alpha = T / (loop.speed_filter_s + T)
    # the controller on x_k: s_k = (1 - alpha) s + alpha (q - q_prev) / T; u = -kp q + ki I - kd s_k
    s_row = np.array([alpha / T, 0.0, 0.0, 1.0 - alpha, -alpha / T])
    u_row = np.array([-kp_loop, 0.0, ki_loop, 0.0, 0.0]) - kd * s_row
    A = np.zeros((5, 5))
    A[0] = np.array([1.0, first, 0.0, 0.0, 0.0]) + a * second * u_row
    A[1] = np.array([0.0, decay, 0.0, 0.0, 0.0]) + a * first * u_row
    A[2] = np.array([-T, 0.0, 1.0, 0.0, 0.0])
    A[3] = s_row
    A[4] = np.array([1.0, 0.0, 0.0, 0.0, 0.0])
    return A


def bilinear(c: np.ndarray) -> np.ndarray:
    """The polynomial in w = mu / (mu + 2) of the polynomial ``c`` in mu (constant term first):
    (1 - w)^n c(2 w / (1 - w)). With mu = z - 1 it maps |z| < 1 onto Re(w) < 0."""
    n = len(c) - 1
    out = np.zeros(n + 1, dtype=c.dtype)
    for k in range(n + 1):
        for j in range(n - k + 1):
            out[k + j] += c[k] * (2.0**k) * math.comb(n - k, j) * (-1.0) ** j
    return out


def hurwitz(a: np.ndarray) -> bool:
    """Whether every root of the polynomial ``a`` (constant term first) has a negative real
    part: the Routh array's first column, all of one sign."""
    a = np.asarray(a)[::-1]  # highest first
    if a[0] < 0:
        a = -a
    n = len(a) - 1
    rows = [list(a[0::2]), list(a[1::2])]
    width = len(rows[0])
    rows = [r + [0.0] * (width + 1 - len(r)) for r in rows]
    for _ in range(n - 1):
        upper, lower = rows[-2], rows[-1]
        if not lower[0] > 0:
            return False
        rows.append([(lower[0] * upper[i + 1] - upper[0] * lower[i + 1]) / lower[0] for i in range(width)] + [0.0])
    return all(r[0] > 0 for r in rows[: n + 1])


def shifted_characteristic(
    loop: JointLoop, kp: float, ki: float, kd: float, stiffening: float = 1.0, hold: bool = False, dtype=np.float32
) -> np.ndarray:
    """The coefficients (6,) of det(mu I - (A - I)) for the loop of :func:`loop_matrix`, constant
    term first, in closed form (derived with sympy): every coefficient a sum of terms of one
    sign, so that single precision carries each to 1e-7 of itself. (Faddeev-LeVerrier in single
    precision misjudged 7 % of random gains near the circle; the slow poles lie within 1e-3 of
    it.) ``dtype``: the arithmetic's (the device's is float32)."""
    f = dtype
    T = f(loop.period)
    a = f(1.0) / (f(loop.ohm_per_k) * f(loop.rotor) * f(loop.gear))
    b = (f(loop.ohm_per_k) * f(loop.viscous) + f(loop.emf)) * f(loop.gear) * a
    dm1 = f(math.expm1(-float(b * T)))  # decay - 1
    fir = -dm1 / b if b > 0 else T
    sec = (T - fir) / b if b > 0 else f(0.5) * T * T
    E = fir * fir - dm1 * sec  # > 0: both terms of one sign
    p = f(kp) * f(stiffening)
    i = f(ki) + (p / f(loop.hold_integral_time_s) if hold else f(0.0))
    k = f(kd)
    al = T / (f(loop.speed_filter_s) + T)
    one = f(1.0)
    c0 = T * a * al * i * E
    c1 = a * (T * i * (al * E + al * sec + E) + al * p * E)
    c2 = (
        T * T * a * i * (al * sec + E + sec) + T * a * p * (al * E + al * sec + E) - T * al * dm1 + a * al * k * E
    ) / T
    c3 = (
        T * T * a * i * sec + T * a * p * (al * sec + E + sec) + T * al * (one - dm1) - T * dm1 + a * al * k * (E + sec)
    ) / T
    c4 = (T * a * p * sec + T * al - T * dm1 + T + a * al * k * sec) / T
    if i == 0:  # no integral: its state leaves the loop (a root mu = 0), a root z = 0 in its place
        return np.array([c1, c1 + c2, c2 + c3, c3 + c4, c4 + one, one], dtype=f)
    return np.array([c0, c1, c2, c3, c4, one], dtype=f)


def stable(c_mu: np.ndarray) -> bool:
    """Whether every root z = 1 + mu of the polynomial ``c_mu`` in mu (constant term first)
    lies strictly inside the unit circle: mapped to the left half-plane (:func:`bilinear`) and
    judged by Routh-Hurwitz, in the polynomial's own precision."""
    with np.errstate(all="ignore"):
        return bool(hurwitz(bilinear(np.asarray(c_mu))))


def stiffening_taken(loop: JointLoop, kp: float, ki: float, kd: float) -> float:
    """The hold's stiffening a joint's gains take — HOLD_STIFFENING, halved until the hold's
    loop takes it, down to 1 — or 0 when they take none: the loop stable at the device's rate
    with every gain x GAINS_MARGIN, tracking and holding, and quiet at the hold (one encoder
    count of error and of speed moves its voltage by GAINS_COUNT_V at most). ``stiffening_taken``
    in device.c: gains tuned far above the built-in ones hold stiffly with less stiffening."""
    f = np.float32
    m = f(GAINS_MARGIN)
    p, i, k = float(m * f(kp)), float(m * f(ki)), float(m * f(kd))  # exact in float32: rounded as the device's
    if not stable(shifted_characteristic(loop, p, i, k)):
        return 0.0
    alpha = f(loop.period) / (f(loop.speed_filter_s) + f(loop.period))
    count = f(loop.count)
    s = f(HOLD_STIFFENING)
    while s >= 1.0:
        quiet = f(kp) * s * count + f(kd) * alpha * count / f(loop.period) <= f(GAINS_COUNT_V)
        if quiet and stable(shifted_characteristic(loop, p, i, k, float(s), hold=True)):
            return float(s)
        s = s * f(0.5)
    return 0.0
