"""The manip app: teach, execute and manage movements from a terminal (thesis chapter 7).

Three views (:mod:`.views`: Teach, Execute, Library) over one arm: the simulated one by
default, a serial-linked one with ``--port``. The arm is driven by
:class:`~manip_apps.tui.worker.ArmWorker` in its own thread; the screen refreshes from its
snapshots 20 times a second and never waits for the arm. Every key is in :mod:`.keys`.
"""

from __future__ import annotations

import asyncio
import os
import threading
import time
from pathlib import Path

from textual.app import App, ComposeResult
from textual.css.query import NoMatches
from textual.widget import Widget
from textual.widgets import Footer, Header, Static, TabbedContent, TabPane, Tabs

from manip.model.robot import Robot
from manip.movements.library import Library
from manip.run.signals import ENDING_SIGNALS, describe

from . import keys
from .commands import OpenPreview, Reset
from .views import ExecuteView, LibraryChanged, LibraryView, TeachView
from .widgets import HelpScreen
from .worker import ArmWorker

ARM_VIEW_PERIOD = 0.1  #: [s] the arm views follow the arm at most this often
TERMINAL_LOST_JOIN = 0.6  #: [s] the arm worker gets to stop the run and park the arm when the terminal goes
#: what takes the focus in each view: Teach itself (its arrows jog), the others their list
VIEW_FOCUS = {"teach": "#teach-view", "execute": "#run-list", "library": "#library-table"}


