"""The runner: one loop for every arm — trajectory -> controller -> arm — with logs and stops.

- Eases in from the arm's present pose to the movement's first point (a quintic at a
  gentle speed) instead of jumping.
- DIRECT mode: the host runs manip's PID (+ feedforward) at the control rate, paced by
  absolute deadlines (never relative sleeps), counting overruns.
- STREAMING mode: the host keeps the device's setpoint buffer ``lookahead`` seconds
  ahead, at a relaxed rate; the device runs the same PID at 1 kHz, so host stalls
  shorter than the lookahead leave the motion undisturbed.
- Logs every cycle (t, reference, measured, voltages and their parts) to a CSV file
  the experiments and identification read; the log is flushed as it goes and closed
  properly on every stop.
- Stops: tracking error beyond tolerance, NaN, a link failure or a stop the device
  latched end the run with the cause in plain words; a latched stop needs a reset.
"""

from __future__ import annotations

import contextlib
import enum
import gc
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from manip.arm.base import Arm, ArmLinkError, ArmRefused, ArmState
from manip.arm.protocol import Flag, Mode
from manip.constants import LIMIT_OVERTRAVEL
from manip.control.controllers import PID, Feedforward
from manip.errors import TrajectoryError
from manip.model import limits
from manip.model.collision import CollisionError, CollisionModel
from manip.model.robot import COMPILED_BATCH, Robot
from manip.motion.trajectory import Trajectory
from manip.run.log import RunLog
from manip.run.timeline import Timeline, ease_in, scaled

if TYPE_CHECKING:
    from manip.model.dynamics.identified import IdentifiedModel

#: [s] a replanned stream starts this far ahead of the device: the new setpoints must reach it first
REPLAN_MARGIN = 0.03
#: the share of the device's setpoint buffer a stream fills at most (a replan needs room)
BUFFER_FILL = 0.9
#: [s] the widest spacing of streamed setpoints (the device interpolates linearly between them)
MAX_SETPOINT_SPACING = 0.02
#: a host cycle ending more than this many periods after the next slot's deadline is an overrun
OVERRUN_SLACK = 0.5
#: direct mode: a VOLTAGES reply older than this many periods (the host stalled after it) is
#: not used; the cycle reads a fresh state instead (two round trips, that cycle only)
STALE_REPLY = 1.5
#: how a user clears a latched stop (it never moves the arm)
RESET_HINT = "reset it first (`manip reset`, with --port for a serial arm; ctrl+r in the app)"
#: [s] the first setpoint of a stream lies this far ahead of the device: a host stalled right
#: after sending it (before the queue has filled) must not leave the device without setpoints
START_LEAD = 0.15


#: [rad] how far a pose reported at ENABLE may lie from the one read just before, beyond what
#: the arm can move between: a falling arm's few counts, a hold's first sag
ENABLE_JUMP_SLACK = 0.01


@dataclass(frozen=True)
class RunOptions:
    mode: Mode = Mode.STREAMING
    feedforward: str = "dynamic"  #: none, static or dynamic (the controller's model)
    speed: float = 1.0  #: time scaling: 0.5 plays the movement at half speed
    tracking_tolerance: float = 0.25  #: [rad] beyond it: protective stop
    ease_in_speed: float = 0.5  #: [rad/s] peak joint speed when easing in
    lookahead: float = 1.5  #: [s] of setpoints kept queued on the device (streaming); pauses and stops replan it
    host_period: float = 0.01  #: [s] host cycle in streaming mode
    settle: float = 0.2  #: [s] held at the end before the run counts as finished
    #: [s] longest the run waits after ``settle`` for the arm to come to rest at its end
    #: (:data:`SETTLED`): a run that ends lagging (PID only, a heavy arm) finishes its motion
    #: inside the run, where it is shown, not after it
    settle_timeout: float = 3.0
    log_path: Path | None = None
    #: the arm's identified model (its profile's, :mod:`manip.arm.profile`): the dynamic
    #: feedforward is built on it instead of the parameter file's model
    identified: IdentifiedModel | None = None


