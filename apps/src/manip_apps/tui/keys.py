"""Every key of the app, written once: the bindings of each view, the help screen and the
hints the views show are all made from these tables.

A :class:`KeyRow` is one line as people read it ("- / +  jog the joint by one step") with
the Textual bindings behind it; a view's ``BINDINGS`` are the bindings of its rows.
"""

from __future__ import annotations

from dataclasses import dataclass

from textual.binding import Binding, BindingType


@dataclass(frozen=True)
class KeyRow:
    """How the keys are written for people, what they do, and their bindings."""

    label: str
    description: str
    bindings: tuple[Binding, ...]


def _row(label: str, description: str, *bindings: tuple[str, str] | Binding) -> KeyRow:
    """A row; ``(key, action)`` pairs become bindings not shown in the footer."""
    made = tuple(b if isinstance(b, Binding) else Binding(b[0], b[1], description, show=False) for b in bindings)
    return KeyRow(label, description, made)


#: Keys that act in every view (the app's bindings). escape, ctrl+r and ctrl+q are priority
#: bindings: they work whatever has the focus, a dialog included; the others not in a dialog.
EVERYWHERE = (
    _row("escape", "EMERGENCY STOP: drives off at once", Binding("escape", "emergency_stop", "E-STOP", priority=True)),
    _row("ctrl+r", "reset after a stop", Binding("ctrl+r", "reset", "reset", priority=True)),
    _row("s", "stop the present motion", ("s", "stop_motion")),
    _row(
        "t e l",
        "Teach / Execute / Library view",
        Binding("t", "view('teach')", "teach"),
        Binding("e", "view('execute')", "execute"),
        Binding("l", "view('library')", "library"),
    ),
    _row("v", "3D view in a browser (meshcat)", Binding("v", "preview", "3D view")),
    _row("?", "this help", Binding("question_mark", "help", "help")),
    _row("ctrl+q", "quit", Binding("ctrl+q", "quit", "quit", priority=True)),
)

TEACH = (
    _row("1 2 3", "choose the joint", ("1", "select_joint(0)"), ("2", "select_joint(1)"), ("3", "select_joint(2)")),
    _row("- / +", "jog the joint by one step", ("minus", "jog(-1)"), ("plus", "jog(1)"), ("equals_sign", "jog(1)")),
    _row("left/right", "tool x - / +", ("left", "jog_tool(0, -1)"), ("right", "jog_tool(0, 1)")),
    _row("down/up", "tool y - / +", ("down", "jog_tool(1, -1)"), ("up", "jog_tool(1, 1)")),
    _row("pgdn/pgup", "tool z - / +", ("pagedown", "jog_tool(2, -1)"), ("pageup", "jog_tool(2, 1)")),
    _row(
        "[ / ]", "smaller / larger jog step", ("left_square_bracket", "step(-1)"), ("right_square_bracket", "step(1)")
    ),
    _row("g / G", "continuous jog + / - (s stops)", ("g", "jog_continuous(1)"), ("G", "jog_continuous(-1)")),
    _row("enter", "capture a waypoint", ("enter", "capture")),
    _row("backspace", "remove the last waypoint", ("backspace", "drop_waypoint")),
    _row("r", "recording on / off", ("r", "record")),
    _row("f", "free-drive (s stops)", ("f", "free_drive")),
    _row("n", "name and save the movement", ("n", "save")),
)

EXECUTE = (
    _row("up/down", "choose a movement", ("up", "cursor_up"), ("down", "cursor_down")),
    # a priority binding of the view: it comes before the list's own enter (select the row)
    _row("enter", "execute it", Binding("enter", "execute", "execute", show=False, priority=True)),
    _row("space", "pause / resume", ("space", "pause_resume")),
    _row("< / >", "slower / faster", ("less_than_sign", "speed(-1)"), ("greater_than_sign", "speed(1)")),
    _row("c", "PID or PID + feedforward", ("c", "toggle_controller")),
)

LIBRARY = (
    _row("up/down", "choose a movement", ("up", "cursor_up"), ("down", "cursor_down")),
    _row("m", "rename", ("m", "rename")),
    _row("u", "duplicate", ("u", "duplicate")),
    _row("delete", "erase (asks first)", ("delete", "erase")),
    _row("i", "import a movement file", ("i", "import_file")),
    _row("x", "export to a file", ("x", "export")),
)

#: what the status line at the top shows, for the help screen
STATUS_LINE = (
    "connection | the device's flags (drives off, ENABLED, STREAMING, STOPPED ...) | q: joint angles [rad]",
    "| tool: the tool's x y z [m]; while a movement runs: host loop N Hz, how often this computer",
    "reads the arm and tops up its queue, and the plan time t / T s, its ease-in from where the arm",
    "stood included (so T is longer than the movement's own duration in the list).",
)

#: the rows whose bindings the list widgets of a view already have (they move its cursor)
_LIST_ACTIONS = {"cursor_up", "cursor_down"}


def bindings(rows: tuple[KeyRow, ...]) -> list[BindingType]:
    """The bindings of ``rows`` for a view's ``BINDINGS`` (cursor keys stay the list's own)."""
    return [b for row in rows for b in row.bindings if b.action not in _LIST_ACTIONS]


def lines(rows: tuple[KeyRow, ...], label_width: int = 11) -> list[str]:
    """One line per row: the keys, then what they do (with ``[`` escaped for Textual markup)."""
    return [f"  {_escape(f'{row.label:<{label_width}}')} {row.description}" for row in rows]


def hints(rows: tuple[KeyRow, ...]) -> list[str]:
    """The rows as short hints, ``key what``, for a view's foot (plain text, not markup)."""
    return [f"{row.label} {row.description}" for row in rows]


def _escape(text: str) -> str:
    """``text`` shown as it is by Textual markup (``[`` would open a tag)."""
    return text.replace("[", r"\[")


def help_text() -> str:
    """The help screen: every key of every view, in two columns."""
    sections = (
        ("Everywhere", EVERYWHERE),
        ("Teach  (jogs are capped at the teaching speed, 250 mm/s at the tool)", TEACH),
        ("Execute", EXECUTE),
        ("Library", LIBRARY),
    )
    out = ["[b]manip — keys[/b]"]
    for title, rows in sections:
        out += ["", f"[b]{title}[/b]"]
        cells = [f"{row.label:<11} {row.description}" for row in rows]
        half = (len(cells) + 1) // 2
        for left, right in zip(cells[:half], [*cells[half:], ""]):
            out.append(_escape(f"  {left:<48}{right}".rstrip()))
    out += ["", "[b]The status line[/b]"]
    out += [_escape(f"  {line}") for line in STATUS_LINE]
    out += ["", "Press ?, q or enter to close."]
    return "\n".join(out)