class ManipApp(App):
    CSS_PATH = "app.tcss"
    AUTO_FOCUS = None  # focus follows the view (_focus_view), never the first focusable widget
    TITLE = "manip"
    BINDINGS = keys.bindings(keys.EVERYWHERE)

    def __init__(self, arm, robot: Robot, library: Library, connection: str, identified=None):
        """``identified``: the arm profile's model (None: the parameter file's)."""
        super().__init__()
        self.robot = robot
        self.library = library
        self.connection = connection
        self.worker = ArmWorker(arm, robot, library, f"connecting to {connection}", identified)
        self._shown_version = -1
        self._plotted_until = None
        self._plotted_at = 0.0
        self._drawn_at = 0.0
        self._status_text = ""
        self._shown_message: tuple[str, bool] | None = None
        self._ending = ""
        self._ttys: list[int] = []

    # ------------------------------------------------------------------ layout

    def compose(self) -> ComposeResult:
        yield Header()
        yield Static(id="status")
        with TabbedContent(initial="teach", id="views"):
            with TabPane("Teach", id="teach"):
                yield TeachView(self.worker, self.robot, self.library, id="teach-view")
            with TabPane("Execute", id="execute"):
                yield ExecuteView(self.worker, self.robot, self.library, id="execute-view")
            with TabPane("Library", id="library"):
                yield LibraryView(self.library, id="library-view")
        yield Static(id="message", markup=False)  # plain words: "[mrad]" is a unit, not a tag
        yield Footer()

    def on_mount(self) -> None:
        self.sub_title = f"{self.robot.name} on the {self.connection}"
        # the view changes only by t / e / l or the mouse: the tab bar never takes the focus,
        # so no arrow key switches the view under a user who meant to jog
        for tabs in self.query(Tabs):
            tabs.can_focus = False
        self._focus_view()
        self.refresh_library()
        self.worker.start()
        self.set_interval(1 / 20, self.refresh_from_worker)
        self._watch_terminal()

    # ------------------------------------------------------------------ the terminal going away

    def _watch_terminal(self) -> None:
        """End safely with the terminal: SIGHUP / SIGTERM, or a terminal that is no more a tty
        (its other end closed: reads give EOF, writes EIO)."""
        loop = asyncio.get_running_loop()
        for sig in ENDING_SIGNALS:
            try:
                loop.add_signal_handler(sig, self.terminal_lost, describe(sig))
            except (NotImplementedError, RuntimeError, ValueError):  # not the main thread (tests)
                pass
        self._ttys = [fd for fd in (0, 1) if os.isatty(fd)]
        if self._ttys and not self.is_headless:
            threading.Thread(target=self._watch_tty, name="manip-tty-watch", daemon=True).start()

    def _watch_tty(self) -> None:
        """A thread of its own, not the event loop: once the terminal is gone, Textual's input
        thread spins on EOF and the loop's timers come late (seconds, on a loaded machine)."""
        while not self._ending:
            if any(not os.isatty(fd) for fd in self._ttys):
                self._ending = "the terminal closed"
                self.worker.terminal_lost(self._ending)
                self.worker.join(timeout=TERMINAL_LOST_JOIN)
                os._exit(1)  # no terminal to restore, and Textual's writer can hang on a dead one
            time.sleep(0.1)

    def terminal_lost(self, why: str) -> None:
        """Protective stop (the device holds the arm), the run's log closed, exit — within 1 s."""
        if self._ending:
            return
        self._ending = why
        self.worker.terminal_lost(why)
        self.worker.join(timeout=TERMINAL_LOST_JOIN)  # the run ends and closes its log; the arm is parked
        if self.is_headless:  # a test's Pilot: no terminal to lose
            self.exit(return_code=1)
            return
        if any(not os.isatty(fd) for fd in self._ttys):
            # no terminal to restore, and Textual's writer can hang on a dead one: end now
            os._exit(1)
        self.exit(return_code=1, message=f"manip app: {why}: protective stop, the arm holds its pose")
        ending = threading.Timer(1.0, os._exit, args=(1,))  # should the shutdown itself hang
        ending.daemon = True
        ending.start()

    # ------------------------------------------------------------------ refresh

    def refresh_from_worker(self) -> None:
        if self._ending:
            return
        try:
            status_line = self.query_one("#status", Static)
        except NoMatches:  # the app is exiting: its screen is gone, the timer not yet
            return
        snap = self.worker.snapshot
        if snap.version == self._shown_version:
            return
        self._shown_version = snap.version
        status = f"[b]{snap.connection}[/b]"
        if snap.state is not None:
            st = snap.state
            flags = " ".join(f.name or "" for f in type(st.flags) if f & st.flags) or "drives off"
            q = "  ".join(f"{n} {v:+.3f}" for n, v in zip(self.robot.joint_names, st.q))
            tool = " ".join(f"{v:+.3f}" for v in (snap.tool if snap.tool is not None else ()))
            status += f"  |  {flags}  |  q (rad): {q}  |  tool (m): {tool}"
            if snap.busy:
                status += f"  |  host loop {snap.loop_hz:.0f} Hz"
        if snap.busy:
            status += f"\n[b yellow]{snap.busy}[/b yellow]"
            if snap.progress[1]:
                a, b = snap.progress
                status += f"  plan {a:.1f} / {b:.1f} s, ease-in included" + ("  PAUSED" if snap.paused else "")
        if snap.recording:
            status += "  [b red]● REC[/b red]"
        if status != self._status_text:  # a new layout only when it may wrap differently: the
            resized = len(status) != len(self._status_text)  # numbers have fixed widths
            self._status_text = status
            status_line.update(status, layout=resized)
        if (snap.message, snap.error) != self._shown_message:  # an update lays the screen out again
            self._shown_message = (snap.message, snap.error)
            message = self.query_one("#message", Static)
            message.update(snap.message)
            message.set_class(snap.error, "error")
        self.query_one(TeachView).show_waypoints(snap)
        now = time.monotonic()
        if now - self._drawn_at >= ARM_VIEW_PERIOD:  # the arm views: 10 Hz is smooth enough, and cheaper
            self._drawn_at = now
            if self.view == "teach":
                self.query_one(TeachView).show_arm(snap)
            elif self.view == "execute":
                self.query_one(ExecuteView).show_arm(snap)
        if (
            self.view == "execute"
            and snap.plot
            and snap.plot[-1][0] != self._plotted_until
            and now - self._plotted_at > 0.1
        ):
            self._plotted_until, self._plotted_at = snap.plot[-1][0], now  # new samples, visible, 10 Hz
            self.query_one(ExecuteView).show_plot(snap)

    def refresh_library(self) -> None:
        """Read the library folder again into the Execute and Library views' lists."""
        movements, problems = self.library.scan()
        self.query_one(ExecuteView).show_movements(movements)
        self.query_one(LibraryView).show_movements(movements, problems)

    def on_library_changed(self, message: LibraryChanged) -> None:
        self.refresh_library()

    @property
    def view(self) -> str:
        return self.query_one("#views", TabbedContent).active

    # ------------------------------------------------------------------ actions

    def action_emergency_stop(self) -> None:
        self.worker.emergency_stop()
        self.refresh_from_worker()

    def action_reset(self) -> None:
        self.worker.post(Reset())

    def action_stop_motion(self) -> None:
        """``s``: end what moves now, along its path (a jog, a free-drive or an execution)."""
        self.worker.stop_motion()

    def action_preview(self) -> None:
        """Open the meshcat 3D view following the arm (its address appears below)."""
        self.worker.post(OpenPreview())

    def action_help(self) -> None:
        self.push_screen(HelpScreen())

    def action_view(self, view: str) -> None:
        self.query_one("#views", TabbedContent).active = view

    def on_tabbed_content_tab_activated(self, event: TabbedContent.TabActivated) -> None:
        """Arrow keys go to the view's list at once; the view shown draws the arm as it is now
        (an idle arm sends the screen no new snapshot)."""
        self._focus_view()
        self._shown_version, self._drawn_at = -1, 0.0

    def _focus_view(self) -> None:
        """Only the shown view can take the focus: the Teach view itself, or the list of the others.

        A focused widget in a hidden view would make the view switch to it (Textual shows the
        tab of whatever has the focus): with this, no key but t / e / l changes the view."""
        shown = VIEW_FOCUS[self.view]
        for selector in VIEW_FOCUS.values():
            self.query_one(selector, Widget).can_focus = selector == shown
        self.query_one(shown, Widget).focus()

    async def action_quit(self) -> None:
        self._end_worker()
        self.exit()

    def on_unmount(self) -> None:
        """However the app ends (quit, a test's pilot, an embedding program), its arm's thread
        ends with it: a worker left running would go on commanding the arm, and share the GIL."""
        self._end_worker()

    def _end_worker(self) -> None:
        self.worker.shutdown()
        if self.worker.is_alive():
            self.worker.join(timeout=3)


