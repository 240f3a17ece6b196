"""URDF generated from the parameter file: the kinematic tree, inertias, visuals and the
links' collision capsules (each a cylinder and two spheres: URDF has no capsule).

The URDF is derived, never edited: ``manip urdf`` writes ``robot_description/<name>.urdf``
and ``manip urdf --check`` fails when a committed file differs from what its YAML
generates. Floats are written with ``repr`` so the file round-trips every number exactly.

Frames follow parameters.md §3: every link frame sits at its proximal joint with axes
equal to the base axes at q = 0; the arm hangs along -z.
"""

from __future__ import annotations

import math
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from manip.model.params import ArmGeometry, CollisionBody, JointParams, LinkParams, RobotParams, SingleLinkGeometry

TOOL_FRAME = "tool"
BASE_LINK = "base"

_COLOURS = {  # display only
    "base": "0.25 0.25 0.28 1",
    "column": "0.80 0.45 0.10 0.4",  # translucent: the arms hanging at q = 0 show through
    "arm": "0.15 0.45 0.80 1",
    "joint": "0.10 0.10 0.10 1",
    "tool": "0.85 0.10 0.10 1",
}


def _f(*values: float) -> str:
    return " ".join(repr(float(v)) for v in values)


def _cylinder(
    radius: float, length: float, xyz: tuple[float, float, float], along_y: bool = False, material="arm"
) -> str:
    rpy = _f(math.pi / 2, 0, 0) if along_y else _f(0, 0, 0)
    return (
        f'    <visual>\n      <origin xyz="{_f(*xyz)}" rpy="{rpy}"/>\n'
        f'      <geometry><cylinder radius="{radius!r}" length="{length!r}"/></geometry>\n'
        f'      <material name="{material}"/>\n    </visual>\n'
    )


def _sphere(radius: float, material: str) -> str:
    return (
        f'    <visual>\n      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>\n'
        f'      <geometry><sphere radius="{radius!r}"/></geometry>\n'
        f'      <material name="{material}"/>\n    </visual>\n'
    )


def _collision(body: CollisionBody) -> str:
    """A capsule as URDF can say it (no capsule there): a cylinder along the segment and a
    sphere at each end, whose union is the capsule."""
    a, b = np.array(body.start), np.array(body.end)
    axis = b - a
    length = float(np.linalg.norm(axis))
    parts = []
    if length > 0:
        pitch = math.atan2(math.hypot(axis[0], axis[1]), axis[2])
        yaw = math.atan2(axis[1], axis[0]) if math.hypot(axis[0], axis[1]) > 0 else 0.0
        mid = 0.5 * (a + b)
        parts.append(
            f'    <collision name="{body.name}">\n      <origin xyz="{_f(*mid)}" rpy="{_f(0.0, pitch, yaw)}"/>\n'
            f'      <geometry><cylinder radius="{body.radius!r}" length="{length!r}"/></geometry>\n    </collision>\n'
        )
    for end in (a, b) if length > 0 else (a,):
        parts.append(
            f'    <collision name="{body.name}">\n      <origin xyz="{_f(*end)}" rpy="0.0 0.0 0.0"/>\n'
            f'      <geometry><sphere radius="{body.radius!r}"/></geometry>\n    </collision>\n'
        )
    return "".join(parts)


def _collisions(params: RobotParams, link: str) -> str:
    return "".join(_collision(b) for b in params.collision if b.link == link)


def _inertial(link: LinkParams) -> str:
    ixx, iyy, izz, ixy, ixz, iyz = link.inertia
    return (
        f'    <inertial>\n      <origin xyz="{_f(*link.com)}" rpy="0.0 0.0 0.0"/>\n'
        f'      <mass value="{link.mass!r}"/>\n'
        f'      <inertia ixx="{ixx!r}" ixy="{ixy!r}" ixz="{ixz!r}" iyy="{iyy!r}" iyz="{iyz!r}" izz="{izz!r}"/>\n'
        f"    </inertial>\n"
    )


def _link(name: str, body: str) -> str:
    return f'  <link name="{name}">\n{body}  </link>\n'


def _revolute(joint: JointParams, parent: str, child: str, xyz, axis, supply_voltage: float) -> str:
    drive = joint.drive
    stall_torque = drive.k_phi * supply_voltage / drive.resistance * drive.gear_ratio
    return (
        f'  <joint name="{joint.name}" type="revolute">\n'
        f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
        f'    <origin xyz="{_f(*xyz)}" rpy="0.0 0.0 0.0"/>\n    <axis xyz="{_f(*axis)}"/>\n'
        f'    <limit lower="{joint.lower!r}" upper="{joint.upper!r}" velocity="{joint.velocity_limit!r}" '
        f'effort="{stall_torque!r}"/>\n  </joint>\n'
    )


