"""The arm drawn in the terminal: a side view (the arm's own plane) and a top view.

Both are braille drawings (2 x 4 dots per character cell, so a dot is about square) at
one scale [m per dot], with the things a user jogs and plans by:

- the arm: column, upper arm and forearm, and the tool point;
- the planned path of the movement (Execute: the selected one; Teach: through the
  captured waypoints) and the captured waypoints;
- the world (its file, :mod:`manip.model.world`): the table, the base, the drawing tablet
  and what a user added, each as its outline (the side view: its section in the x-z
  plane, the arm's plane at q1 = 0); the reach: the circle the tool point cannot leave
  (L2 + L3 from the shoulder; in the top view, the largest horizontal reach);
- the first colliding pose of a refused plan, in red, until the next plan is shown.

Side view: horizontal p = L2 sin q2 + L3 sin(q2 + q3) [m], the tool's signed distance
from the column in the arm's plane (it turns with q1), vertical z [m] above the table.
Top view: x right, y up [m]. A path's points are drawn at their own p, so the side view
is the arm's plane wherever the column points.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from rich.text import Span, Text
from textual.widget import Widget

from manip.model.params import ArmGeometry, RobotParams

_BRAILLE = np.array([" "] + [chr(0x2800 + v) for v in range(1, 256)])  #: the character of each dot pattern
_BITS = np.array([[0x01, 0x08], [0x02, 0x10], [0x04, 0x20], [0x40, 0x80]], dtype=np.int32)  # [row % 4][col % 2]

#: Layers, drawn in this order: a cell takes the style of the last one with a dot in it.
LAYERS = ("reach", "table", "world", "tablet", "path", "waypoint", "refused", "arm", "tool")
STYLES = {
    "reach": "grey35",
    "table": "grey50",
    "world": "dark_orange",
    "tablet": "blue",
    "refused": "bold red",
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
    ("world ", STYLES["world"]),
    ("refused ", STYLES["refused"]),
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
        """Straight segments through ``points`` (N, 2) [m]; finite points only. Sampled
        along its length at half a dot, in one vectorised pass."""
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        points = points[np.isfinite(points).all(axis=1)]
        if len(points) == 0:
            return
        along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
        samples = max(2, int(np.ceil(along[-1] * self.scale * 2)) + 1)
        at = np.linspace(0.0, along[-1], samples)
        self._plot(layer, np.interp(at, along, points[:, 0]), np.interp(at, along, points[:, 1]))

    def point(self, layer: str, at, size: int = 0) -> None:
        """A dot at ``at`` (2,) [m], or a (2 size + 1)-dot square."""
        offsets = np.arange(-size, size + 1) / self.scale
        xs, ys = np.meshgrid(at[0] + offsets, at[1] + offsets)
        self._plot(layer, xs.ravel(), ys.ravel())

    def circle(self, layer: str, centre, radius: float) -> None:
        t = np.linspace(0.0, 2 * np.pi, max(16, int(2 * np.pi * radius * self.scale * 1.5)))
        self._plot(layer, centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t))

    def rows(self) -> list[Text]:
        """The drawing, a Text per character row (vectorised: a few numpy passes, then one
        span per run of a style)."""
        h, w, layers = self.height, self.width, len(LAYERS)
        dots = self.dots.reshape(layers, h, 4, w, 2)
        cells = np.zeros((layers, h, w), dtype=np.int32)
        for i in range(4):  # each of a cell's 8 dots sets its bit
            for j in range(2):
                cells |= dots[:, :, i, :, j] * np.int32(_BITS[i, j])
        code = np.bitwise_or.reduce(cells, axis=0)
        has = cells > 0
        top = np.where(has.any(axis=0), layers - 1 - np.argmax(has[::-1], axis=0), -1)  # (h, w)
        out = []
        for r in range(h):
            plain = "".join(_BRAILLE[code[r]].tolist())
            row = top[r]
            edges = np.concatenate([[0], np.flatnonzero(np.diff(row)) + 1, [w]])
            spans = [Span(int(a), int(b), STYLES[LAYERS[row[a]]]) for a, b in zip(edges[:-1], edges[1:]) if row[a] >= 0]
            out.append(Text(plain, spans=spans))
        return out


@dataclass
class Scene:
    """What the views show: the arm's pose, a planned path, waypoints (joint angles [rad])."""

    q: np.ndarray | None = None  #: (3,)
    path: np.ndarray | None = None  #: (N, 3)
    waypoints: np.ndarray | None = None  #: (M, 3)
    refused: np.ndarray | None = None  #: (3,) the first colliding pose of a refused plan


