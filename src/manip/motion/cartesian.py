"""Cartesian paths of the tool point, timed by a quintic and converted with the analytic IK.

As the thesis's Fig. 28: the tool point moves along a straight line, a circular arc or a
polyline with a fifth-order time law on the path length (at rest at both ends; a
polyline stops at each corner), and every sample is converted to joint angles by the
analytic IK on *one* branch — the one chosen at the start — so the joints move
continuously. Joint speeds and accelerations follow from the Jacobian:
dq = J^-1 dp, ddq = J^-1 (ddp - dJ dq).

>>> from manip import Robot
>>> robot = Robot.load("manip3")
>>> traj = cartesian_trajectory(robot, Line([0.25, -0.05, 0.3], [0.25, 0.05, 0.3]), 1.0, rate=100.0)
>>> p = robot.fk(traj.q)
>>> bool(abs(p[:, 0] - 0.25).max() < 1e-12 and abs(p[:, 2] - 0.3).max() < 1e-12)
True
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from manip.errors import InputError
from manip.model.kinematics import FloatVector, tool_jacobians
from manip.motion.trajectory import Segment, Trajectory, TrajectoryError, quintic_coefficients

_SINGULAR_CONDITION = 1e6  # a Jacobian worse conditioned than this is too close to a singularity


def _point(p, name: str) -> np.ndarray:
    arr = np.asarray(p, dtype=float)
    if arr.shape != (3,) or not np.isfinite(arr).all():
        raise InputError(f"{name} must be 3 finite coordinates [m], got {p!r}")
    return arr


@dataclass(frozen=True, init=False)
class Line:
    """Straight line from ``start`` to ``end`` (3,) [m]."""

    start: np.ndarray
    end: np.ndarray

    def __init__(self, start: FloatVector, end: FloatVector):
        object.__setattr__(self, "start", _point(start, "start"))
        object.__setattr__(self, "end", _point(end, "end"))
        if self.length == 0:
            raise InputError("a line needs two different points")

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.end - self.start))

    def evaluate(self, s: np.ndarray):
        """p, dp/ds, d2p/ds2 (len(s), 3) at path lengths s [m]."""
        u = (self.end - self.start) / self.length
        s = np.asarray(s, float)[:, None]
        return self.start + s * u, np.broadcast_to(u, (len(s), 3)).copy(), np.zeros((len(s), 3))


@dataclass(frozen=True, init=False)
class Arc:
    """Circular arc about ``center`` (3,) [m] from ``start`` (3,) [m], turning ``angle`` [rad]
    about ``normal`` (3,) (stored as a unit vector)."""

    center: np.ndarray
    start: np.ndarray
    angle: float
    normal: np.ndarray

    def __init__(self, center: FloatVector, start: FloatVector, angle: float, normal: FloatVector = (0.0, 0.0, 1.0)):
        object.__setattr__(self, "center", _point(center, "center"))
        object.__setattr__(self, "start", _point(start, "start"))
        object.__setattr__(self, "angle", angle)
        n = _point(normal, "normal")
        if np.linalg.norm(n) == 0 or not math.isfinite(self.angle) or self.angle == 0:
            raise InputError("an arc needs a non-zero normal and a non-zero finite angle")
        n = n / np.linalg.norm(n)
        r = self.start - self.center
        if abs(r @ n) > 1e-9 * max(1.0, float(np.linalg.norm(r))) or np.linalg.norm(r) == 0:
            raise InputError(
                "the arc's start must lie in the plane through the center normal to `normal`, off the center"
            )
        object.__setattr__(self, "normal", n)

    @property
    def radius(self) -> float:
        return float(np.linalg.norm(self.start - self.center))

    @property
    def length(self) -> float:
        return abs(self.angle) * self.radius

    def evaluate(self, s: np.ndarray):
        r = self.radius
        e1 = (self.start - self.center) / r
        e2 = np.cross(self.normal, e1) * math.copysign(1.0, self.angle)
        phi = np.asarray(s, float)[:, None] / r
        c, sn = np.cos(phi), np.sin(phi)
        p = self.center + r * (c * e1 + sn * e2)
        dp = -sn * e1 + c * e2
        ddp = -(c * e1 + sn * e2) / r
        return p, dp, ddp


@dataclass(frozen=True, init=False)
class Hold:
    """Stay at ``point`` (3,) [m] (a dwell inside a Cartesian movement)."""

    point: np.ndarray

    def __init__(self, point: FloatVector):
        object.__setattr__(self, "point", _point(point, "point"))

    length = 0.0

    def evaluate(self, s: np.ndarray):
        k = len(np.atleast_1d(s))
        return np.broadcast_to(self.point, (k, 3)).copy(), np.zeros((k, 3)), np.zeros((k, 3))


def polyline(points: Sequence[Sequence[float]]) -> list[Line]:
    """Consecutive straight lines through ``points`` (K, 3) [m] (stopping at each corner)."""
    pts = [_point(p, f"points[{i}]") for i, p in enumerate(points)]
    if len(pts) < 2:
        raise InputError("a polyline needs at least 2 points")
    return [Line(a, b) for a, b in zip(pts[:-1], pts[1:])]


class CartesianEvaluator:
    """q, dq, ddq at any time along consecutive paths, each timed by a rest-to-rest quintic."""

    def __init__(self, robot, paths, durations, branch: int, q1_turns: float):
        self.robot = robot
        self.paths = list(paths)
        self.durations = np.asarray(durations, dtype=float)
        self.starts = np.concatenate([[0.0], np.cumsum(self.durations)[:-1]])
        self.duration = float(self.durations.sum())
        self.branch = branch
        self.q1_turns = q1_turns
        self.timings = [
            Segment(0.0, float(T), quintic_coefficients([0.0], [path.length], float(T)))
            for path, T in zip(self.paths, self.durations)
        ]

    def tool(self, t: np.ndarray):
        """p, dp, ddp (len(t), 3) of the tool point at times t [s]."""
        index = np.clip(np.searchsorted(self.starts, t, side="right") - 1, 0, len(self.paths) - 1)
        p, dp, ddp = (np.empty((len(t), 3)) for _ in range(3))
        for k, (path, timing) in enumerate(zip(self.paths, self.timings)):
            mask = index == k
            if not mask.any():
                continue
            s, ds, dds = (a[:, 0] for a in timing.evaluate(t[mask] - self.starts[k]))
            x, dx, ddx = path.evaluate(s)
            p[mask] = x
            dp[mask] = dx * ds[:, None]
            ddp[mask] = ddx * (ds**2)[:, None] + dx * dds[:, None]
        return p, dp, ddp

    def __call__(self, t: np.ndarray):
        g = self.robot.params.geometry
        p, dp, ddp = self.tool(t)
        sol = self.robot.ik(p)
        q = sol.solutions[:, self.branch].copy()
        q[:, 0] += self.q1_turns
        J = tool_jacobians(g.L1, g.L2, g.L3, q)
        with np.errstate(all="ignore"):
            dq = _solve(J, dp)
            h = 1e-6  # dJ/dt dq by a central difference of J along dq
            dJ_dq = np.einsum(
                "nij,nj->ni",
                (tool_jacobians(g.L1, g.L2, g.L3, q + h * dq) - tool_jacobians(g.L1, g.L2, g.L3, q - h * dq)) / (2 * h),
                dq,
            )
            ddq = _solve(J, ddp - dJ_dq)
        return q, dq, ddq


def _solve(J: np.ndarray, b: np.ndarray) -> np.ndarray:
    """J^-1 b for stacks of 3x3 Jacobians; NaN where J is singular (the check reports it)."""
    try:
        return np.linalg.solve(J, b[..., None])[..., 0]
    except np.linalg.LinAlgError:
        out = np.full(b.shape, np.nan)
        regular = np.abs(np.linalg.det(J)) > 1e-300
        if regular.any():
            out[regular] = np.linalg.solve(J[regular], b[regular][..., None])[..., 0]
        return out


def cartesian_trajectory(
    robot,
    paths,
    durations,
    rate: float = 1000.0,
    q_start: FloatVector | None = None,
    elbow: str | None = None,
) -> Trajectory:
    """Joint trajectory moving the tool along ``paths`` (one path or a list), refused if it cannot.

    ``durations`` [s]: one per path, or one total shared in proportion to the lengths.
    The IK branch is the one closest to ``q_start`` (or of ``elbow``) at the first point,
    kept for the whole movement. Raises :class:`~manip.motion.trajectory.TrajectoryError` with
    the time where the path leaves the workspace or the joint limits, passes a
    singularity, or makes the joints jump.
    """
    paths = list(paths) if isinstance(paths, (list, tuple)) else [paths]
    if not paths:
        raise InputError("no path given")
    lengths = np.array([path.length for path in paths])
    durations = np.atleast_1d(np.asarray(durations, dtype=float))
    if len(durations) == 1 and len(paths) > 1:
        if lengths.sum() == 0:
            raise InputError("the paths have no length: give one duration per path")
        durations = durations[0] * lengths / lengths.sum()
    if len(durations) != len(paths) or not (durations > 0).all() or not np.isfinite(durations).all():
        raise InputError(f"give one positive duration per path or one in total, got {durations.tolist()}")
    first_point = paths[0].evaluate(np.array([0.0]))[0][0]
    first = robot.ik(first_point, q_near=q_start, elbow=elbow)
    if not first.success:
        raise TrajectoryError(f"the path's first point {first_point.round(4).tolist()} m: {first.reason}", 0.0)
    batch = robot.ik(first_point[None, :])
    branch = int(np.argmin(np.nan_to_num(np.abs(batch.solutions[0] - first.q).sum(axis=1), nan=np.inf)))
    turns = float(first.q[0] - batch.solutions[0, branch, 0])
    evaluator = CartesianEvaluator(robot, paths, durations, branch, turns)
    traj = Trajectory(evaluator, evaluator.duration, rate, 3)
    _check_cartesian(robot, evaluator, traj)
    return traj


def _check_cartesian(robot, evaluator: CartesianEvaluator, traj: Trajectory) -> None:
    p, _, _ = evaluator.tool(traj.t)
    sol = robot.ik(p)
    fails = ~np.isfinite(sol.solutions[:, evaluator.branch]).all(axis=1)
    if fails.any():
        k = int(np.argmax(fails))
        reason = sol.reason[k] or "the chosen elbow/reach branch has no solution there"
        raise TrajectoryError(
            f"the path is not reachable at t = {traj.t[k]:.3f} s (p = {p[k].round(4).tolist()} m): {reason}",
            float(traj.t[k]),
        )
    g = robot.params.geometry
    conditions = np.linalg.cond(tool_jacobians(g.L1, g.L2, g.L3, traj.q))
    bad = ~(conditions < _SINGULAR_CONDITION)
    if bad.any():
        k = int(np.argmax(bad))
        raise TrajectoryError(
            f"the path passes through a singularity at t = {traj.t[k]:.3f} s (p = {p[k].round(4).tolist()} m: "
            "arm stretched or tool on the column axis); move the path away from it",
            float(traj.t[k]),
        )
    jumps = np.abs(np.diff(traj.q, axis=0)).max(axis=1) > 0.5
    if jumps.any():
        k = int(np.argmax(jumps))
        raise TrajectoryError(
            f"the joints would jump between t = {traj.t[k]:.3f} and {traj.t[k + 1]:.3f} s", float(traj.t[k])
        )
