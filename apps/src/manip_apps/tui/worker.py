"""The arm worker: one thread owns the arm; the screen only reads snapshots and posts commands.

Every arm call goes through a lock, so the emergency stop can be sent from the screen's
thread at any moment (it waits at most for one arm call to finish). While idle the
worker keeps the link alive and the arm holding its pose (streaming mode), 10 times a
second, and changes its snapshot only when the arm moved.
"""

from __future__ import annotations

import functools
import queue
import statistics
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import numpy as np

from manip.arm.base import Arm, ArmLinkError, ArmRefused, ArmState, SimulatedClock
from manip.arm.protocol import Flag, Mode
from manip.errors import CollisionError, ManipError
from manip.model.robot import Robot
from manip.movements.library import Library, Movement, RecordedPath
from manip.movements.playback import play_movement
from manip.movements.teach import Teacher, free_drive, thin
from manip.run.runner import RunControl, RunOptions, StopCause

if TYPE_CHECKING:
    from ..preview import Preview

from .commands import (
    MOVES,
    Capture,
    Command,
    DropWaypoint,
    Execute,
    FreeDrive,
    JogContinuous,
    JogJoint,
    JogTool,
    OpenPreview,
    Quit,
    Reset,
    Save,
    ToggleRecording,
)

#: [Hz] the slowest host loop the app starts a motion on: beside heavy load it measured 3 Hz,
#: and every jog and run then ended in an underrun stop before the arm moved
MIN_HOST_LOOP_HZ = 10.0
#: host cycles timed before a motion starts (read the arm, wait a host period): 90 ms
HOST_PROBE_CYCLES = 9
#: [s] between the idle worker's reads of the arm: its link kept alive (the streaming
#: watchdog allows 0.5 s) and the screen following a hand that moves it, at 10 Hz
IDLE_READ_PERIOD_S = 0.1


class LockedArm:
    """An arm whose every call holds one lock (the worker's and the E-stop's calls never interleave)."""

    def __init__(self, arm: Arm):
        self._arm = arm
        self.lock = threading.RLock()

    def __getattr__(self, name):
        value = getattr(self._arm, name)
        if not callable(value):
            return value

        @functools.wraps(value)
        def locked(*args, **kwargs):
            with self.lock:
                return value(*args, **kwargs)

        return locked

    def __enter__(self):
        self.connect()
        return self

    def __exit__(self, *exc):
        self.close()


@dataclass
class Snapshot:
    """What the screen shows, replaced as a whole (no torn reads)."""

    connection: str = "connecting"
    state: ArmState | None = None
    tool: np.ndarray | None = None
    busy: str = ""  #: what the arm is doing ('' when idle)
    message: str = ""  #: the last outcome or error, in plain words
    error: bool = False
    waypoints: tuple = ()
    recording: bool = False
    free_drive: bool = False
    paused: bool = False
    progress: tuple[float, float] = (0.0, 0.0)  #: elapsed, total [s] of the running movement
    loop_hz: float = 0.0
    result: str = ""  #: summary of the last execution (MSE per joint, log path)
    plot: tuple = ()  #: recent (t, q_ref, q, u) rows for the live charts
    refused: np.ndarray | None = None  #: (3,) [rad] the first colliding pose of the last refused plan
    version: int = 0


