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
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .arm.base import Arm, ArmLinkError, ArmRefused, ArmState
from .arm.protocol import Flag, Mode
from .control import PID, Feedforward
from .model import Robot
from .trajectory import Segment, Trajectory, quintic_coefficients


@dataclass(frozen=True)
class RunOptions:
    mode: Mode = Mode.STREAMING
    feedforward: str = "dynamic"  #: none, static or dynamic (the controller's model)
    speed: float = 1.0  #: time scaling: 0.5 plays the movement at half speed
    tracking_tolerance: float = 0.25  #: [rad] beyond it: protective stop
    ease_in_speed: float = 0.5  #: [rad/s] peak joint speed when easing in
    lookahead: float = 0.3  #: [s] of setpoints kept queued on the device (streaming)
    host_period: float = 0.01  #: [s] host cycle in streaming mode
    settle: float = 0.2  #: [s] held at the end before the run counts as finished
    log_path: Path | None = None


@dataclass
class RunResult:
    completed: bool
    cause: str  #: why the run ended early, '' when completed
    log_path: Path | None
    t: np.ndarray
    q_ref: np.ndarray
    q: np.ndarray
    u: np.ndarray
    periods: list = field(default_factory=list)  #: [s] between host cycles
    overruns: int = 0
    final_state: ArmState | None = None

    @property
    def mse(self) -> np.ndarray:
        """Mean squared tracking error per joint [rad^2] (measured positions)."""
        return np.mean((self.q_ref - self.q) ** 2, axis=0) if len(self.t) else np.full(self.q.shape[1:], np.nan)

    def period_stats(self) -> dict:
        if not self.periods:
            return {}
        p = np.array(self.periods)
        return {"median_ms": float(np.median(p) * 1e3), "p99_ms": float(np.percentile(p, 99) * 1e3), "max_ms": float(p.max() * 1e3), "overruns": self.overruns}


class _Chain:
    """Evaluator of two trajectories one after the other."""

    def __init__(self, first: Trajectory, second: Trajectory):
        self.first, self.second = first, second

    def __call__(self, t):
        q, dq, ddq = self.first.at(t)
        late = t > self.first.duration
        if late.any():
            q[late], dq[late], ddq[late] = self.second.at(t[late] - self.first.duration)
        return q, dq, ddq


class _Scaled:
    def __init__(self, traj: Trajectory, speed: float):
        self.traj, self.speed = traj, speed

    def __call__(self, t):
        q, dq, ddq = self.traj.at(t * self.speed)
        return q, dq * self.speed, ddq * self.speed**2


def ease_in(q_from, trajectory: Trajectory, speed: float) -> Trajectory:
    """``trajectory`` preceded by a quintic from ``q_from`` to its first point at ``speed`` [rad/s] peak."""
    q_from = np.asarray(q_from, dtype=float)
    distance = float(np.abs(trajectory.q[0] - q_from).max())
    if distance < 1e-4:
        return trajectory
    duration = max(0.3, 1.875 * distance / speed)  # a quintic's peak speed is 1.875 x mean
    approach = Trajectory.from_segments([Segment(0.0, duration, quintic_coefficients(q_from, trajectory.q[0], duration))], trajectory.rate)
    return Trajectory(_Chain(approach, trajectory), approach.duration + trajectory.duration, trajectory.rate, trajectory.n_joints)


def scaled(trajectory: Trajectory, speed: float) -> Trajectory:
    """The same path in time scaled by ``speed`` (2.0: twice as fast)."""
    if not (speed > 0 and math.isfinite(speed)):
        raise ValueError(f"speed scaling must be a positive number, got {speed!r}")
    if speed == 1.0:
        return trajectory
    return Trajectory(_Scaled(trajectory, speed), trajectory.duration / speed, trajectory.rate, trajectory.n_joints)


class RunLog:
    """The CSV log of a run: header of columns, one row per cycle, flushed as it goes."""

    def __init__(self, path: Path | None, joint_names):
        self.path = path
        self._file = None
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(path, "w", newline="", encoding="utf-8")
            self._writer = csv.writer(self._file)
            cols = ["t"]
            for prefix in ("q_ref", "q", "dq", "u", "u_pid", "u_ff"):
                cols += [f"{prefix}_{name}" for name in joint_names]
            self._writer.writerow(cols + ["flags"])
        self.rows = 0

    def write(self, t, q_ref, q, dq, u, u_pid, u_ff, flags) -> None:
        if self._file is None:
            return
        self._writer.writerow([f"{t:.6f}", *(f"{v:.9g}" for v in (*q_ref, *q, *dq, *u, *u_pid, *u_ff)), int(flags)])
        self.rows += 1
        if self.rows % 200 == 0:
            self._file.flush()

    def close(self) -> None:
        if self._file is not None and not self._file.closed:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()


