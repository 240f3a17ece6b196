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
from dataclasses import dataclass
from typing import Sequence

import numpy as np

ELBOWS = ("up", "down")
"""``up``: q3 <= 0, the thesis's branch (q2 = alpha + beta); ``down``: q3 >= 0."""

REACHES = ("front", "back")
"""``front``: q1 = atan2(y, x); ``back``: q1 + pi with the arm swung over the column."""

_AXIS_TOL = 1e-12  # [m] a target closer than this to the column axis leaves q1 free
_LIMIT_TOL = 1e-12  # [rad] slack on the joint limits for round-off


def tool_point(L1: float, L2: float, L3: float, q: Sequence[float] | np.ndarray) -> np.ndarray:
    """Tool point [m], (3,) or (N, 3), of joint angles q [rad], (3,) or (N, 3).

    p = L2 sin q2 + L3 sin(q2 + q3), z = L1 - L2 cos q2 - L3 cos(q2 + q3),
    x = p cos q1, y = p sin q1  (parameters.md §3).
    """
    q = np.asarray(q, dtype=float)
    q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2]
    p = L2 * np.sin(q2) + L3 * np.sin(q2 + q3)
    z = L1 - L2 * np.cos(q2) - L3 * np.cos(q2 + q3)
    return np.stack([p * np.cos(q1), p * np.sin(q1), z], axis=-1)


def tool_jacobian(L1: float, L2: float, L3: float, q: Sequence[float]) -> np.ndarray:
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


def dh_frames(rows, q: Sequence[float]) -> list[np.ndarray]:
    """``T_base_i`` for i = 1..n, the product of the DH transforms, each (4, 4).

    ``rows`` are :class:`manip.params.DHRow` (``theta = q + theta_offset``).
    """
    T = np.eye(4)
    frames = []
    for row, qi in zip(rows, q):
        T = T @ dh_transform(float(qi) + row.theta_offset, row.d, row.a, row.alpha)
        frames.append(T)
    return frames


def dh_tool_point(rows, q: Sequence[float]) -> np.ndarray:
    """Tool point (3,) [m] as the origin of the last DH frame."""
    return dh_frames(rows, q)[-1][:3, 3].copy()


# --------------------------------------------------------------------------- inverse


@dataclass(frozen=True)
class IKSolution:
    """Result of an inverse-kinematics query; never raises on a bad target.

    Single target: ``q`` (3,) [rad] (NaN when ``success`` is False), ``success`` bool,
    ``reason`` a sentence ('' on success), ``solutions`` (k, 3) every geometric
    solution found (k = 0, 1, 2 or 4; within limits or not), ``within_limits`` (k,).
    Batch of N targets: ``q`` (N, 3), ``success`` (N,), ``reason`` (N,) of str,
    ``solutions`` (N, 4, 3) NaN-padded, ``within_limits`` (N, 4).
    """

    q: np.ndarray
    success: bool | np.ndarray
    reason: str | np.ndarray
    solutions: np.ndarray
    within_limits: np.ndarray

    def __bool__(self) -> bool:  # an IKSolution is truthy only if every target was solved
        return bool(np.all(self.success))


_NAN3 = (math.nan, math.nan, math.nan)


def _fail(reason: str, solutions=(), within=()) -> IKSolution:
    return IKSolution(
        np.array(_NAN3),
        False,
        reason,
        np.array(solutions, dtype=float).reshape(-1, 3),
        np.array(within, dtype=bool),
    )


def _wrap(angle: float) -> float:
    """``angle`` [rad] into (-pi, pi]; alpha +- beta can leave it by up to pi."""
    if angle > math.pi:
        return angle - 2 * math.pi
    if angle <= -math.pi:
        return angle + 2 * math.pi
    return angle


def _into_limits(angle: float, lower: float, upper: float) -> float:
    """``angle`` or its twin a turn away, whichever lies in [lower, upper] (else ``angle``)."""
    if angle > upper and angle - 2 * math.pi >= lower:
        return angle - 2 * math.pi
    if angle < lower and angle + 2 * math.pi <= upper:
        return angle + 2 * math.pi
    return angle


def _shoulder_and_elbow_angles(L2: float, L3: float, c: float) -> tuple[float, float]:
    """beta (eq. 5.16) and the elbow bend gamma = pi - interior angle (eq. 5.17) [rad].

    Half-angle (Heron) forms of the thesis's arccos expressions: exact to round-off up
    to full stretch, where arccos loses half the digits. Beyond full stretch (only
    within the singular band, eq. 5.18-5.20) both are 0: the arm is straight.
    """
    s = 0.5 * (L2 + L3 + c)
    sc, s2, s3 = max(s - c, 0.0), s - L2, s - L3
    beta = 2.0 * math.atan2(math.sqrt(s2 * sc), math.sqrt(s * s3))
    gamma = 2.0 * math.atan2(math.sqrt(s * sc), math.sqrt(s2 * s3))
    return beta, gamma


