"""The arm's world: the table, the tablet, the base and what a user adds, in a file they edit.

A world file (``robot_description/worlds/<robot>.yaml`` ships the default; a user's own,
``<config>/worlds/<robot>.yaml``, replaces it, see :func:`world_path`) lists fixed objects
in world coordinates (parameters.md §3: z up, origin on the column's axis at table height)
and the safety margin every body keeps from every other. Every number is a quantity
``{value, unit, source}``, read by the parameter file's reader (units, sources, line numbers
in its errors). Shapes:

| key | what | keys [m unless said] |
|---|---|---|
| ``plane`` | a half-space: everything below the plane through ``point`` with upward ``normal`` | ``point`` (3), ``normal`` (3, unit 1) |
| ``box`` | a box, turned by ``yaw`` [rad] about z | ``center`` (3), ``size`` (3), ``yaw`` (optional) |
| ``cylinder`` | a vertical cylinder | ``center`` (x, y), ``radius``, ``bottom``, ``top`` |
| ``sphere`` | a ball | ``center`` (3), ``radius`` |

An object may be a ``drawing_surface`` with a ``depth`` [m]: the tool may touch it on
purpose, down to that depth (a pen's give); every other body keeps the margin from it.

>>> w = load_world("manip3")
>>> w.margin, [o.name for o in w.objects]
(0.01, ['table', 'base', 'tablet'])
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from manip.folders import config_folder
from manip.model import limits
from manip.model.params import RobotParams, load_params
from manip.model.schema import Node, ParameterError, read_yaml

WORLD_SCHEMA_VERSION = 1
SHAPES = ("plane", "box", "cylinder", "sphere")
#: objects a world may hold. A world is bounded by what it costs, not only by its bytes: the
#: device checks every object in every 1 ms tick (the tool and the elbow, where they are and
#: where a stop would end: 4 depths each) and against every setpoint it queues, and the host
#: checks every plan against every object (a legal 1 MiB world of 8,154 spheres stalled the
#: emulator at 0.8 % of real time and a --fast play for over 10 minutes)
MAX_OBJECTS = 16

#: shape codes of the compiled distance kernel (:mod:`manip.model.clearance_kernel`)
PLANE, BOX, CYLINDER, SPHERE, CAPSULE = 0, 1, 2, 3, 4


@dataclass(frozen=True)
class WorldObject:
    """One fixed object: its ``shape`` (one of :data:`SHAPES`) and its numbers [m, rad].

    ``packed`` is the kernel's row: plane (nx, ny, nz, d) with the solid n.p <= d; box
    (cx, cy, cz, hx, hy, hz, yaw); cylinder (cx, cy, radius, bottom, top); sphere
    (cx, cy, cz, radius). ``depth``: how deep the tool may touch it (None: not a drawing
    surface)."""

    name: str
    shape: str
    packed: tuple[float, ...]
    depth: float | None = None
    touching: tuple[str, ...] = ()  #: links whose bodies may touch it (the base carries the column)

    @property
    def code(self) -> int:
        return SHAPES.index(self.shape)


@dataclass(frozen=True)
class World:
    """The fixed objects and the margin [m] every body keeps (the tool on a drawing
    surface: down to its depth). ``source``: the file it was read from."""

    objects: tuple[WorldObject, ...]
    margin: float
    source: str
    #: [rad] (n,) a clear pose the arm passes through when the straight way from where it is
    #: to a plan's start would collide (None: none named)
    ready: tuple[float, ...] | None = None

    def object(self, name: str) -> WorldObject:
        for obj in self.objects:
            if obj.name == name:
                return obj
        raise KeyError(name)


# --------------------------------------------------------------------------- the file


def user_world_path(robot: str) -> Path:
    """Where a user's own world for a robot lives: ``<config>/worlds/<robot>.yaml``."""
    return config_folder() / "worlds" / f"{robot}.yaml"


def shipped_world_path(params: RobotParams) -> Path:
    """The world beside a robot's parameter file: ``<its folder>/worlds/<its stem>.yaml``."""
    source = Path(params.source_file)
    return source.parent / "worlds" / f"{source.stem}.yaml"


def world_path(params: RobotParams) -> Path | None:
    """The world a robot uses: ``$MANIP_WORLD`` if set, else the user's, else the one shipped
    beside its parameter file (None when there is none: the robot has no world)."""
    chosen = os.environ.get("MANIP_WORLD")
    if chosen:
        return Path(chosen)
    for path in (user_world_path(params.name), shipped_world_path(params)):
        if path.is_file():
            return path
    return None


def _vector(node: Node, key: str, length: int, unit: str = "m") -> tuple[float, ...]:
    return tuple(node.quantity(key, unit, length=length))


