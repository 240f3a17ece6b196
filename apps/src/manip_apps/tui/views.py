"""The app's three views — Teach, Execute, Library (the thesis's teaching, executing and
erasing areas) — each a container with its own keys (:mod:`.keys`) and actions.

A view's keys act only while the focus is inside it: Teach takes the focus itself (its
arrows jog), Execute and Library give it to their lists (their arrows choose a row).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.message import Message
from textual.widgets import DataTable, Static

from manip.errors import ManipError
from manip.model.robot import Robot
from manip.motion.trajectory import TrajectoryError
from manip.movements.library import Library, Movement, MovementError, plan

from . import keys
from .arm_view import ArmView
from .commands import Capture, DropWaypoint, Execute, FreeDrive, JogContinuous, JogJoint, JogTool, Save, ToggleRecording
from .widgets import Chart, ChoiceScreen, ConfirmScreen, KeyHints, NameScreen
from .worker import ArmWorker, Snapshot

PATH_RATE = 50.0  #: [Hz] samples of a planned path drawn in the arm views
JOG_STEPS = (0.01, 0.02, 0.05, 0.1, 0.2)  #: [rad]; tool steps are a fifth of them in metres
TOOL_STEP_PER_RAD = 0.2  #: [m/rad] a tool jog's step per joint jog step
SPEED_STEP, SPEED_MIN, SPEED_MAX = 0.1, 0.1, 2.0  #: the Execute view's time scaling


class LibraryChanged(Message):
    """A view changed the movements on disk (or is about to): the lists should be read again."""


class TeachView(Vertical):
    """Jog the arm, capture waypoints or record a path, and save them as a movement."""

    BINDINGS = keys.bindings(keys.TEACH)
    can_focus = True

    def __init__(self, worker: ArmWorker, robot: Robot, library: Library, **kwargs):
        super().__init__(**kwargs)
        self.worker, self.robot, self.library = worker, robot, library
        self.step_index = 2
        self.joint = 0

    def compose(self) -> ComposeResult:
        with Horizontal():
            yield Static(id="teach-help", classes="panel")
            with Vertical(classes="panel"):
                yield ArmView(self.robot.params, id="teach-arm")
                yield Static("Captured waypoints", classes="heading")
                yield DataTable(id="waypoints", cursor_type="row")

    def on_mount(self) -> None:
        table = self.query_one("#waypoints", DataTable)
        # Text, not markup: "[rad]" is a unit; narrow columns, so the table fits 100 columns
        table.add_columns("#", *(Text(label) for label in ("q [rad]", "tool [mm]", "after [s]")))
        table.can_focus = False  # the view keeps the focus: its arrows jog
        self.show_help()

    @property
    def step(self) -> float:
        """[rad] of a joint jog."""
        return JOG_STEPS[self.step_index]

    def show_help(self) -> None:
        joint = self.robot.joint_names[self.joint]
        step = self.step
        self.query_one("#teach-help", Static).update(
            "\n".join(
                [
                    f"[b]Jog[/b] joint [b]{joint}[/b], step {step:.2f} rad / {step * TOOL_STEP_PER_RAD * 1e3:.0f} mm",
                    "",
                    *keys.lines(keys.TEACH),
                    "",
                    "[b]escape: EMERGENCY STOP[/b]    s: stop    ?: all keys",
                ]
            )
        )

    def show_arm(self, snap: Snapshot) -> None:
        """The arm views follow the arm; the path goes through the captured waypoints."""
        if snap.state is not None:
            self.query_one("#teach-arm", ArmView).show(q=snap.state.q, refused=_refused(snap))

    def show_waypoints(self, snap: Snapshot) -> None:
        table = self.query_one("#waypoints", DataTable)
        if table.row_count == len(snap.waypoints):
            return
        path = None
        if len(snap.waypoints) >= 2:
            taught = Movement("taught", self.robot.name, self.robot.joint_names, waypoints=tuple(snap.waypoints))
            path = planned_path(taught, self.robot)
        self.query_one("#teach-arm", ArmView).show(
            path=path, waypoints=np.array([w.q for w in snap.waypoints]).reshape(-1, 3), keep_path=False
        )
        table.clear()
        for i, w in enumerate(snap.waypoints, start=1):
            tool = " ".join(f"{v * 1e3:.0f}" for v in w.cartesian) if w.cartesian is not None else "-"
            table.add_row(str(i), " ".join(f"{v:.2f}" for v in w.q), tool, f"{w.duration:.2f}")

    # ------------------------------------------------------------------ actions

    def action_select_joint(self, joint: int) -> None:
        self.joint = joint
        self.show_help()

    def action_jog(self, sign: int) -> None:
        self.worker.post(JogJoint(self.joint, sign * self.step))

    def action_jog_tool(self, axis: int, sign: int) -> None:
        self.worker.post(JogTool(axis, sign * self.step * TOOL_STEP_PER_RAD))

    def action_jog_continuous(self, direction: int) -> None:
        self.worker.post(JogContinuous(self.joint, direction))

    def action_step(self, change: int) -> None:
        self.step_index = max(0, min(len(JOG_STEPS) - 1, self.step_index + change))
        self.show_help()

    def action_capture(self) -> None:
        self.worker.post(Capture())

    def action_drop_waypoint(self) -> None:
        self.worker.post(DropWaypoint())

    def action_record(self) -> None:
        self.worker.post(ToggleRecording())

    def action_free_drive(self) -> None:
        self.worker.post(FreeDrive())

    def action_save(self) -> None:
        self.app.push_screen(NameScreen("Name of the new movement:"), self._save_named)

    def _save_named(self, name: str | None) -> None:
        if not name:
            return
        try:
            taken = self.library.exists(name)  # (checks the name too)
        except ManipError as exc:  # a name the library refuses: said, and the waypoints stay
            self.app.notify(f"{exc}; the waypoints are kept: n to save them under another name", severity="error")
            return
        if taken:
            self.app.notify(f"a movement named {name!r} exists already", severity="error")
            return
        self.worker.post(Save(name))
        self.set_timer(0.5, lambda: self.post_message(LibraryChanged()))  # once the worker has saved it


class ExecuteView(Horizontal):
    """Choose a movement and execute it, with live charts of the tracking and the voltages."""

    BINDINGS = keys.bindings(keys.EXECUTE)

    def __init__(self, worker: ArmWorker, robot: Robot, library: Library, **kwargs):
        super().__init__(**kwargs)
        self.worker, self.robot, self.library = worker, robot, library
        self.movements: dict[str, Movement] = {}

    def compose(self) -> ComposeResult:
        with Vertical(id="execute-left", classes="panel"):
            yield Static("Movements (enter executes)", classes="heading")
            yield DataTable(id="run-list", cursor_type="row")
            yield ArmView(self.robot.params, id="execute-arm")
            yield Static(id="run-settings")
        with Vertical(id="charts", classes="panel"):
            for j, name in enumerate(self.robot.joint_names):
                yield Chart(f"{name} (rad) reference/actual", ["grey62", "bold green"], id=f"chart-q{j}")
            yield Chart("voltage (V) per joint", ["red", "yellow", "cyan"], id="chart-u")

    def on_mount(self) -> None:
        self.query_one("#run-list", DataTable).add_columns("movement", "duration (s)", "kind")
        self.show_settings()

    def show_settings(self) -> None:
        controller = "PID + feedforward" if self.worker.controller == "ff" else "PID only"
        self.query_one("#run-settings", Static).update(
            "\n".join(
                [f"speed x{self.worker.speed:.1f}", f"controller: {controller}", "", *keys.lines(keys.EXECUTE, 8)]
            )
        )

    def show_movements(self, movements: dict[str, Movement]) -> None:
        table = self.query_one("#run-list", DataTable)
        keep = _selected(table)
        self.movements = movements
        table.clear()
        for name in sorted(movements):
            m = movements[name]
            table.add_row(name, f"{m.duration:.1f}", "demo" if m.is_demo else m.taught, key=name)
        if keep in movements:
            table.move_cursor(row=table.get_row_index(keep))
        self.show_selected_path()

    def on_data_table_row_highlighted(self, event: DataTable.RowHighlighted) -> None:
        self.show_selected_path()

    def show_selected_path(self) -> None:
        """The arm views show the plan of the movement under the cursor, and its waypoints."""
        name = _selected(self.query_one("#run-list", DataTable))
        movement = self.movements.get(name) if name else None
        if movement is None:
            return
        waypoints = np.array([w.q for w in movement.waypoints]).reshape(-1, 3)
        self.query_one("#execute-arm", ArmView).show(
            path=planned_path(movement, self.robot), waypoints=waypoints, keep_path=False
        )

    def show_arm(self, snap: Snapshot) -> None:
        if snap.state is not None:
            self.query_one("#execute-arm", ArmView).show(q=snap.state.q, refused=_refused(snap))

    def show_plot(self, snap: Snapshot) -> None:
        rows = snap.plot[-200:]
        ref = np.array([r[1] for r in rows])
        q = np.array([r[2] for r in rows])
        u = np.array([r[3] for r in rows])
        for j in range(self.robot.nq):
            self.query_one(f"#chart-q{j}", Chart).plot([ref[:, j], q[:, j]], "grey: reference, green: actual")
        self.query_one("#chart-u", Chart).plot([u[:, j] for j in range(self.robot.nq)], "red/yellow/cyan: joints 1-3")

    # ------------------------------------------------------------------ actions

    def action_execute(self) -> None:
        name = _selected(self.query_one("#run-list", DataTable))
        if name is None or self.worker.snapshot.busy:
            return
        try:
            self.worker.post(Execute(self.library.load(name)))
        except ManipError as exc:
            self.app.notify(str(exc), severity="error")

    def action_pause_resume(self) -> None:
        self.worker.pause_resume()

    def action_speed(self, change: int) -> None:
        self.worker.speed = round(min(SPEED_MAX, max(SPEED_MIN, self.worker.speed + change * SPEED_STEP)), 1)
        self.show_settings()

    def action_toggle_controller(self) -> None:
        self.worker.controller = "pid" if self.worker.controller == "ff" else "ff"
        self.show_settings()


class LibraryView(Vertical):
    """The movements on disk: rename, duplicate, erase, import, export."""

    BINDINGS = keys.bindings(keys.LIBRARY)

    def __init__(self, library: Library, **kwargs):
        super().__init__(**kwargs)
        self.library = library
        self.follow: str | None = None  #: the movement the cursor goes to at the next refresh

    def compose(self) -> ComposeResult:
        with Vertical(classes="panel"):
            yield DataTable(id="library-table", cursor_type="row")
            yield Static(id="library-problems")
            yield KeyHints(keys.hints(keys.LIBRARY), id="library-keys")

    def on_mount(self) -> None:
        self.query_one("#library-table", DataTable).add_columns(
            "movement", "duration (s)", "waypoints", "taught", "created", "file"
        )

    def show_movements(self, movements: dict[str, Movement], problems: list) -> None:
        """The list, with the cursor on the movement just made (renamed, copied, imported),
        or still on the one it was on."""
        table = self.query_one("#library-table", DataTable)
        keep = self.follow or self.selected
        self.follow = None
        table.clear()
        for name in sorted(movements):
            m = movements[name]
            kind = "demo" if m.is_demo else m.taught
            count = str(len(m.waypoints)) if m.waypoints else f"path ({len(m.path.q) if m.path else 0})"
            table.add_row(name, f"{m.duration:.1f}", count, kind, m.created[:16], Path(m.source).name, key=name)
        text = "\n".join(f"[red]unreadable:[/red] {p.message}" for p in problems)
        self.query_one("#library-problems", Static).update(text or f"library folder: {self.library.folder}")
        if keep in movements:
            table.move_cursor(row=table.get_row_index(keep))

    @property
    def selected(self) -> str | None:
        return _selected(self.query_one("#library-table", DataTable))

    # ------------------------------------------------------------------ actions

    def action_rename(self) -> None:
        name = self.selected
        if name:
            self.app.push_screen(
                NameScreen(f"Rename {name!r} as:", name), lambda new: self._manage("rename", name, new)
            )

    def action_duplicate(self) -> None:
        name = self.selected
        if name:
            self.app.push_screen(
                NameScreen(f"Duplicate {name!r} as:", f"{name}_copy"), lambda new: self._manage("duplicate", name, new)
            )

    def action_erase(self) -> None:
        name = self.selected
        if name and self.library.is_shipped(name):  # said before any question, not after a yes
            self.app.notify(
                f"{name!r} ships with manip and cannot be erased (u duplicates it, to change a copy)",
                severity="warning",
                timeout=8,
            )
        elif name:
            self.app.push_screen(
                ConfirmScreen(f"Erase the movement {name!r} for good?"), lambda yes: self._manage("erase", name, yes)
            )

    def action_import_file(self) -> None:
        self.app.push_screen(NameScreen("Import the movement file at:"), self._import_from)

    def _import_from(self, answer: str | None) -> None:
        if not answer:
            return
        source = Path(answer).expanduser()
        try:
            name = self.library.import_name(source)
        except (ManipError, OSError) as exc:
            self.app.notify(str(exc), severity="error", timeout=8)
            return
        if not self.library.exists(name):
            self._manage("import", None, (source, "refuse"))
            return
        if self.library.is_shipped(name):
            question = f"{name!r} is a shipped demo (never replaced). Import the file beside it?"
            choices = [("k", "keep both"), ("c", "cancel")]
        else:
            question = f"A movement named {name!r} exists. Replace it with the file, or keep both?"
            choices = [("r", "replace"), ("k", "keep both"), ("c", "cancel")]
        existing = {"r": "replace", "k": "keep_both"}
        self.app.push_screen(
            ChoiceScreen(question, choices),
            lambda key: self._manage("import", None, (source, existing[key])) if key in existing else None,
        )

    def action_export(self) -> None:
        name = self.selected
        if name:
            self.app.push_screen(
                NameScreen(f"Export {name!r} to (file or folder):", str(Path.home() / f"{name}.yaml")),
                lambda path: self._manage("export", name, path),
            )

    def _manage(self, action: str, name: str | None, answer) -> None:
        if not answer:
            return
        try:
            if action == "rename" and name:
                self.follow = Path(self.library.rename(name, answer)).stem
                self.app.notify(f"renamed {name} as {self.follow}")
            elif action == "duplicate" and name:
                self.follow = Path(self.library.duplicate(name, answer)).stem
                self.app.notify(f"duplicated {name} as {self.follow}")
            elif action == "erase" and name:
                self.library.erase(name, confirm=True)
                self.app.notify(f"erased {name}")
            elif action == "import":
                source, existing = answer
                self.follow = Path(self.library.import_file(source, existing=existing)).stem
                self.app.notify(f"imported as {self.follow}")
            elif action == "export" and name:
                self.app.notify(f"exported to {self.library.export(name, Path(answer))}")
        except (ManipError, OSError) as exc:
            self.app.notify(str(exc), severity="error", timeout=8)
        self.post_message(LibraryChanged())


def planned_path(movement: Movement, robot: Robot) -> np.ndarray | None:
    """The joint angles (N, 3) [rad] of a movement's plan at :data:`PATH_RATE`, or None if it
    has none (a movement that cannot be planned is refused when executed, with the reason)."""
    try:
        return plan(movement, robot, PATH_RATE).q
    except (MovementError, TrajectoryError, ValueError):
        return None


def _selected(table: DataTable) -> str | None:
    """The key of the row under the cursor (None for an empty table)."""
    if not table.row_count:
        return None
    return str(table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value)


def _refused(snap: Snapshot) -> np.ndarray:
    """The refused plan's pose to draw, or an empty array: none (the last one is cleared)."""
    return snap.refused if snap.refused is not None else np.empty(0)
