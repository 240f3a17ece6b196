"""The 3D preview: the arm, its plans and its motion in a browser (meshcat).

``manip preview`` starts a meshcat server on localhost (or reuses the one a previous
preview left running), loads the arm from the URDF's visual geometry through
Pinocchio's meshcat visualizer, and draws the world (the world file's table, base, tablet
and a user's fixtures, :mod:`manip.model.world`), a movement's planned tool path and its
waypoints, and on request the reachable workspace and the links' collision capsules. A
plan the collision check refuses shows its first colliding pose in red. It then plays the
plan (preview mode) or follows an arm (live mode) at a display rate that never waits for
the arm.
"""

from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path

import numpy as np

from manip.files import write_atomically
from manip.model.params import ArmGeometry
from manip.model.robot import Robot

DISPLAY_RATE = 30.0  # [Hz]
TABLE_COLOUR = 0x8C7B6B
TABLET_COLOUR = 0x2F4F4F
PATH_COLOUR = 0xE8A33D
WAYPOINT_COLOUR = 0xD62728
FIXTURE_COLOUR = 0xC46A1B  #: a user's objects in the world
REFUSED_COLOUR = 0xE01010  #: the first colliding pose of a refused plan


def _state_file() -> Path:
    from manip.folders import cache_folder

    return cache_folder() / "meshcat-server.json"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except (OSError, ProcessLookupError):
        return False
    return True


def _answers(zmq_url: str, timeout_ms: int = 1000) -> bool:
    """Whether a meshcat server answers on ``zmq_url`` within the timeout (a stale one may not)."""
    import zmq

    context: zmq.Context = zmq.Context.instance()
    socket = context.socket(zmq.REQ)
    socket.setsockopt(zmq.LINGER, 0)
    socket.setsockopt(zmq.RCVTIMEO, timeout_ms)
    socket.setsockopt(zmq.SNDTIMEO, timeout_ms)
    try:
        socket.connect(zmq_url)
        socket.send(b"url")
        return bool(socket.recv())
    except zmq.ZMQError:
        return False
    finally:
        socket.close()


def _with_timeouts(vis, timeout_ms: int = 5000) -> None:
    """Make every request to the meshcat server fail after a timeout instead of hanging."""
    import zmq

    socket = vis.window.zmq_socket
    socket.setsockopt(zmq.RCVTIMEO, timeout_ms)
    socket.setsockopt(zmq.SNDTIMEO, timeout_ms)
    socket.setsockopt(zmq.LINGER, 0)


def connect(reuse: bool = True):
    """A meshcat Visualizer: the running server a previous preview started, or a new one.

    Returns (visualizer, web address, reused?). The new server stays up for later
    previews; its addresses are kept in the user cache folder.
    """
    import meshcat

    path = _state_file()
    if reuse and path.is_file():
        try:
            state = json.loads(path.read_text())
            if _alive(int(state["pid"])) and _answers(state["zmq_url"]):
                return meshcat.Visualizer(zmq_url=state["zmq_url"]), state["web_url"], True
        except (OSError, ValueError, KeyError):
            pass
    vis = meshcat.Visualizer()  # starts meshcat-server on free localhost ports
    server = vis.window.server_proc
    state = {
        "pid": server.pid if server is not None else os.getpid(),
        "zmq_url": vis.window.zmq_url,
        "web_url": vis.url(),
    }
    try:
        write_atomically(path, json.dumps(state))
    except OSError:
        pass  # no cache: the next preview starts its own server
    return vis, state["web_url"], False


#: [rad] the pose the preview shows until it plays a plan or follows an arm: every link in
#: sight (at q = 0 the arms hang along the column, which is drawn translucent for them)
SHOW_POSE = (0.5, 0.9, 0.9)


def show_pose(robot: Robot) -> np.ndarray:
    """:data:`SHOW_POSE` for an arm of three joints, clipped into the joint limits; zeros else."""
    if robot.nq != len(SHOW_POSE):
        return np.zeros(robot.nq)
    lower = np.array([j.lower for j in robot.params.joints])
    upper = np.array([j.upper for j in robot.params.joints])
    return np.clip(np.array(SHOW_POSE), lower, upper)


