"""Teaching: jog the arm, capture waypoints, record paths, guide the arm by hand.

- Jog a joint by a step, or continuously until stopped; jog the tool point along x, y or
  z through the IK (a straight tool line). Every jog is a short movement through the
  runner, capped at the teaching speed (default 250 mm/s at the tool point, as
  industrial reduced-speed teaching).
- Every jog stops at the collision model's margin (:mod:`manip.model.collision`): it is cut
  short where a body would come closer to another or to the world than it may, and
  :attr:`Teacher.note` says which bodies are close; capturing a pose in collision is refused.
- Capture the present pose as a waypoint.
- Record the encoder signals while the arm moves (by jogging, or by hand in free-drive),
  filter them (zero-phase low-pass: the thesis had to filter its encoder signals) and
  thin them to waypoints on request.
- Free-drive: the drives only hold the arm's weight (gravity feedforward, no position
  loop), so on a real arm it can be guided by hand — the thesis's arm is not self-locking.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from manip.arm.base import Arm, ArmState
from manip.arm.protocol import Mode
from manip.errors import InputError
from manip.model.collision import CollisionModel, Hit
from manip.model.robot import Robot
from manip.motion.cartesian import Line, cartesian_trajectory
from manip.motion.trajectory import Segment, Trajectory, quintic_coefficients
from manip.movements.library import Movement, RecordedPath, Waypoint
from manip.run.runner import RunControl, Runner, RunOptions, RunResult

if TYPE_CHECKING:
    from manip.model.dynamics.identified import IdentifiedModel

TEACH_TOOL_SPEED = 0.25  # [m/s] at the tool point


def tool_speed_cap(robot: Robot, traj: Trajectory, cap: float) -> float:
    """How much longer ``traj`` must take so the tool point stays under ``cap`` [m/s] (>= 1)."""
    speeds = np.linalg.norm(
        np.einsum("nij,nj->ni", np.array([robot.jacobian(q) for q in traj.q[::10]]), traj.dq[::10]), axis=1
    )
    return max(1.0, float(speeds.max()) / cap * 1.02)


#: [rad] a continuous joint jog ends this far inside the limit it runs towards
JOG_STOPS_SHORT_OF_LIMIT = 0.02


def within_limits(make, duration: float, robot: Robot, cap: float) -> Trajectory:
    """``make(duration)`` stretched until the joints' speed and acceleration limits and the
    tool speed ``cap`` [m/s] all hold (a teaching move is never refused for being fast)."""
    params = robot.params
    for _ in range(8):
        traj = make(duration)
        factor = max(
            float((np.abs(traj.dq).max(axis=0) / params.velocity_limits).max()),
            float(np.sqrt((np.abs(traj.ddq).max(axis=0) / params.acceleration_limits).max())),
            tool_speed_cap(robot, traj, cap),
        )
        if factor <= 1.0:
            return traj
        duration *= factor * 1.02
    return traj


def joint_move(q_from, q_to, robot: Robot, cap: float, rate: float) -> Trajectory:
    """A rest-to-rest quintic from q_from to q_to within the joint limits and the tool cap."""
    q_from, q_to = np.asarray(q_from, float), np.asarray(q_to, float)
    duration = max(0.2, float((1.875 * np.abs(q_to - q_from) / (0.5 * robot.params.velocity_limits)).max()))

    def make(T):
        return Trajectory.from_segments([Segment(0.0, T, quintic_coefficients(q_from, q_to, T))], rate)

    return within_limits(make, duration, robot, cap)


@dataclass
class Recording:
    """Samples of a recorded path: device times [s] and positions [rad]."""

    t: list = field(default_factory=list)
    q: list = field(default_factory=list)

    def add(self, state: ArmState) -> None:
        if not self.t or state.time > self.t[-1]:
            self.t.append(state.time)
            self.q.append(np.array(state.q))


def filtered_path(recording: Recording, rate: float = 100.0, cutoff: float = 4.0) -> RecordedPath:
    """The recording resampled at ``rate`` [Hz] and low-pass filtered without delay (filtfilt)."""
    from scipy.signal import butter, filtfilt

    if len(recording.t) < 2:
        raise InputError("the recording holds fewer than 2 samples: nothing was recorded")
    t = np.array(recording.t) - recording.t[0]
    q = np.array(recording.q)
    grid = np.arange(0.0, t[-1] + 0.5 / rate, 1.0 / rate)
    resampled = np.column_stack([np.interp(grid, t, q[:, j]) for j in range(q.shape[1])])
    b, a = butter(2, cutoff / (0.5 * rate))
    if len(grid) > 3 * max(len(a), len(b)):
        resampled = filtfilt(b, a, resampled, axis=0, padtype="odd")
    return RecordedPath(rate, resampled)


def thin(path: RecordedPath, tolerance: float = 0.01) -> list[Waypoint]:
    """Waypoints keeping the path within ``tolerance`` [rad] (Ramer-Douglas-Peucker in joint space)."""
    q = path.q
    keep = np.zeros(len(q), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(q) - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        w = np.linspace(0.0, 1.0, b - a + 1)[:, None]
        chord = q[a] + w * (q[b] - q[a])
        error = np.abs(q[a : b + 1] - chord).max(axis=1)
        k = int(np.argmax(error))
        if error[k] > tolerance:
            keep[a + k] = True
            stack += [(a, a + k), (a + k, b)]
    index = np.flatnonzero(keep)
    times = index / path.rate
    waypoints = [Waypoint(tuple(q[index[0]]), 0.0)]
    for i, t_prev in zip(index[1:], times[:-1]):
        waypoints.append(Waypoint(tuple(q[i]), float(i / path.rate - t_prev)))
    return waypoints


def clear_part(model: CollisionModel, q_from, q_to) -> tuple[float, Hit | None]:
    """How far (0..1) along the straight joint-space line from q_from to q_to the arm stays
    clear, and the hit that ends it (None: clear all the way). The line is sampled so that
    no point moves more than a quarter of the margin from one sample to the next, and the
    part kept ends one sample before the first that is too close."""
    q_from, q_to = np.asarray(q_from, float), np.asarray(q_to, float)
    reach = float(np.max(np.abs(q_to - q_from)) * model.speed / float(model.params.velocity_limits.min()))
    n = max(2, int(math.ceil(reach / (0.25 * model.margin))) + 1)
    s = np.linspace(0.0, 1.0, n)
    hit = model.first_hit(q_from + s[:, None] * (q_to - q_from), coming_back=True)
    if hit is None:
        return 1.0, None
    return float(s[max(hit.index - 1, 0)]), hit


class Teacher:
    """Teaching session on one arm: jogs, waypoints, recordings."""

    def __init__(
        self,
        arm: Arm,
        robot: Robot,
        tool_speed: float = TEACH_TOOL_SPEED,
        options: RunOptions | None = None,
        identified: IdentifiedModel | None = None,
    ):
        """``identified``: the arm profile's model, for the jogs' feedforward (with the
        default ``options``)."""
        self.arm = arm
        self.robot = robot
        self.tool_speed = tool_speed
        # a stop replans the queue (REPLAN) and acts at once, so the jog's look-ahead only has
        # to outlast the host's gaps
        self.options = options or RunOptions(
            mode=Mode.STREAMING, feedforward="dynamic", lookahead=1.0, settle=0.05, identified=identified
        )
        self.waypoints: list[Waypoint] = []
        self.recording: Recording | None = None
        self.collisions = CollisionModel.of(robot)
        #: what cut the last jog short ("forearm and tablet 10.1 mm apart ..."), or None
        self.note: str | None = None
        self.control = RunControl()
        #: sees every cycle of every jog, ``on_cycle(state, q_ref)`` (a screen's live status)
        self.on_cycle: Callable[[ArmState, np.ndarray], None] | None = None

    @property
    def rate(self) -> float:
        return self.robot.params.control.rate

    def _run(self, traj: Trajectory) -> RunResult:
        self.control = RunControl()
        recording, observer = self.recording, self.on_cycle

        def on_cycle(state: ArmState, reference: np.ndarray) -> None:
            if recording is not None:
                recording.add(state)
            if observer is not None:
                observer(state, reference)

        return Runner(self.arm, self.robot, self.options).run(traj, on_cycle=on_cycle, control=self.control)

    def _joint_jog(self, q: np.ndarray, target: np.ndarray) -> RunResult:
        """A joint jog from q to target, cut short at the collision model's margin."""
        part, hit = clear_part(self.collisions, q, target)
        self.note = None
        if hit is not None:
            self.note = f"stopped at the margin: a step farther, {hit.gap}"
            target = q + part * (target - q)
            if part == 0.0 or np.abs(target - q).max() < 1e-6:
                return _no_move(self.arm, self.note)
        return self._run(joint_move(q, target, self.robot, self.tool_speed, self.rate))

    def jog_joint(self, joint: int, step: float) -> RunResult:
        """Move one joint by ``step`` [rad] (clipped to its limits and to the collision margin)."""
        q = self.arm.read_state().q
        target = q.copy()
        p = self.robot.params
        target[joint] = float(np.clip(q[joint] + step, p.lower_limits[joint], p.upper_limits[joint]))
        return self._joint_jog(q, target)

    def jog_joint_continuous(self, joint: int, direction: int) -> RunResult:
        """Move one joint towards its limit at teaching speed until :meth:`stop` (or the
        limit, or the collision margin)."""
        p = self.robot.params
        q = self.arm.read_state().q
        target = q.copy()
        short = JOG_STOPS_SHORT_OF_LIMIT
        target[joint] = p.upper_limits[joint] - short if direction > 0 else p.lower_limits[joint] + short
        return self._joint_jog(q, target)

    def jog_tool(self, axis: int, step: float) -> RunResult:
        """Move the tool point by ``step`` [m] along base axis 0, 1 or 2 (x, y, z), straight;
        cut short at the collision model's margin."""
        q = self.arm.read_state().q
        start = self.robot.fk(q)
        end = start.copy()
        end[axis] += step
        self.note = None

        def plan(stop):
            line = Line(start, stop)
            duration = max(0.2, 1.875 * float(np.linalg.norm(stop - start)) / self.tool_speed)
            make = lambda T: cartesian_trajectory(self.robot, line, T, self.rate, q_start=q)  # noqa: E731
            return within_limits(make, duration, self.robot, self.tool_speed)

        traj = plan(end)
        hit = self.collisions.check_trajectory(traj, coming_back=True)
        if hit is not None:
            self.note = f"stopped at the margin: a step farther, {hit.gap}"
            clear = traj.q[max(self._index_at(traj, hit.t) - 1, 0)]
            end = self.robot.fk(clear)
            if float(np.linalg.norm(end - start)) < 1e-5:
                return _no_move(self.arm, self.note)
            traj = plan(end)
        return self._run(traj)

    @staticmethod
    def _index_at(traj: Trajectory, t: float) -> int:
        """The last of the trajectory's samples at or before t [s]."""
        return int(np.searchsorted(traj.t, t, side="right")) - 1

    def stop(self) -> None:
        """End a continuous jog (decelerates along the path)."""
        self.control.stop("jog stopped")

    def capture(self, dwell: float = 0.0) -> Waypoint:
        """The present pose as a waypoint; its duration keeps the tool under the teaching speed.
        A pose closer to the arm's body or its world than the margin is refused
        (:class:`~manip.model.collision.CollisionError`)."""
        q = self.arm.read_state().q
        self.collisions.refuse_pose(q, "the waypoint is not captured")
        if not self.waypoints:
            duration = 0.0
        else:  # from the last waypoint kept (a dropped one no longer counts)
            probe = joint_move(np.array(self.waypoints[-1].q), q, self.robot, self.tool_speed * 0.5, self.rate)
            duration = round(max(1.0, probe.duration), 2)
        waypoint = Waypoint(tuple(float(v) for v in q), duration, dwell, tuple(float(v) for v in self.robot.fk(q)))
        self.waypoints.append(waypoint)
        return waypoint

    def start_recording(self) -> None:
        self.recording = Recording()
        self.recording.add(self.arm.read_state())

    def stop_recording(self, rate: float = 100.0) -> RecordedPath:
        recording, self.recording = self.recording, None
        if recording is None:
            raise InputError("no recording in progress")
        recording.add(self.arm.read_state())
        return filtered_path(recording, rate)

    def movement(self, name: str, description: str = "", path: RecordedPath | None = None) -> Movement:
        """The taught waypoints (or a recorded path) as a movement to save."""
        params = self.robot.params
        if path is not None:
            return Movement(name, params.name, params.joint_names, "recording", description=description, path=path)
        if len(self.waypoints) < 2:
            raise InputError(f"capture at least 2 waypoints first ({len(self.waypoints)} so far)")
        return Movement(
            name, params.name, params.joint_names, "waypoints", description=description, waypoints=tuple(self.waypoints)
        )


