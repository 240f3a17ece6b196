"""Analytic kinematics of the RRR arm, in the convention of parameters.md §3.

Pure functions of plain numbers: no Pinocchio, no I/O. ``q`` is (3,) or (N, 3) [rad],
points are (3,) or (N, 3) [m] in the world frame (z up, origin on the base axis at
table height). q = 0 hangs the arm straight down:

>>> tool_point(0.485, 0.18, 0.18, [0.0, 0.0, 0.0]).round(6).tolist()
[0.0, 0.0, 0.125]
>>> tool_point(0.485, 0.18, 0.18, [0.0, math.pi / 2, 0.0]).round(6).tolist()
[0.36, 0.0, 0.485]
"""

from __future__ import annotations

import math
import types
from collections.abc import Sequence

import numpy as np

from manip.errors import InputError

ELBOWS = ("up", "down")
"""``up``: q3 <= 0, the thesis's branch (q2 = alpha + beta); ``down``: q3 >= 0."""

REACHES = ("front", "back")
"""``front``: q1 = atan2(y, x); ``back``: q1 + pi with the arm swung over the column."""

FloatVector = Sequence[float] | np.ndarray
"""A vector of floats: a sequence or a 1-D array (joint angles [rad], a point [m], limits)."""

_AXIS_TOL = 1e-12  # [m] a target closer than this to the column axis leaves q1 free
_LIMIT_TOL = 1e-12  # [rad] slack on the joint limits for round-off
_ELBOW_CODE = {None: 0, "up": 1, "down": 2}  # ik_kernel.solve's elbow argument


def arm_points(L1: float, L2: float, L3: float, q1: float, q2: float, q3: float) -> tuple[float, ...]:
    """The tool point and the elbow [m] at pose (q1, q2, q3) [rad]: ``(x, y, z)`` of the tool
    then of the elbow (parameters.md §3)::

        r_elbow = L2 sin q2,   z_elbow = L1 - L2 cos q2
        r_tool = r_elbow + L3 sin(q2 + q3),   z_tool = z_elbow - L3 cos(q2 + q3)
        (x, y) = r (cos q1, sin q1)

    The arm's forward kinematics, written once: the analytic FK (:func:`tool_point`, one pose
    or a batch), the keep-outs (:mod:`manip.model.keepouts`) and the clearance kernel (this
    function compiled) all call it, and the firmware's ``arm_points`` is generated from it
    (``manip_geometry.h``, :func:`manip.arm.firmware_codegen.geometry_header`: this code run
    on sympy's symbols), held to it by ``tests/firmware/test_firmware.py``. Written in plain
    arithmetic and ``math.sin`` / ``math.cos`` only, for all three to run it.

    >>> [round(v, 6) for v in arm_points(0.485, 0.18, 0.18, 0.0, math.pi / 2, 0.0)]
    [0.36, 0.0, 0.485, 0.18, 0.0, 0.485]
    """
    c1, s1 = math.cos(q1), math.sin(q1)
    r_elbow = L2 * math.sin(q2)
    r_tool = r_elbow + L3 * math.sin(q2 + q3)
    z_elbow = L1 - L2 * math.cos(q2)
    z_tool = z_elbow - L3 * math.cos(q2 + q3)
    return r_tool * c1, r_tool * s1, z_tool, r_elbow * c1, r_elbow * s1, z_elbow


#: :func:`arm_points` on arrays of poses: the same code, its ``math`` numpy's ufuncs
_arm_points_of_arrays = types.FunctionType(
    arm_points.__code__, arm_points.__globals__ | {"math": types.SimpleNamespace(cos=np.cos, sin=np.sin)}
)


def tool_point(L1: float, L2: float, L3: float, q: FloatVector) -> np.ndarray:
    """Tool point [m], (3,) or (N, 3), of joint angles q [rad], (3,) or (N, 3)
    (:func:`arm_points`)."""
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        return np.array(arm_points(L1, L2, L3, float(q[0]), float(q[1]), float(q[2]))[:3])
    x, y, z, *_ = _arm_points_of_arrays(L1, L2, L3, q[..., 0], q[..., 1], q[..., 2])
    return np.stack([x, y, z], axis=-1)


