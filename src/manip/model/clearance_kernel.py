"""The distances between the arm's capsules and the world's shapes, compiled (numba).

One loop over poses and pairs. A capsule is a segment a-b [m] swept by a radius; the
distance of a capsule from a shape is the least signed distance of the shape from a point
of the segment, less the radius. Closed forms for capsule-capsule (closest points of two
segments), capsule-plane (the nearer end) and capsule-sphere (point to segment); for boxes
and vertical cylinders the signed distance along the segment is convex (that of a convex
solid along a line), and a golden-section search finds its least value to 1e-9 of the
segment's length. A box or cylinder farther than ``near`` beyond its pair's allowed
distance (by the bound of its enclosing ball) is not searched: its entry is that lower
bound, never more than the distance. Imported on first use (numba), as
:mod:`manip.model.ik_kernel`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from manip.model import kinematics
from manip.model.world import BOX, CAPSULE, CYLINDER, PLANE, SPHERE

RRR_ARM, SINGLE_LINK = 0, 1
"""The arm geometries the kernel places the links of (``kind`` of :func:`_segments`)."""

GOLDEN_STEPS = 44  #: 0.618^44 = 6e-10 of the segment's length
_INV_PHI = (math.sqrt(5.0) - 1.0) / 2.0


@njit(cache=True, nogil=True, inline="always")
def _point_segment(px, py, pz, ax, ay, az, ux, uy, uz):
    """Distance [m] of a point from the segment a + t u, t in [0, 1]."""
    uu = ux * ux + uy * uy + uz * uz
    t = 0.0
    if uu > 0.0:
        t = ((px - ax) * ux + (py - ay) * uy + (pz - az) * uz) / uu
        t = min(max(t, 0.0), 1.0)
    dx, dy, dz = px - (ax + t * ux), py - (ay + t * uy), pz - (az + t * uz)
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, nogil=True)
def _segment_segment(ax, ay, az, d1x, d1y, d1z, cx, cy, cz, d2x, d2y, d2z):
    """Least distance [m] between segments a + s d1 and c + t d2, s, t in [0, 1] (Ericson,
    Real-Time Collision Detection, 5.1.9), degenerate segments included."""
    rx, ry, rz = ax - cx, ay - cy, az - cz
    e1 = d1x * d1x + d1y * d1y + d1z * d1z
    e2 = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    eps = 1e-18
    if e1 <= eps and e2 <= eps:
        s = 0.0
        t = 0.0
    elif e1 <= eps:
        s = 0.0
        t = min(max(f / e2, 0.0), 1.0)
    else:
        cc = d1x * rx + d1y * ry + d1z * rz
        if e2 <= eps:
            t = 0.0
            s = min(max(-cc / e1, 0.0), 1.0)
        else:
            bb = d1x * d2x + d1y * d2y + d1z * d2z
            denom = e1 * e2 - bb * bb
            s = min(max((bb * f - cc * e2) / denom, 0.0), 1.0) if denom > 1e-12 * e1 * e2 else 0.0
            t = (bb * s + f) / e2
            if t < 0.0:
                t = 0.0
                s = min(max(-cc / e1, 0.0), 1.0)
            elif t > 1.0:
                t = 1.0
                s = min(max((bb - cc) / e1, 0.0), 1.0)
    px = rx + s * d1x - t * d2x
    py = ry + s * d1y - t * d2y
    pz = rz + s * d1z - t * d2z
    return math.sqrt(px * px + py * py + pz * pz)


@njit(cache=True, nogil=True, inline="always")
def _solid_sdf(code, w, j, x, y, z):
    """Signed distance [m] of a point from the box or vertical cylinder of world row j."""
    if code == BOX:
        cs, sn = math.cos(w[j, 6]), math.sin(w[j, 6])
        dx, dy = x - w[j, 0], y - w[j, 1]
        ex = abs(cs * dx + sn * dy) - w[j, 3]
        ey = abs(-sn * dx + cs * dy) - w[j, 4]
        ez = abs(z - w[j, 2]) - w[j, 5]
        ox, oy, oz = max(ex, 0.0), max(ey, 0.0), max(ez, 0.0)
        return math.sqrt(ox * ox + oy * oy + oz * oz) + min(max(ex, max(ey, ez)), 0.0)
    radial = math.sqrt((x - w[j, 0]) ** 2 + (y - w[j, 1]) ** 2) - w[j, 2]
    axial = abs(z - 0.5 * (w[j, 3] + w[j, 4])) - 0.5 * (w[j, 4] - w[j, 3])
    o1, o2 = max(radial, 0.0), max(axial, 0.0)
    return math.sqrt(o1 * o1 + o2 * o2) + min(max(radial, axial), 0.0)


@njit(cache=True, nogil=True)
def _segment_solid(code, w, j, ax, ay, az, ux, uy, uz):
    """Least signed distance [m] of a box or cylinder (world row j) from the points of the
    segment a + t u, by golden-section search (the distance is convex along it)."""
    lo, hi = 0.0, 1.0
    t1 = hi - _INV_PHI * (hi - lo)
    t2 = lo + _INV_PHI * (hi - lo)
    f1 = _solid_sdf(code, w, j, ax + t1 * ux, ay + t1 * uy, az + t1 * uz)
    f2 = _solid_sdf(code, w, j, ax + t2 * ux, ay + t2 * uy, az + t2 * uz)
    for _ in range(GOLDEN_STEPS):
        if f1 <= f2:
            hi = t2
            t2, f2 = t1, f1
            t1 = hi - _INV_PHI * (hi - lo)
            f1 = _solid_sdf(code, w, j, ax + t1 * ux, ay + t1 * uy, az + t1 * uz)
        else:
            lo = t1
            t1, f1 = t2, f2
            t2 = lo + _INV_PHI * (hi - lo)
            f2 = _solid_sdf(code, w, j, ax + t2 * ux, ay + t2 * uy, az + t2 * uz)
    best = min(f1, f2)
    best = min(best, _solid_sdf(code, w, j, ax, ay, az))
    return min(best, _solid_sdf(code, w, j, ax + ux, ay + uy, az + uz))


@njit(cache=True, nogil=True)
def _segment_box(w, j, ax, ay, az, vx, vy, vz, ts):
    """Least signed distance [m] of the box of world row j from the segment a + t v: exact
    when they do not meet (the squared distance is a convex quadratic between the t where a
    coordinate crosses a face's plane), else the golden-section search's. ts: scratch (8,)."""
    cs, sn = math.cos(w[j, 6]), math.sin(w[j, 6])
    dx, dy = ax - w[j, 0], ay - w[j, 1]
    p0x, p0y, p0z = cs * dx + sn * dy, -sn * dx + cs * dy, az - w[j, 2]
    ux, uy, uz = cs * vx + sn * vy, -sn * vx + cs * vy, vz
    hx, hy, hz = w[j, 3], w[j, 4], w[j, 5]
    lo, hi = 0.0, 1.0  # the segment clipped by the three slabs: do they meet?
    for p, u, h in ((p0x, ux, hx), (p0y, uy, hy), (p0z, uz, hz)):
        if abs(u) < 1e-300:
            if abs(p) > h:
                lo, hi = 1.0, 0.0
        else:
            t1, t2 = (-h - p) / u, (h - p) / u
            lo, hi = max(lo, min(t1, t2)), min(hi, max(t1, t2))
    if lo <= hi:
        return _segment_solid(BOX, w, j, ax, ay, az, vx, vy, vz)
    m = 0
    for p, u, h in ((p0x, ux, hx), (p0y, uy, hy), (p0z, uz, hz)):
        if abs(u) > 1e-300:
            for side in (-1.0, 1.0):
                t = (side * h - p) / u
                if 0.0 < t < 1.0:
                    ts[m] = t
                    m += 1
    ts[m] = 0.0
    ts[m + 1] = 1.0
    m += 2
    for a in range(1, m):  # insertion sort of at most 8
        x = ts[a]
        b = a - 1
        while b >= 0 and ts[b] > x:
            ts[b + 1] = ts[b]
            b -= 1
        ts[b + 1] = x
    best = np.inf
    for k in range(m - 1):
        mid = 0.5 * (ts[k] + ts[k + 1])
        num, den = 0.0, 0.0
        for p, u, h in ((p0x, ux, hx), (p0y, uy, hy), (p0z, uz, hz)):
            x = p + mid * u
            if x > h:
                num += (p - h) * u
                den += u * u
            elif x < -h:
                num += (p + h) * u
                den += u * u
        t = ts[k] if den <= 0.0 else min(max(-num / den, ts[k]), ts[k + 1])
        total = 0.0
        for p, u, h in ((p0x, ux, hx), (p0y, uy, hy), (p0z, uz, hz)):
            x = abs(p + t * u) - h
            if x > 0.0:
                total += x * x
        best = min(best, total)
    return math.sqrt(best)


@njit(cache=True, nogil=True)
def _bound_ball(code, w, j, out):
    """The ball (cx, cy, cz, r) enclosing the box or cylinder of world row j, into out[j]."""
    if code == BOX:
        out[j, 0], out[j, 1], out[j, 2] = w[j, 0], w[j, 1], w[j, 2]
        out[j, 3] = math.sqrt(w[j, 3] ** 2 + w[j, 4] ** 2 + w[j, 5] ** 2)
    else:
        half = 0.5 * (w[j, 4] - w[j, 3])
        out[j, 0], out[j, 1], out[j, 2] = w[j, 0], w[j, 1], 0.5 * (w[j, 3] + w[j, 4])
        out[j, 3] = math.sqrt(w[j, 2] ** 2 + half * half)


@njit(cache=True, nogil=True)
def _place(R, o, k, c1, s1, c, s):
    """Frame k: Rz(q1) Ry(-angle) with (c, s) = (cos, sin) of the angle."""
    R[k, 0, 0], R[k, 0, 1], R[k, 0, 2] = c1 * c, -s1, -c1 * s
    R[k, 1, 0], R[k, 1, 1], R[k, 1, 2] = s1 * c, c1, -s1 * s
    R[k, 2, 0], R[k, 2, 1], R[k, 2, 2] = s, 0.0, c


_arm_points = njit(cache=True, nogil=True)(kinematics.arm_points)


@njit(cache=True, nogil=True)
def _segments(kind, geom, q, body_link, start, end, A, B, R, o):
    """The bodies' segment ends A, B (nb, 3) [m] in world coordinates at pose q [rad]
    (parameters.md §3); R (4, 3, 3) and o (4, 3) take the link frames. rrr_arm:
    geom = (L1, L2, L3), links 0 column, 1 upper arm, 2 forearm, 3 tool; single_link:
    geom = (pivot height, length), links 0 holder, 1 tool."""
    if kind == RRR_ARM:
        c1, s1 = math.cos(q[0]), math.sin(q[0])
        # column Rz(q1); upper arm Rz(q1) Ry(-q2); forearm and tool Rz(q1) Ry(-q2 - q3)
        _place(R, o, 0, c1, s1, 1.0, 0.0)
        _place(R, o, 1, c1, s1, math.cos(q[1]), math.sin(q[1]))
        _place(R, o, 2, c1, s1, math.cos(q[1] + q[2]), math.sin(q[1] + q[2]))
        _place(R, o, 3, c1, s1, math.cos(q[1] + q[2]), math.sin(q[1] + q[2]))
        # the column at the base, the upper arm at the shoulder, the forearm at the elbow, the tool at its point
        o[3, 0], o[3, 1], o[3, 2], o[2, 0], o[2, 1], o[2, 2] = _arm_points(geom[0], geom[1], geom[2], q[0], q[1], q[2])
        for d in range(3):
            o[0, d] = 0.0
            o[1, d] = 0.0
        o[1, 2] = geom[0]
    else:
        _place(R, o, 0, 1.0, 0.0, math.cos(q[0]), math.sin(q[0]))
        _place(R, o, 1, 1.0, 0.0, math.cos(q[0]), math.sin(q[0]))
        o[0, 0], o[0, 1], o[0, 2] = 0.0, 0.0, geom[0]
        for d in range(3):
            o[1, d] = o[0, d] - geom[1] * R[0, d, 2]
    for i in range(body_link.shape[0]):
        k = body_link[i]
        for d in range(3):
            A[i, d] = o[k, d] + R[k, d, 0] * start[i, 0] + R[k, d, 1] * start[i, 1] + R[k, d, 2] * start[i, 2]
            B[i, d] = o[k, d] + R[k, d, 0] * end[i, 0] + R[k, d, 1] * end[i, 1] + R[k, d, 2] * end[i, 2]


@njit(cache=True, nogil=True)
def _balls(pair_code, pair_other, world):
    """The enclosing balls (nw, 4) of the world's boxes and cylinders."""
    balls = np.zeros((world.shape[0], 4))
    for k in range(pair_code.shape[0]):
        code = pair_code[k]
        if code == BOX or code == CYLINDER:
            _bound_ball(code, world, pair_other[k], balls)
    return balls


@njit(cache=True, nogil=True, inline="always")
def _pair_distance(k, A, B, radius, pair_body, pair_code, pair_other, allowed, world, balls, near, ts):
    """Distance [m] of pair k at the segments A, B (nb, 3); ts: scratch (8,)."""
    i = pair_body[k]
    j = pair_other[k]
    code = pair_code[k]
    ax, ay, az = A[i, 0], A[i, 1], A[i, 2]
    ux, uy, uz = B[i, 0] - ax, B[i, 1] - ay, B[i, 2] - az
    if code == CAPSULE:
        d = _segment_segment(
            ax, ay, az, ux, uy, uz, A[j, 0], A[j, 1], A[j, 2], B[j, 0] - A[j, 0], B[j, 1] - A[j, 1], B[j, 2] - A[j, 2]
        )
        d -= radius[j]
    elif code == PLANE:
        da = world[j, 0] * ax + world[j, 1] * ay + world[j, 2] * az - world[j, 3]
        d = min(da, da + world[j, 0] * ux + world[j, 1] * uy + world[j, 2] * uz)
    elif code == SPHERE:
        d = _point_segment(world[j, 0], world[j, 1], world[j, 2], ax, ay, az, ux, uy, uz) - world[j, 3]
    else:
        d = _point_segment(balls[j, 0], balls[j, 1], balls[j, 2], ax, ay, az, ux, uy, uz) - balls[j, 3]
        if d - radius[i] <= allowed[k] + near:
            if code == BOX:
                d = _segment_box(world, j, ax, ay, az, ux, uy, uz, ts)
            else:
                d = _segment_solid(code, world, j, ax, ay, az, ux, uy, uz)
    return d - radius[i]


@njit(cache=True, nogil=True)
def distances(
    q, kind, geom, body_link, start, end, radius, pair_body, pair_code, pair_other, allowed, world, near, out
):
    """Every pair's distance into out (N, P) [m] (negative: overlapping) at poses q (N, n).

    Bodies: link index body_link (nb,), segment start, end (nb, 3) in the link's frame,
    radius (nb,). Pair k: body pair_body[k] against, by pair_code[k], body pair_other[k]
    (CAPSULE) or row pair_other[k] of world (nw, 7); allowed (P,) [m]; near [m]: boxes and
    cylinders farther than allowed + near get their enclosing ball's lower bound."""
    nb = body_link.shape[0]
    A = np.empty((nb, 3))
    B = np.empty((nb, 3))
    balls = _balls(pair_code, pair_other, world)
    ts = np.empty(8)
    R = np.empty((4, 3, 3))
    o = np.empty((4, 3))
    for n in range(q.shape[0]):
        _segments(kind, geom, q[n], body_link, start, end, A, B, R, o)
        for k in range(pair_body.shape[0]):
            out[n, k] = _pair_distance(
                k, A, B, radius, pair_body, pair_code, pair_other, allowed, world, balls, near, ts
            )


@njit(cache=True, nogil=True)
def first_hit(
    q,
    t,
    kind,
    geom,
    body_link,
    start,
    end,
    radius,
    pair_body,
    pair_code,
    pair_other,
    allowed,
    world,
    speed,
    min_step,
    coming_back,
    out,
):
    """The first pose of q (N, n) at times t (N,) [s] where a pair is closer than allowed:
    returns (sample, pair), (-1, -1) for none; out (P,) gets that pose's distances [m].

    ``speed`` [m/s]: a bound on how fast any point of the arm moves. A pair clear by c
    cannot close that gap within c / speed s (c / (2 speed) for two moving bodies), so it is
    next checked at the last sample before then, yet never more than ``min_step`` [s] after
    (the step at which no point moves more than half the margin); ``speed`` 0: every pair at
    every sample. ``coming_back``: pairs too close at the first pose may not come closer
    than they have been where they were checked."""
    nb = body_link.shape[0]
    P = pair_body.shape[0]
    A = np.empty((nb, 3))
    B = np.empty((nb, 3))
    balls = _balls(pair_code, pair_other, world)
    slack = np.zeros(P)
    due = np.full(P, -np.inf)  # [s] when each pair must next be checked
    ts = np.empty(8)
    R = np.empty((4, 3, 3))
    o = np.empty((4, 3))
    N = q.shape[0]
    n = 0
    while n < N:
        later = t[n + 1] if n + 1 < N else np.inf
        _segments(kind, geom, q[n], body_link, start, end, A, B, R, o)
        for k in range(P):
            if speed > 0.0 and due[k] >= later:
                continue
            d = _pair_distance(k, A, B, radius, pair_body, pair_code, pair_other, allowed, world, balls, 0.0, ts)
            deficit = allowed[k] - d
            if coming_back:
                if n == 0 or deficit < slack[k]:
                    slack[k] = max(deficit, 0.0)
            clear = slack[k] - deficit
            if clear < -1e-12:
                for m in range(P):  # the exact distances of the pose that hit
                    out[m] = _pair_distance(
                        m, A, B, radius, pair_body, pair_code, pair_other, allowed, world, balls, np.inf, ts
                    )
                return n, k
            if speed > 0.0:
                closing = speed if pair_code[k] != CAPSULE else 2.0 * speed
                due[k] = t[n] + max(clear / closing, min_step)
        n += 1
        if speed > 0.0:  # on to the last sample before the first pair falls due
            first_due = np.inf
            for k in range(P):
                first_due = min(first_due, due[k])
            while n + 1 < N and t[n + 1] <= first_due:
                n += 1
    return -1, -1
