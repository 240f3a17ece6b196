"""The device's own line against the world: keep-out shapes for two points of the arm.

A controller board cannot run the collision model, but it can keep its tool point and its
elbow out of a few shapes every tick. The shapes are the world file's objects
(:mod:`manip.model.world`) grown by the point's radius (the elbow's: its link's capsule;
the tool point is the pen's tip, radius 0); a drawing surface's top is lowered by its
depth for the tool, which may press that far into it. No margin: the host keeps the
margin when it plans, the device refuses what would touch. Both devices read them
from here: the Python device directly, the C firmware from its generated header
(:mod:`manip.arm.firmware_codegen`).

>>> from manip.model.params import load_params
>>> [k.name for k in keep_outs(load_params("manip3"))]
['tool in table', 'elbow in table', 'tool in base', 'elbow in base', 'tool in tablet', 'elbow in tablet']
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from manip.model import kinematics
from manip.model.params import ArmGeometry, RobotParams
from manip.model.world import BOX, CYLINDER, PLANE, SHAPES, SPHERE, World, WorldObject, load_world

TOOL, ELBOW = 0, 1
POINTS = ("tool", "elbow")


@dataclass(frozen=True)
class KeepOut:
    """A shape one point (:data:`TOOL` or :data:`ELBOW`) must stay out of: ``code`` and
    ``packed`` as a world object's (:class:`~manip.model.world.WorldObject`), grown."""

    name: str
    point: int
    code: int
    packed: tuple[float, ...]
    give: float = 0.0  #: [m] how far the point may press into the object (a drawing surface's depth)

    def describe(self, depth: float) -> str:
        """A point ``depth`` [m] inside this keep-out, in words."""
        if self.give > 0:
            return f"the {POINTS[self.point]} pressed {(depth + self.give) * 1000:.1f} mm into the {self.name.split(' in ', 1)[1]} (its give: {self.give * 1000:.1f} mm)"
        return f"the {self.name}, {depth * 1000:.1f} mm inside it"


def _grown(obj: WorldObject, radius: float, depth: float) -> tuple[float, ...]:
    """The object's row grown by ``radius`` [m], its top lowered by ``depth`` [m]."""
    v = list(obj.packed)
    if obj.shape == "plane":
        v[3] += radius - depth
    elif obj.shape == "box":
        v[3], v[4], v[5] = v[3] + radius, v[4] + radius, v[5] + radius - 0.5 * depth
        v[2] -= 0.5 * depth
    elif obj.shape == "cylinder":
        v[2], v[3], v[4] = v[2] + radius, v[3] - radius, v[4] + radius - depth
    else:
        v[3] += radius - depth
    return tuple(v)


def elbow_radius(params: RobotParams) -> float:
    """[m] the largest capsule at the elbow (of the upper arm or the forearm)."""
    links = {link.name for link in params.links[1:3]}
    return max((b.radius for b in params.collision if b.link in links), default=0.0)


def keep_outs(params: RobotParams, world: World | None = None) -> tuple[KeepOut, ...]:
    """The keep-outs of a robot in its world (default: :func:`manip.model.world.load_world`);
    none for a robot without a collision model or one that is not an RRR arm."""
    if not params.collision or not isinstance(params.geometry, ArmGeometry):
        return ()
    world = load_world(params) if world is None else world
    out = []
    radius = (0.0, elbow_radius(params))
    for obj in world.objects:
        for point in (TOOL, ELBOW):
            depth = obj.depth if (point == TOOL and obj.depth is not None) else 0.0
            grown = _grown(obj, radius[point], depth)
            out.append(KeepOut(f"{POINTS[point]} in {obj.name}", point, obj.code, grown, depth))
    return tuple(out)


def arm_points(geometry: ArmGeometry, q) -> np.ndarray:
    """The tool point and the elbow (2, 3) [m] at pose q (3,) (:func:`manip.model.kinematics.arm_points`)."""
    g = geometry
    return np.array(kinematics.arm_points(g.L1, g.L2, g.L3, float(q[0]), float(q[1]), float(q[2]))).reshape(2, 3)


def depth_inside(keep_out: KeepOut, p) -> float:
    """[m] how deep the point p (3,) lies inside the keep-out (<= 0: outside)."""
    v, x, y, z = keep_out.packed, p[0], p[1], p[2]
    if keep_out.code == PLANE:
        return v[3] - (v[0] * x + v[1] * y + v[2] * z)
    if keep_out.code == SPHERE:
        return v[3] - math.sqrt((x - v[0]) ** 2 + (y - v[1]) ** 2 + (z - v[2]) ** 2)
    if keep_out.code == BOX:
        cs, sn = math.cos(v[6]), math.sin(v[6])
        dx, dy = x - v[0], y - v[1]
        e: tuple[float, ...] = (abs(cs * dx + sn * dy) - v[3], abs(-sn * dx + cs * dy) - v[4], abs(z - v[2]) - v[5])
    else:
        assert keep_out.code == CYLINDER, SHAPES
        e = (math.hypot(x - v[0], y - v[1]) - v[2], abs(z - 0.5 * (v[3] + v[4])) - 0.5 * (v[4] - v[3]))
    outside = math.sqrt(sum(max(c, 0.0) ** 2 for c in e))
    return -(outside + min(max(e), 0.0))


def depths(keep_outs_: tuple[KeepOut, ...], geometry: ArmGeometry, q) -> np.ndarray:
    """[m] (K,) how deep each keep-out's point lies inside it at pose q (<= 0: outside)."""
    points = arm_points(geometry, q)
    return np.array([depth_inside(k, points[k.point]) for k in keep_outs_])