def _fixed(name: str, parent: str, child: str, xyz) -> str:
    return (
        f'  <joint name="{name}" type="fixed">\n    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
        f'    <origin xyz="{_f(*xyz)}" rpy="0.0 0.0 0.0"/>\n  </joint>\n'
    )


def _arm_body(params: RobotParams, g: ArmGeometry) -> str:
    v, (j1, j2, j3), (l1, l2, l3) = params.visual, params.joints, params.links
    u = params.control.supply_voltage
    base = _cylinder(v.base_radius, v.base_height, (0, 0, v.base_height / 2), material="base")
    column = _inertial(l1) + _cylinder(v.column_radius, g.L1, (0, 0, g.L1 / 2), material="column")
    column += _cylinder(v.joint_radius, 2 * v.joint_radius, (0, 0, g.L1), along_y=True, material="joint")
    upper = _inertial(l2) + _cylinder(v.arm_radius, g.L2, (0, 0, -g.L2 / 2))
    upper += _cylinder(v.joint_radius, 2 * v.joint_radius, (0, 0, -g.L2), along_y=True, material="joint")
    fore = _inertial(l3) + _cylinder(v.arm_radius, g.L3, (0, 0, -g.L3 / 2))
    c = lambda name: _collisions(params, name)  # noqa: E731
    return (
        _link(BASE_LINK, base)
        + _link(l1.name, column + c(l1.name))
        + _link(l2.name, upper + c(l2.name))
        + _link(l3.name, fore + c(l3.name))
        + _link(TOOL_FRAME, _sphere(v.tool_radius, "tool") + c(TOOL_FRAME))
        + _revolute(j1, BASE_LINK, l1.name, (0, 0, 0), (0, 0, 1), u)
        + _revolute(j2, l1.name, l2.name, (0, 0, g.L1), (0, -1, 0), u)
        + _revolute(j3, l2.name, l3.name, (0, 0, -g.L2), (0, -1, 0), u)
        + _fixed("tool_mount", l3.name, TOOL_FRAME, (0, 0, -g.L3))
    )


def _single_link_body(params: RobotParams, g: SingleLinkGeometry) -> str:
    v, (joint,), (link,) = params.visual, params.joints, params.links
    base = _cylinder(v.base_radius, v.base_height, (0, 0, v.base_height / 2), material="base")
    base += _cylinder(v.column_radius, g.pivot_height, (0, 0, g.pivot_height / 2), material="column")
    base += _cylinder(v.joint_radius, 2 * v.joint_radius, (0, 0, g.pivot_height), along_y=True, material="joint")
    holder = _inertial(link) + _cylinder(v.arm_radius, g.length, (0, 0, -g.length / 2))
    return (
        _link(BASE_LINK, base)
        + _link(link.name, holder + _collisions(params, link.name))
        + _link(TOOL_FRAME, _sphere(v.tool_radius, "tool") + _collisions(params, TOOL_FRAME))
        + _revolute(joint, BASE_LINK, link.name, (0, 0, g.pivot_height), (0, -1, 0), params.control.supply_voltage)
        + _fixed("tool_mount", link.name, TOOL_FRAME, (0, 0, -g.length))
    )


def generate_urdf(params: RobotParams) -> str:
    """The URDF text of a robot, deterministic for a given parameter file."""
    if isinstance(params.geometry, ArmGeometry):
        body = _arm_body(params, params.geometry)
    else:
        body = _single_link_body(params, params.geometry)
    materials = "".join(
        f'  <material name="{name}"><color rgba="{rgba}"/></material>\n' for name, rgba in _COLOURS.items()
    )
    source = Path(params.source_file).name
    return (
        '<?xml version="1.0"?>\n'
        f"<!-- Generated by `manip urdf` from {source}; do not edit: change the YAML and regenerate. -->\n"
        f"<robot name={quoteattr(params.name)}>\n{materials}{body}</robot>\n"
    )


def urdf_path(params: RobotParams) -> Path:
    """Where the committed URDF of a parameter file lives: beside it, ``<name>.urdf``."""
    return Path(params.source_file).with_suffix(".urdf")


def write_urdf(params: RobotParams, path: Path | None = None) -> Path:
    """Write the generated URDF atomically (temporary file, then rename)."""
    path = urdf_path(params) if path is None else path
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(generate_urdf(params), encoding="utf-8")
    tmp.replace(path)
    return path


def urdf_in_sync(params: RobotParams, path: Path | None = None) -> bool:
    """True when the file at ``path`` equals what the parameter file generates."""
    path = urdf_path(params) if path is None else path
    return path.is_file() and path.read_text(encoding="utf-8") == generate_urdf(params)