class StopCause(enum.Enum):
    """Why a run ended: what code branches on (the cause's text is for people)."""

    COMPLETED = "completed"
    USER_STOP = "user stop"  #: RunControl.stop: the plan came to rest along its path, the arm holds
    PROTECTIVE_STOP = "protective stop"  #: RunControl.protective_stop: decelerated, latched, holding
    EMERGENCY_STOP = "emergency stop"  #: drives cut
    DEVICE_STOPPED = "device stopped"  #: the device latched a stop of its own (limit, watchdog, underrun, fault)
    TRACKING_ERROR = "tracking error"  #: beyond the tolerance: protective stop
    NON_FINITE = "non-finite"  #: the arm reported a non-finite position: protective stop
    LINK_LOST = "link lost"  #: the serial link failed
    REFUSED = "refused"  #: the arm refused a command mid-run


class Cause(str):
    """The text of why a run ended, with its :class:`StopCause` as ``kind``."""

    kind: StopCause

    def __new__(cls, text: str, kind: StopCause) -> Cause:
        cause = super().__new__(cls, text)
        cause.kind = kind
        return cause


@dataclass
class RunResult:
    completed: bool
    cause: str  #: why the run ended early, '' when completed (a :class:`Cause`)
    log_path: Path | None
    t: np.ndarray
    q_ref: np.ndarray
    q: np.ndarray
    u: np.ndarray
    periods: list = field(default_factory=list)  #: [s] between host cycles
    overruns: int = 0
    final_state: ArmState | None = None

    @property
    def stop(self) -> StopCause:
        """Why the run ended."""
        if self.completed:
            return StopCause.COMPLETED
        return getattr(self.cause, "kind", StopCause.REFUSED)

    @property
    def mse(self) -> np.ndarray:
        """Mean squared tracking error per joint [rad^2] (measured positions)."""
        return np.mean((self.q_ref - self.q) ** 2, axis=0) if len(self.t) else np.full(self.q.shape[1:], np.nan)

    def period_stats(self) -> dict:
        if not self.periods:
            return {}
        p = np.array(self.periods)
        return {
            "median_ms": float(np.median(p) * 1e3),
            "p99_ms": float(np.percentile(p, 99) * 1e3),
            "max_ms": float(p.max() * 1e3),
            "overruns": self.overruns,
        }


class RunControl:
    """Requests to a running movement from another thread (a UI): pause, resume, stop, E-stop.

    ``pause`` and ``stop`` decelerate along the path (the timeline slows to a halt);
    ``protective_stop`` has the device stop at its acceleration limits and hold, latched
    (the terminal or the process is going away: there is no time to follow the path);
    ``emergency_stop`` cuts the drives at once and is also sent to the arm directly.
    """

    def __init__(self) -> None:
        self.paused = False
        self.stop_reason: str | None = None
        self.halt_reason: str | None = None
        self.estop = False
        #: [s] plan time reached and the plan's whole duration (ease-in included), for a
        #: progress display: it stands still while paused and never passes the total
        self.progress: tuple[float, float] = (0.0, 0.0)
        self.running = False  #: a run is under way (:meth:`Runner.run` sets it)

    def pause(self) -> None:
        self.paused = True

    def resume(self) -> None:
        self.paused = False

    def stop(self, reason: str = "stopped by the user") -> None:
        self.stop_reason = reason

    def protective_stop(self, reason: str) -> None:
        self.halt_reason = self.halt_reason or reason

    def emergency_stop(self) -> None:
        self.estop = True

    @property
    def ended(self) -> bool:
        """True once a stop of any kind was asked for."""
        return bool(self.estop or self.halt_reason or self.stop_reason)


