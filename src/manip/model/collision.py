"""The arm's body and its world: is a pose, a plan, a jog clear of both? (parameters.md §13)

The links carry capsules (the parameter file's ``collision`` list); the world file gives
the fixed objects and the margin (:mod:`manip.model.world`). Checked pairs: every body
against every body of a link that is not its own, its parent's or its child's (the tool
is the forearm's own), and every moving body against every world object except those the
object lists as ``touching`` (the base carries the column). Each pair must keep the
world's margin, except the tool's bodies against a drawing surface, which may touch it
down to its depth.

A plan is checked at samples close enough that nothing hides between two of them: no
point of the arm moves more than half the margin from one to the next (the bound: the
fastest point's speed, from the joints' velocity limits and the farthest point from each
axis, times the step). A plan that starts too close (where a stop left the arm) may move
away and never come closer, as a joint past its limit may come back.

>>> import numpy as np
>>> from manip.model.robot import Robot
>>> model = CollisionModel.of(Robot.load("manip3"))
>>> model.first_hit(np.array([[0.0, 0.0, 0.0]])) is None
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from manip.errors import CollisionError, TrajectoryError
from manip.model import clearance_kernel
from manip.model.clearance_kernel import RRR_ARM, SINGLE_LINK
from manip.model.params import ArmGeometry, CollisionBody, ParameterError, RobotParams
from manip.model.world import CAPSULE, World, WorldObject, load_world, world_path

NEAR = 0.05
"""[m] pairs within this of their allowed distance are computed exactly (farther boxes and
cylinders get a lower bound): what a jog reports as "close"."""


@dataclass(frozen=True)
class Pair:
    """A checked pair: moving body ``body`` against ``other`` (a body or a world object),
    which it must stay ``allowed`` [m] away from (negative: may press that deep)."""

    body: str
    other: str
    allowed: float
    self_collision: bool

    def __str__(self) -> str:
        return f"{self.body} and {self.other}"


@dataclass(frozen=True)
class Hit:
    """The first pose of a plan (or of poses) too close: sample ``index`` at ``t`` [s], the
    pair, its distance [m] (negative: overlapping) and what it must keep."""

    index: int
    t: float
    pair: Pair
    distance: float
    q: np.ndarray

    @property
    def gap(self) -> str:
        """The pair and how close they are, in words."""
        return gap_words(self.pair, self.distance)

    def describe(self) -> str:
        where = f"t = {self.t:.3f} s into the plan" if math.isfinite(self.t) else "the pose"
        keep = (
            f"may touch down to {-self.pair.allowed * 1000:.1f} mm"
            if self.pair.allowed <= 0
            else f"must keep {self.pair.allowed * 1000:.0f} mm"
        )
        q = ", ".join(f"{v:+.3f}" for v in self.q)
        return f"collision at {where}: {self.gap} ({keep}); q = ({q}) rad"


def _chain(params: RobotParams) -> tuple[str, ...]:
    """The frames from the column out: each a child of the one before (tool: the forearm's)."""
    return (*(link.name for link in params.links), "tool")


class CollisionModel:
    """The capsules of a robot and the world it stands in, with the pairs to check."""

    def __init__(self, params: RobotParams, world: World):
        self.params, self.world = params, world
        self.bodies: tuple[CollisionBody, ...] = params.collision
        self.margin = world.margin
        chain = _chain(params)
        g = params.geometry
        if isinstance(g, ArmGeometry):
            self._kind, self._geom = RRR_ARM, np.array([g.L1, g.L2, g.L3])
        else:
            self._kind, self._geom = SINGLE_LINK, np.array([g.pivot_height, g.length])
        self._body_link = np.array([chain.index(b.link) for b in self.bodies], dtype=np.int64)
        rows, pairs = [], []
        for i, body in enumerate(self.bodies):
            for j in range(i + 1, len(self.bodies)):
                other = self.bodies[j]
                if not _adjacent(chain, body.link, other.link):
                    rows.append((i, CAPSULE, j, world.margin))
                    pairs.append(Pair(body.name, other.name, world.margin, True))
            for o, obj in enumerate(world.objects):
                if body.link in obj.touching:
                    continue
                allowed = -obj.depth if (obj.depth is not None and body.link == "tool") else world.margin
                rows.append((i, obj.code, o, allowed))
                pairs.append(Pair(body.name, obj.name, allowed, False))
        self.pairs: tuple[Pair, ...] = tuple(pairs)
        table = np.array(rows, dtype=float).reshape(-1, 4)
        self._pair_body = table[:, 0].astype(np.int64)
        self._pair_code = table[:, 1].astype(np.int64)
        self._pair_other = table[:, 2].astype(np.int64)
        self.allowed = table[:, 3].copy()
        world_rows = np.zeros((max(len(world.objects), 1), 7))
        for o, obj in enumerate(world.objects):
            world_rows[o, : len(obj.packed)] = obj.packed
        self._world = world_rows
        self._radius = np.array([b.radius for b in self.bodies])
        self._start = np.array([b.start for b in self.bodies]).reshape(-1, 3)
        self._end = np.array([b.end for b in self.bodies]).reshape(-1, 3)
        #: [m/s] a bound on any point's speed (the joints at their velocity limits)
        self.speed = float(self._reach() @ params.velocity_limits)
        self.step = 0.5 * self.margin / self.speed if self.speed > 0 else math.inf
        if world.ready is not None:
            hit = self.first_hit(np.array([world.ready]))
            if hit is not None:
                raise ParameterError(world.source, "ready", f"the ready pose is not clear: {hit.describe()}")

    @classmethod
    def of(cls, robot) -> CollisionModel:
        """The model of a :class:`~manip.model.robot.Robot` (or its parameters) in its world
        (:func:`manip.model.world.world_path`), shared per parameters and world file."""
        params = getattr(robot, "params", robot)
        path = world_path(params)
        stamp = path.stat().st_mtime_ns if path is not None and path.is_file() else None
        key = (params.source_file, params.digest, params.collision, tuple(params.velocity_limits), str(path), stamp)
        model = _MODELS.get(key)
        if model is None:
            model = _MODELS[key] = cls(params, load_world(params))
        return model

    def _reach(self) -> np.ndarray:
        """[m] (n,) a bound on how far any body's surface gets from each joint's axis: the
        links' lengths out to the body plus its end's distance from its own link's joint."""
        g = self.params.geometry
        chain = _chain(self.params)
        if isinstance(g, ArmGeometry):
            lengths: dict[str, tuple[float, ...]] = {
                chain[0]: (math.inf, math.inf, math.inf),
                chain[1]: (0.0, 0.0, math.inf),
            }
            lengths[chain[2]] = (g.L2, g.L2, 0.0)
            lengths["tool"] = (g.L2, g.L2, 0.0)
            tool_offset = np.array([0.0, 0.0, -g.L3])
        else:
            lengths = {chain[0]: (0.0,), "tool": (0.0,)}
            tool_offset = np.array([0.0, 0.0, -g.length])
        reach = np.zeros(self.params.n_joints)
        for i, body in enumerate(self.bodies):
            ends = np.array([self._start[i], self._end[i]])
            if body.link == "tool":
                ends = ends + tool_offset
            own = float(np.linalg.norm(ends, axis=1).max()) + body.radius
            for j, before in enumerate(lengths[body.link]):
                if before == math.inf:  # a body of the column about its own axis
                    if j == 0:
                        reach[0] = max(reach[0], float(np.hypot(ends[:, 0], ends[:, 1]).max()) + body.radius)
                    continue
                reach[j] = max(reach[j], before + own)
        return reach

    # ------------------------------------------------------------------ geometry

    def _args(self) -> tuple:
        return (self._kind, self._geom, self._body_link, self._start, self._end, self._radius)

    def _pairs(self) -> tuple:
        return (self._pair_body, self._pair_code, self._pair_other, self.allowed, self._world)

    def segments(self, q) -> tuple[np.ndarray, np.ndarray]:
        """The bodies' segment ends (nb, 3) [m] in world coordinates at pose q (n,)."""
        A = np.empty((len(self.bodies), 3))
        B = np.empty_like(A)
        R, o = np.empty((4, 3, 3)), np.empty((4, 3))
        q = np.asarray(q, dtype=float)
        clearance_kernel._segments(self._kind, self._geom, q, self._body_link, self._start, self._end, A, B, R, o)
        return A, B

    def distances(self, q) -> np.ndarray:
        """Distances (N, P) [m] of every pair at poses q (N, n); pairs far beyond their
        allowed distance (by more than :data:`NEAR`) may get a lower bound."""
        q = np.ascontiguousarray(np.atleast_2d(np.asarray(q, dtype=float)))
        out = np.empty((len(q), len(self.pairs)))
        if self.pairs:
            kernel: Any = clearance_kernel.distances  # numba's dispatcher: untyped
            kernel(q, *self._args(), *self._pairs(), NEAR, out)
        return out

    def first_hit(self, q, t=None, coming_back: bool = False) -> Hit | None:
        """The first of poses q (N, n) (at times t (N,) [s], increasing) where a pair is
        closer than it may be, or None. With times, poses the arm cannot reach a pair from
        in time (:attr:`speed`) are passed over. ``coming_back``: the first pose may already
        be too close (where a stop left the arm); a pair too close may then not come closer."""
        q = np.ascontiguousarray(np.atleast_2d(np.asarray(q, dtype=float)))
        if not self.pairs or not len(q):
            return None
        if not np.isfinite(q).all():
            raise TrajectoryError("a pose to check for collisions holds a non-finite value")
        times = np.zeros(len(q)) if t is None else np.ascontiguousarray(np.asarray(t, dtype=float))
        out = np.empty(len(self.pairs))
        kernel: Any = clearance_kernel.first_hit  # numba's dispatcher: untyped
        k, p = kernel(
            q,
            times,
            *self._args(),
            *self._pairs(),
            self.speed if t is not None else 0.0,
            self.step if t is not None else 0.0,
            coming_back,
            out,
        )
        if k < 0:
            return None
        return Hit(int(k), math.nan if t is None else float(times[k]), self.pairs[p], float(out[p]), q[k].copy())

    def closest(self, q) -> tuple[Pair, float] | None:
        """The pair nearest to its allowed distance at pose q (n,), and its distance [m]."""
        if not self.pairs:
            return None
        d = self.distances(np.asarray(q, dtype=float)[None, :])[0]
        k = int(np.argmin(d - self.allowed))
        return self.pairs[k], float(d[k])

    # ------------------------------------------------------------------ plans

    def check_trajectory(self, trajectory, coming_back: bool = False) -> Hit | None:
        """The first hit of a :class:`~manip.motion.trajectory.Trajectory`, sampled at its own
        samples and at least every :attr:`step` seconds, or None."""
        t = trajectory.t
        if self.pairs and len(t) and self.step < math.inf:
            dense = int(math.ceil(trajectory.duration / self.step)) + 1
            if dense > len(t):
                t = np.unique(np.concatenate([t, np.linspace(0.0, trajectory.duration, dense)]))
        if not self.pairs:
            return None
        q = trajectory.q if t is trajectory.t else trajectory.at(t)[0]
        return self.first_hit(q, t, coming_back=coming_back)

    def refuse(self, trajectory, what: str = "the plan", coming_back: bool = False) -> None:
        """Raise :class:`CollisionError` for a trajectory that would collide."""
        hit = self.check_trajectory(trajectory, coming_back=coming_back)
        if hit is not None:
            raise CollisionError(f"{what}: {hit.describe()}", hit)

    def refuse_pose(self, q, what: str = "the pose") -> None:
        """Raise :class:`CollisionError` for a pose (n,) too close to the body or the world."""
        hit = self.first_hit(np.asarray(q, dtype=float)[None, :])
        if hit is not None:
            raise CollisionError(f"{what}: {hit.describe()}", hit)


def _adjacent(chain: tuple[str, ...], a: str, b: str) -> bool:
    """Whether two links are the same, parent and child, or the forearm and its tool."""
    if a == b:
        return True
    i, j = chain.index(a), chain.index(b)
    return abs(i - j) <= 1


_MODELS: dict[tuple, CollisionModel] = {}  #: per parameter file, limits and world file


def describe_object(obj: WorldObject) -> str:
    """One line for a world object: its name and shape."""
    extra = f", drawing surface (down to {obj.depth * 1000:.1f} mm)" if obj.depth is not None else ""
    return f"{obj.name}: {obj.shape}{extra}"


def gap_words(pair: Pair, distance: float) -> str:
    """A pair and its distance [m] in words: "forearm and tablet 12.0 mm apart"."""
    if distance < 0:
        return f"{pair} overlap by {-distance * 1000:.1f} mm"
    return f"{pair} {distance * 1000:.1f} mm apart"


class CoalChecker:
    """The same pairs through Pinocchio's geometry model and coal, one pose at a time (a plain
    per-sample :func:`pinocchio.computeDistances`): the links' shapes as the URDF's
    ``<collision>`` elements give them (a capsule's cylinder and end spheres), the world's as
    coal shapes on the universe. The reference the compiled kernel is held to (tests), and
    its peer in ``bench/bench_collision.py``."""

    def __init__(self, robot, model: CollisionModel | None = None):
        import coal
        import pinocchio as pin

        self.robot, self.model = robot, model or CollisionModel.of(robot)
        self.pin = pin
        geometry = pin.buildGeomFromUrdfString(robot.model, robot.urdf, pin.GeometryType.COLLISION)
        parts: dict[str, list[int]] = {}  # body name -> its geometry objects
        counter: dict[str, int] = {}
        for body in self.model.bodies:
            count = 1 if body.start == body.end else 3
            first = counter.get(body.link, 0)
            names = [f"{body.link}_{first + k}" for k in range(count)]
            parts[body.name] = [geometry.getGeometryId(n) for n in names]
            counter[body.link] = first + count
        world_ids = {}
        for obj in self.model.world.objects:
            shape, placement = _coal_shape(coal, pin, obj)
            world_ids[obj.name] = geometry.addGeometryObject(pin.GeometryObject(obj.name, 0, 0, placement, shape))
        self.pair_parts: list[list[int]] = []
        for pair in self.model.pairs:
            others = parts[pair.other] if pair.self_collision else [world_ids[pair.other]]
            first = len(geometry.collisionPairs)
            for a in parts[pair.body]:
                for b in others:
                    geometry.addCollisionPair(pin.CollisionPair(a, b))
            self.pair_parts.append(list(range(first, len(geometry.collisionPairs))))
        self.geometry = geometry
        self.geometry_data = pin.GeometryData(geometry)
        self.data = robot.model.createData()

    def distances(self, q) -> np.ndarray:
        """Every pair's distance (P,) [m] at pose q (n,): the least over its parts."""
        self.pin.computeDistances(self.robot.model, self.data, self.geometry, self.geometry_data, np.asarray(q, float))
        results = self.geometry_data.distanceResults
        return np.array([min(results[k].min_distance for k in parts) for parts in self.pair_parts])


def _coal_shape(coal, pin, obj: WorldObject):
    """A world object as a coal shape and its placement."""
    v = obj.packed
    if obj.shape == "plane":
        return coal.Halfspace(np.array(v[:3]), v[3]), pin.SE3.Identity()
    if obj.shape == "sphere":
        return coal.Sphere(v[3]), pin.SE3(np.eye(3), np.array(v[:3]))
    if obj.shape == "box":
        c, s = math.cos(v[6]), math.sin(v[6])
        rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return coal.Box(2 * v[3], 2 * v[4], 2 * v[5]), pin.SE3(rotation, np.array(v[:3]))
    cx, cy, r, bottom, top = v
    return coal.Cylinder(r, top - bottom), pin.SE3(np.eye(3), np.array([cx, cy, 0.5 * (bottom + top)]))