#: [s] the longest stretch a paced simulated arm runs between two calls of its host: two of
#: the host's 10 ms cycles, far inside the streaming look-ahead and the watchdogs
PACED_STALL = 0.02


def build(
    port: str | None = None,
    robot: str = "manip3",
    library: str | None = None,
    realtime: bool = True,
    profile: str | None = None,
    mismatch=None,
    paced: bool = False,
) -> ManipApp:
    """The app on the simulated arm (its plant under ``mismatch``), or on the serial arm at
    ``port``; ``profile``: the arm profile's option (:func:`manip.arm.profile.choose`: None
    the robot's own if it has one, "none", or a path), named in the status bar. ``paced``:
    the real-time simulated arm waits for a host the machine starves (its clock skips what
    lies past PACED_STALL between two calls, :class:`~manip.arm.simulated.SimArm`), so that
    no underrun or watchdog comes of a loaded machine: for what tests the app's own logic."""
    from manip.arm import open_arm, place_of
    from manip.arm.profile import arm_settings, choose

    model = Robot.load(robot)
    chosen = choose(model, profile)
    params, settings = arm_settings(chosen, model.params)
    where = f"serial arm on {port}" if port else "simulated arm" + (f" ({mismatch.describe()})" if mismatch else "")
    connection = where + (
        f" · profile {chosen.path.name} ({chosen.created[:10]})" if chosen and chosen.path else " · no profile"
    )
    stall_limit = PACED_STALL if paced else None
    place = place_of(port, realtime=realtime, mismatch=mismatch, stall_limit=stall_limit)
    arm = lambda: open_arm(params, place, **settings)  # noqa: E731  (built in the worker thread)
    library_folder = Path(library) if library else None
    return ManipApp(
        arm, model, Library(model.params, library_folder), connection, chosen.identified if chosen else None
    )
