"""Joint trajectories: quintic (eq. 3.11-3.12) and cubic (eq. 3.9-3.10) segments.

A :class:`Trajectory` is a piecewise polynomial in time; it carries ``t`` (N,) [s] and
``q``, ``dq``, ``ddq`` (N, n) sampled at its rate, and :meth:`Trajectory.at` evaluates
it at any times.

>>> traj = rest_to_rest([[0.0], [1.0]], 2.0, rate=100.0)
>>> traj.q[[0, 100, 200], 0].round(6).tolist(), float(traj.dq[100, 0])
([0.0, 0.5, 1.0], 0.9375)
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from manip.errors import InputError, UnknownName
from manip.errors import TrajectoryError as TrajectoryError
from manip.model import limits


@dataclass(frozen=True)
class Segment:
    """q(t0 + s) = sum_k coeffs[k] s^k for s in [0, duration]; coeffs (degree+1, n)."""

    t0: float  #: [s]
    duration: float  #: [s]
    coeffs: np.ndarray

    def evaluate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, dq, ddq (len(s), n) at local times s [s] (clipped to the segment)."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.duration)[:, None]
        c = self.coeffs
        degree = len(c) - 1
        powers = s ** np.arange(degree + 1)  # (len(s), degree+1)
        k = np.arange(degree + 1)
        q = powers @ c
        dq = powers[:, :degree] @ (c[1:] * k[1:, None])
        ddq = powers[:, : degree - 1] @ (c[2:] * (k[2:] * (k[2:] - 1))[:, None])
        return q, dq, ddq


def quintic_coefficients(q0, q1, duration, v0=0.0, v1=0.0, a0=0.0, a1=0.0) -> np.ndarray:
    """Coefficients (6, n) of the fifth-order polynomial meeting position, velocity and
    acceleration at both ends (eq. 3.11-3.12; Robotics Toolbox ``jtraj``). Many segments at
    once: ``duration`` (S,) and the ends (S, n) give (6, S, n), to the bit as one at a time."""
    q0, q1, T = _ends(q0, q1, duration, 5)
    v0, v1, a0, a1 = (np.broadcast_to(np.asarray(v, float), q0.shape) for v in (v0, v1, a0, a1))
    h = q1 - q0
    return np.array(
        [
            q0,
            v0,
            a0 / 2,
            (20 * h - (8 * v1 + 12 * v0) * T[1] - (3 * a0 - a1) * T[2]) / (2 * T[3]),
            (-30 * h + (14 * v1 + 16 * v0) * T[1] + (3 * a0 - 2 * a1) * T[2]) / (2 * T[4]),
            (12 * h - 6 * (v1 + v0) * T[1] + (a1 - a0) * T[2]) / (2 * T[5]),
        ]
    )


def cubic_coefficients(q0, q1, duration, v0=0.0, v1=0.0) -> np.ndarray:
    """Coefficients (4, n) of the cubic meeting position and velocity at both ends (eq. 3.9-3.10);
    (4, S, n) for ``duration`` (S,) and ends (S, n)."""
    q0, q1, T = _ends(q0, q1, duration, 3)
    v0, v1 = (np.broadcast_to(np.asarray(v, float), q0.shape) for v in (v0, v1))
    h = q1 - q0
    return np.array([q0, v0, (3 * h - (2 * v0 + v1) * T[1]) / T[2], (-2 * h + (v0 + v1) * T[1]) / T[3]])


def _ends(q0, q1, duration, degree: int):
    """(q0, q1, [1, T, T^2, ..., T^degree]) of one segment (powers: floats) or of many (each
    power (S, 1) beside ends (S, n)); the powers are Python's, so a batch is to the bit what
    its segments are one by one."""
    if np.ndim(duration) == 0:
        if not duration > 0:
            raise InputError(f"a segment needs a positive duration, got {duration!r} s")
        q0, q1 = np.atleast_1d(np.asarray(q0, float)), np.atleast_1d(np.asarray(q1, float))
        T = float(duration)
        return q0, q1, [T**k for k in range(degree + 1)]
    durations = np.asarray(duration, dtype=float)
    if not (durations > 0).all():
        raise InputError(f"every segment needs a positive duration, got {durations[~(durations > 0)][:3].tolist()} s")
    values = durations.tolist()
    powers = [np.array([T**k for T in values])[:, None] for k in range(degree + 1)]
    return np.asarray(q0, float), np.asarray(q1, float), powers


def _chain(durations: np.ndarray, coeffs: np.ndarray) -> list[Segment]:
    """Segments end to end from t = 0: ``durations`` (S,) [s], ``coeffs`` (degree+1, S, n)."""
    starts = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
    return [Segment(float(t0), float(T), coeffs[:, k]) for k, (t0, T) in enumerate(zip(starts, durations, strict=True))]


class PiecewisePolynomial:
    """Consecutive polynomial segments; evaluates q, dq, ddq at any times."""

    def __init__(self, segments: Sequence[Segment]):
        if not segments:
            raise InputError("a trajectory needs at least one segment")
        self.segments = tuple(segments)
        self.starts = np.array([seg.t0 for seg in self.segments])
        self.duration = self.segments[-1].t0 + self.segments[-1].duration - self.segments[0].t0
        self.n_joints = self.segments[0].coeffs.shape[1]

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        index = np.clip(np.searchsorted(self.starts, t, side="right") - 1, 0, len(self.segments) - 1)
        first, last = (int(index[0]), int(index[-1])) if len(t) else (0, 0)
        if first == last and (index == first).all():  # a control loop's batch: mostly one segment
            segment = self.segments[first]
            return segment.evaluate(t - segment.t0)
        order = None if (np.diff(index) >= 0).all() else np.argsort(index, kind="stable")
        if order is not None:
            t, index = t[order], index[order]
        n = self.n_joints
        q, dq, ddq = np.empty((len(t), n)), np.empty((len(t), n)), np.empty((len(t), n))
        # the times of one segment lie together: each is evaluated on its slice, linear in the
        # samples and the segments (a recording has thousands)
        bounds = np.flatnonzero(np.diff(index)) + 1
        for a, b in zip(np.concatenate([[0], bounds]), np.concatenate([bounds, [len(t)]]), strict=True):
            segment = self.segments[index[a]]
            q[a:b], dq[a:b], ddq[a:b] = segment.evaluate(t[a:b] - segment.t0)
        if order is not None:
            back = np.empty_like(order)
            back[order] = np.arange(len(order))
            q, dq, ddq = q[back], dq[back], ddq[back]
        return q, dq, ddq


#: Bounds of any trajectory: an hour of motion, sampled at 10 kHz at most. A plan beyond them
#: is a typo or an attack (1e6 s at 1 kHz would be 7.5 GiB of samples), never a movement.
MAX_DURATION = 3600.0  # [s]
MAX_RATE = 10_000.0  # [Hz]


def continuous_extremes(segments: Sequence[Segment]) -> np.ndarray:
    """Times [s] (M,) where some joint's q, dq or ddq may peak: every segment's ends and the
    real roots of dq, ddq and jerk inside it (a quintic's extrema are exact there). All the
    segments of one degree at once: a recording's thousands take milliseconds."""
    starts = np.array([seg.t0 for seg in segments])
    durations = np.array([seg.duration for seg in segments])
    times = [starts, starts + durations]
    by_size: dict[int, list[int]] = {}
    for i, seg in enumerate(segments):
        by_size.setdefault(len(seg.coeffs), []).append(i)
    for size, members in by_size.items():
        coeffs = np.stack([segments[i].coeffs for i in members])  # (S, size, n)
        n = coeffs.shape[2]
        polys = coeffs.transpose(0, 2, 1).reshape(-1, size)  # (S n, size): each joint's, ascending powers
        t0, duration = np.repeat(starts[members], n), np.repeat(durations[members], n)
        for order in (1, 2, 3):
            if size - order < 2:
                continue
            k = np.arange(order, size)
            falling = np.prod([k - i for i in range(order)], axis=0)  # d^order/ds^order of s^k
            times.append(_roots_within(polys[:, order:] * falling, t0, duration))
    return np.unique(np.concatenate(times))


def _roots_within(polys: np.ndarray, t0: np.ndarray, duration: np.ndarray) -> np.ndarray:
    """t0 + the real roots inside (0, duration) of each polynomial (M, k) (ascending powers;
    its degree is that of its last non-zero coefficient): companion matrices' eigenvalues,
    batched by degree."""
    nonzero = polys != 0.0
    degree = np.where(nonzero.any(axis=1), polys.shape[1] - 1 - np.argmax(nonzero[:, ::-1], axis=1), 0)
    out = []
    for g in range(1, polys.shape[1]):
        rows = np.flatnonzero(degree == g)
        if not len(rows):
            continue
        monic = polys[rows, :g] / polys[rows, g : g + 1]  # (R, g)
        companion = np.zeros((len(rows), g, g))
        companion[:, np.arange(1, g), np.arange(g - 1)] = 1.0
        companion[:, :, -1] = -monic
        roots = np.linalg.eigvals(companion)  # (R, g)
        span = duration[rows, None]
        real = np.abs(roots.imag) <= 1e-9 * np.maximum(1.0, span)
        inside = real & (roots.real > 0.0) & (roots.real < span)
        out.append((t0[rows, None] + roots.real)[inside])
    return np.concatenate(out) if out else np.empty(0)


@dataclass(frozen=True)
class Trajectory:
    """A joint trajectory of ``duration`` [s], sampled at ``rate`` [Hz].

    ``t`` (N,) [s], ``q`` (N, n) [rad], ``dq`` [rad/s], ``ddq`` [rad/s^2]: all filled;
    :meth:`at` evaluates the underlying motion (``evaluator``) at any times.
    """

    evaluator: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]  # t (N,) -> q, dq, ddq (N, n)
    duration: float
    rate: float
    n_joints: int
    t: np.ndarray = field(init=False, repr=False)
    q: np.ndarray = field(init=False, repr=False)
    dq: np.ndarray = field(init=False, repr=False)
    ddq: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        if not 0 < self.rate <= MAX_RATE:
            raise InputError(f"the sample rate must be within (0, {MAX_RATE:g}] Hz, got {self.rate!r} Hz")
        if not 0 <= self.duration <= MAX_DURATION:
            raise InputError(f"a trajectory lasts 0 to {MAX_DURATION:g} s, got {self.duration!r} s")
        n_samples = int(round(self.duration * self.rate)) + 1
        t = np.arange(n_samples) / self.rate
        q, dq, ddq = self.at(t)
        for name, value in (("t", t), ("q", q), ("dq", dq), ("ddq", ddq)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def from_segments(cls, segments: Sequence[Segment], rate: float = 1000.0) -> Trajectory:
        poly = PiecewisePolynomial(segments)
        return cls(poly, poly.duration, rate, poly.n_joints)

    @property
    def segments(self) -> tuple[Segment, ...]:
        return getattr(self.evaluator, "segments", ())

    def at(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, dq, ddq (len(t), n) at times t [s]; held at the end pose, at rest, beyond it."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if np.isnan(t).any():
            raise InputError("a trajectory cannot be evaluated at NaN seconds")
        t = np.clip(t, 0.0, None)
        beyond = t > self.duration
        q, dq, ddq = self.evaluator(np.minimum(t, self.duration))
        dq[beyond] = 0.0
        ddq[beyond] = 0.0
        return q, dq, ddq

    def resample(self, rate: float) -> Trajectory:
        """The same movement sampled at another rate [Hz]."""
        return Trajectory(self.evaluator, self.duration, rate, self.n_joints)

    def check(self, params, tolerance: float = 1e-9, from_outside: bool = False) -> None:
        """Refuse (raise :class:`TrajectoryError`) a trajectory that leaves the joint limits.

        Checks position, velocity and acceleration limits at every sample and, for
        polynomial segments, at their analytic extrema between samples (so a plan shorter
        than a sample period cannot hide its speed); says the first time and joint where
        one is exceeded. ``from_outside``: the trajectory may start past a position limit
        (an ease-in from where a stop left the arm) and come back inside, never going
        farther out (:func:`manip.model.limits.first_violation_coming_back`).
        """
        if self.n_joints != params.n_joints:
            raise TrajectoryError(f"the trajectory has {self.n_joints} joints, {params.name} has {params.n_joints}")
        t, q, dq, ddq = self.t, self.q, self.dq, self.ddq
        if self.segments:
            between = continuous_extremes(self.segments)
            between = between[between <= self.duration]
            t = np.concatenate([t, between])
            order = np.argsort(t, kind="stable")
            extra = self.at(between)
            t, q, dq, ddq = t[order], *(np.concatenate([a, b])[order] for a, b in zip((q, dq, ddq), extra))
        for name, values in (("q", q), ("dq", dq), ("ddq", ddq)):
            bad = ~np.isfinite(values)
            if bad.any():
                k, j = np.argwhere(bad)[0]
                raise TrajectoryError(
                    f"{name} is not finite at t = {t[k]:.3f} s, joint {params.joints[j].name}",
                    float(t[k]),
                    params.joints[j].name,
                )
        checks = (
            ("position", q, params.lower_limits, params.upper_limits, "rad"),
            ("velocity", dq, -params.velocity_limits, params.velocity_limits, "rad/s"),
            ("acceleration", ddq, -params.acceleration_limits, params.acceleration_limits, "rad/s^2"),
        )
        first = None  # the earliest violation of any kind
        for what, values, lo, hi, unit in checks:
            if what == "position" and from_outside:
                bad = limits.first_violation_coming_back(values, lo, hi, tolerance)
            else:
                bad = limits.first_violation(values, lo, hi, tolerance)
            if bad is not None and (first is None or bad.row < first[0]):
                first = (bad.row, bad.joint, what, bad.value, bad.lower, bad.upper, unit)
        if first is not None:
            k, j, what, value, lo, hi, unit = first
            joint = params.joints[j]
            raise TrajectoryError(
                f"{what} limit exceeded at t = {t[k]:.3f} s into the plan by joint {joint.name}: "
                f"{value:+.4f} {unit}, allowed [{lo:+.4g}, {hi:+.4g}]",
                float(t[k]),
                joint.name,
            )


def _poses_and_durations(poses, durations) -> tuple[np.ndarray, np.ndarray]:
    """Poses (K, n), K >= 2, finite, and one positive duration [s] per segment (K - 1,)."""
    poses = np.asarray(poses, dtype=float)
    if poses.ndim != 2 or len(poses) < 2:
        raise InputError(f"poses must be (K, n) with K >= 2, got shape {poses.shape}")
    if not np.isfinite(poses).all():
        raise InputError("poses hold a non-finite value")
    durations = np.broadcast_to(np.asarray(durations, dtype=float), (len(poses) - 1,))
    if not ((durations > 0) & (durations <= MAX_DURATION)).all():
        raise InputError(f"every segment needs a duration within (0, {MAX_DURATION:g}] s, got {durations.tolist()}")
    return poses, durations


def rest_to_rest(poses: ArrayLike, durations, rate: float = 1000.0, kind: str = "quintic") -> Trajectory:
    """Through ``poses`` (K, n) [rad], stopping at each; ``durations`` [s] per segment (or one for all)."""
    poses, durations = _poses_and_durations(poses, durations)
    make = {"quintic": quintic_coefficients, "cubic": cubic_coefficients}.get(kind)
    if make is None:
        raise InputError(f"kind must be 'quintic' or 'cubic', got {kind!r}")
    return Trajectory.from_segments(_chain(durations, make(poses[:-1], poses[1:], durations)), rate)


def via_points(poses: ArrayLike, durations, mode: str = "pass", rate: float = 1000.0) -> Trajectory:
    """Quintic segments through ``poses`` (K, n) [rad], starting and ending at rest.

    ``mode="stop"``: at rest at every pose (as :func:`rest_to_rest`). ``mode="pass"``:
    through the interior poses without stopping — the velocity there is the mean of the
    neighbouring segments' slopes where they agree in sign and 0 where the joint turns
    back (so no joint overshoots a via point), the acceleration 0; velocity and
    acceleration are continuous everywhere.
    """
    if mode == "stop":
        return rest_to_rest(poses, durations, rate)
    if mode != "pass":
        raise InputError(f"mode must be 'stop' or 'pass', got {mode!r}")
    poses, durations = _poses_and_durations(poses, durations)
    slopes = np.diff(poses, axis=0) / durations[:, None]
    velocities = np.zeros_like(poses)
    inner = 0.5 * (slopes[:-1] + slopes[1:])
    agree = np.sign(slopes[:-1]) == np.sign(slopes[1:])
    velocities[1:-1] = np.where(agree, inner, 0.0)
    coeffs = quintic_coefficients(poses[:-1], poses[1:], durations, velocities[:-1], velocities[1:])
    return Trajectory.from_segments(_chain(durations, coeffs), rate)


def movement(params, name: str, rate: float = 1000.0) -> Trajectory:
    """A reference movement of the parameter file (e.g. ``"comparison"``) as a quintic trajectory."""
    try:
        m = params.movements[name]
    except KeyError:
        raise UnknownName(
            f"no movement {name!r} in {params.source_file}; movements: {', '.join(params.movements)}"
        ) from None
    return rest_to_rest(m.poses, m.segment_duration, rate)


def hold(pose: ArrayLike, duration: float, rate: float = 1000.0) -> Trajectory:
    """Stand still at ``pose`` for ``duration`` [s]."""
    pose = np.atleast_1d(np.asarray(pose, dtype=float))
    if not np.isfinite(pose).all():
        raise InputError(f"the pose to hold must be finite, got {pose.tolist()}")
    if not 0 < duration <= MAX_DURATION:
        raise InputError(f"a hold lasts (0, {MAX_DURATION:g}] s, got {duration!r} s")
    coeffs = np.zeros((6, len(pose)))
    coeffs[0] = pose
    return Trajectory.from_segments([Segment(0.0, float(duration), coeffs)], rate)