class ArmWorker(threading.Thread):
    """``arm`` is an Arm, or a callable making one: it is then built in this thread, so the
    screen appears at once while the arm connects (loading the compiled simulator takes ~1 s)."""

    def __init__(self, arm, robot: Robot, library: Library, connection: str, identified=None):
        """``identified``: the arm profile's model, for every run's feedforward (None: the file's)."""
        super().__init__(name="manip-arm", daemon=True)
        self.identified = identified
        self._arm_source = arm
        self.arm: Arm | None = None  #: a LockedArm, once the thread has connected
        self.robot = robot
        self.library = library
        self.commands: queue.Queue[Command] = queue.Queue()
        self.control = RunControl()
        self.snapshot = Snapshot(connection=connection)
        self._plot: deque = deque(maxlen=400)
        self._cycles: deque = deque(maxlen=50)
        self._stop_event = threading.Event()
        self._snapshot_lock = threading.Lock()  # the screen's thread updates it too (emergency stop)
        self.teacher: Teacher | None = None
        self.speed = 1.0
        self.controller = "ff"
        self.preview: Preview | None = None  #: the 3D view following the arm, once opened

    # ------------------------------------------------------------------ from the screen

    def post(self, command: Command) -> None:
        """Queue ``command`` for the worker's thread (which carries them out one at a time)."""
        self.commands.put(command)

    def emergency_stop(self) -> None:
        """Drives off now: flagged for the runner and sent to the arm from this thread."""
        self.control.emergency_stop()
        if self.arm is None:
            self._update(message="EMERGENCY STOP: the arm is not connected yet", error=True)
            return
        try:
            self.arm.emergency_stop()
        except (ArmLinkError, ArmRefused) as exc:
            self._update(message=f"emergency stop could not reach the arm: {exc}", error=True)
            return
        self._update(message="EMERGENCY STOP: drives cut. Press ctrl+r to reset.", error=True)

    def pause_resume(self) -> None:
        if self.control.paused:
            self.control.resume()
        else:
            self.control.pause()
        self._update(paused=self.control.paused)

    def stop_motion(self) -> None:
        """``s``: end what moves now, along its path — a jog, a free-drive or an execution."""
        busy = self.snapshot.busy
        if busy.startswith(("jogging", "moving")) and self.teacher is not None:
            self.teacher.stop()  # the jog's own words: "jog stopped"
        else:  # an execution or a free-drive (or nothing yet: each command has its own control)
            self.control.stop("stopped by the user")

    def terminal_lost(self, why: str) -> None:
        """The screen is going away: a protective stop (the device holds the arm), then end.

        Sent to the arm from the caller's thread at once, like the emergency stop, and
        flagged for the run in progress so that it ends and closes its log."""
        self.control.protective_stop(why)
        if self.arm is not None:
            try:
                self.arm.protective_stop()
            except (ArmLinkError, ArmRefused):
                pass
        self.shutdown()

    def shutdown(self) -> None:
        self._stop_event.set()
        self.commands.put(Quit())

    # ------------------------------------------------------------------ the thread

    def _update(self, **changes) -> None:
        """A new snapshot with ``changes``; atomic, so no thread's change is lost to another's."""
        with self._snapshot_lock:
            snap = self.snapshot
            self.snapshot = Snapshot(**{**snap.__dict__, **changes, "version": snap.version + 1})

    def _observe(self, state: ArmState, reference=None) -> None:
        now = time.perf_counter()
        self._cycles.append(now)
        hz = (len(self._cycles) - 1) / (self._cycles[-1] - self._cycles[0]) if len(self._cycles) > 2 else 0.0
        if reference is not None:
            self._plot.append((state.time, np.array(reference), state.q, state.u))
        self._update(state=state, tool=self.robot.fk(state.q), loop_hz=hz, plot=tuple(self._plot))
        if self.preview is not None:
            self.preview.offer(state.q)  # never blocks: the preview shows the newest pose at 30 Hz

    def _observe_idle(self, state: ArmState) -> None:
        """An idle read: a new snapshot only when the arm moved or its flags changed (a hand
        pushing it, a stop), so that an idle screen draws nothing."""
        shown = self.snapshot.state
        if (
            shown is not None
            and state.flags == shown.flags
            and state.cause == shown.cause
            and np.array_equal(state.q, shown.q)
        ):
            return
        self._observe(state)

    @property
    def connected_arm(self) -> Arm:
        """The arm, from the worker's thread once it has connected (before it takes commands)."""
        if self.arm is None:
            raise ArmLinkError("the arm is not connected yet")
        return self.arm

    @property
    def connected_teacher(self) -> Teacher:
        """The teacher of the connected arm (set with it)."""
        if self.teacher is None:
            raise ArmLinkError("the arm is not connected yet")
        return self.teacher

    def run(self) -> None:
        try:
            arm = self._arm_source() if callable(self._arm_source) else self._arm_source
            self.arm = locked = cast(Arm, LockedArm(arm))
            with locked:
                self.teacher = Teacher(locked, self.robot, identified=self.identified)
                self.teacher.on_cycle = self._observe  # the status line lives while jogging
                self._hold()
                state = self.connected_arm.read_state()
                message = "ready"
                if state.stopped:  # an arm found latched (a stop before the app came) says why, at start too
                    message += f"; the arm is stopped ({state.stop_cause}): press ctrl+r to reset it"
                self._update(
                    connection=self.snapshot.connection.replace("connecting to ", ""),
                    message=message,
                    error=state.stopped,
                    state=state,
                    tool=self.robot.fk(state.q),
                )
                while not self._stop_event.is_set():
                    try:
                        command = self.commands.get(timeout=IDLE_READ_PERIOD_S)
                    except queue.Empty:
                        self._observe_idle(self.connected_arm.read_state())
                        continue
                    if isinstance(command, Quit):
                        break
                    self._do(command)
        except ArmLinkError as exc:
            self._update(message=f"link to the arm lost: {exc}", error=True, busy="", connection="disconnected")
        except ManipError as exc:  # a refusal at connect (a hold model the device will not take)
            self._update(message=str(exc), error=True, busy="", connection="disconnected")
        except Exception as exc:  # the screen must hear about anything, never hang
            self._update(message=f"internal error in the arm worker: {exc!r}", error=True, busy="")

    def _hold(self) -> None:
        """Drives on, the device holding the present pose (streaming mode, idle): never left
        to a host-closed loop or off while the app waits for the user."""
        state = self.connected_arm.read_state()
        if not state.stopped and not (state.enabled and state.flags & Flag.STREAMING):
            self.connected_arm.enable(Mode.STREAMING)

    def _do(self, command: Command) -> None:
        self.control = RunControl()
        self.connected_teacher.control = self.control
        names = self.robot.joint_names
        try:
            if self.snapshot.refused is not None:  # the next command takes the last refusal's pose away
                self._update(refused=None)
            state = self.connected_arm.read_state() if isinstance(command, MOVES) else None
            if state is not None and state.stopped:
                self._update(message=f"the arm is stopped ({state.stop_cause}): press ctrl+r to reset it", error=True)
                return
            slow = self._host_too_slow() if isinstance(command, MOVES) else ""
            if slow:
                self._update(message=slow, error=True)
                return
            match command:
                case Reset():
                    self.connected_arm.reset()
                    self._hold()
                    self._update(message="reset: drives on, holding the pose", error=False)
                case OpenPreview():
                    self._open_preview()
                case JogJoint(joint, step):
                    self._busy(f"jogging {names[joint]}", lambda: self.connected_teacher.jog_joint(joint, step))
                case JogContinuous(joint, direction):
                    self._busy(
                        f"moving {names[joint]} until you press s",
                        lambda: self.connected_teacher.jog_joint_continuous(joint, direction),
                    )
                case JogTool(axis, step):
                    self._busy(
                        f"jogging the tool along {'xyz'[axis]}", lambda: self.connected_teacher.jog_tool(axis, step)
                    )
                case Capture():
                    w = self.connected_teacher.capture()
                    self._update(
                        waypoints=tuple(self.connected_teacher.waypoints),
                        message=f"waypoint {len(self.connected_teacher.waypoints)} captured at q = {np.round(w.q, 3).tolist()}",
                        error=False,
                    )
                case DropWaypoint():
                    if self.connected_teacher.waypoints:
                        self.connected_teacher.waypoints.pop()
                    self._update(
                        waypoints=tuple(self.connected_teacher.waypoints), message="last waypoint removed", error=False
                    )
                case ToggleRecording():
                    self._record()
                case FreeDrive():
                    self._free_drive()
                case Save(name, description):
                    self._save(name, description)
                case Execute(movement):
                    self._execute(movement)
        except ArmLinkError:
            raise  # the link is gone: run() says so and ends
        except CollisionError as exc:  # said, and its pose drawn in red
            self._update(message=str(exc), error=True, busy="", refused=exc.hit.q)
        except (ManipError, ValueError, OSError) as exc:  # said; the worker, its waypoints and recording go on
            self._update(message=str(exc), error=True, busy="")
        finally:
            if self.snapshot.busy:
                self._update(busy="")

    def _host_too_slow(self) -> str:
        """Why this machine cannot run a motion's host loop now ('' when it can): a few host
        cycles timed on the wall clock, each a read of the arm and a host period's wait. A run
        started on a loop under MIN_HOST_LOOP_HZ would end in an underrun before the arm moved;
        it is not started. An arm on a simulated clock waits for the host: nothing to time."""
        arm = self.connected_arm
        if isinstance(arm.clock, SimulatedClock):
            return ""
        period = RunOptions.host_period
        cycles = []
        for _ in range(HOST_PROBE_CYCLES):
            start = time.perf_counter()
            arm.read_state()
            time.sleep(max(0.0, start + period - time.perf_counter()))
            cycles.append(time.perf_counter() - start)
        # the median cycle: one the scheduler or the collector held up is not the loop's pace
        # (beside two busy loops the mean of five read 8 Hz once, of a loop that ran its runs)
        hz = 1.0 / statistics.median(cycles)
        if hz >= MIN_HOST_LOOP_HZ:
            return ""
        return (
            f"not started: the host loop runs at {hz:.0f} Hz on this machine now, and a motion needs "
            f"{MIN_HOST_LOOP_HZ:g} Hz at least to keep the arm's setpoints coming (the machine is loaded: "
            "close what loads it, then try again)"
        )

    def _busy(self, what: str, action) -> None:
        self._update(busy=what, message=what, error=False, progress=(0.0, 0.0))
        result = action()
        note = self.connected_teacher.note  # a jog cut short at the collision margin says which bodies
        self._update(
            busy="",
            message=(note or "") if result.completed else result.cause,
            error=result.stop not in (StopCause.COMPLETED, StopCause.USER_STOP),  # a jog the user ended is no error
        )
        self._observe(self.connected_arm.read_state())

    def _record(self) -> None:
        if self.connected_teacher.recording is None:
            self.connected_teacher.start_recording()
            self._update(
                recording=True,
                message="recording: jog the arm (or guide it in free-drive), press r again to stop",
                error=False,
            )
            return
        path = self.connected_teacher.stop_recording()
        self._recorded: RecordedPath | None = path
        points = thin(path, tolerance=0.01)
        self._update(
            recording=False,
            message=f"recorded {len(path.q)} samples ({len(points)} waypoints when thinned): press n to name it",
            error=False,
        )

    def _free_drive(self) -> None:
        self._update(
            free_drive=True,
            busy="free-drive: guide the arm by hand, press s to stop",
            message="free-drive",
            error=False,
        )
        recording = self.connected_teacher.recording

        def clearance(pair: str, distance: float, too_close: bool) -> None:
            if too_close:
                self._update(message=f"free-drive: {pair} too close, {distance * 1000:.1f} mm", error=True)
            else:
                self._update(message=f"free-drive: nearest {pair}, {distance * 1000:.0f} mm", error=False)

        free_drive(
            self.connected_arm,
            self.robot,
            self.control,
            on_cycle=(recording.add if recording is not None else self._observe),
            on_clearance=clearance,
        )
        self._update(free_drive=False, busy="", message="free-drive ended", error=False)
        self._hold()

    def _save(self, name: str, description: str = "") -> None:
        path = getattr(self, "_recorded", None)
        movement = self.connected_teacher.movement(
            name, description, path=path if not self.connected_teacher.waypoints else None
        )
        saved = self.library.save(movement)
        kept = ""
        if path is not None and self.connected_teacher.waypoints:  # the waypoints went: the recording stays
            kept = f"; the recording ({len(path.q)} samples) is kept: n again (no waypoints) saves it"
        else:
            self._recorded = None
        self.connected_teacher.waypoints.clear()
        self._update(waypoints=(), message=f"saved {name!r} to {saved}{kept}", error=False)

    def _open_preview(self) -> None:
        from ..preview import Preview

        if self.preview is None:
            self.preview = Preview(self.robot)
        self._update(message=f"3D preview following the arm at {self.preview.url}", error=False)

    def _execute(self, movement: Movement) -> None:
        self._plot.clear()
        self._update(
            busy=f"executing {movement.name}",
            message=f"executing {movement.name}",
            error=False,
            result="",
            paused=False,
        )

        def cycle(state, reference):
            self._observe(state, reference)
            self._update(progress=self.control.progress)

        outcome = play_movement(
            movement,
            self.connected_arm,
            self.robot,
            self.speed,
            self.controller,
            on_cycle=cycle,
            control=self.control,
            identified=self.identified,
        )
        r = outcome.result
        rms = ", ".join(f"{n} {v:.2f}" for n, v in zip(self.robot.joint_names, np.sqrt(r.mse) * 1e3))
        tracking = f"RMS error [mrad]: {rms}." if len(r.t) else "No cycle ran: no tracking error to give."
        summary = f"{movement.name}: {'done' if r.completed else r.cause}. {tracking}"
        if r.overruns:  # a host loop that missed its period: worth knowing, rarely the cause of a stop
            summary += f" The host loop missed its period {r.overruns} times."
        summary += f" Log: {r.log_path}"
        final = {} if r.final_state is None else {"state": r.final_state, "tool": self.robot.fk(r.final_state.q)}
        self._update(
            busy="",
            result=summary,
            message=summary,
            error=not r.completed,
            paused=False,
            progress=(0.0, 0.0),  # nothing executes: no stale figure beside the next jog
            **final,
        )
        if not self.connected_arm.read_state().stopped:
            self._hold()