class CycleRecorder:
    """What every host cycle of a run leaves, in either mode: its log row, its samples of the
    result, the ``on_cycle`` call, and the wait for the next cycle.

    Cycles are paced by absolute deadlines ``start + k period``, never by relative sleeps.
    One overrun rule: a cycle that ends more than :data:`OVERRUN_SLACK` periods after the
    next slot's deadline is an overrun, and the slots it missed are skipped (no burst of
    catch-up cycles: both loops work from the device's present, not from a count of cycles).
    """

    def __init__(self, log: RunLog, clock, period: float, n_joints: int, on_cycle=None):
        self.log, self.clock, self.period, self.on_cycle = log, clock, period, on_cycle
        self.n_joints = n_joints
        self.t: list[float] = []
        self.q_ref: list[np.ndarray] = []
        self.q: list[np.ndarray] = []
        self.u: list[np.ndarray] = []
        self.periods: list[float] = []  # [s] between the ends of consecutive cycles
        self.overruns = 0
        self._start = self._last = clock.now()
        self._slot = 0

    def record(self, state: ArmState, q_ref, u, u_pid, u_ff) -> None:
        """One cycle's sample: the state read, the reference (n,) [rad] and the voltages (n,) [V]."""
        self.log.write(state.time, q_ref, state.q, state.dq, u, u_pid, u_ff, state.flags)
        self.t.append(state.time)
        self.q_ref.append(q_ref)
        self.q.append(state.q)
        self.u.append(u)
        if self.on_cycle is not None:
            self.on_cycle(state, q_ref)

    def wait_for_next(self) -> None:
        """End this cycle: count it, then sleep until the next slot's deadline."""
        self._slot += 1
        now = self.clock.now()
        self.periods.append(now - self._last)
        self._last = now
        if now > self._start + (self._slot + OVERRUN_SLACK) * self.period:
            self.overruns += 1
            self._slot = int((now - self._start) / self.period) + 1
        self.clock.sleep_until(self._start + self._slot * self.period)

    def result(self, cause: str, final: ArmState | None) -> RunResult:
        rows = lambda samples: np.array(samples).reshape(-1, self.n_joints)  # noqa: E731
        return RunResult(
            not cause,
            cause,
            self.log.path,
            np.array(self.t),
            rows(self.q_ref),
            rows(self.q),
            rows(self.u),
            self.periods,
            self.overruns,
            final,
        )


def _refused(exc: TrajectoryError, suffix: str) -> tuple:
    """The arguments of ``exc``'s type again, its message extended by ``suffix``."""
    if isinstance(exc, CollisionError):
        return (f"{exc}{suffix}", exc.hit)
    return (f"{exc}{suffix}", exc.t, exc.joint)