def tool_jacobian(L1: float, L2: float, L3: float, q: FloatVector) -> np.ndarray:
    """d(tool point)/dq, (3, 3) [m/rad], for one q (3,).

    >>> J = tool_jacobian(0.485, 0.18, 0.18, [0.0, 0.0, 0.0])
    >>> (J.round(3) + 0.0).tolist()  # at rest only the shoulder and elbow move the tool, along +x
    [[0.0, 0.36, 0.18], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    """
    q1, q2, q3 = (float(v) for v in q)
    s1, c1 = math.sin(q1), math.cos(q1)
    s2, c2 = math.sin(q2), math.cos(q2)
    s23, c23 = math.sin(q2 + q3), math.cos(q2 + q3)
    p = L2 * s2 + L3 * s23
    dp2, dp3 = L2 * c2 + L3 * c23, L3 * c23
    return np.array(
        [
            [-p * s1, dp2 * c1, dp3 * c1],
            [p * c1, dp2 * s1, dp3 * s1],
            [0.0, p, L3 * s23],
        ]
    )


def tool_jacobians(L1: float, L2: float, L3: float, q: np.ndarray) -> np.ndarray:
    """Tool-point Jacobians (N, 3, 3) [m/rad] of q (N, 3): :func:`tool_jacobian` vectorised."""
    q1, q2, q3 = q[:, 0], q[:, 1], q[:, 2]
    s1, c1 = np.sin(q1), np.cos(q1)
    s2, c2 = np.sin(q2), np.cos(q2)
    s23, c23 = np.sin(q2 + q3), np.cos(q2 + q3)
    p = L2 * s2 + L3 * s23
    dp2, dp3 = L2 * c2 + L3 * c23, L3 * c23
    J = np.empty((len(q), 3, 3))
    J[:, 0] = np.stack([-p * s1, dp2 * c1, dp3 * c1], axis=1)
    J[:, 1] = np.stack([p * c1, dp2 * s1, dp3 * s1], axis=1)
    J[:, 2] = np.stack([np.zeros_like(p), p, L3 * s23], axis=1)
    return J


