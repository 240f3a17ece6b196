"""The arm drawn in the terminal: a side view (the arm's own plane) and a top view.

Both are braille drawings (2 x 4 dots per character cell, so a dot is about square) at
one scale [m per dot], with the things a user jogs and plans by:

- the arm: column, upper arm and forearm, and the tool point;
- the planned path of the movement (Execute: the selected one; Teach: through the
  captured waypoints) and the captured waypoints;
- the drawing tablet (``visual.tablet_*`` of the parameter file) and the reach: the
  circle the tool point cannot leave (L2 + L3 from the shoulder; in the top view, the
  largest horizontal reach).

Side view: horizontal p = L2 sin q2 + L3 sin(q2 + q3) [m], the tool's signed distance
from the column in the arm's plane (it turns with q1), vertical z [m] above the table.
Top view: x right, y up [m]. A path's points are drawn at their own p, so the side view
is the arm's plane wherever the column points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from rich.text import Text
from textual.widget import Widget

from manip.model.params import ArmGeometry, RobotParams

_BITS = np.array([[0x01, 0x08], [0x02, 0x10], [0x04, 0x20], [0x40, 0x80]], dtype=np.int32)  # [row % 4][col % 2]

#: Layers, drawn in this order: a cell takes the style of the last one with a dot in it.
LAYERS = ("reach", "table", "tablet", "path", "waypoint", "arm", "tool")
STYLES = {
    "reach": "grey35",
    "table": "grey50",
    "tablet": "blue",
    "path": "yellow",
    "waypoint": "bold magenta",
    "arm": "bold white",
    "tool": "bold red",
}
LEGEND = Text.assemble(
    ("arm ", STYLES["arm"]),
    ("tool ", STYLES["tool"]),
    ("path ", STYLES["path"]),
    ("waypoints ", STYLES["waypoint"]),
    ("tablet ", STYLES["tablet"]),
    ("reach", STYLES["reach"]),
)


class BrailleCanvas:
    """``width`` x ``height`` character cells showing the rectangle ``x_range`` x ``y_range``
    [m] at one scale (square dots, centred in the cells)."""

    def __init__(self, width: int, height: int, x_range: tuple[float, float], y_range: tuple[float, float]):
        self.width, self.height = max(int(width), 1), max(int(height), 1)
        dots_x, dots_y = 2 * self.width, 4 * self.height
        span_x, span_y = x_range[1] - x_range[0], y_range[1] - y_range[0]
        self.scale = min((dots_x - 1) / span_x, (dots_y - 1) / span_y)  #: [dots per m]
        # centre the drawing: the margins split the spare dots
        self.x0 = x_range[0] - ((dots_x - 1) / self.scale - span_x) / 2
        self.y1 = y_range[1] + ((dots_y - 1) / self.scale - span_y) / 2
        self.dots = np.zeros((len(LAYERS), dots_y, dots_x), dtype=bool)

    @property
    def metres_per_dot(self) -> float:
        return 1.0 / self.scale

    def _plot(self, layer: str, x: np.ndarray, y: np.ndarray) -> None:
        cols = np.round((np.asarray(x) - self.x0) * self.scale).astype(int)
        rows = np.round((self.y1 - np.asarray(y)) * self.scale).astype(int)
        inside = (cols >= 0) & (cols < self.dots.shape[2]) & (rows >= 0) & (rows < self.dots.shape[1])
        self.dots[LAYERS.index(layer), rows[inside], cols[inside]] = True

    def polyline(self, layer: str, points: np.ndarray) -> None:
        """Straight segments through ``points`` (N, 2) [m]; finite points only."""
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        points = points[np.isfinite(points).all(axis=1)]
        if len(points) == 1:
            self.point(layer, points[0])
        for a, b in zip(points[:-1], points[1:]):
            steps = int(np.ceil(np.abs(b - a).max() * self.scale)) + 1
            t = np.linspace(0.0, 1.0, steps + 1)
            self._plot(layer, a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))

    def point(self, layer: str, at, size: int = 0) -> None:
        """A dot at ``at`` (2,) [m], or a (2 size + 1)-dot square."""
        offsets = np.arange(-size, size + 1) / self.scale
        xs, ys = np.meshgrid(at[0] + offsets, at[1] + offsets)
        self._plot(layer, xs.ravel(), ys.ravel())

    def circle(self, layer: str, centre, radius: float) -> None:
        t = np.linspace(0.0, 2 * np.pi, max(16, int(2 * np.pi * radius * self.scale * 1.5)))
        self._plot(layer, centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t))

    def rows(self) -> list[Text]:
        """The drawing, a Text per character row."""
        h, w = self.height, self.width
        cells = np.zeros((len(LAYERS), h, w), dtype=np.int32)
        bits = np.tile(_BITS, (h, w))  # (4h, 2w): each dot's bit in its cell
        for k in range(len(LAYERS)):
            weighted = np.where(self.dots[k], bits, 0).reshape(h, 4, w, 2)
            cells[k] = weighted.sum(axis=(1, 3))
        code = np.bitwise_or.reduce(cells, axis=0)
        has = cells > 0
        top = np.where(has.any(axis=0), len(LAYERS) - 1 - np.argmax(has[::-1], axis=0), -1)
        out = []
        for r in range(h):
            text = Text()
            chars = "".join(chr(0x2800 + v) if v else " " for v in code[r].tolist())
            start = 0
            for c in range(1, w + 1):
                if c == w or top[r, c] != top[r, start]:
                    layer = top[r, start]
                    text.append(chars[start:c], style=STYLES[LAYERS[layer]] if layer >= 0 else "")
                    start = c
            out.append(text)
        return out


@dataclass
class Scene:
    """What the views show: the arm's pose, a planned path, waypoints (joint angles [rad])."""

    q: np.ndarray | None = None  #: (3,)
    path: np.ndarray | None = None  #: (N, 3)
    waypoints: np.ndarray | None = None  #: (M, 3)