def _read_shape(node: Node, name: str) -> tuple[str, tuple[float, ...]]:
    kinds = [k for k in SHAPES if k in node.data]
    if len(kinds) != 1:
        raise node.error(None, f"object {name!r} needs exactly one shape of {', '.join(SHAPES)}, got {kinds or 'none'}")
    kind = kinds[0]
    s = node.child(kind)
    if kind == "plane":
        point = np.array(_vector(s, "point", 3))
        normal = np.array(_vector(s, "normal", 3, "1"))
        size = float(np.linalg.norm(normal))
        if size < 1e-9:
            raise s.error("normal", "the plane's normal must not be zero")
        normal = normal / size
        packed: tuple[float, ...] = (*normal, float(normal @ point))
    elif kind == "box":
        center = _vector(s, "center", 3)
        size3 = s.quantity("size", "m", length=3, positive=True)
        yaw = s.quantity("yaw", "rad") if "yaw" in s.data else 0.0
        packed = (*center, *(0.5 * x for x in size3), yaw)
    elif kind == "cylinder":
        cx, cy = _vector(s, "center", 2)
        radius = s.quantity("radius", "m", positive=True)
        bottom, top = s.quantity("bottom", "m"), s.quantity("top", "m")
        if not top > bottom:
            raise s.error("top", f"the top ({top} m) must lie above the bottom ({bottom} m)")
        packed = (cx, cy, radius, bottom, top)
    else:
        packed = (*_vector(s, "center", 3), s.quantity("radius", "m", positive=True))
    s.done()
    return kind, tuple(float(x) for x in packed)


def read_world(path: str | Path, params: RobotParams | None = None) -> World:
    """Read and check a world file; raises :class:`ParameterError` naming the file, key and line."""
    path = Path(path)
    if not os.path.lexists(path):
        raise ParameterError(path, "", "no such world file")
    data, _ = read_yaml(path, kind="world file")
    top = Node(data, "", str(path), {})
    version = top.raw("schema_version")
    if version != WORLD_SCHEMA_VERSION or isinstance(version, bool):
        raise top.error(
            "schema_version", f"this manip reads world schema version {WORLD_SCHEMA_VERSION}, got {version!r}"
        )
    robot = top.name("robot")
    if params is not None and robot != params.name:
        raise top.error("robot", f"this world is for {robot!r}; the arm is {params.name!r}")
    margin = top.quantity("margin", "m", positive=True)
    if margin > 0.1:
        raise top.error("margin", f"a margin of {margin} m would keep the arm from everything; at most 0.1 m")
    ready = None
    if "ready" in top.data:
        n = params.n_joints if params is not None else len(top.data["ready"].get("value", ()))
        ready = tuple(top.quantity("ready", "rad", length=n))
        if params is not None:
            bad = limits.first_violation(ready, params.lower_limits, params.upper_limits)
            if bad is not None:
                raise top.error("ready", f"{params.joints[bad.joint].name} = {bad.value} rad is outside its limits")
    objects = []
    seen: set[str] = set()
    listed = top.list("objects")
    if len(listed) > MAX_OBJECTS:
        raise top.error(
            "objects",
            f"{len(listed)} objects; a world holds at most {MAX_OBJECTS} (the device checks each in every tick): "
            "merge small ones into a box around them",
        )
    for i, raw in enumerate(listed):
        node = top.item("objects", i, raw)
        name = node.name("name")
        if name in seen:
            raise node.error("name", f"duplicate object {name!r}")
        seen.add(name)
        shape, packed = _read_shape(node, name)
        depth = None
        if "drawing_surface" in node.data:
            surface = node.child("drawing_surface")
            depth = surface.quantity("depth", "m", nonnegative=True)
            if depth > 0.02:
                raise surface.error("depth", f"a pen gives a few millimetres, not {depth} m; at most 0.02 m")
            surface.done()
        touching: tuple[str, ...] = ()
        if "touching" in node.data:
            links = node.list("touching")
            known = () if params is None else (*(link.name for link in params.links), "tool")
            for link in links:
                if not isinstance(link, str) or (known and link not in known):
                    raise node.error("touching", f"{link!r} is not a link of the arm; links: {', '.join(known)}")
            touching = tuple(links)
        node.done()
        objects.append(WorldObject(name, shape, packed, depth, touching))
    top.done()
    return World(tuple(objects), margin, str(path), ready)


def load_world(robot: str | RobotParams, shipped: bool = False) -> World:
    """The world of a robot (by name, or by its parameters): :func:`world_path`'s, or with
    ``shipped`` the one beside its parameter file (a firmware's, whatever the user's
    configuration); an empty world with the default margin when it has none."""
    if isinstance(robot, str):
        robot = load_params(robot)
    path = shipped_world_path(robot) if shipped else world_path(robot)
    if path is not None and shipped and not path.is_file():
        path = None
    if path is None:
        return World((), DEFAULT_MARGIN, "")
    return read_world(path, robot)


DEFAULT_MARGIN = 0.010
"""[m] the margin of a robot without a world file."""