def dh_transform(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Standard DH link transform Rz(theta) Tz(d) Tx(a) Rx(alpha), (4, 4)."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def dh_frames(rows, q: FloatVector) -> list[np.ndarray]:
    """``T_base_i`` for i = 1..n, the product of the DH transforms, each (4, 4).

    ``rows`` are :class:`manip.model.params.DHRow` (``theta = q + theta_offset``).
    """
    T = np.eye(4)
    frames = []
    for row, qi in zip(rows, q):
        T = T @ dh_transform(float(qi) + row.theta_offset, row.d, row.a, row.alpha)
        frames.append(T)
    return frames


def dh_tool_point(rows, q: FloatVector) -> np.ndarray:
    """Tool point (3,) [m] as the origin of the last DH frame."""
    return dh_frames(rows, q)[-1][:3, 3].copy()


# --------------------------------------------------------------------------- inverse


class IKSolution:
    """Result of an inverse-kinematics query; never raises on a bad target.

    Single target: ``q`` (3,) [rad] (NaN when ``success`` is False), ``success`` bool,
    ``reason`` a sentence ('' on success), ``solutions`` (k, 3) every geometric
    solution found (k = 0, 1, 2 or 4; within limits or not), ``within_limits`` (k,).
    Batch of N targets: ``q`` (N, 3), ``success`` (N,), ``reason`` (N,) of str,
    ``solutions`` (N, 4, 3) NaN-padded, ``within_limits`` (N, 4).

    A light class rather than a dataclass: a single IK call costs a few microseconds
    and building the arrays of ``solutions`` is deferred until they are asked for.
    """

    __slots__ = ("q", "success", "reason", "_solutions", "_within")

    def __init__(self, q: np.ndarray, success, reason, solutions, within_limits):
        self.q = q
        self.success = success
        self.reason = reason
        self._solutions = solutions
        self._within = within_limits

    @property
    def solutions(self) -> np.ndarray:
        if not isinstance(self._solutions, np.ndarray):
            self._solutions = np.array(self._solutions, dtype=float).reshape(-1, 3)
        return self._solutions

    @property
    def within_limits(self) -> np.ndarray:
        if not isinstance(self._within, np.ndarray):
            self._within = np.array(self._within, dtype=bool)
        return self._within

    def __bool__(self) -> bool:  # truthy only if every target was solved
        return bool(np.all(self.success))

    def __repr__(self) -> str:
        return f"IKSolution(q={self.q!r}, success={self.success!r}, reason={self.reason!r})"


_NAN3 = (math.nan, math.nan, math.nan)
#: [rad] a q_near (the pose a solution should be near) beyond this is no pose but a typing error
Q_NEAR_BOUND = 100.0


def _beyond_reach(distance: float, reach: float) -> str:
    """The reason, with digits enough to show the excess (a target 2 um out must not read
    "0.3600 m, more than 0.3600 m")."""
    excess = distance - reach
    if excess >= 1e3:  # (a target a kilometre or 1e308 m away: no digits to show, no overflow)
        return f"out of reach: the target is {distance:.4g} m from the shoulder, far beyond L2 + L3 = {reach:.4f} m"
    digits = max(4, int(math.ceil(-math.log10(excess))) + 1) if excess > 0 else 4
    size = f"{excess:.{digits}f} m"  # (in metres like the rest: mm beside m misread)
    return (
        f"out of reach: the target is {distance:.{digits}f} m from the shoulder, "
        f"{size} more than L2 + L3 = {reach:.{digits}f} m"
    )


def _fail(reason: str, solutions=(), within=()) -> IKSolution:
    return IKSolution(np.array(_NAN3), False, reason, solutions, within)


def _into_limits(angle: float, lower: float, upper: float) -> float:
    """``angle`` or its twin a turn away, whichever lies in [lower, upper] (else ``angle``)."""
    if angle > upper and angle - 2 * math.pi >= lower:
        return angle - 2 * math.pi
    if angle < lower and angle + 2 * math.pi <= upper:
        return angle + 2 * math.pi
    return angle


def solve_ik(
    L1: float,
    L2: float,
    L3: float,
    band: float,
    lower: FloatVector,
    upper: FloatVector,
    target: FloatVector,
    q_near: FloatVector | None = None,
    elbow: str | None = None,
    joint_names: Sequence[str] = ("q1", "q2", "q3"),
) -> IKSolution:
    """Analytic IK of one tool point (eq. 5.14-5.20, with atan2, parameters.md §3).

    Finds every solution (front/back reach x elbow up/down), keeps those within the
    joint limits ``lower``/``upper`` (3,) [rad] and of the requested ``elbow``, and
    returns the one closest to ``q_near`` — or, without ``q_near``, the first in the
    order front-up (the thesis's branch), front-down, back-up, back-down. A target
    up to ``band`` [m] beyond full stretch gets the straight arm (eq. 5.18-5.20);
    inside full stretch the solution is exact, no band needed.

    The scalar twin of the compiled batch (:func:`solve_ik_batch`, :mod:`manip.model.ik_kernel`):
    the same formulas on Python floats, for one target without loading numba (its first
    call in a process costs about a second; this costs microseconds). tests/model holds the
    two to the same solutions, choices and limits on random targets.

    >>> s = solve_ik(0.485, 0.18, 0.18, 1e-6, [-3, -2, -2.6], [3, 2, 2.6], [0.2, 0.1, 0.3])
    >>> s.success, s.q.round(4).tolist(), len(s.solutions)
    (True, [0.4636, 1.5128, -1.2663], 4)
    >>> solve_ik(0.485, 0.18, 0.18, 1e-6, [-3, -2, -2.6], [3, 2, 2.6], [1.0, 0, 0]).reason
    'out of reach: the target is 1.1114 m from the shoulder, 0.7514 m more than L2 + L3 = 0.3600 m'
    """
    if elbow is not None and elbow not in ELBOWS:
        raise InputError(f"elbow must be one of {ELBOWS} or None, got {elbow!r}")
    # Written out flat on purpose: this is the hot path of Cartesian planning (~4 us).
    x, y, z = target
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        return _fail(f"the target {[float(x), float(y), float(z)]} is not finite")
    if q_near is not None:
        n1, n2, n3 = q_near
        if not (math.isfinite(n1) and math.isfinite(n2) and math.isfinite(n3)):
            return _fail(f"q_near {[float(n1), float(n2), float(n3)]} is not finite")
        if max(abs(n1), abs(n2), abs(n3)) > Q_NEAR_BOUND:
            return _fail(f"q_near {[float(n1), float(n2), float(n3)]} rad is no pose (beyond {Q_NEAR_BOUND:g} rad)")
    p = math.hypot(x, y)  # (hypot: a target of 1e308 m overflows no square)
    h = L1 - z
    c = math.hypot(p, h)
    if c > L2 + L3 + band:
        return _fail(_beyond_reach(c, L2 + L3))
    fold = abs(L2 - L3)
    if c < fold + band:
        where = "at the shoulder itself (singular)" if fold < band else f"closer than |L2 - L3| = {fold:.4f} m"
        return _fail(f"out of reach: the target is {c:.4g} m from the shoulder, {where}")
    lo1, lo2, lo3 = lower
    hi1, hi2, hi3 = upper
    pi = math.pi
    if p > _AXIS_TOL:
        q1 = math.atan2(y, x)
        q1_back = q1 - pi if q1 > 0 else q1 + pi
        if q1 > hi1 or q1 < lo1:
            q1 = _into_limits(q1, lo1, hi1)
        if q1_back > hi1 or q1_back < lo1:
            q1_back = _into_limits(q1_back, lo1, hi1)
    else:  # on the column axis any q1 will do: keep the present one; "back" needs no turn
        q1 = q1_back = min(max(n1, lo1), hi1) if q_near is not None else 0.0
    # beta (eq. 5.16) and the elbow bend gamma = pi - interior angle (eq. 5.17), in the
    # half-angle (Heron) forms of the thesis's arccos expressions: exact to round-off up
    # to full stretch, where arccos loses half the digits. Beyond full stretch (within
    # the band only) s - c < 0 is clamped and both are 0: the straight arm.
    s = 0.5 * (L2 + L3 + c)
    sc, s2, s3 = max(s - c, 0.0), s - L2, s - L3
    beta = 2.0 * math.atan2(math.sqrt(s2 * sc), math.sqrt(s * s3))
    gamma = 2.0 * math.atan2(math.sqrt(s * sc), math.sqrt(s2 * s3))
    alpha = math.atan2(p, h)  # eq. 5.15; the back reach has -alpha
    tol = _LIMIT_TOL
    front_ok = lo1 - tol <= q1 <= hi1 + tol
    back_ok = lo1 - tol <= q1_back <= hi1 + tol
    if gamma == 0.0:  # eq. 5.18-5.20: straight elbow, one solution per reach
        sols = [(q1, alpha, 0.0), (q1_back, -alpha, 0.0)]
        elbows: tuple[str, ...] = ("both", "both")
        up_ok = down_ok = lo3 - tol <= 0.0 <= hi3 + tol
        oks: tuple[bool, ...] = (front_ok and up_ok, back_ok and up_ok)
    else:
        a = alpha + beta
        b = alpha - beta
        a = a - 2 * pi if a > pi else a
        b = b + 2 * pi if b <= -pi else b
        sols = [(q1, a, -gamma), (q1, b, gamma), (q1_back, -b, -gamma), (q1_back, -a, gamma)]
        elbows = ("up", "down", "up", "down")
        up_ok = lo3 - tol <= -gamma <= hi3 + tol
        down_ok = lo3 - tol <= gamma <= hi3 + tol
        oks = (front_ok and up_ok, front_ok and down_ok, back_ok and up_ok, back_ok and down_ok)
    within = [ok and lo2 - tol <= sol[1] <= hi2 + tol for ok, sol in zip(oks, sols)]
    best = None
    best_d = math.inf
    for k in range(len(sols)):
        if not within[k] or (elbow is not None and elbows[k] != elbow and elbows[k] != "both"):
            continue
        if q_near is None:
            best = sols[k]
            break
        s1, s2_, s3_ = sols[k]
        d = (s1 - n1) ** 2 + (s2_ - n2) ** 2 + (s3_ - n3) ** 2
        if d < best_d:
            best, best_d = sols[k], d
    if best is None:
        return _fail(_limits_reason(sols, within, elbow, lower, upper, joint_names), sols, within)
    return IKSolution(np.array(best), True, "", sols, within)


def _limits_reason(sols, within, elbow, lower, upper, names) -> str:
    if any(within):  # only the elbow filter can have removed them
        return f"no elbow-{elbow} solution within the joint limits (the other elbow has one)"
    worst = []
    for s in sols:
        for j in range(3):
            if not lower[j] - _LIMIT_TOL <= s[j] <= upper[j] + _LIMIT_TOL:
                over = max(lower[j] - s[j], s[j] - upper[j])
                worst.append((over, j, s[j]))
                break
    over, j, value = min(worst)
    return (
        f"outside the joint limits: all {len(sols)} solutions violate a limit; the nearest needs "
        f"{names[j]} = {value:.4f} rad, outside [{lower[j]:g}, {upper[j]:g}]"
    )


_BATCH_REASONS = np.array(
    [
        "",
        "the target is not finite",
        "out of reach: farther from the shoulder than L2 + L3",
        "out of reach: too close to the shoulder",
        "outside the joint limits: every solution violates a limit",
        "no solution of the requested elbow within the joint limits",
    ],
    dtype=object,
)


def _batch_targets(targets, elbow: str | None) -> np.ndarray:
    """The targets (N, 3) [m] as a C-contiguous float array, and the elbow, checked."""
    if elbow is not None and elbow not in ELBOWS:
        raise InputError(f"elbow must be one of {ELBOWS} or None, got {elbow!r}")
    P = np.ascontiguousarray(targets, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3:
        raise InputError(f"targets must have shape (N, 3), got {P.shape}")
    return P


def solve_ik_batch(
    L1: float,
    L2: float,
    L3: float,
    band: float,
    lower: FloatVector,
    upper: FloatVector,
    targets: np.ndarray,
    q_near: FloatVector | None = None,
    elbow: str | None = None,
) -> IKSolution:
    """Vectorised :func:`solve_ik` for targets (N, 3) [m]; ``q_near`` (3,) or (N, 3).

    Same solutions and choice as the single form; ``reason`` holds a short sentence
    per target. Solution order along axis 1: front-up, front-down, back-up, back-down.
    One compiled loop over the targets (:mod:`manip.model.ik_kernel`, ~0.12 us each); the
    scalar form stays for one target, without loading numba (0.4 s to import, against 2.5 s
    with the compiled kernel's load).
    """
    from manip.model import ik_kernel  # start-up: loading the compiled kernel takes 2 s; one target needs none

    P = _batch_targets(targets, elbow)
    n = P.shape[0]
    if q_near is None:
        near = np.zeros((1, 3))
    else:
        near = np.ascontiguousarray(q_near, dtype=float)
        if near.shape not in ((3,), (n, 3)):
            raise InputError(f"q_near must have shape (3,) or ({n}, 3), got {near.shape}")
        near = near.reshape(-1, 3)
    q = np.empty((n, 3))
    S = np.empty((n, 4, 3))
    within = np.empty((n, 4), dtype=bool)
    code = np.empty(n, dtype=np.intp)
    ik_kernel.solve(
        P,
        float(L1),
        float(L2),
        float(L3),
        float(band),
        np.asarray(lower, dtype=float),
        np.asarray(upper, dtype=float),
        _LIMIT_TOL,
        _AXIS_TOL,
        near,
        q_near is not None,
        _ELBOW_CODE[elbow],
        q,
        S,
        within,
        code,
    )
    return IKSolution(q, code == 0, _BATCH_REASONS[code], S, within)
