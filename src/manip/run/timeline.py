"""Plan time for a run: the timeline a pause or stop slows to a halt along the path, the
ease-in from where the arm is, and time scaling.
"""

from __future__ import annotations

import numpy as np

from manip.errors import InputError
from manip.motion.trajectory import Segment, Trajectory, quintic_coefficients

#: [s] a pause or resume ramps the plan's rate over this long (no jolt)
RATE_RAMP = 0.3
#: [s] the shortest ease-in from where the arm is to the plan's first pose
EASE_IN_MIN_DURATION = 0.3


class Timeline:
    """Plan time tau advanced at a rate that ramps between 1 (run) and 0 (halt).

    References at rate r: q(tau), r dq/dtau, r^2 d2q/dtau2 + (dr/dt) dq/dtau, so a pause
    or a stop decelerates smoothly along the planned path.
    """

    def __init__(self, plan: Trajectory, dt: float, ramp: float = RATE_RAMP):
        self.plan, self.dt = plan, dt
        self.tau = 0.0
        self.rate = 1.0
        self.target = 1.0
        self.slew = dt / ramp
        self.rates = np.empty(0)

    def step(self, count: int):
        """The references of the next ``count`` control periods: tau, q, dq, ddq (count, n).

        ``rates`` then holds the rate of each of them (with tau, what :meth:`restore` takes)."""
        taus, rates, drates = np.empty(count), np.empty(count), np.empty(count)
        for i in range(count):
            new = (
                min(self.rate + self.slew, self.target)
                if self.rate < self.target
                else max(self.rate - self.slew, self.target)
            )
            drates[i] = (new - self.rate) / self.dt
            self.rate = new
            self.tau = min(self.tau + self.rate * self.dt, self.plan.duration)
            taus[i], rates[i] = self.tau, self.rate
        self.rates = rates
        q, dq, ddq = self.plan.at(taus)
        return taus, q, dq * rates[:, None], ddq * (rates**2)[:, None] + dq * drates[:, None]

    def restore(self, tau: float, rate: float) -> None:
        """Go back to the plan time and rate of an earlier period (a replan from there)."""
        self.tau, self.rate = tau, rate

    @property
    def finished(self) -> bool:
        return self.tau >= self.plan.duration

    @property
    def halted(self) -> bool:
        return self.rate == 0.0 and self.target == 0.0


#: Time scaling a movement may be played at: a twentieth of its speed up to five times it
#: (faster ones rarely stay within the limits, which every plan is checked against).
SPEED_RANGE = (0.05, 5.0)


class _Chain:
    """Evaluator of two trajectories one after the other."""

    def __init__(self, first: Trajectory, second: Trajectory):
        self.first, self.second = first, second

    @property
    def segments(self) -> tuple[Segment, ...]:
        """Both trajectories' polynomial segments, if both have them (for the limit check)."""
        first, second = self.first.segments, self.second.segments
        if not (first and second):
            return ()
        shift = self.first.duration
        return first + tuple(Segment(seg.t0 + shift, seg.duration, seg.coeffs) for seg in second)

    def __call__(self, t):
        q, dq, ddq = self.first.at(t)
        late = t > self.first.duration
        if late.any():
            q[late], dq[late], ddq[late] = self.second.at(t[late] - self.first.duration)
        return q, dq, ddq


class _Scaled:
    def __init__(self, traj: Trajectory, speed: float):
        self.traj, self.speed = traj, speed

    @property
    def segments(self) -> tuple[Segment, ...]:
        """The segments in scaled time: q(s t) has the coefficients c_k s^k."""
        s = self.speed
        return tuple(
            Segment(seg.t0 / s, seg.duration / s, seg.coeffs * (s ** np.arange(len(seg.coeffs)))[:, None])
            for seg in self.traj.segments
        )

    def __call__(self, t):
        q, dq, ddq = self.traj.at(t * self.speed)
        return q, dq * self.speed, ddq * self.speed**2


def ease_in(q_from, trajectory: Trajectory, speed: float) -> Trajectory:
    """``trajectory`` preceded by a quintic from ``q_from`` to its first point at ``speed`` [rad/s] peak."""
    q_from = np.asarray(q_from, dtype=float)
    distance = float(np.abs(trajectory.q[0] - q_from).max())
    if distance < 1e-4:
        return trajectory
    duration = max(EASE_IN_MIN_DURATION, 1.875 * distance / speed)  # a quintic's peak speed is 1.875 x mean
    approach = Trajectory.from_segments(
        [Segment(0.0, duration, quintic_coefficients(q_from, trajectory.q[0], duration))], trajectory.rate
    )
    return Trajectory(
        _Chain(approach, trajectory), approach.duration + trajectory.duration, trajectory.rate, trajectory.n_joints
    )


def scaled(trajectory: Trajectory, speed: float) -> Trajectory:
    """The same path in time scaled by ``speed`` (2.0: twice as fast)."""
    low, high = SPEED_RANGE
    if not low <= speed <= high:  # NaN fails too
        raise InputError(f"speed scaling must be within {low:g} .. {high:g}, got {speed!r}")
    if speed == 1.0:
        return trajectory
    return Trajectory(_Scaled(trajectory, speed), trajectory.duration / speed, trajectory.rate, trajectory.n_joints)
