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

import csv
import enum
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from manip.arm.base import Arm, ArmLinkError, ArmRefused, ArmState
from manip.arm.protocol import Flag, Mode
from manip.control.controllers import PID, Feedforward
from manip.errors import InputError, RunLogError
from manip.model.robot import Robot
from manip.motion.trajectory import Segment, Trajectory, quintic_coefficients

#: [s] a replanned stream starts this far ahead of the device: the new setpoints must reach it first
REPLAN_MARGIN = 0.03
#: [s] the first setpoint of a stream lies this far ahead of the device: a host stalled right
#: after sending it (before the queue has filled) must not leave the device without setpoints
START_LEAD = 0.15

#: [s] a pause or resume ramps the plan's rate over this long (no jolt)
RATE_RAMP = 0.3
#: [s] the shortest ease-in from where the arm is to the plan's first pose
EASE_IN_MIN_DURATION = 0.3
#: rows a run log buffers before it flushes (a crash loses at most this many)
LOG_FLUSH_ROWS = 200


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
    log_path: Path | None = None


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

    def __init__(self):
        self.paused = False
        self.stop_reason: str | None = None
        self.halt_reason: str | None = None
        self.estop = False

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


class RunLog:
    """The CSV log of a run: header of columns, one row per cycle, flushed as it goes.

    A row holds the state read at device time ``t`` (its encoder reading) and the voltages
    sent in that cycle; the device applies them from its next tick on.
    """

    def __init__(self, path: Path | None, joint_names):
        self.path = path
        self._file = None
        if path is not None:
            cols = ["t"]
            for prefix in ("q_ref", "q", "dq", "u", "u_pid", "u_ff"):
                cols += [f"{prefix}_{name}" for name in joint_names]
            try:  # written and flushed now: a log that cannot be written is said before the arm moves
                path.parent.mkdir(parents=True, exist_ok=True)
                self._file = open(path, "w", newline="", encoding="utf-8")
                self._writer = csv.writer(self._file)
                self._writer.writerow(cols + ["flags"])
                self._file.flush()
            except OSError as exc:
                if self._file is not None:
                    try:
                        self._file.close()
                    except OSError:
                        pass  # the same error again, from the close's flush
                    self._file = None
                raise OSError(exc.errno, f"cannot write the run log: {exc.strerror}", str(path)) from None
        self.rows = 0

    def write(self, t, q_ref, q, dq, u, u_pid, u_ff, flags) -> None:
        if self._file is None:
            return
        try:
            self._writer.writerow([f"{t:.6f}", *(f"{v:.9g}" for v in (*q_ref, *q, *dq, *u, *u_pid, *u_ff)), int(flags)])
            self.rows += 1
            if self.rows % LOG_FLUSH_ROWS == 0:
                self._file.flush()
        except OSError as exc:
            raise OSError(exc.errno, f"cannot write the run log: {exc.strerror}", str(self.path)) from None

    def close(self) -> None:
        if self._file is not None and not self._file.closed:
            try:
                self._file.flush()
                os.fsync(self._file.fileno())
            except OSError as exc:
                raise OSError(exc.errno, f"cannot write the run log: {exc.strerror}", str(self.path)) from None
            finally:
                try:
                    self._file.close()
                except OSError:
                    pass


def read_log(path: Path) -> dict:
    """A run log as arrays: ``t`` (K,), and ``q_ref``, ``q``, ``dq``, ``u``, ``u_pid``, ``u_ff`` (K, n).

    A file that is not a run log, or has a broken row, is refused naming the file and line.
    """
    from manip.files import UnreadableFile, open_text

    try:
        handle = open_text(path, "run log")
    except UnreadableFile as exc:
        raise RunLogError(str(exc)) from None
    with handle:
        try:
            rows, n = _log_rows(path, csv.reader(handle))
        except (UnicodeDecodeError, csv.Error) as exc:
            raise RunLogError(f"{path}: not a run log: {exc}") from None
    if not rows:
        raise RunLogError(f"{path}: the log has no rows")
    rows = np.array(rows)
    out = {"t": rows[:, 0], "flags": rows[:, -1].astype(int)}
    for k, name in enumerate(("q_ref", "q", "dq", "u", "u_pid", "u_ff")):
        out[name] = rows[:, 1 + k * n : 1 + (k + 1) * n]
    return out