class Runner:
    """Plays trajectories on an arm (any :class:`~manip.arm.base.Arm`), each checked against
    the joint limits and the arm's body and world (:mod:`manip.model.collision`) before
    anything is sent."""

    def __init__(self, arm: Arm, model: Robot | None = None, options: RunOptions = RunOptions()):
        self.arm = arm
        self.model = model or Robot(arm.params)
        self.options = options
        self.collisions = CollisionModel.of(self.model)
        #: the last plan's ease-in went through the world's ready pose
        self.via_ready = False

    def approach(self, q_from: np.ndarray, trajectory: Trajectory) -> Trajectory:
        """``trajectory`` eased in from pose ``q_from``: straight in joint space, or through the
        world's ready pose when the straight way would collide; checked against the limits
        (from a pose past one, back inside) and the collision model (from a pose too close,
        away). Raises :class:`TrajectoryError` or :class:`CollisionError`."""
        speed = self.options.ease_in_speed
        plan = ease_in(q_from, trajectory, speed)
        plan.check(self.arm.params, from_outside=True)  # an arm a stop left past a limit comes back
        hit = self.collisions.check_trajectory(plan, coming_back=True)
        self.via_ready = False
        ready = self.collisions.world.ready
        if hit is not None and ready is not None:
            routed = ease_in(q_from, ease_in(np.array(ready), trajectory, speed), speed)
            routed.check(self.arm.params, from_outside=True)
            if self.collisions.check_trajectory(routed, coming_back=True) is None:
                self.via_ready = True
                return routed
        if hit is not None:
            via = " (and through the ready pose too)" if ready is not None else ""
            raise CollisionError(f"the ease-in{via}: {hit.describe()}", hit)
        return plan

    def run(
        self,
        trajectory: Trajectory,
        on_cycle: Callable[[ArmState, np.ndarray], None] | None = None,
        control: RunControl | None = None,
    ) -> RunResult:
        """Run a trajectory to the end or to a stop; ``on_cycle(state, q_ref)`` sees every
        cycle; ``control`` takes pause / resume / stop / emergency stop from another thread."""
        opts = self.options
        try:
            # a plan may start past a limit (where a stop left the arm: `manip goto` plans from the
            # arm's pose) and come back in, never go farther out; its ease-in is checked from the
            # arm's pose, so a plan starting outside is run only from there
            trajectory.check(self.arm.params, from_outside=True)
            self.collisions.refuse(trajectory, coming_back=True)  # the ease-in is checked from the arm's pose
        except TrajectoryError as exc:
            raise type(exc)(*_refused(exc, "; nothing was sent: the arm has not moved")) from None
        state = self.arm.read_state()
        if state.stopped:
            raise ArmRefused(f"the arm is stopped ({state.stop_cause}): {RESET_HINT}")
        if not np.isfinite(state.q).all():
            raise ArmRefused("the arm reports a non-finite position")
        try:
            plan = self.approach(state.q, scaled(trajectory, opts.speed))
        except TrajectoryError as exc:
            raise type(exc)(
                *_refused(exc, " (the ease-in from where the arm is included); nothing was sent: the arm has not moved")
            ) from None
        log = RunLog(opts.log_path, self.arm.params.joint_names)
        control = control or RunControl()
        try:
            control.running = True
            with frozen_heap():
                if opts.mode == Mode.DIRECT:
                    return self._run_direct(plan, log, on_cycle, control, state)
                return self._run_streaming(plan, log, on_cycle, control, state)
        except BaseException:
            # anything unforeseen mid-run (a log that cannot be written, a callback's error,
            # Ctrl-C): the arm decelerates and holds before the error goes on
            self._stop()
            raise
        finally:
            control.running = False
            log.close()

    # ------------------------------------------------------------------ direct

    def _enable(self, mode: Mode, before: ArmState) -> ArmState:
        """ENABLE, and refuse (ArmRefused, the arm held by a protective stop) when the pose it
        reports is not where the plan starts: farther from the pose read just before than
        the arm can move in the device time between (velocity limits x 1.25, plus
        ENABLE_JUMP_SLACK), or past a limit by more than a stop can leave it. A plan from
        the old pose would snap the arm back at full voltage."""
        after = self.arm.enable(mode)
        params = self.arm.params
        names = params.joint_names
        elapsed = max(after.time - before.time, 0.0)
        reach = 1.25 * params.velocity_limits * elapsed + ENABLE_JUMP_SLACK
        jump = np.abs(after.q - before.q)
        problem = ""
        if not np.isfinite(after.q).all():
            problem = f"reports a position that is not a number, {after.q.tolist()}"
        elif (jump > reach).any():
            j = int(np.argmax(jump - reach))
            problem = (
                f"reported the {names[j]} at {after.q[j]:+.4f} rad on ENABLE, {before.q[j]:+.4f} rad "
                f"{elapsed * 1e3:.0f} ms before: farther than it can move"
            )
        else:
            beyond = limits.first_violation(after.q, params.lower_limits, params.upper_limits, LIMIT_OVERTRAVEL)
            if beyond is not None:
                j = beyond.joint
                past = max(beyond.lower - beyond.value, beyond.value - beyond.upper)
                problem = f"reports the {names[j]} at {after.q[j]:+.4f} rad, {past:.3f} rad past its limit"
        if problem:
            self._stop()
            raise ArmRefused(
                f"the arm {problem}: nothing was sent (the encoders, their wiring or the link may be at fault)"
            )
        return after

    def _run_direct(self, plan: Trajectory, log: RunLog, on_cycle, control: RunControl, before: ArmState) -> RunResult:
        params = self.arm.params
        dt = 1.0 / params.control.rate
        feedforward = self._feedforward(plan)
        timeline = Timeline(plan, dt)
        pid = PID(params)
        clock = self.arm.clock
        self._enable(Mode.DIRECT, before)
        cycles = CycleRecorder(log, clock, dt, params.n_joints, on_cycle)
        cause = ""
        settle = int(self.options.settle / dt)
        previous_reading = None
        u = np.zeros(params.n_joints)
        try:
            # one round trip per cycle: the state of a cycle is the one the previous cycle's
            # VOLTAGES reply carried (the device's reading at its last tick: one sample old)
            state = self.arm.read_state()
            received = clock.now()
            while True:
                if clock.now() - received > STALE_REPLY * dt:
                    state = self.arm.read_state()  # the host stalled: a fresh reading, not the stale reply
                # the reference and the PID follow the device's clock: a host cycle that came
                # late advances them by the ticks it missed, one that read the same sample again
                # only keeps the link alive
                ticks = 1 if previous_reading is None else int(round((state.time - previous_reading) / dt))
                if ticks <= 0:
                    _, state = self.arm.drive(u)
                    received = clock.now()
                else:
                    previous_reading = state.time
                    cause = self._control(control, timeline, state)
                    _, q_ref, dq_ref, ddq_ref = (a[-1:] for a in timeline.step(ticks))
                    control.progress = (timeline.tau, plan.duration)
                    cause = cause or self._check(state, q_ref[0])
                    if cause:
                        break
                    u_ff = feedforward.voltages(q_ref, dq_ref, ddq_ref)[0]
                    u, u_pid = pid.update(q_ref[0], state.q, u_ff, dq_ref[0], dt=ticks * dt)
                    applied, state = self.arm.drive(u)
                    received = clock.now()
                    # the log pairs the voltages with the newest reading, as the device sees
                    # them: the reply's tick, after which they apply (what identification needs)
                    cycles.record(state, q_ref[0], applied, u_pid, u_ff)
                    if timeline.finished or (timeline.halted and control.stop_reason):
                        settle -= ticks
                        if settle < 0:
                            cause = Cause(control.stop_reason, StopCause.USER_STOP) if control.stop_reason else ""
                            break
                cycles.wait_for_next()
        except ArmLinkError as exc:
            cause = Cause(f"link to the arm lost: {exc}", StopCause.LINK_LOST)
        except ArmRefused as exc:
            cause = self._refused(exc, control)
        if getattr(cause, "kind", None) is not StopCause.LINK_LOST:
            self._hand_over_hold()
        return self._finish(cause, cycles)

    def _hand_over_hold(self) -> None:
        """After a direct-mode run the device holds the arm where it is (streaming mode, idle):
        direct mode needs a host sending every cycle, and a host that goes on to something
        else (a fit, a prompt) would have the watchdog cut the drives of an arm without brakes."""
        try:
            state = self.arm.read_state()
            if state.enabled and not state.stopped and not state.flags & Flag.STREAMING:
                self.arm.enable(Mode.STREAMING)
        except (ArmLinkError, ArmRefused):
            pass

    # ------------------------------------------------------------------ streaming

    def _run_streaming(
        self, plan: Trajectory, log: RunLog, on_cycle, control: RunControl, before: ArmState
    ) -> RunResult:
        params = self.arm.params
        opts = self.options
        dt = setpoint_spacing(self.arm.buffer_capacity, opts.lookahead, params.control.rate)
        feedforward = self._feedforward(plan)
        timeline = Timeline(plan, dt)
        clock = self.arm.clock
        state = self._enable(Mode.STREAMING, before)
        t0 = state.time + START_LEAD  # device time of the first setpoint; until then the device holds
        sent_refs: list[np.ndarray] = []  # the reference of every setpoint sent, by index
        sent_ff: list[np.ndarray] = []
        sent_plan: list[tuple[float, float]] = []  # the timeline's (tau, rate) of each
        requests = (timeline.target, control.stop_reason)  # a change replans the queue
        cycles = CycleRecorder(log, clock, opts.host_period, params.n_joints, on_cycle)
        cause = ""
        settle_until = None
        per_frame = self.arm.max_setpoints
        try:
            while True:
                # top up to a look-ahead from the device's present, not from the previous cycle's
                # reading: after a host stall the buffer is refilled in full at once
                state = self.arm.read_state()
                cause = self._control(control, timeline, state)
                changed, requests = (
                    (timeline.target, control.stop_reason) != requests,
                    (timeline.target, control.stop_reason),
                )
                replan = (
                    changed and not cause and self._rewind(timeline, state.time - t0, sent_refs, sent_ff, sent_plan)
                )
                if replan:
                    settle_until = None  # the run's end moves with the queue's
                horizon = state.time + opts.lookahead
                wanted = int(math.floor((horizon - t0) / dt)) + 1 - len(sent_refs)
                # once the plan has ended (or a stop has halted it), nothing more is queued: the
                # device holds its last setpoint, at rest, when the buffer runs dry; a replan is
                # sent in any case, with one setpoint at least, to take back what was queued
                ended = timeline.finished or (timeline.halted and control.stop_reason)
                while (wanted > 0 and not cause and not ended) or replan:
                    count = max(1, min(wanted, per_frame))
                    taus, q, dq, ddq = timeline.step(count)
                    u_ff = feedforward.voltages(q, dq, ddq)
                    times = t0 + dt * np.arange(len(sent_refs), len(sent_refs) + count)
                    state = self.arm.send_setpoints(times, q, dq, u_ff, replace=replan)
                    replan = False
                    sent_refs.extend(q)
                    sent_ff.extend(u_ff)
                    sent_plan.extend(zip(taus, timeline.rates))
                    wanted -= count
                reference, ff = _between(sent_refs, sent_ff, (state.time - t0) / dt, state.q)
                if sent_plan:  # the plan time of the setpoint the device follows now
                    now = int(np.clip((state.time - t0) / dt, 0, len(sent_plan) - 1))
                    control.progress = (float(sent_plan[now][0]), plan.duration)
                cause = cause or self._check(state, reference)
                cycles.record(state, reference, state.u, state.u - ff, ff)
                if cause:
                    break
                if (timeline.finished or (timeline.halted and control.stop_reason)) and settle_until is None:
                    settle_until = t0 + len(sent_refs) * dt + opts.settle
                if (
                    settle_until is not None
                    and state.time >= settle_until
                    and (_settled(state, reference) or state.time >= settle_until + opts.settle_timeout)
                ):
                    cause = Cause(control.stop_reason, StopCause.USER_STOP) if control.stop_reason else ""
                    break
                cycles.wait_for_next()
        except ArmLinkError as exc:
            cause = Cause(f"link to the arm lost: {exc}", StopCause.LINK_LOST)
        except ArmRefused as exc:
            cause = self._refused(exc, control)
        return self._finish(cause, cycles)

    # ------------------------------------------------------------------ shared

    def _feedforward(self, plan: Trajectory) -> Feedforward:
        """The run's feedforward, its first calls made now rather than in the real-time loop:
        one state (Pinocchio) and one batch (the compiled kernel, which a fresh install
        compiles once: seconds that would starve the loop and run the device's buffer dry)."""
        mode = self.options.feedforward
        identified = self.options.identified if mode == "dynamic" else None
        feedforward = Feedforward(self.model, mode, identified=identified)
        feedforward.voltages(*plan.at(np.zeros(1)))
        feedforward.voltages(*plan.at(np.linspace(0.0, plan.duration, COMPILED_BATCH)))
        return feedforward

    def _control(self, control: RunControl, timeline: Timeline, state: ArmState) -> str:
        """Apply the UI's requests; a reason when the run must end now (emergency stop)."""
        if control.estop:
            try:
                self.arm.emergency_stop()
            except (ArmLinkError, ArmRefused):
                pass
            return Cause("emergency stop: drives cut", StopCause.EMERGENCY_STOP)
        if control.halt_reason:
            self._stop()
            return Cause(f"protective stop ({control.halt_reason}): the arm holds its pose", StopCause.PROTECTIVE_STOP)
        timeline.target = 0.0 if (control.paused or control.stop_reason) else 1.0
        return ""

    @staticmethod
    def _rewind(timeline: Timeline, elapsed: float, sent_refs: list, sent_ff: list, sent_plan: list) -> bool:
        """A pause, resume or stop came: take back the setpoints queued beyond REPLAN_MARGIN
        from the device's present (``elapsed`` [s] since the first setpoint) and go on from
        there, so the change acts now rather than after the look-ahead. True when some were."""
        dt = timeline.dt
        keep = max(1, int(math.ceil((elapsed + REPLAN_MARGIN) / dt)))
        if keep >= len(sent_refs):
            return False
        timeline.restore(*sent_plan[keep - 1])
        del sent_refs[keep:], sent_ff[keep:], sent_plan[keep:]
        return True

    def _refused(self, exc: ArmRefused, control: RunControl) -> str:
        """Why the run ends when the arm refused a command mid-run: mostly a stop that came from
        elsewhere between two cycles (the screen's emergency stop), which says it better."""
        if control.estop:
            return Cause("emergency stop: drives cut", StopCause.EMERGENCY_STOP)
        try:
            state = self.arm.read_state()
        except (ArmLinkError, ArmRefused):
            state = None
        if state is not None and state.flags.latched:
            return _stopped(state)
        # a refused frame stops nothing on the device (it goes on with what was queued): the
        # run is over, so the arm decelerates and holds now
        self._stop()
        return Cause(f"the arm refused a command: {exc}", StopCause.REFUSED)

    def _check(self, state: ArmState, reference: np.ndarray) -> str:
        if state.flags.latched:
            return _stopped(state)
        if not np.isfinite(state.q).all():
            self._stop()
            return Cause("the arm reported a non-finite position", StopCause.NON_FINITE)
        error = np.abs(reference - state.q)
        if (error > self.options.tracking_tolerance).any():
            j = int(np.argmax(error))
            self._stop()
            name = self.arm.params.joints[j].name
            return Cause(
                f"tracking error of {name} reached {error[j]:.3f} rad (tolerance {self.options.tracking_tolerance:g} rad): protective stop",
                StopCause.TRACKING_ERROR,
            )
        return ""

    def _stop(self) -> None:
        try:
            self.arm.protective_stop()
        except (ArmLinkError, ArmRefused):
            pass

    def _finish(self, cause: str, cycles: CycleRecorder) -> RunResult:
        final = None
        if cause and getattr(cause, "kind", None) is not StopCause.LINK_LOST:
            try:
                final = self.arm.read_state()
            except (ArmLinkError, ArmRefused):
                final = None
        elif not cause:
            final = self.arm.read_state()
        return cycles.result(cause, final)