def read_log(path: Path) -> dict:
    """A run log as arrays: ``t`` (K,), and ``q_ref``, ``q``, ``dq``, ``u``, ``u_pid``, ``u_ff`` (K, n)."""
    with open(path, newline="", encoding="utf-8") as handle:
        reader = csv.reader(handle)
        header = next(reader)
        rows = np.array([[float(v) for v in row] for row in reader if row])
    if rows.size == 0:
        raise ValueError(f"{path}: the log has no rows")
    n = (len(header) - 2) // 6
    out = {"t": rows[:, 0], "flags": rows[:, -1].astype(int)}
    for k, name in enumerate(("q_ref", "q", "dq", "u", "u_pid", "u_ff")):
        out[name] = rows[:, 1 + k * n : 1 + (k + 1) * n]
    return out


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
        should_stop: Callable[[], str | None] = lambda: None,
    ) -> RunResult:
        """Run a trajectory to the end or to a stop; ``on_cycle(state, q_ref)`` sees every cycle,
        ``should_stop()`` returns a reason to stop (the user's stop key) or None."""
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
            if opts.mode == Mode.DIRECT:
                return self._run_direct(plan, log, on_cycle, should_stop)
            return self._run_streaming(plan, log, on_cycle, should_stop)
        finally:
            log.close()

    # ------------------------------------------------------------------ direct

    def _run_direct(self, plan: Trajectory, log: RunLog, on_cycle, should_stop) -> RunResult:
        params = self.arm.params
        dt = 1.0 / params.control.rate
        mid = plan.at(plan.t + 0.5 * dt)
        u_ff = Feedforward(self.model, self.options.feedforward).voltages(*mid)
        pid = PID(params)
        clock = self.arm.clock
        self.arm.enable(Mode.DIRECT)
        steps = len(plan.t) + int(self.options.settle / dt)
        ts, refs, qs, us = [], [], [], []
        periods, overruns = [], 0
        cause = ""
        start = clock.now()
        last = start
        state = None
        try:
            for k in range(steps):
                i = min(k, len(plan.t) - 1)
                state = self.arm.read_state()
                cause = self._check(state, plan.q[i]) or should_stop() or ""
                if cause:
                    break
                u, u_pid = pid.update(plan.q[i], state.q, u_ff[i])
                applied = self.arm.command_voltages(u)
                log.write(state.time, plan.q[i], state.q, state.dq, applied, u_pid, u_ff[i], state.flags)
                ts.append(state.time)
                refs.append(plan.q[i])
                qs.append(state.q)
                us.append(applied)
                if on_cycle is not None:
                    on_cycle(state, plan.q[i])
                deadline = start + (k + 1) * dt
                now = clock.now()
                periods.append(now - last)
                last = now
                if now > deadline + 0.5 * dt:
                    overruns += 1
                clock.sleep_until(deadline)
        except ArmLinkError as exc:
            cause = f"link to the arm lost: {exc}"
        return self._finish(cause, log, ts, refs, qs, us, periods, overruns)

    # ------------------------------------------------------------------ streaming

    def _run_streaming(self, plan: Trajectory, log: RunLog, on_cycle, should_stop) -> RunResult:
        params = self.arm.params
        opts = self.options
        dt = 1.0 / params.control.rate
        u_ff = Feedforward(self.model, opts.feedforward).voltages(plan.q, plan.dq, plan.ddq)
        clock = self.arm.clock
        state = self.arm.enable(Mode.STREAMING)
        t0 = state.time + 0.02  # device time of the plan's start, a little ahead
        sent = 0
        ts, refs, qs, us = [], [], [], []
        periods, overruns = [], 0
        cause = ""
        start = clock.now()
        last = start
        end = t0 + plan.duration + opts.settle
        k = 0
        try:
            while True:
                horizon = state.time + opts.lookahead
                upto = min(len(plan.t), int(math.floor((horizon - t0) / dt)) + 1)
                while sent < upto:
                    batch = slice(sent, min(upto, sent + getattr(self.arm, "max_setpoints", 100)))
                    state = self.arm.send_setpoints(t0 + plan.t[batch], plan.q[batch], plan.dq[batch], u_ff[batch])
                    sent = batch.stop
                if sent >= upto:
                    state = self.arm.read_state()
                i = int(np.clip(round((state.time - t0) / dt), 0, len(plan.t) - 1))
                reference = plan.q[i]
                cause = self._check(state, reference) or should_stop() or ""
                log.write(state.time, reference, state.q, state.dq, state.u, state.u - u_ff[i], u_ff[i], state.flags)
                ts.append(state.time)
                refs.append(reference)
                qs.append(state.q)
                us.append(state.u)
                if on_cycle is not None:
                    on_cycle(state, reference)
                if cause or state.time >= end:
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
            cause = f"link to the arm lost: {exc}"
        return self._finish(cause, log, ts, refs, qs, us, periods, overruns)

    # ------------------------------------------------------------------ shared

    def _check(self, state: ArmState, reference: np.ndarray) -> str | None:
        if state.flags.latched:
            return f"the arm stopped: {state.cause or _flag_words(state.flags)}"
        if not np.isfinite(state.q).all():
            self._stop()
            return "the arm reported a non-finite position"
        error = np.abs(reference - state.q)
        if (error > self.options.tracking_tolerance).any():
            j = int(np.argmax(error))
            self._stop()
            name = self.arm.params.joints[j].name
            return f"tracking error of {name} reached {error[j]:.3f} rad (tolerance {self.options.tracking_tolerance:g} rad): protective stop"
        return None

    def _stop(self) -> None:
        try:
            self.arm.protective_stop()
        except (ArmLinkError, ArmRefused):
            pass

    def _finish(self, cause, log, ts, refs, qs, us, periods, overruns) -> RunResult:
        n = self.arm.params.n_joints
        final = None
        if cause and "link" not in cause:
            try:
                final = self.arm.read_state()
            except (ArmLinkError, ArmRefused):
                final = None
        elif not cause:
            final = self.arm.read_state()
        as_array = lambda rows: np.array(rows).reshape(-1, n)  # noqa: E731
        return RunResult(not cause, cause, log.path, np.array(ts), as_array(refs), as_array(qs), as_array(us), periods, overruns, final)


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