def _log_rows(path: Path, reader) -> tuple[list[list[float]], int]:
    header = next(reader, [])
    n = (len(header) - 2) // 6
    if (
        n < 1
        or len(header) != 6 * n + 2
        or header[0] != "t"
        or header[-1] != "flags"
        or not header[1].startswith("q_ref_")
    ):
        raise RunLogError(
            f"{path}: not a run log: its header must be t, then q_ref, q, dq, u, u_pid, u_ff per joint, then flags"
        )
    rows = []
    for row in reader:
        if not row:
            continue
        if len(row) != len(header):
            raise RunLogError(
                f"{path}:{reader.line_num}: broken row of the run log: {len(row)} fields, the header has {len(header)}"
            )
        try:
            values = [float(v) for v in row]
        except ValueError:
            column, text = next((name, v) for name, v in zip(header, row) if not _is_float(v))
            shown = f" {text!r}" if len(text) <= 20 else ""
            raise RunLogError(
                f"{path}:{reader.line_num}: broken row of the run log: {column}{shown} is not a number"
            ) from None
        if not all(math.isfinite(v) for v in values):
            column = next(name for name, v in zip(header, values) if not math.isfinite(v))
            raise RunLogError(f"{path}:{reader.line_num}: broken row of the run log: {column} is not finite")
        rows.append(values)
    return rows, n


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