class ArmSketch:
    """The arm's points and the views' extents, from the parameter file."""

    def __init__(self, params: RobotParams):
        geometry = params.geometry
        if not isinstance(geometry, ArmGeometry):
            raise TypeError(f"{params.name} is not an arm: no side and top views")
        self.L1, self.L2, self.L3 = geometry.L1, geometry.L2, geometry.L3
        self.reach = self.L2 + self.L3
        self.visual = params.visual
        from manip.model.world import load_world

        self.world = load_world(params)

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
        self.draw_background(canvas, scene, "side")
        self.draw_arm(canvas, scene, "side")

    def draw_top(self, canvas: BrailleCanvas, scene: Scene) -> None:
        self.draw_background(canvas, scene, "top")
        self.draw_arm(canvas, scene, "top")

    def draw_background(self, canvas: BrailleCanvas, scene: Scene, view: str) -> None:
        """What stays while the arm moves: the reach, the table, the tablet, the path, the waypoints."""
        if view == "side":
            self._side_background(canvas)
        else:
            self._top_background(canvas)
        if scene.path is not None and len(scene.path):
            canvas.polyline("path", self.points(scene.path)[view][:, 3])
        if scene.waypoints is not None:
            for at in self.points(scene.waypoints)[view][:, 3]:
                canvas.point("waypoint", at, size=1)
        if scene.refused is not None:
            canvas.polyline("refused", self.points(scene.refused)[view])

    def draw_arm(self, canvas: BrailleCanvas, scene: Scene, view: str) -> None:
        if scene.q is not None:
            arm = self.points(scene.q)[view]
            canvas.polyline("arm", arm)
            canvas.point("tool", arm[3], size=1)

    def _side_background(self, canvas: BrailleCanvas) -> None:
        shoulder = (0.0, self.L1)
        canvas.circle("reach", shoulder, self.reach)
        for obj in self.world.objects:
            layer = _layer(obj)
            v = obj.packed
            if obj.shape == "plane":
                if abs(v[2]) > 0.99:  # a horizontal plane: its line
                    z = v[3] / v[2]
                    canvas.polyline(layer, np.array([[-self.reach, z], [self.reach, z]]))
            elif obj.shape == "sphere":
                canvas.circle(layer, (v[0], v[2]), v[3])
            else:
                (x0, x1), _, (z0, z1) = _extent(obj)
                canvas.polyline(layer, np.array([[x0, z0], [x1, z0], [x1, z1], [x0, z1], [x0, z0]]))

    def _top_background(self, canvas: BrailleCanvas) -> None:
        canvas.circle("reach", (0.0, 0.0), self.reach)
        for obj in self.world.objects:
            layer = _layer(obj)
            v = obj.packed
            if obj.shape == "box":
                c, s = np.cos(v[6]), np.sin(v[6])
                corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]]) * [v[3], v[4]]
                canvas.polyline(layer, corners @ np.array([[c, s], [-s, c]]) + [v[0], v[1]])
            elif obj.shape == "cylinder":
                canvas.circle(layer, (v[0], v[1]), v[2])
            elif obj.shape == "sphere":
                canvas.circle(layer, (v[0], v[1]), v[3])


def _layer(obj) -> str:
    """Drawing surfaces in the tablet's colour, the table and base in the table's, the rest
    (a user's fixtures) in the world's."""
    if obj.depth is not None:
        return "tablet"
    return "table" if obj.name in ("table", "base") else "world"


def _extent(obj) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
    """The x, y and z ranges [m] of a box (turned by its yaw) or a vertical cylinder."""
    v = obj.packed
    if obj.shape == "box":
        c, s = abs(np.cos(v[6])), abs(np.sin(v[6]))
        hx, hy = c * v[3] + s * v[4], s * v[3] + c * v[4]
        return (v[0] - hx, v[0] + hx), (v[1] - hy, v[1] + hy), (v[2] - v[5], v[2] + v[5])
    return (v[0] - v[2], v[0] + v[2]), (v[1] - v[2], v[1] + v[2]), (v[3], v[4])


class ArmView(Widget):
    """Side and top views of the arm, side by side, with a legend and the scale."""

    DEFAULT_CSS = "ArmView { height: 1fr; min-height: 6; }"

    def __init__(self, params: RobotParams, **kwargs):
        super().__init__(**kwargs)
        self.sketch = ArmSketch(params)
        self.scene = Scene()
        #: (size, path, waypoints, refused, side, top): the drawing without the arm, for that size and scene
        self._backgrounds: tuple | None = None

    def show(self, q=None, path=None, waypoints=None, *, keep_path: bool = True, refused=None) -> None:
        """Update the pose (3,) [rad], the planned path (N, 3), the waypoints (M, 3) and a
        refused plan's colliding pose (3,); None keeps what was shown (``keep_path=False``
        clears the path, and a new path, or an empty ``refused``, the refused pose)."""
        scene = self.scene
        kept_refusal = scene.refused if (path is None and keep_path) else None
        new = Scene(
            scene.q if q is None else np.asarray(q, dtype=float),
            (scene.path if keep_path else None) if path is None else np.asarray(path, dtype=float),
            scene.waypoints if waypoints is None else np.asarray(waypoints, dtype=float).reshape(-1, 3),
            kept_refusal if refused is None else (np.asarray(refused, dtype=float) if len(refused) else None),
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
        key = (left, right, body)
        cached = self._backgrounds
        if (
            cached is None
            or cached[0] != key
            or cached[1] is not self.scene.path  # the very arrays drawn (identity, not an id that may be reused)
            or cached[2] is not self.scene.waypoints
            or cached[3] is not self.scene.refused
        ):
            backgrounds = []
            for view, width_ in (("side", left), ("top", right)):
                extent = self.sketch.side_range() if view == "side" else self.sketch.top_range()
                canvas = BrailleCanvas(width_, body, *extent)
                self.sketch.draw_background(canvas, self.scene, view)
                backgrounds.append(canvas)
            cached = self._backgrounds = (key, self.scene.path, self.scene.waypoints, self.scene.refused, *backgrounds)
        side, top = (copy.deepcopy(c) for c in cached[4:])
        self.sketch.draw_arm(side, self.scene, "side")
        self.sketch.draw_arm(top, self.scene, "top")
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
    def eq(x, y, tolerance=1e-9):
        if x is None or y is None:
            return x is y
        return x.shape == y.shape and bool(np.allclose(x, y, rtol=0.0, atol=tolerance))

    # a pose within 2 mrad (under 1 mm at the tool, a tenth of a dot) draws the same
    return eq(a.q, b.q, 2e-3) and eq(a.path, b.path) and eq(a.waypoints, b.waypoints) and eq(a.refused, b.refused)