class Preview:
    """The arm in a meshcat scene, with paths, markers and motion."""

    def __init__(self, robot: Robot, vis=None):
        import pinocchio as pin
        import zmq
        from pinocchio.visualize import MeshcatVisualizer

        self.robot = robot
        self._latest: np.ndarray | None = None
        visual_model = pin.buildGeomFromUrdfString(robot.model, robot.urdf, pin.GeometryType.VISUAL)
        collision_model = pin.buildGeomFromUrdfString(robot.model, robot.urdf, pin.GeometryType.COLLISION)
        for attempt in (0, 1):
            if vis is None or attempt:
                vis, self.url, self.reused = connect(reuse=attempt == 0)
            else:
                self.url, self.reused = vis.url(), False
            _with_timeouts(vis)
            try:
                self.vis = vis
                self.viz = MeshcatVisualizer(robot.model, collision_model, visual_model)
                self.viz.initViewer(viewer=vis)
                self.viz.loadViewerModel(rootNodeName=robot.name)
                self.viz.displayCollisions(False)
                break
            except zmq.ZMQError:  # a server that stopped answering: start a fresh one, once
                if attempt:
                    raise RuntimeError("the meshcat server does not answer") from None
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self.draw_scene()
        self.frame_camera()
        self.display(show_pose(robot))

    def frame_camera(self) -> None:
        """Look at the arm from the front-right, at its mid height (meshcat's camera is y-up)."""
        import meshcat.transformations as tf

        height = getattr(self.robot.params.geometry, "L1", 0.4)
        self.vis["/Cameras/default"].set_transform(tf.translation_matrix([0.1 * height, 0.0, 0.75 * height]))
        self.vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [0.75 * height, 0.3 * height, 1.4 * height]
        )

    def draw_scene(self) -> None:

        # meshcat's own ground grid: edge-on from our camera it crossed the view as a grey
        # band above the arm; the table below stands for the ground
        self.vis["/Grid"].set_property("visible", False)
        # a plain light background: the links' colours stand out (meshcat's is a blue gradient)
        self.vis["/Background"].set_property("top_color", [0.97, 0.97, 0.98])
        self.vis["/Background"].set_property("bottom_color", [0.80, 0.82, 0.85])
        from manip.model.world import load_world

        for obj in load_world(self.robot.params).objects:
            self._draw_object(obj)

    def _draw_object(self, obj) -> None:
        """A world object under ``manip/<its name>``: the table a thin slab, the rest as they are."""
        import meshcat.geometry as g
        import meshcat.transformations as tf

        v = obj.packed
        colour = (
            TABLET_COLOUR
            if obj.depth is not None
            else TABLE_COLOUR
            if obj.name in ("table", "base")
            else FIXTURE_COLOUR
        )
        material = g.MeshLambertMaterial(color=colour, opacity=0.6 if obj.shape == "plane" else 0.85)
        node = self.vis[f"manip/{obj.name}"]
        if obj.shape == "plane":  # a slab under the plane, 1 m across, around the base
            normal, point = np.array(v[:3]), np.array(v[:3]) * v[3]
            node.set_object(g.Box([1.0, 1.0, 0.01]), material)
            axis = np.cross([0.0, 0.0, 1.0], normal)
            angle = float(np.arccos(np.clip(normal[2], -1.0, 1.0)))
            turn = tf.rotation_matrix(angle, axis) if np.linalg.norm(axis) > 1e-9 else np.eye(4)
            node.set_transform(tf.translation_matrix(point - 0.005 * normal) @ turn)
        elif obj.shape == "box":
            node.set_object(g.Box([2 * v[3], 2 * v[4], 2 * v[5]]), material)
            node.set_transform(tf.translation_matrix(v[:3]) @ tf.rotation_matrix(v[6], [0.0, 0.0, 1.0]))
        elif obj.shape == "cylinder":  # meshcat's cylinders stand along y
            node.set_object(g.Cylinder(v[4] - v[3], v[2]), material)
            node.set_transform(
                tf.translation_matrix([v[0], v[1], 0.5 * (v[3] + v[4])]) @ tf.rotation_matrix(np.pi / 2, [1, 0, 0])
            )
        else:
            node.set_object(g.Sphere(v[3]), material)
            node.set_transform(tf.translation_matrix(v[:3]))

    def show_collisions(self, shown: bool = True) -> None:
        """The links' collision capsules (the URDF's <collision> elements) in place of their
        visuals, or the visuals back."""
        self.viz.displayCollisions(shown)
        self.viz.displayVisuals(not shown)

    def show_refused(self, q) -> None:
        """The arm's capsules at pose q (3,) [rad], in red: where a refused plan collides."""
        import meshcat.geometry as g
        import meshcat.transformations as tf

        from manip.model.collision import CollisionModel

        model = CollisionModel.of(self.robot)
        self.vis["manip/refused"].delete()
        A, B = model.segments(np.asarray(q, dtype=float))
        material = g.MeshLambertMaterial(color=REFUSED_COLOUR, opacity=0.7)
        for body, a, b in zip(model.bodies, A, B):
            axis = b - a
            length = float(np.linalg.norm(axis))
            for k, end in enumerate((a, b)):
                node = self.vis[f"manip/refused/{body.name}/end{k}"]
                node.set_object(g.Sphere(body.radius), material)
                node.set_transform(tf.translation_matrix(end))
            if length > 0:  # meshcat's cylinders stand along y: turn y onto the segment
                turn = np.cross([0.0, 1.0, 0.0], axis / length)
                angle = float(np.arccos(np.clip(axis[1] / length, -1.0, 1.0)))
                rotation = tf.rotation_matrix(angle, turn) if np.linalg.norm(turn) > 1e-9 else np.eye(4)
                node = self.vis[f"manip/refused/{body.name}/rod"]
                node.set_object(g.Cylinder(length, body.radius), material)
                node.set_transform(tf.translation_matrix(0.5 * (a + b)) @ rotation)

    def display(self, q) -> None:
        self.viz.display(np.asarray(q, dtype=float))

    def show_path(self, points: np.ndarray, name: str = "path") -> None:
        """A polyline through tool points (K, 3) [m]."""
        import meshcat.geometry as g

        points = np.asarray(points, dtype=float)
        self.vis[f"manip/{name}"].set_object(
            g.Line(g.PointsGeometry(points.T.astype(np.float32)), g.LineBasicMaterial(color=PATH_COLOUR, linewidth=3))
        )

    def show_waypoints(self, points: np.ndarray, name: str = "waypoints") -> None:
        import meshcat.geometry as g
        import meshcat.transformations as tf

        self.vis[f"manip/{name}"].delete()
        for k, p in enumerate(np.asarray(points, dtype=float)):
            node = self.vis[f"manip/{name}/{k}"]
            node.set_object(
                g.Sphere(self.robot.params.visual.tool_radius * 1.2), g.MeshLambertMaterial(color=WAYPOINT_COLOUR)
            )
            node.set_transform(tf.translation_matrix(p))

    def show_workspace(self) -> None:
        """The boundary the tool point can reach: a sphere of radius L2 + L3 about the shoulder."""
        import meshcat.geometry as g
        import meshcat.transformations as tf

        geometry = self.robot.params.geometry
        if not isinstance(geometry, ArmGeometry):
            return
        node = self.vis["manip/workspace"]
        node.set_object(
            g.Sphere(geometry.L2 + geometry.L3), g.MeshBasicMaterial(color=0x4C78A8, wireframe=True, opacity=0.25)
        )
        node.set_transform(tf.translation_matrix([0.0, 0.0, geometry.L1]))

    def show_movement(self, trajectory, waypoints=None) -> None:
        self.show_path(self.robot.fk(trajectory.q[:: max(1, len(trajectory.q) // 600)]))
        if waypoints is not None and len(waypoints):
            self.show_waypoints(waypoints)

    def play(self, trajectory, speed: float = 1.0, stop: threading.Event | None = None) -> None:
        """Preview mode: show the plan moving in (scaled) real time."""
        start = time.perf_counter()
        while stop is None or not stop.is_set():
            t = (time.perf_counter() - start) * speed
            if t > trajectory.duration:
                break
            q, _, _ = trajectory.at([t])
            self.display(q[0])
            time.sleep(1.0 / DISPLAY_RATE)
        self.display(trajectory.q[-1])

    # live mode: the arm worker offers poses; a thread shows the latest at the display rate
    def offer(self, q) -> None:
        """Non-blocking: keep only the newest pose (called from the control side)."""
        with self._lock:
            self._latest = np.array(q, dtype=float)
        if self._thread is None:
            self._thread = follower = threading.Thread(target=self._follow, name="manip-preview", daemon=True)
            follower.start()

    def _follow(self) -> None:
        shown = None
        while True:
            with self._lock:
                q = self._latest
            if q is not None and (shown is None or not np.array_equal(q, shown)):
                try:
                    self.display(q)
                except Exception:  # a closed viewer must never disturb the arm
                    return
                shown = q
            time.sleep(1.0 / DISPLAY_RATE)

    def scene_html(self) -> str:
        """The scene as the server holds it (meshcat's static HTML)."""
        return self.vis.static_html()

    def scene_paths(self) -> list[str]:
        """Paths of every object the server's scene holds (decoded from its static HTML)."""
        return [m.get("path", "") for m in scene_messages(self.vis)]


def scene_messages(vis) -> list[dict]:
    """The messages a meshcat server's scene is made of (objects, transforms, properties),
    decoded from its static HTML."""
    import base64
    import re

    import umsgpack

    blobs = re.findall(r'"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"', vis.static_html())
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def run(
    robot: Robot,
    movement=None,
    follow=None,
    workspace: bool = False,
    open_browser: bool = True,
    speed: float = 1.0,
    once: bool = False,
    out=print,
    collisions: bool = False,
):
    """``manip preview``: show a movement's plan (looping) or follow an arm, until Ctrl-C.
    ``collisions``: the links' collision capsules instead of their visuals."""
    preview = Preview(robot)
    out(f"meshcat preview at {preview.url}" + (" (reusing the running server)" if preview.reused else ""))
    if workspace:
        preview.show_workspace()
    if collisions:
        preview.show_collisions(True)
    if open_browser:
        import webbrowser

        try:
            if not webbrowser.open(preview.url):
                out("no browser could be opened here: visit the address above")
        except Exception as exc:  # a missing browser is not an error of the preview
            out(f"no browser could be opened ({exc}): visit the address above")
    plan = None
    if movement is not None:
        from manip.movements.library import plan as plan_movement

        plan = plan_movement(movement, robot, 100.0)
        waypoints = [w.cartesian if w.cartesian is not None else robot.fk(w.q) for w in movement.waypoints]
        preview.show_movement(plan, np.array(waypoints) if waypoints else None)
        out(
            f"{movement.name}: {plan.duration:.1f} s, its tool path in orange{', waypoints in red' if waypoints else ''}"
        )
        from manip.model.collision import CollisionModel

        hit = CollisionModel.of(robot).check_trajectory(plan)
        if hit is not None:
            preview.show_refused(hit.q)
            out(f"the runner would refuse it: {hit.describe()}; the colliding pose is drawn in red")
    if movement is None and follow is None:
        out(f"no movement and no arm: the arm in a display pose, q = {list(show_pose(robot))} rad")
    try:
        while True:
            if plan is not None:
                preview.play(plan, speed)
            elif follow is not None:
                preview.display(follow.read_state().q)
                time.sleep(1.0 / DISPLAY_RATE)
            else:
                time.sleep(0.2)
            if once:
                break
            if plan is not None:
                time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    return preview