def solve_ik(
    L1: float,
    L2: float,
    L3: float,
    band: float,
    lower: Sequence[float],
    upper: Sequence[float],
    target: Sequence[float],
    q_near: Sequence[float] | None = None,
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

    >>> s = solve_ik(0.485, 0.18, 0.18, 1e-6, [-3, -2, -2.6], [3, 2, 2.6], [0.2, 0.1, 0.3])
    >>> s.success, s.q.round(4).tolist(), len(s.solutions)
    (True, [0.4636, 1.5128, -1.2663], 4)
    >>> solve_ik(0.485, 0.18, 0.18, 1e-6, [-3, -2, -2.6], [3, 2, 2.6], [1.0, 0, 0]).reason
    'out of reach: the target is 1.1114 m from the shoulder, more than L2 + L3 = 0.3600 m'
    """
    if elbow is not None and elbow not in ELBOWS:
        raise ValueError(f"elbow must be one of {ELBOWS} or None, got {elbow!r}")
    x, y, z = (float(v) for v in target)
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        return _fail(f"the target {[x, y, z]} is not finite")
    if q_near is not None:
        n1, n2, n3 = (float(v) for v in q_near)
        if not (math.isfinite(n1) and math.isfinite(n2) and math.isfinite(n3)):
            return _fail(f"q_near {[n1, n2, n3]} is not finite")
    p = math.hypot(x, y)
    h = L1 - z
    c = math.hypot(p, h)
    stretch = L2 + L3
    if c > stretch + band:
        return _fail(f"out of reach: the target is {c:.4f} m from the shoulder, more than L2 + L3 = {stretch:.4f} m")
    fold = abs(L2 - L3)
    if c < fold + band:
        return _fail(
            f"out of reach: the target is {c:.4g} m from the shoulder, "
            f"{'at the shoulder itself (singular)' if fold < band else f'closer than |L2 - L3| = {fold:.4f} m'}"
        )
    if p > _AXIS_TOL:
        q1 = math.atan2(y, x)
    else:  # on the column axis: any q1 will do; keep the present one
        q1 = min(max(n1, lower[0]), upper[0]) if q_near is not None else 0.0
    beta, gamma = _shoulder_and_elbow_angles(L2, L3, c)
    if p > _AXIS_TOL:
        q1_back = _into_limits(q1 - math.pi if q1 > 0 else q1 + math.pi, lower[0], upper[0])
        q1 = _into_limits(q1, lower[0], upper[0])
    else:  # on the axis the mirrored ("back") solutions need no turn of the column
        q1_back = q1
    alpha_front = math.atan2(p, h)  # eq. 5.15
    alpha_back = math.atan2(-p, h)
    if gamma == 0.0:
        sols = ((q1, alpha_front, 0.0), (q1_back, alpha_back, 0.0))
        elbows = ("both", "both")
    else:
        sols = (
            (q1, _wrap(alpha_front + beta), -gamma),
            (q1, _wrap(alpha_front - beta), gamma),
            (q1_back, _wrap(alpha_back + beta), -gamma),
            (q1_back, _wrap(alpha_back - beta), gamma),
        )
        elbows = ("up", "down", "up", "down")
    lo1, lo2, lo3 = lower
    hi1, hi2, hi3 = upper
    within = tuple(
        lo1 - _LIMIT_TOL <= s[0] <= hi1 + _LIMIT_TOL
        and lo2 - _LIMIT_TOL <= s[1] <= hi2 + _LIMIT_TOL
        and lo3 - _LIMIT_TOL <= s[2] <= hi3 + _LIMIT_TOL
        for s in sols
    )
    best = None
    best_d = math.inf
    for s, ok, e in zip(sols, within, elbows):
        if not ok or (elbow is not None and e != elbow and e != "both"):
            continue
        if q_near is None:
            best = s
            break
        d = (s[0] - n1) ** 2 + (s[1] - n2) ** 2 + (s[2] - n3) ** 2
        if d < best_d:
            best, best_d = s, d
    if best is None:
        return _fail(_limits_reason(sols, within, elbow, lower, upper, joint_names), sols, within)
    return IKSolution(np.array(best), True, "", np.array(sols), np.array(within))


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


def _into_limits_batch(angle: np.ndarray, lower: float, upper: float) -> np.ndarray:
    """Vectorised :func:`_into_limits`."""
    turn = 2 * np.pi
    angle = np.where((angle > upper) & (angle - turn >= lower), angle - turn, angle)
    return np.where((angle < lower) & (angle + turn <= upper), angle + turn, angle)


def solve_ik_batch(
    L1: float,
    L2: float,
    L3: float,
    band: float,
    lower: Sequence[float],
    upper: Sequence[float],
    targets: np.ndarray,
    q_near: np.ndarray | None = None,
    elbow: str | None = None,
) -> IKSolution:
    """Vectorised :func:`solve_ik` for targets (N, 3) [m]; ``q_near`` (3,) or (N, 3).

    Same solutions and choice as the single form; ``reason`` holds a short sentence
    per target. Solution order along axis 1: front-up, front-down, back-up, back-down.
    """
    if elbow is not None and elbow not in ELBOWS:
        raise ValueError(f"elbow must be one of {ELBOWS} or None, got {elbow!r}")
    P = np.asarray(targets, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3:
        raise ValueError(f"targets must have shape (N, 3), got {P.shape}")
    n = P.shape[0]
    x, y, z = P[:, 0], P[:, 1], P[:, 2]
    finite = np.isfinite(P).all(axis=1)
    p = np.hypot(x, y)
    h = L1 - z
    c = np.hypot(p, h)
    stretch, fold = L2 + L3, abs(L2 - L3)
    too_far = c > stretch + band
    too_near = c < fold + band
    # half-angle forms of eq. 5.16-5.17 (see _shoulder_and_elbow_angles)
    half = 0.5 * (L2 + L3 + c)
    sc = np.maximum(half - c, 0.0)
    s2, s3 = np.maximum(half - L2, 0.0), np.maximum(half - L3, 0.0)
    beta = 2.0 * np.arctan2(np.sqrt(s2 * sc), np.sqrt(half * s3))
    gamma = 2.0 * np.arctan2(np.sqrt(half * sc), np.sqrt(s2 * s3))
    straight = gamma == 0.0  # eq. 5.18-5.20: one elbow solution only
    if q_near is not None:
        near = np.broadcast_to(np.asarray(q_near, dtype=float), (n, 3))
        q1_free = np.clip(near[:, 0], lower[0], upper[0])
    else:
        near = None
        q1_free = np.zeros(n)
    q1 = np.where(p > _AXIS_TOL, np.arctan2(y, x), q1_free)  # on the axis q1 is free
    off_axis = p > _AXIS_TOL
    q1_back = np.where(off_axis, _into_limits_batch(np.where(q1 > 0, q1 - np.pi, q1 + np.pi), lower[0], upper[0]), q1)
    q1 = _into_limits_batch(q1, lower[0], upper[0])
    a_front = np.arctan2(p, h)
    a_back = np.arctan2(-p, h)

    Q = np.empty((n, 4, 3))
    Q[:, 0, 0] = Q[:, 1, 0] = q1
    Q[:, 2, 0] = Q[:, 3, 0] = q1_back
    Q[:, 0, 1], Q[:, 1, 1] = a_front + beta, a_front - beta
    Q[:, 2, 1], Q[:, 3, 1] = a_back + beta, a_back - beta
    q2 = Q[:, :, 1]  # into (-pi, pi], as _wrap
    q2[q2 > np.pi] -= 2 * np.pi
    q2[q2 <= -np.pi] += 2 * np.pi
    Q[:, 0, 2] = Q[:, 2, 2] = -gamma
    Q[:, 1, 2] = Q[:, 3, 2] = gamma

    exists = np.broadcast_to((finite & ~too_far & ~too_near)[:, None], (n, 4)).copy()
    exists[:, 1] &= ~straight  # at full stretch the elbow-down solution is the elbow-up one
    exists[:, 3] &= ~straight
    lo = np.asarray(lower, dtype=float) - _LIMIT_TOL
    hi = np.asarray(upper, dtype=float) + _LIMIT_TOL
    within = exists & ((Q >= lo) & (Q <= hi)).all(axis=2)
    allowed = within.copy()
    if elbow == "up":
        allowed[:, 1] &= straight
        allowed[:, 3] &= straight
    elif elbow == "down":
        allowed[:, 0] &= straight
        allowed[:, 2] &= straight
    success = allowed.any(axis=1)
    if near is None:
        pick = np.argmax(allowed, axis=1)
    else:
        dist = ((Q - near[:, None, :]) ** 2).sum(axis=2)
        pick = np.argmin(np.where(allowed, dist, np.inf), axis=1)
    q = Q[np.arange(n), pick]
    q[~success] = np.nan
    Q[~exists] = np.nan

    code = np.zeros(n, dtype=np.intp)
    code[~success & within.any(axis=1)] = 5
    code[~success & ~within.any(axis=1)] = 4
    code[too_near] = 3
    code[too_far] = 2
    code[~finite] = 1
    return IKSolution(q, success, _BATCH_REASONS[code], Q, within)
