"""The analytic inverse kinematics of a batch of targets, compiled (numba): one loop over
the targets with the same formulas, the same four solutions and the same choice as the
scalar :func:`manip.model.kinematics.solve_ik` (tests hold each the other's oracle).
Imported on first use, so ``import manip`` does not load numba.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: codes of the reasons (kinematics._BATCH_REASONS)
OK, NOT_FINITE, TOO_FAR, TOO_NEAR, LIMITS, ELBOW = 0, 1, 2, 3, 4, 5


@njit(cache=True, nogil=True)
def _wrap(angle):
    """into (-pi, pi]; alpha +- beta leaves it by up to pi."""
    if angle > math.pi:
        return angle - 2 * math.pi
    if angle <= -math.pi:
        return angle + 2 * math.pi
    return angle


@njit(cache=True, nogil=True)
def _into_limits(angle, lower, upper):
    """One turn back into [lower, upper] when that lands inside."""
    turn = 2 * math.pi
    if angle > upper and angle - turn >= lower:
        angle -= turn
    if angle < lower and angle + turn <= upper:
        angle += turn
    return angle


@njit(cache=True, nogil=True)
def solve(P, L1, L2, L3, band, lower, upper, tol, axis_tol, near, use_near, elbow, q, S, within, code):
    """Targets P (N, 3) [m] into q (N, 3) [rad], S (N, 4, 3) (front-up, front-down,
    back-up, back-down), within (N, 4) and code (N,) (OK or the reason's code).
    ``near`` (R, 3) with R = 1 or N when ``use_near``; ``elbow``: 0 either, 1 up, 2 down."""
    N = P.shape[0]
    lo1, lo2, lo3 = lower[0] - tol, lower[1] - tol, lower[2] - tol
    hi1, hi2, hi3 = upper[0] + tol, upper[1] + tol, upper[2] + tol
    q2s = np.empty(4)
    dist = np.empty(4)
    allowed = np.empty(4, dtype=np.bool_)
    for i in range(N):
        x, y, z = P[i, 0], P[i, 1], P[i, 2]
        p = math.sqrt(x * x + y * y)
        h = L1 - z
        c = math.sqrt(p * p + h * h)
        finite = math.isfinite(c)
        too_far = c > L2 + L3 + band
        too_near = c < abs(L2 - L3) + band
        exists = finite and not too_far and not too_near
        half = 0.5 * (L2 + L3 + c)
        sc = max(half - c, 0.0)
        s2 = max(half - L2, 0.0)
        s3 = max(half - L3, 0.0)
        beta = 2.0 * math.atan2(math.sqrt(s2 * sc), math.sqrt(half * s3))
        gamma = 2.0 * math.atan2(math.sqrt(half * sc), math.sqrt(s2 * s3))
        straight = gamma == 0.0
        r = i if near.shape[0] > 1 else 0
        if p > axis_tol:
            q1 = math.atan2(y, x)
            q1b = q1 - math.pi if q1 > 0 else q1 + math.pi
        else:  # on the axis q1 is free: keep the present one
            q1 = min(max(near[r, 0], lower[0]), upper[0]) if use_near else 0.0
            q1b = q1
        q1b = _into_limits(q1b, lower[0], upper[0])
        q1 = _into_limits(q1, lower[0], upper[0])
        a = math.atan2(p, h)
        q2s[0], q2s[1], q2s[2], q2s[3] = _wrap(a + beta), _wrap(a - beta), _wrap(-a + beta), _wrap(-a - beta)
        ok1f = lo1 <= q1 <= hi1
        ok1b = lo1 <= q1b <= hi1
        ok3u = gamma <= -lo3 and -gamma <= hi3
        ok3d = lo3 <= gamma <= hi3
        any_within = False
        for k in range(4):
            base = exists if k % 2 == 0 else exists and not straight
            w = base and (ok1f if k < 2 else ok1b) and lo2 <= q2s[k] <= hi2 and (ok3u if k % 2 == 0 else ok3d)
            within[i, k] = w
            any_within = any_within or w
            allowed[k] = w
            if elbow == 1 and k % 2 == 1:
                allowed[k] = w and straight
            elif elbow == 2 and k % 2 == 0:
                allowed[k] = w and straight
        success = allowed[0] or allowed[1] or allowed[2] or allowed[3]
        pick = 3
        if not use_near:
            for k in range(4):
                if allowed[k]:
                    pick = k
                    break
        else:
            e1f, e1b = (q1 - near[r, 0]) ** 2, (q1b - near[r, 0]) ** 2
            e3u, e3d = (gamma + near[r, 2]) ** 2, (gamma - near[r, 2]) ** 2
            best = np.inf
            for k in range(4):
                if allowed[k]:
                    dist[k] = (e1f if k < 2 else e1b) + (q2s[k] - near[r, 1]) ** 2 + (e3u if k % 2 == 0 else e3d)
                else:
                    dist[k] = np.inf
                best = min(best, dist[k])
            for k in range(4):
                if dist[k] == best:
                    pick = k
                    break
        if success:
            q[i, 0] = q1 if pick < 2 else q1b
            q[i, 1] = q2s[pick]
            q[i, 2] = -gamma if pick % 2 == 0 else gamma
        else:
            q[i, 0] = q[i, 1] = q[i, 2] = np.nan
        for k in range(4):
            if not exists or (straight and k % 2 == 1):
                S[i, k, 0] = S[i, k, 1] = S[i, k, 2] = np.nan
            else:
                S[i, k, 0] = q1 if k < 2 else q1b
                S[i, k, 1] = q2s[k]
                S[i, k, 2] = -gamma if k % 2 == 0 else gamma
        if not finite:
            code[i] = NOT_FINITE
        elif too_far:
            code[i] = TOO_FAR
        elif too_near:
            code[i] = TOO_NEAR
        elif success:
            code[i] = OK
        else:
            code[i] = ELBOW if any_within else LIMITS