#: (position [rad], speed [rad/s]): a run's end is reached when every joint is this near its
#: last setpoint and this slow
SETTLED = (0.005, 0.02)


def _settled(state: ArmState, reference: np.ndarray) -> bool:
    return bool((np.abs(state.q - reference) <= SETTLED[0]).all() and (np.abs(state.dq) <= SETTLED[1]).all())


_frozen_runs = 0
_frozen_lock = threading.Lock()


@contextlib.contextmanager
def frozen_heap():
    """Within the block, what the host program had allocated before it is left out of the
    garbage collector's passes (:func:`gc.freeze`): a full collection of a large program's
    heap (a test session's, an application's) can hold the real-time loop for longer than
    the device's watchdog; the run's own garbage is collected as usual. Runs in several
    threads share one freeze, lifted when the last ends."""
    global _frozen_runs
    with _frozen_lock:
        if _frozen_runs == 0:
            gc.freeze()
        _frozen_runs += 1
    try:
        yield
    finally:
        with _frozen_lock:
            _frozen_runs -= 1
            if _frozen_runs == 0:
                gc.unfreeze()


def setpoint_spacing(capacity: int, lookahead: float, rate: float) -> float:
    """[s] between streamed setpoints: one control period, or the whole number of them that
    fits ``lookahead`` [s] into :data:`BUFFER_FILL` of a device buffer of ``capacity``."""
    ticks = max(1, math.ceil(lookahead * rate / (capacity * BUFFER_FILL)))
    spacing = ticks / rate
    if spacing > MAX_SETPOINT_SPACING:
        raise ArmRefused(
            f"the device buffers {capacity} setpoints: too few for a look-ahead of {lookahead:g} s "
            f"(they would be {spacing * 1e3:.0f} ms apart, {MAX_SETPOINT_SPACING * 1e3:.0f} ms at most)"
        )
    return spacing


