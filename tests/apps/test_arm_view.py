"""The arm drawn in the terminal (manip_apps.tui.arm_view): geometry, drawing, layers."""

from __future__ import annotations

import numpy as np
import pytest

from manip.movements import library
from manip_apps.tui.arm_view import LAYERS, STYLES, ArmSketch, BrailleCanvas, Scene


def styled_cells(rows, style: str) -> set[tuple[int, int]]:
    """(row, column) of the characters drawn in ``style``."""
    out = set()
    for r, text in enumerate(rows):
        for span in text.spans:
            if str(span.style) == style:
                out |= {(r, c) for c in range(span.start, span.end) if text.plain[c] != " "}
    return out


def test_the_views_put_the_joints_where_the_kinematics_does(robot):
    sketch = ArmSketch(robot.params)
    rng = np.random.default_rng(3)
    q = rng.uniform(-1.5, 1.5, (50, 3))
    points = sketch.points(q)
    tool = robot.fk(q)
    p = robot.params.geometry.L2 * np.sin(q[:, 1]) + robot.params.geometry.L3 * np.sin(q[:, 1] + q[:, 2])
    assert np.allclose(points["side"][:, 3], np.column_stack([p, tool[:, 2]]), atol=1e-12)
    assert np.allclose(points["top"][:, 3], tool[:, :2], atol=1e-12)
    assert np.allclose(points["side"][:, 1], [0.0, robot.params.geometry.L1])  # the shoulder
    assert np.allclose(np.hypot(*points["top"][:, 3].T), np.abs(p))  # the side view is the arm's plane


def test_a_line_is_drawn_from_end_to_end_at_one_scale():
    canvas = BrailleCanvas(20, 10, (0.0, 1.0), (0.0, 1.0))
    assert canvas.scale == pytest.approx(39.0)  # 40 x 40 dots: the square fits, dots are square
    canvas.polyline("arm", np.array([[0.0, 0.0], [1.0, 1.0]]))
    dots = canvas.dots[LAYERS.index("arm")]
    assert dots[-1, 0] and dots[0, -1] and dots.sum() >= 40  # bottom-left to top-right, unbroken
    rows, cols = np.nonzero(dots)
    assert np.abs(rows + cols - 39).max() <= 1  # the diagonal, to the rounding of a dot
    canvas.point("tool", (5.0, 5.0))  # outside: clipped, no error
    assert not canvas.dots[LAYERS.index("tool")].any()


def test_the_top_layer_gives_a_cell_its_style():
    canvas = BrailleCanvas(10, 5, (0.0, 1.0), (0.0, 1.0))
    canvas.polyline("path", np.array([[0.0, 0.5], [1.0, 0.5]]))
    canvas.point("tool", (0.5, 0.5), size=1)
    rows = canvas.rows()
    tool, path = styled_cells(rows, STYLES["tool"]), styled_cells(rows, STYLES["path"])
    assert tool and path and not tool & path
    assert {r for r, _ in tool} <= {r for r, _ in path}  # the tool sits on the path's row


def test_the_demo_square_is_drawn_on_the_tablet(robot):
    sketch = ArmSketch(robot.params)
    movement = library.read(library.DEMO_DIR / "demo_square.yaml", robot.params)
    trajectory = library.plan(movement, robot, 50.0)
    drawing = (trajectory.t >= 1.3) & (trajectory.t <= trajectory.duration - 1.0)  # lowered, not yet lifted
    path = trajectory.q[drawing]
    side = BrailleCanvas(40, 20, *sketch.side_range())
    sketch.draw_side(side, Scene(q=path[0], path=path))
    on_tablet = sketch.points(path)["side"][:, 3, 1]
    tablet_box = sketch.world.object("tablet").packed
    assert np.allclose(on_tablet, tablet_box[2] + tablet_box[5], atol=1e-9)  # the tablet's top
    tablet = side.dots[LAYERS.index("tablet")]
    drawn = side.dots[LAYERS.index("path")]
    assert (np.nonzero(drawn)[0] == np.nonzero(tablet)[0][0]).all()  # one dot row: the tablet's
    top = BrailleCanvas(40, 20, *sketch.top_range())
    sketch.draw_top(top, Scene(path=path))
    rows, cols = np.nonzero(top.dots[LAYERS.index("path")])
    tablet_rows, tablet_cols = np.nonzero(top.dots[LAYERS.index("tablet")])
    assert rows.min() >= tablet_rows.min() and rows.max() <= tablet_rows.max()  # inside the tablet
    assert cols.min() >= tablet_cols.min() and cols.max() <= tablet_cols.max()


def test_the_world_and_a_refused_pose_are_drawn(robot):
    """Issue 25, 4: the side and top views draw the table, the base, the tablet (its
    outline) and a user's fixtures from the world file, and a refused plan's colliding pose
    in its own colour."""
    sketch = ArmSketch(robot.params)
    refused = np.array([0.0, 0.86, 0.0])  # the stretched arm swung up into the tablet
    for view, draw in (("side", sketch.draw_side), ("top", sketch.draw_top)):
        canvas = BrailleCanvas(60, 30, *(sketch.side_range() if view == "side" else sketch.top_range()))
        draw(canvas, Scene(q=np.zeros(3), refused=refused))
        for layer in ("table", "tablet", "refused"):
            assert canvas.dots[LAYERS.index(layer)].any(), (view, layer)
        rows = canvas.rows()
        assert styled_cells(rows, STYLES["refused"]) and styled_cells(rows, STYLES["tablet"])