def _no_move(arm: Arm, cause: str) -> RunResult:
    """The result of a jog that could not move at all (the arm already at the margin)."""
    state = arm.read_state()
    empty = np.empty((0, arm.params.n_joints))
    return RunResult(True, "", None, np.empty(0), empty, empty, empty, [], 0, state)


#: [Hz] how often free-drive reports the nearest pair
CLEARANCE_RATE = 20.0


def free_drive(
    arm: Arm,
    robot: Robot,
    control: RunControl,
    on_cycle=None,
    duration: float = math.inf,
    on_clearance: Callable[[str, float, bool], None] | None = None,
) -> list[ArmState]:
    """Free-drive until ``control`` stops it: the device carries the arm's weight itself (its
    gravity model, Mode.FREE_DRIVE) and a hand guides the arm; at the end the device holds
    the pose where the hand left it.

    The host only watches (at the control rate): a host that stalls longer than the
    device's watchdog gets a protective stop, which holds the arm. Returns the states seen;
    feed them to a :class:`Recording`.
    """
    dt = 1.0 / arm.params.control.rate
    arm.enable(Mode.FREE_DRIVE)
    clock = arm.clock
    start = clock.now()
    states = []
    k = 0
    every = max(1, round(arm.params.control.rate / CLEARANCE_RATE))
    model = CollisionModel.of(robot) if on_clearance is not None else None
    while not control.ended and clock.now() - start < duration:
        state = arm.read_state()
        if state.stopped:
            break
        states.append(state)
        if on_cycle is not None:
            on_cycle(state)
        if model is not None and on_clearance is not None and k % every == 0:
            nearest = model.closest(state.q)
            if nearest is not None:
                pair, distance = nearest
                on_clearance(str(pair), distance, distance < pair.allowed)
        k += 1
        clock.sleep_until(start + k * dt)
    if control.estop:
        arm.emergency_stop()
    elif control.halt_reason:
        arm.protective_stop()
    elif not arm.read_state().stopped:
        arm.enable(Mode.STREAMING)  # hold where the hand left the arm
    return states