def _between(refs: list, ffs: list, position: float, default: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The reference and feedforward the device follows at ``position`` (in setpoint periods
    after the first), interpolated between the setpoints sent as the device does."""
    if not refs:
        return default, np.zeros_like(default)
    k = min(max(position, 0.0), len(refs) - 1.0)
    i = min(int(k), len(refs) - 2) if len(refs) > 1 else 0
    w = k - i if len(refs) > 1 else 0.0
    if w == 0.0:
        return refs[i], ffs[i]
    return refs[i] + w * (refs[i + 1] - refs[i]), ffs[i] + w * (ffs[i + 1] - ffs[i])


def _stopped(state: ArmState) -> str:
    """Why a latched arm stopped, in plain words."""
    kind = StopCause.EMERGENCY_STOP if state.flags & Flag.ESTOP else StopCause.DEVICE_STOPPED
    return Cause(f"the arm stopped: {state.cause or _flag_words(state.flags)}", kind)


def _flag_words(flags: Flag) -> str:
    words = {
        Flag.WATCHDOG: "watchdog (the host went silent)",
        Flag.ESTOP: "emergency stop",
        Flag.STOPPED: "protective stop",
        Flag.STOPPING: "protective stop (decelerating)",
        Flag.UNDERRUN: "setpoint buffer ran dry",
        Flag.LIMIT: "a joint limit or a keep-out",
        Flag.FAULT: "fault",
        Flag.RUNAWAY: "a joint ran away from where the device drove it (drives cut)",
    }
    return ", ".join(text for flag, text in words.items() if flags & flag) or "stopped"