class ArmSketch:
    """The arm's points and the views' extents, from the parameter file."""

    def __init__(self, params: RobotParams):
        geometry = params.geometry
        if not isinstance(geometry, ArmGeometry):
            raise TypeError(f"{params.name} is not an arm: no side and top views")
        self.L1, self.L2, self.L3 = geometry.L1, geometry.L2, geometry.L3
        self.reach = self.L2 + self.L3
        self.visual = params.visual

    def points(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Base, shoulder, elbow and tool of poses q (..., 3): side (p, z) and top (x, y) [m]."""
        q = np.asarray(q, dtype=float)
        q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2]
        p_elbow = self.L2 * np.sin(q2)
        z_elbow = self.L1 - self.L2 * np.cos(q2)
        p_tool = p_elbow + self.L3 * np.sin(q2 + q3)
        z_tool = z_elbow - self.L3 * np.cos(q2 + q3)
        zero = np.zeros_like(q1)
        side = np.stack(
            [np.stack([zero, zero], -1), np.stack([zero, zero + self.L1], -1)]
            + [np.stack([p_elbow, z_elbow], -1), np.stack([p_tool, z_tool], -1)],
            axis=-2,
        )
        c, s = np.cos(q1), np.sin(q1)
        top = np.stack(
            [np.stack([zero, zero], -1), np.stack([zero, zero], -1)]
            + [np.stack([p_elbow * c, p_elbow * s], -1), np.stack([p_tool * c, p_tool * s], -1)],
            axis=-2,
        )
        return {"side": side, "top": top}

    def side_range(self) -> tuple[tuple[float, float], tuple[float, float]]:
        margin = 0.02
        return (-self.reach - margin, self.reach + margin), (-margin, self.L1 + self.reach + margin)

    def top_range(self) -> tuple[tuple[float, float], tuple[float, float]]:
        margin = 0.02
        return (-self.reach - margin, self.reach + margin), (-self.reach - margin, self.reach + margin)

    def draw_side(self, canvas: BrailleCanvas, scene: Scene) -> None:
        shoulder = (0.0, self.L1)
        canvas.circle("reach", shoulder, self.reach)
        canvas.polyline("table", np.array([[-self.reach, 0.0], [self.reach, 0.0]]))
        v = self.visual
        if v.tablet_size > 0:
            half = v.tablet_size / 2
            canvas.polyline(
                "tablet", np.array([[v.tablet_x - half, v.tablet_height], [v.tablet_x + half, v.tablet_height]])
            )
        self._draw_scene(canvas, scene, "side")

    def draw_top(self, canvas: BrailleCanvas, scene: Scene) -> None:
        canvas.circle("reach", (0.0, 0.0), self.reach)
        v = self.visual
        if v.tablet_size > 0:
            half = v.tablet_size / 2
            x0, x1 = v.tablet_x - half, v.tablet_x + half
            canvas.polyline("tablet", np.array([[x0, -half], [x1, -half], [x1, half], [x0, half], [x0, -half]]))
        canvas.circle("table", (0.0, 0.0), v.column_radius)
        self._draw_scene(canvas, scene, "top")

    def _draw_scene(self, canvas: BrailleCanvas, scene: Scene, view: str) -> None:
        if scene.path is not None and len(scene.path):
            canvas.polyline("path", self.points(scene.path)[view][:, 3])
        if scene.waypoints is not None:
            for at in self.points(scene.waypoints)[view][:, 3]:
                canvas.point("waypoint", at, size=1)
        if scene.q is not None:
            arm = self.points(scene.q)[view]
            canvas.polyline("arm", arm)
            canvas.point("tool", arm[3], size=1)


class ArmView(Widget):
    """Side and top views of the arm, side by side, with a legend and the scale."""

    DEFAULT_CSS = "ArmView { height: 1fr; min-height: 6; }"

    def __init__(self, params: RobotParams, **kwargs):
        super().__init__(**kwargs)
        self.sketch = ArmSketch(params)
        self.scene = Scene()

    def show(self, q=None, path=None, waypoints=None, *, keep_path: bool = True) -> None:
        """Update the pose (3,) [rad], the planned path (N, 3) and the waypoints (M, 3); None
        keeps what was shown (``keep_path=False`` clears the path)."""
        scene = self.scene
        new = Scene(
            scene.q if q is None else np.asarray(q, dtype=float),
            (scene.path if keep_path else None) if path is None else np.asarray(path, dtype=float),
            scene.waypoints if waypoints is None else np.asarray(waypoints, dtype=float).reshape(-1, 3),
        )
        if not _same(new, scene):
            self.scene = new
            self.refresh()

    def render(self) -> Text:
        width, height = self.size.width, self.size.height
        body = max(height - 2, 1)  # a title row and a legend row
        gap = 2
        left = (width - gap) // 2
        right = width - gap - left
        side = BrailleCanvas(left, body, *self.sketch.side_range())
        self.sketch.draw_side(side, self.scene)
        top = BrailleCanvas(right, body, *self.sketch.top_range())
        self.sketch.draw_top(top, self.scene)
        dot = max(side.metres_per_dot, top.metres_per_dot) * 1e3
        top_title = next(t for t in (f"top, {dot:.0f} mm/dot", "top") if len(t) <= right or t == "top")
        titles = Text(f"{'side (arm plane)':<{left}}{'':<{gap}}{top_title:<{right}}"[:width], style="bold")
        lines = [titles]
        for a, b in zip(side.rows(), top.rows()):
            lines.append(a + Text(" " * gap) + b)
        legend = LEGEND.copy()
        legend.truncate(width)
        lines.append(legend)
        return Text("\n").join(lines[:height])


def _same(a: Scene, b: Scene) -> bool:
    def eq(x, y):
        if x is None or y is None:
            return x is y
        return x.shape == y.shape and bool(np.allclose(x, y, atol=1e-4))

    return eq(a.q, b.q) and eq(a.path, b.path) and eq(a.waypoints, b.waypoints)
