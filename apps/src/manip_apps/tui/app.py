"""The manip app: teach, execute and manage movements from a terminal (thesis chapter 7).

Three views — Teach, Execute, Library (the thesis's teaching, executing and erasing
areas) — over one arm: the simulated one by default, a serial-linked one with
``--port``. The arm is driven by :class:`~manip.tui.worker.ArmWorker` in its own thread;
the screen refreshes from its snapshots 20 times a second and never waits for the arm.
"""

from __future__ import annotations

import asyncio
import os
import threading
import time
from pathlib import Path

import numpy as np
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.css.query import NoMatches
from textual.widgets import DataTable, Footer, Header, Static, TabbedContent, TabPane, Tabs

from manip.model.robot import Robot
from manip.movements.library import Library, MovementError
from manip.run.signals import ENDING_SIGNALS, describe

from .widgets import Chart, ConfirmScreen, HelpScreen, NameScreen
from .worker import ArmWorker

JOG_STEPS = (0.01, 0.02, 0.05, 0.1, 0.2)  # [rad]; tool steps are a fifth of them in metres
JOINT_SELECT = {"1": 0, "2": 1, "3": 2}
JOG_SIGN = {"minus": -1, "plus": 1, "equals_sign": 1}
TERMINAL_LOST_JOIN = 0.6  #: [s] the arm worker gets to stop the run and park the arm when the terminal goes
VIEW_LISTS = {"execute": "#run-list", "library": "#library-table"}  #: the list each view's keys act on
TOOL_KEYS = {"left": (0, -1), "right": (0, 1), "down": (1, -1), "up": (1, 1), "pagedown": (2, -1), "pageup": (2, 1)}