class Runner:
    """Plays trajectories on an arm (any :class:`~manip.arm.base.Arm`)."""

    def __init__(self, arm: Arm, model: Robot | None = None, options: RunOptions = RunOptions()):
        self.arm = arm
        self.model = model or Robot(arm.params)
        self.options = options

    def run(
        self,
        trajectory: Trajectory,
        on_cycle: Callable[[ArmState, np.ndarray], None] | None = None,
        control: RunControl | None = None,
    ) -> RunResult:
        """Run a trajectory to the end or to a stop; ``on_cycle(state, q_ref)`` sees every
        cycle; ``control`` takes pause / resume / stop / emergency stop from another thread."""
        opts = self.options
        trajectory.check(self.arm.params)
        state = self.arm.read_state()
        if state.stopped:
            raise ArmRefused(f"the arm is stopped ({state.cause or 'latched stop'}): reset it first")
        if not np.isfinite(state.q).all():
            raise ArmRefused("the arm reports a non-finite position")
        plan = ease_in(state.q, scaled(trajectory, opts.speed), opts.ease_in_speed)
        plan.check(self.arm.params)
        log = RunLog(opts.log_path, self.arm.params.joint_names)
        try:
            control = control or RunControl()
            if opts.mode == Mode.DIRECT:
                return self._run_direct(plan, log, on_cycle, control)
            return self._run_streaming(plan, log, on_cycle, control)
        except BaseException:
            # anything unforeseen mid-run (a log that cannot be written, a callback's error,
            # Ctrl-C): the arm decelerates and holds before the error goes on
            self._stop()
            raise
        finally:
            log.close()

    # ------------------------------------------------------------------ direct

    def _run_direct(self, plan: Trajectory, log: RunLog, on_cycle, control: RunControl) -> RunResult:
        params = self.arm.params
        dt = 1.0 / params.control.rate
        feedforward = self._feedforward(plan)
        timeline = Timeline(plan, dt)
        pid = PID(params)
        clock = self.arm.clock
        self.arm.enable(Mode.DIRECT)
        ts, refs, qs, us = [], [], [], []
        periods, overruns = [], 0
        cause = ""
        settle = int(self.options.settle / dt)
        start = clock.now()
        last = start
        previous_reading = None
        u = np.zeros(params.n_joints)
        k = 0
        try:
            while True:
                state = self.arm.read_state()
                # the reference and the PID follow the device's clock: a host cycle that came
                # late advances them by the ticks it missed, one that read the same sample again
                # only keeps the link alive
                ticks = 1 if previous_reading is None else int(round((state.time - previous_reading) / dt))
                if ticks <= 0:
                    self.arm.command_voltages(u)
                else:
                    previous_reading = state.time
                    cause = self._control(control, timeline, state)
                    _, q_ref, dq_ref, ddq_ref = (a[-1:] for a in timeline.step(ticks))
                    cause = cause or self._check(state, q_ref[0])
                    if cause:
                        break
                    u_ff = feedforward.voltages(q_ref, dq_ref, ddq_ref)[0]
                    u, u_pid = pid.update(q_ref[0], state.q, u_ff, dq_ref[0], dt=ticks * dt)
                    applied = self.arm.command_voltages(u)
                    log.write(state.time, q_ref[0], state.q, state.dq, applied, u_pid, u_ff, state.flags)
                    ts.append(state.time)
                    refs.append(q_ref[0])
                    qs.append(state.q)
                    us.append(applied)
                    if on_cycle is not None:
                        on_cycle(state, q_ref[0])
                    if timeline.finished or (timeline.halted and control.stop_reason):
                        settle -= ticks
                        if settle < 0:
                            cause = Cause(control.stop_reason, StopCause.USER_STOP) if control.stop_reason else ""
                            break
                k += 1
                now = clock.now()
                periods.append(now - last)
                last = now
                if now > start + (k + 0.5) * dt:
                    overruns += 1
                    k = int((now - start) / dt) + 1  # skip the slots already missed: no burst of catch-up cycles
                clock.sleep_until(start + k * dt)
        except ArmLinkError as exc:
            cause = Cause(f"link to the arm lost: {exc}", StopCause.LINK_LOST)
        except ArmRefused as exc:
            cause = self._refused(exc, control)
        return self._finish(cause, log, ts, refs, qs, us, periods, overruns)

    # ------------------------------------------------------------------ streaming

    def _run_streaming(self, plan: Trajectory, log: RunLog, on_cycle, control: RunControl) -> RunResult:
        params = self.arm.params
        opts = self.options
        dt = 1.0 / params.control.rate
        feedforward = self._feedforward(plan)
        timeline = Timeline(plan, dt)
        clock = self.arm.clock
        state = self.arm.enable(Mode.STREAMING)
        t0 = state.time + START_LEAD  # device time of the first setpoint; until then the device holds
        sent_refs: list[np.ndarray] = []  # the reference of every setpoint sent, by index
        sent_ff: list[np.ndarray] = []
        sent_plan: list[tuple[float, float]] = []  # the timeline's (tau, rate) of each
        requests = (timeline.target, control.stop_reason)  # a change replans the queue
        ts, refs, qs, us = [], [], [], []
        periods, overruns = [], 0
        cause = ""
        start = clock.now()
        last = start
        settle_until = None
        per_frame = self.arm.max_setpoints
        k = 0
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
                i = int(np.clip(round((state.time - t0) / dt), 0, len(sent_refs) - 1)) if sent_refs else 0
                reference = sent_refs[i] if sent_refs else state.q
                ff = sent_ff[i] if sent_ff else np.zeros(params.n_joints)
                cause = cause or self._check(state, reference)
                log.write(state.time, reference, state.q, state.dq, state.u, state.u - ff, ff, state.flags)
                ts.append(state.time)
                refs.append(reference)
                qs.append(state.q)
                us.append(state.u)
                if on_cycle is not None:
                    on_cycle(state, reference)
                if cause:
                    break
                if (timeline.finished or (timeline.halted and control.stop_reason)) and settle_until is None:
                    settle_until = t0 + len(sent_refs) * dt + opts.settle
                if settle_until is not None and state.time >= settle_until:
                    cause = Cause(control.stop_reason, StopCause.USER_STOP) if control.stop_reason else ""
                    break
                k += 1
                deadline = start + k * opts.host_period
                now = clock.now()
                periods.append(now - last)
                last = now
                if now > deadline + opts.host_period:
                    overruns += 1
                clock.sleep_until(deadline)
        except ArmLinkError as exc:
            cause = Cause(f"link to the arm lost: {exc}", StopCause.LINK_LOST)
        except ArmRefused as exc:
            cause = self._refused(exc, control)
        return self._finish(cause, log, ts, refs, qs, us, periods, overruns)

    # ------------------------------------------------------------------ shared

    def _feedforward(self, plan: Trajectory) -> Feedforward:
        """The run's feedforward, its first call (which loads the model's kernels, ~10 ms) made
        now rather than in the first control cycle."""
        feedforward = Feedforward(self.model, self.options.feedforward)
        feedforward.voltages(*plan.at(np.zeros(1)))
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
            return Cause(f"the arm refused a command: {exc}", StopCause.REFUSED)
        return _stopped(state) if state.flags.latched else Cause(f"the arm refused a command: {exc}", StopCause.REFUSED)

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

    def _finish(self, cause, log, ts, refs, qs, us, periods, overruns) -> RunResult:
        n = self.arm.params.n_joints
        final = None
        if cause and getattr(cause, "kind", None) is not StopCause.LINK_LOST:
            try:
                final = self.arm.read_state()
            except (ArmLinkError, ArmRefused):
                final = None
        elif not cause:
            final = self.arm.read_state()
        as_array = lambda rows: np.array(rows).reshape(-1, n)  # noqa: E731
        return RunResult(
            not cause,
            cause,
            log.path,
            np.array(ts),
            as_array(refs),
            as_array(qs),
            as_array(us),
            periods,
            overruns,
            final,
        )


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
        Flag.LIMIT: "joint limit",
        Flag.FAULT: "fault",
    }
    return ", ".join(text for flag, text in words.items() if flags & flag) or "stopped"
