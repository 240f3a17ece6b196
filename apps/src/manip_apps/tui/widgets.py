"""Widgets of the app: a braille line chart and the modal dialogs."""

from __future__ import annotations

import numpy as np
from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widget import Widget
from textual.widgets import Button, Input, Label, Static

from .keys import help_text

_BITS = np.array([[0x01, 0x08], [0x02, 0x10], [0x04, 0x20], [0x40, 0x80]], dtype=np.int32)  # [row % 4][col % 2]


def braille_lines(series: list[np.ndarray], width: int, height: int, styles: list[str], lo=None, hi=None) -> Text:
    """Series drawn as braille lines in width x height cells (later series on top); vectorised."""
    width, height = max(width, 4), max(height, 1)
    finite = [s[np.isfinite(s)] for s in series if len(s)]
    finite = [f for f in finite if len(f)]
    if not finite:
        return Text("\n".join(" " * width for _ in range(height)))
    lo = min(float(f.min()) for f in finite) if lo is None else lo
    hi = max(float(f.max()) for f in finite) if hi is None else hi
    if hi - lo < 1e-9:
        lo, hi = lo - 1e-3, hi + 1e-3
    cells = np.zeros((height, width), dtype=np.int32)
    owner = np.full((height, width), -1)
    for index, s in enumerate(series):
        s = np.asarray(s, dtype=float)
        ok = np.isfinite(s)
        if ok.sum() < 2:
            continue
        xs = np.linspace(0, 2 * width - 1, len(s)).round().astype(int)[ok]
        ys = np.clip(((hi - s[ok]) / (hi - lo) * (4 * height - 1)).round().astype(int), 0, 4 * height - 1)
        rows, cols = ys // 4, xs // 2
        np.bitwise_or.at(cells, (rows, cols), _BITS[ys % 4, xs % 2])
        owner[rows, cols] = index
    text = Text()
    for r in range(height):
        chars = "".join(chr(0x2800 + v) if v else " " for v in cells[r].tolist())
        own = owner[r]
        start = 0
        for c in range(1, width + 1):  # runs of one owner share a style
            if c == width or own[c] != own[start]:
                text.append(chars[start:c], style=styles[own[start]] if own[start] >= 0 else "")
                start = c
        if r < height - 1:
            text.append("\n")
    return text


class Chart(Widget):
    """A titled line chart of a few series (reference vs actual, or voltages)."""

    DEFAULT_CSS = "Chart { height: 6; }"

    def __init__(self, label: str, colors: list[str], **kwargs):
        super().__init__(**kwargs)
        self.chart_label = label
        self.series_colors = colors
        self.series: list[np.ndarray] = []
        self.legend = ""

    def plot(self, series: list[np.ndarray], legend: str = "") -> None:
        self.series, self.legend = series, legend
        self.refresh()

    def render(self) -> Text:
        width, height = self.size.width, max(self.size.height - 1, 1)
        finite = [s for s in self.series if len(s)]
        span = ""
        if finite:
            lo, hi = min(float(np.nanmin(s)) for s in finite), max(float(np.nanmax(s)) for s in finite)
            span = f" [{lo:+.3f} .. {hi:+.3f}]"
        header = Text(f"{self.chart_label}{span} {self.legend}"[:width], style="bold")
        return header + Text("\n") + braille_lines(self.series, width, height, self.series_colors)


class KeyHints(Widget):
    """Key hints ``key what``, packed into lines of the widget's width: a hint never breaks."""

    DEFAULT_CSS = "KeyHints { height: auto; color: $text-muted; }"

    def __init__(self, hints: list[str], **kwargs):
        super().__init__(**kwargs)
        self.hints = hints

    def lines(self, width: int) -> list[str]:
        out: list[str] = []
        for hint in self.hints:
            if out and len(out[-1]) + 3 + len(hint) <= width:
                out[-1] += "   " + hint
            else:
                out.append(hint)
        return out

    def get_content_height(self, container, viewport, width: int) -> int:
        return len(self.lines(width))

    def render(self) -> Text:
        return Text("\n".join(self.lines(self.size.width)))


class NameScreen(ModalScreen[str | None]):
    """Asks for a name (a new movement, a rename, a file path)."""

    AUTO_FOCUS = "*"  # the app focuses nothing by itself; a dialog focuses its first field

    def __init__(self, prompt: str, initial: str = ""):
        super().__init__()
        self.prompt, self.initial = prompt, initial

    def compose(self) -> ComposeResult:
        with Vertical(id="dialog"):
            yield Label(self.prompt)
            yield Input(value=self.initial, id="name")
            yield Label("enter: OK (leave it empty to cancel)", classes="hint")

    def on_input_submitted(self, event: Input.Submitted) -> None:
        self.dismiss(event.value.strip() or None)


class ConfirmScreen(ModalScreen[bool]):
    """Yes / no, with no as the default; nothing else can happen meanwhile."""

    AUTO_FOCUS = "*"  # the app focuses nothing by itself; a dialog focuses its first field

    BINDINGS = [Binding("y", "answer(True)", "yes"), Binding("n", "answer(False)", "no")]

    def __init__(self, question: str):
        super().__init__()
        self.question = question

    def compose(self) -> ComposeResult:
        with Vertical(id="dialog"):
            yield Label(self.question)
            yield Button("Yes (y)", id="yes", variant="error")
            yield Button("No (n)", id="no", variant="primary")

    def on_button_pressed(self, event: Button.Pressed) -> None:
        self.dismiss(event.button.id == "yes")

    def action_answer(self, value: bool) -> None:
        self.dismiss(value)


class ChoiceScreen(ModalScreen[str | None]):
    """A question with a few answers, each a button with its key; escape cancels (None)."""

    AUTO_FOCUS = "*"

    BINDINGS = [Binding("escape", "choose('')", "cancel")]

    def __init__(self, question: str, choices: list[tuple[str, str]]):
        """``choices``: (key, label) pairs; the key is typed or the button pressed."""
        super().__init__()
        self.question, self.choices = question, choices

    def compose(self) -> ComposeResult:
        with Vertical(id="dialog"):
            yield Label(self.question)
            for key, label in self.choices:
                yield Button(f"{label} ({key})", id=f"choice-{key}")

    def on_key(self, event) -> None:
        if any(event.key == key for key, _ in self.choices):
            event.stop()
            self.dismiss(event.key)

    def on_button_pressed(self, event: Button.Pressed) -> None:
        self.dismiss((event.button.id or "").removeprefix("choice-"))

    def action_choose(self, key: str) -> None:
        self.dismiss(key or None)


class HelpScreen(ModalScreen[None]):
    AUTO_FOCUS = "*"  # the app focuses nothing by itself; a dialog focuses its first field
    BINDINGS = [
        Binding("question_mark", "close", "close"),
        Binding("q", "close", "close"),
        Binding("enter", "close", "close"),
    ]

    def compose(self) -> ComposeResult:
        with Vertical(id="help"):
            yield Static(help_text(), markup=True)

    def action_close(self) -> None:
        self.dismiss(None)