class ManipApp(App):
    CSS_PATH = "app.tcss"
    AUTO_FOCUS = None  # focus follows the view (_focus_view), never the first focusable widget
    TITLE = "manip"
    BINDINGS = [
        Binding("escape", "emergency_stop", "E-STOP", priority=True),
        Binding("ctrl+r", "reset", "reset", priority=True),
        Binding("question_mark", "help", "help"),
        Binding("t", "view('teach')", "teach"),
        Binding("e", "view('execute')", "execute"),
        Binding("l", "view('library')", "library"),
        Binding("v", "preview", "3D view"),
        Binding("ctrl+q", "quit", "quit", priority=True),
    ]

    def __init__(self, arm, robot: Robot, library: Library, connection: str):
        super().__init__()
        self.robot = robot
        self.library = library
        self.connection = connection
        self.worker = ArmWorker(arm, robot, library, f"connecting to {connection}")
        self.step_index = 2
        self.last_joint = 0
        self._shown_version = -1
        self._plotted_until = None
        self._plotted_at = 0.0
        self._status_text = ""
        self._ending = ""
        self._ttys: list[int] = []

    # ------------------------------------------------------------------ layout

    def compose(self) -> ComposeResult:
        yield Header()
        yield Static(id="status")
        with TabbedContent(initial="teach", id="views"):
            with TabPane("Teach", id="teach"):
                with Horizontal():
                    yield Static(id="teach-help", classes="panel")
                    with Vertical(classes="panel"):
                        yield Static("Captured waypoints", classes="heading")
                        yield DataTable(id="waypoints", cursor_type="row")
            with TabPane("Execute", id="execute"):
                with Horizontal():
                    with Vertical(id="execute-left", classes="panel"):
                        yield Static("Movements (enter executes)", classes="heading")
                        yield DataTable(id="run-list", cursor_type="row")
                        yield Static(id="run-settings")
                    with Vertical(id="charts", classes="panel"):
                        for j, name in enumerate(self.robot.joint_names):
                            yield Chart(f"{name} (rad) reference/actual", ["grey62", "bold green"], id=f"chart-q{j}")
                        yield Chart("voltage (V) per joint", ["red", "yellow", "cyan"], id="chart-u")
            with TabPane("Library", id="library"):
                with Vertical(classes="panel"):
                    yield DataTable(id="library-table", cursor_type="row")
                    yield Static(id="library-problems")
        yield Static(id="message")
        yield Footer()

    def on_mount(self) -> None:
        self.sub_title = f"{self.robot.name} on the {self.connection}"
        for table_id, columns in (
            ("waypoints", ("#", *self.robot.joint_names, "x (m)", "y (m)", "z (m)", "after (s)")),
            ("run-list", ("movement", "duration (s)", "kind")),
            ("library-table", ("movement", "duration (s)", "waypoints", "taught", "created", "file")),
        ):
            self.query_one(f"#{table_id}", DataTable).add_columns(*columns)
        # the view changes only by t / e / l or the mouse: the tab bar never takes the focus,
        # so no arrow key switches the view under a user who meant to jog
        for widget in (*self.query(Tabs), self.query_one("#waypoints", DataTable)):
            widget.can_focus = False
        self._focus_view()
        self.refresh_library()
        self.update_teach_help()
        self.update_run_settings()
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
            flags = " ".join(f.name for f in type(st.flags) if f & st.flags) or "drives off"
            q = "  ".join(f"{n} {v:+.3f}" for n, v in zip(self.robot.joint_names, st.q))
            tool = " ".join(f"{v:+.3f}" for v in snap.tool)
            status += f"  |  {flags}  |  q (rad): {q}  |  tool (m): {tool}"
            if snap.busy:
                status += f"  |  loop {snap.loop_hz:.0f} Hz"
            if snap.overruns:
                status += f", {snap.overruns} overruns"
        if snap.busy:
            status += f"\n[b yellow]{snap.busy}[/b yellow]"
            if snap.progress[1]:
                status += f"  {snap.progress[0]:.1f} / {snap.progress[1]:.1f} s" + ("  PAUSED" if snap.paused else "")
        if snap.recording:
            status += "  [b red]● REC[/b red]"
        if status != self._status_text:
            self._status_text = status
            status_line.update(status)
        message = self.query_one("#message", Static)
        message.update(snap.message)
        message.set_class(snap.error, "error")
        table = self.query_one("#waypoints", DataTable)
        if table.row_count != len(snap.waypoints):
            table.clear()
            for i, w in enumerate(snap.waypoints, start=1):
                table.add_row(
                    str(i),
                    *(f"{v:+.3f}" for v in w.q),
                    *(f"{v:+.3f}" for v in (w.cartesian or (np.nan,) * 3)),
                    f"{w.duration:.2f}",
                )
        now = time.monotonic()
        if (
            self.view == "execute"
            and snap.plot
            and snap.plot[-1][0] != self._plotted_until
            and now - self._plotted_at > 0.1
        ):
            self._plotted_until, self._plotted_at = snap.plot[-1][0], now  # new samples, visible, 10 Hz
            rows = snap.plot[-200:]
            ref = np.array([r[1] for r in rows])
            q = np.array([r[2] for r in rows])
            u = np.array([r[3] for r in rows])
            for j in range(self.robot.nq):
                self.query_one(f"#chart-q{j}", Chart).plot([ref[:, j], q[:, j]], "grey: reference, green: actual")
            self.query_one("#chart-u", Chart).plot(
                [u[:, j] for j in range(self.robot.nq)], "red/yellow/cyan: joints 1-3"
            )

    def refresh_library(self) -> None:
        movements, problems = self.library.scan()
        run_list = self.query_one("#run-list", DataTable)
        lib_table = self.query_one("#library-table", DataTable)
        run_list.clear()
        lib_table.clear()
        for name in sorted(movements):
            m = movements[name]
            kind = "demo" if m.is_demo else m.taught
            run_list.add_row(name, f"{m.duration:.1f}", kind, key=name)
            count = str(len(m.waypoints)) if m.waypoints else f"path ({len(m.path.q)})"
            lib_table.add_row(name, f"{m.duration:.1f}", count, kind, m.created[:16], Path(m.source).name, key=name)
        text = "\n".join(f"[red]unreadable:[/red] {p.message}" for p in problems)
        self.query_one("#library-problems", Static).update(text or f"library folder: {self.library.folder}")

    def update_teach_help(self) -> None:
        step = JOG_STEPS[self.step_index]
        joint = self.robot.joint_names[self.last_joint]
        self.query_one("#teach-help", Static).update(
            f"[b]Jog[/b]  joint [b]{joint}[/b] (1 2 3)   step {step:.2f} rad / {step * 200:.0f} mm (\\[ ] change)\n"
            "  - / +      jog the joint          g  continuous, s stops\n"
            "  arrows     tool x / y             pgup / pgdn  tool z\n\n"
            "[b]Teach[/b]\n  enter      capture a waypoint     backspace  drop the last\n"
            "  r          record on / off        f  free-drive, s stops\n"
            "  n          name and save          s  stop the motion\n\n"
            "[b]escape: EMERGENCY STOP[/b]    ctrl+r: reset    ?: all keys"
        )

    def update_run_settings(self) -> None:
        controller = "PID + feedforward" if self.worker.controller == "ff" else "PID only"
        self.query_one("#run-settings", Static).update(
            f"speed x{self.worker.speed:.1f} (< >)   controller: {controller} (c)\nspace: pause/resume   s: stop   escape: E-STOP"
        )

    @property
    def view(self) -> str:
        return self.query_one("#views", TabbedContent).active

    # ------------------------------------------------------------------ keys

    def on_key(self, event) -> None:
        if isinstance(self.screen, (NameScreen, ConfirmScreen, HelpScreen)):
            return
        key, view = event.key, self.view
        handled = True
        if key == "s":
            self.worker.stop_motion()
        elif view == "teach":
            handled = self._teach_key(key)
        elif view == "execute":
            handled = self._execute_key(key)
        elif view == "library":
            handled = self._library_key(key)
        else:
            handled = False
        if handled:
            event.stop()

    def _teach_key(self, key: str) -> bool:
        step = JOG_STEPS[self.step_index]
        if key in JOINT_SELECT:
            self.last_joint = JOINT_SELECT[key]
            self.update_teach_help()
        elif key in JOG_SIGN:
            self.worker.post("jog_joint", self.last_joint, JOG_SIGN[key] * step)
        elif key in TOOL_KEYS:
            axis, sign = TOOL_KEYS[key]
            self.worker.post("jog_tool", axis, sign * step / 5)
        elif key == "g":
            self.worker.post("jog_continuous", self.last_joint, 1)
        elif key in ("left_square_bracket", "right_square_bracket"):
            self.step_index = max(
                0, min(len(JOG_STEPS) - 1, self.step_index + (1 if key == "right_square_bracket" else -1))
            )
            self.update_teach_help()
        elif key == "enter":
            self.worker.post("capture")
        elif key == "backspace":
            self.worker.post("drop_waypoint")
        elif key == "r":
            self.worker.post("record")
        elif key == "f":
            self.worker.post("free_drive")
        elif key == "n":
            self.push_screen(NameScreen("Name of the new movement:"), self._save_named)
        else:
            return False
        return True

    def _save_named(self, name: str | None) -> None:
        if name:
            if self.library.exists(name):
                self.notify(f"a movement named {name!r} exists already", severity="error")
                return
            self.worker.post("save", name)
            self.set_timer(0.5, self.refresh_library)

    def _selected(self, table_id: str) -> str | None:
        table = self.query_one(f"#{table_id}", DataTable)
        if not table.row_count:
            return None
        return str(table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value)

    def _execute_key(self, key: str) -> bool:
        if key == "enter":
            name = self._selected("run-list")
            if name and not self.worker.snapshot.busy:
                try:
                    self.worker.post("execute", self.library.load(name))
                except MovementError as exc:
                    self.notify(str(exc), severity="error")
        elif key == "space":
            self.worker.pause_resume()
        elif key in ("less_than_sign", "greater_than_sign"):
            self.worker.speed = round(
                min(2.0, max(0.1, self.worker.speed + (0.1 if key == "greater_than_sign" else -0.1))), 1
            )
            self.update_run_settings()
        elif key == "c":
            self.worker.controller = "pid" if self.worker.controller == "ff" else "ff"
            self.update_run_settings()
        else:
            return False
        return True

    def _library_key(self, key: str) -> bool:
        name = self._selected("library-table")
        if key in ("m", "u") and name:
            verb = "Rename" if key == "m" else "Duplicate"
            self.push_screen(
                NameScreen(f"{verb} {name!r} as:", name if key == "m" else f"{name}_copy"),
                lambda new: self._manage(key, name, new),
            )
        elif key == "delete" and name:
            self.push_screen(
                ConfirmScreen(f"Erase the movement {name!r} for good?"), lambda yes: self._manage("erase", name, yes)
            )
        elif key == "i":
            self.push_screen(
                NameScreen("Import the movement file at:"), lambda path: self._manage("import", name, path)
            )
        elif key == "x" and name:
            self.push_screen(
                NameScreen(f"Export {name!r} to (file or folder):", str(Path.cwd())),
                lambda path: self._manage("export", name, path),
            )
        else:
            return False
        return True

    def _manage(self, action: str, name: str | None, answer) -> None:
        if not answer:
            return
        try:
            if action == "m":
                self.library.rename(name, answer)
            elif action == "u":
                self.library.duplicate(name, answer)
            elif action == "erase":
                self.library.erase(name, confirm=True)
            elif action == "import":
                self.library.import_file(Path(answer))
            elif action == "export":
                self.notify(f"exported to {self.library.export(name, Path(answer))}")
        except (MovementError, OSError) as exc:
            self.notify(str(exc), severity="error", timeout=8)
        self.refresh_library()

    # ------------------------------------------------------------------ actions

    def action_emergency_stop(self) -> None:
        self.worker.emergency_stop()
        self.refresh_from_worker()

    def action_reset(self) -> None:
        self.worker.post("reset")

    def action_preview(self) -> None:
        """Open the meshcat 3D view following the arm (its address appears below)."""
        self.worker.post("preview")

    def action_help(self) -> None:
        self.push_screen(HelpScreen())

    def action_view(self, view: str) -> None:
        self.query_one("#views", TabbedContent).active = view

    def on_tabbed_content_tab_activated(self, event: TabbedContent.TabActivated) -> None:
        """Arrow keys go to the view's list at once."""
        self._focus_view()

    def _focus_view(self) -> None:
        """Only the shown view's list can take the focus (Teach has none: its arrows jog).

        A focused widget in a hidden view would make the view switch to it (Textual shows the
        tab of whatever has the focus): with this, no key but t / e / l changes the view."""
        shown = VIEW_LISTS.get(self.view)
        for table_id in VIEW_LISTS.values():
            self.query_one(table_id, DataTable).can_focus = table_id == shown
        if shown:
            self.query_one(shown, DataTable).focus()
        else:
            self.screen.set_focus(None)

    async def action_quit(self) -> None:
        self.worker.shutdown()
        self.worker.join(timeout=3)
        self.exit()


def build(
    port: str | None = None, robot: str = "manip3", library: str | None = None, realtime: bool = True
) -> ManipApp:
    """The app on the simulated arm, or on the serial arm at ``port``."""
    from manip.arm import open_arm

    model = Robot.load(robot)
    connection = f"serial arm on {port}" if port else "simulated arm"
    arm = lambda: open_arm(model.params, port, realtime)  # noqa: E731  (built in the worker thread)
    return ManipApp(arm, model, Library(model.params, Path(library) if library else None), connection)
