"""Robot parameters: the one validated, immutable source of every number.

A parameter file (``robot_description/<name>.yaml``) is read by :func:`load_params`
into frozen dataclasses. Every quantity in the file is a mapping
``{value: ..., unit: ..., source: ...}``; the loader checks the unit against the one
expected, keeps the provenance, and refuses bad input with a :class:`ParameterError`
that names the file, the key path (and line), and what is allowed.

Refused: missing, unknown and duplicate keys; numbers PyYAML reads as text (``1e3``)
or booleans (``yes``); NaN and infinities; non-positive lengths, masses, inertias and
drive constants; inertia tensors that are not positive definite or violate the
triangle inequality; limits with lower >= upper; a DH table that does not reproduce
the geometry.

>>> p = load_params("manip3")
>>> p.geometry.L1, p.joint_names
(0.485, ('column', 'shoulder', 'elbow'))
>>> p.source_of("geometry.L3")
'decision: Table 12 (Table 16 says 0.185), parameters.md §2'
"""

from __future__ import annotations

import hashlib
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from manip.errors import UnknownName
from manip.folders import DESCRIPTION_DIR as DESCRIPTION_DIR
from manip.model import limits
from manip.model.kinematics import dh_tool_point, tool_point
from manip.model.schema import (  # noqa: F401  (re-exported: the loader's public names)
    NAME_RULE,
    NAME_RULE_TEXT,
    PLAUSIBLE,
    Node,
    ParameterError,
    describe,
    is_name,
    read_yaml,
)
from manip.robots import ArmKind, kind_named, kind_names, robot_path

SCHEMA_VERSION = 1


DRIVE_FRICTION_SET = "drive"
"""Name of the friction set built from each joint's drive (viscous b, Coulomb T)."""

# --------------------------------------------------------------------------- dataclasses


@dataclass(frozen=True)
class DriveParams:
    """A DC gear-motor (eq. 3.18-3.20, 5.1-5.13), its values at its output shaft (the
    gearbox's output, where the thesis measured them):
    ``I ddphi = k_phi (u - c_phi dphi)/R - b dphi - T sign(dphi) + M_load``.

    A further transmission ``gear_ratio`` N between that shaft and the joint (1 for manip3)
    turns the shaft N times per joint turn: at the joint the drive's friction is b N^2 and
    T N, its rotor inertia I N^2, its torque N times the shaft's (docs/parameters.md §6).
    Friction *sets* (:class:`FrictionSet`) are joint-side torques, eq. 3.17.
    """

    name: str
    k_phi: float  #: torque constant [N m/A]
    c_phi: float  #: back-EMF constant [V s/rad]
    resistance: float  #: armature resistance R [ohm]
    viscous: float  #: viscous friction b [N m s/rad]
    coulomb: float  #: Coulomb friction T [N m]
    rotor_inertia: float  #: I [kg m^2], at the joint side
    gear_ratio: float = 1.0  #: joint speed = drive speed / gear_ratio


@dataclass(frozen=True)
class PIDGains:
    """Gains of one joint's PID loop; output in volts (parameters.md §7)."""

    kp: float  #: [V/rad]
    ki: float  #: [V/(rad s)]
    kd: float  #: [V s/rad]


@dataclass(frozen=True)
class JointParams:
    name: str
    lower: float  #: position limit [rad]
    upper: float  #: position limit [rad]
    velocity_limit: float  #: [rad/s]
    acceleration_limit: float  #: [rad/s^2]
    encoder_resolution: int  #: [counts/rev] at the joint
    drive: DriveParams
    pid: PIDGains


@dataclass(frozen=True)
class LinkParams:
    """Inertial parameters of one moving link, in its proximal joint frame."""

    name: str
    mass: float  #: [kg]
    mass_estimated: bool
    com: tuple[float, float, float]  #: centre of gravity [m]
    inertia: tuple[float, float, float, float, float, float]  #: about the COG: Ixx Iyy Izz Ixy Ixz Iyz [kg m^2]

    @property
    def inertia_matrix(self) -> np.ndarray:
        """The (3, 3) inertia tensor about the centre of gravity [kg m^2]."""
        ixx, iyy, izz, ixy, ixz, iyz = self.inertia
        return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


@dataclass(frozen=True)
class FrictionSet:
    """Coulomb + viscous joint friction, eq. 3.17: ``F = B dq + Qc sign(dq)``."""

    name: str
    viscous: tuple[float, ...]  #: B per joint [N m s/rad]
    coulomb: tuple[float, ...]  #: Qc per joint [N m]


@dataclass(frozen=True)
class DHRow:
    """One row of a standard DH table: ``theta = q + theta_offset``."""

    theta_offset: float  #: [rad]
    d: float  #: [m]
    a: float  #: [m]
    alpha: float  #: [rad]


@dataclass(frozen=True)
class ArmGeometry:
    """Lengths of the RRR arm (Table 12) and the IK singular band of eq. 5.18-5.20."""

    L1: float
    L2: float
    L3: float
    ik_singular_band: float


@dataclass(frozen=True)
class SingleLinkGeometry:
    """The single-link rig: drive axis height and holder length [m]."""

    pivot_height: float
    length: float


@dataclass(frozen=True)
class ControlParams:
    rate: float  #: control loop rate [Hz]
    supply_voltage: float  #: drive voltage limit, +- [V]
    derivative_filter_time_constant: float  #: [s]
    #: [rad/s] width w of the feedforward's Coulomb sign, tanh(dq_ref / w); 0 for the exact sign
    feedforward_sign_width: float = 0.0


@dataclass(frozen=True)
class VisualParams:
    """Display-only sizes of the URDF's visual geometry [m]."""

    base_radius: float
    base_height: float
    column_radius: float
    arm_radius: float
    joint_radius: float
    tool_radius: float


@dataclass(frozen=True)
class CollisionBody:
    """A capsule fixed to a link: the segment ``start``-``end`` [m] in the link's frame
    (``tool``: the tool frame at the forearm's end) swept by a sphere of ``radius`` [m];
    ``start == end`` makes a sphere (parameters.md §13)."""

    name: str
    link: str
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    radius: float


@dataclass(frozen=True)
class MovementParams:
    """A reference movement: joint poses visited in turn, rest to rest."""

    name: str
    poses: tuple[tuple[float, ...], ...]  #: (K, n) [rad]
    segment_duration: float  #: [s] of each quintic segment


@dataclass(frozen=True)
class RobotParams:
    """Everything known about one robot, validated and immutable."""

    name: str
    kind: str
    description: str
    gravity: float  #: [m/s^2], along -z
    geometry: ArmGeometry | SingleLinkGeometry
    dh: tuple[DHRow, ...]  #: empty for kinds without a DH table
    joints: tuple[JointParams, ...]
    links: tuple[LinkParams, ...]
    drives: Mapping[str, DriveParams]
    friction_sets: Mapping[str, FrictionSet]
    plant_friction: str  #: name of the friction set the simulated plant uses
    smooth_sign_width: float  #: [rad/s] width of tanh(v / width) in simulation
    control: ControlParams
    visual: VisualParams
    movements: Mapping[str, MovementParams]
    source_file: str
    digest: str  #: SHA-256 of the file's bytes, for caches keyed on the parameters
    provenance: Mapping[str, str] = field(repr=False, compare=False)
    #: the links' collision capsules (empty: a robot without a collision model)
    collision: tuple[CollisionBody, ...] = ()

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def lower_limits(self) -> np.ndarray:
        return np.array([j.lower for j in self.joints])

    @property
    def upper_limits(self) -> np.ndarray:
        return np.array([j.upper for j in self.joints])

    @property
    def velocity_limits(self) -> np.ndarray:
        return np.array([j.velocity_limit for j in self.joints])

    @property
    def acceleration_limits(self) -> np.ndarray:
        return np.array([j.acceleration_limit for j in self.joints])

    def friction(self, name: str | None = None) -> FrictionSet:
        """The friction set called ``name`` (default: the plant's)."""
        name = self.plant_friction if name is None else name
        try:
            return self.friction_sets[name]
        except KeyError:
            raise UnknownName(
                f"unknown friction set {name!r}; known: {', '.join(sorted(self.friction_sets))}"
            ) from None

    def source_of(self, key: str) -> str:
        """The provenance recorded for a key path such as ``'links[1].mass'``."""
        return self.provenance[key]


# --------------------------------------------------------------------------- sections


def _read_drive(node: Node, name: str) -> DriveParams:
    q = node.quantity
    drive = DriveParams(
        name=name,
        k_phi=q("k_phi", "N m/A", positive=True),
        c_phi=q("c_phi", "V s/rad", positive=True),
        resistance=q("resistance", "ohm", positive=True),
        viscous=q("viscous", "N m s/rad", nonnegative=True),
        coulomb=q("coulomb", "N m", nonnegative=True),
        rotor_inertia=q("rotor_inertia", "kg m^2", nonnegative=True),
        gear_ratio=q("gear_ratio", "1", positive=True),
    )
    node.done()
    return drive


def _read_joint(node: Node, drives: Mapping[str, DriveParams]) -> JointParams:
    name = node.name("name")
    lower, upper = node.quantity("position_limits", "rad", length=2)
    if not lower < upper:
        raise node.error("position_limits", f"lower limit {lower} must be below upper limit {upper}")
    drive_name = node.string("drive")
    if drive_name not in drives:
        raise node.error("drive", f"unknown drive {drive_name!r}; defined under drives: {', '.join(drives)}")
    kp, ki, kd = node.quantity("pid", "V/rad, V/(rad s), V s/rad", length=3, nonnegative=True)
    joint = JointParams(
        name=name,
        lower=lower,
        upper=upper,
        velocity_limit=node.quantity("velocity_limit", "rad/s", positive=True),
        acceleration_limit=node.quantity("acceleration_limit", "rad/s^2", positive=True),
        encoder_resolution=node.quantity("encoder_resolution", "counts/rev", integer=True),
        drive=drives[drive_name],
        pid=PIDGains(kp, ki, kd),
    )
    node.done()
    return joint


def _read_link(node: Node) -> LinkParams:
    name = node.name("name")
    mass, estimated = node.quantity("mass", "kg", positive=True, allow_estimated=True)
    com = node.quantity("com", "m", length=3)
    inertia, extras = node.quantity("inertia", "kg m^2", length=6, optional=("printed_precision",))
    _check_inertia(node, inertia, extras.get("printed_precision", 0.0))
    node.done()
    return LinkParams(name, mass, estimated, com, inertia)


def _check_inertia(node: Node, inertia: tuple[float, ...], precision: float) -> None:
    """Positive definite, and the triangle inequality of the principal moments.

    ``precision`` [kg m^2] is the rounding a file declares for published values
    (``printed_precision``): the tensor passes if a physical one lies within it of every
    moment (a + b + 3 precision >= c). It never excuses a non-positive moment.
    """
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    eig = np.linalg.eigvalsh(tensor)
    if eig[0] <= 0:
        raise node.error(
            "inertia",
            f"the inertia tensor must be positive definite; its principal moments are "
            f"{', '.join(f'{e:.6g}' for e in eig)} kg m^2 (a negative moment, as in the thesis's Table 17, "
            "is physically impossible)",
        )
    a, b, c = eig
    if a + b + 3 * precision < c * (1 - 1e-12):
        allowance = f" even within the declared printed_precision {precision:g}" if precision else ""
        raise node.error(
            "inertia",
            f"principal moments {a:.6g}, {b:.6g}, {c:.6g} kg m^2 violate the triangle inequality{allowance} "
            "(each must be at most the sum of the other two; no rigid body has such moments)",
        )


def _read_friction(node: Node, joints: tuple[JointParams, ...]) -> tuple[dict[str, FrictionSet], str, float]:
    n = len(joints)
    sets: dict[str, FrictionSet] = {
        # the drives' own b and T are at their output shafts; at the joint, through a further
        # transmission N, they are b N^2 and T N (docs/parameters.md §6)
        DRIVE_FRICTION_SET: FrictionSet(
            DRIVE_FRICTION_SET,
            tuple(j.drive.viscous * j.drive.gear_ratio**2 for j in joints),
            tuple(j.drive.coulomb * j.drive.gear_ratio for j in joints),
        )
    }
    sets_node = node.child("sets")
    for name in sets_node.keys():
        if name == DRIVE_FRICTION_SET:
            raise sets_node.error(name, f"the set name {DRIVE_FRICTION_SET!r} is reserved for the drives' own friction")
        s = sets_node.child(name)
        sets[name] = FrictionSet(
            name,
            s.quantity("viscous", "N m s/rad", length=n, nonnegative=True),
            s.quantity("coulomb", "N m", length=n, nonnegative=True),
        )
        s.done()
    sets_node.done()
    plant = node.string("plant_set", allowed=tuple(sets))
    width = node.quantity("smooth_sign_width", "rad/s", positive=True)
    node.done()
    return sets, plant, width


def _read_geometry(node: Node, arm_kind: ArmKind) -> ArmGeometry | SingleLinkGeometry:
    q = node.quantity
    if arm_kind.geometry == "three_links":
        geometry: ArmGeometry | SingleLinkGeometry = ArmGeometry(
            L1=q("L1", "m", positive=True),
            L2=q("L2", "m", positive=True),
            L3=q("L3", "m", positive=True),
            ik_singular_band=q("ik_singular_band", "m", positive=True),
        )
    else:
        geometry = SingleLinkGeometry(
            pivot_height=q("pivot_height", "m", positive=True), length=q("length", "m", positive=True)
        )
    node.done()
    return geometry


def _read_dh(top: Node, geometry: ArmGeometry) -> tuple[DHRow, ...]:
    rows = []
    for i, raw in enumerate(top.list("dh", length=3)):
        node = top.item("dh", i, raw)
        rows.append(
            DHRow(
                theta_offset=node.quantity("theta_offset", "rad"),
                d=node.quantity("d", "m"),
                a=node.quantity("a", "m"),
                alpha=node.quantity("alpha", "rad"),
            )
        )
        node.done()
    rows_t = tuple(rows)
    _check_dh_matches_geometry(top, rows_t, geometry)
    return rows_t


def _check_dh_matches_geometry(top: Node, rows: tuple[DHRow, ...], g: ArmGeometry) -> None:
    rng = np.random.default_rng(0)
    for q in [np.zeros(3), *rng.uniform(-math.pi, math.pi, (8, 3))]:
        err = np.linalg.norm(dh_tool_point(rows, q) - tool_point(g.L1, g.L2, g.L3, q))
        if err > 1e-9:
            raise top.error(
                "dh",
                f"the DH table does not reproduce the joint convention of the geometry: at q = "
                f"{np.round(q, 3).tolist()} its tool point is {err:.3g} m away (parameters.md §3 gives a table that does)",
            )


def _read_control(node: Node) -> ControlParams:
    control = ControlParams(
        rate=node.quantity("rate", "Hz", positive=True),
        supply_voltage=node.quantity("supply_voltage", "V", positive=True),
        derivative_filter_time_constant=node.quantity("derivative_filter_time_constant", "s", nonnegative=True),
        feedforward_sign_width=node.quantity("feedforward_sign_width", "rad/s", nonnegative=True),
    )
    node.done()
    return control


def _read_visual(node: Node) -> VisualParams:
    names = VisualParams.__dataclass_fields__
    visual = VisualParams(**{name: node.quantity(name, "m", positive=True) for name in names})
    node.done()
    return visual


def _read_movements(node: Node, joints: tuple[JointParams, ...]) -> dict[str, MovementParams]:
    movements = {}
    for name in node.keys():
        m = node.child(name)
        pose_node = m.child("poses")
        raw = pose_node.raw("value")
        if not isinstance(raw, list) or len(raw) < 2:
            raise pose_node.error("value", f"expected a list of at least 2 poses, got {describe(raw)}")
        poses = []
        for k, pose in enumerate(raw):
            if not isinstance(pose, list) or len(pose) != len(joints):
                raise pose_node.error("value", f"pose {k} must list {len(joints)} joint angles, got {describe(pose)}")
            values = tuple(pose_node.number(v, f"value[{k}][{j}]") for j, v in enumerate(pose))
            bad = limits.first_violation(values, [j.lower for j in joints], [j.upper for j in joints])
            if bad is not None:
                joint = joints[bad.joint]
                raise pose_node.error(
                    "value",
                    f"pose {k}: {joint.name} = {values[bad.joint]} rad is outside its limits [{joint.lower}, {joint.upper}]",
                )
            poses.append(values)
        if pose_node.raw("unit") != "rad":
            raise pose_node.error("unit", f"unit must be 'rad', got {pose_node.raw('unit')!r}")
        pose_node.provenance[pose_node.path] = pose_node.string("source")
        pose_node.done()
        duration = m.quantity("segment_duration", "s", positive=True)
        m.done()
        movements[name] = MovementParams(name, tuple(poses), duration)
    node.done()
    return movements


def _read_collision(top: Node, links: tuple[LinkParams, ...]) -> tuple[CollisionBody, ...]:
    """The optional ``collision`` list: capsules on the links (and ``tool``)."""
    if "collision" not in top.data:
        return ()
    frames = (*(link.name for link in links), "tool")
    bodies = []
    names: set[str] = set()
    for i, raw in enumerate(top.list("collision")):
        node = top.item("collision", i, raw)
        body = CollisionBody(
            name=node.name("name"),
            link=node.string("link", allowed=frames),
            start=node.quantity("from", "m", length=3),
            end=node.quantity("to", "m", length=3),
            radius=node.quantity("radius", "m", positive=True),
        )
        node.done()
        if body.name in names:
            raise node.error("name", f"duplicate collision body {body.name!r}")
        names.add(body.name)
        bodies.append(body)
    return tuple(bodies)


def _named_list(top: Node, key: str, n: int, reader) -> tuple:
    items = []
    names: set[str] = set()
    for i, raw in enumerate(top.list(key, length=n)):
        node = top.item(key, i, raw)
        item = reader(node)
        if item.name in names:
            raise node.error("name", f"duplicate name {item.name!r}")
        names.add(item.name)
        items.append(item)
    return tuple(items)


def _check_field_widths(top: Node, joints: tuple[JointParams, ...], control: ControlParams) -> None:
    """Refuse a robot whose numbers the protocol's fields cannot carry. Positions and speeds
    (int32 counts and counts/s) always fit within :data:`PLAUSIBLE` (a test shows it); the
    rate travels as a uint16 of whole hertz."""
    if control.rate != int(control.rate):
        raise top.error("control.rate", f"the protocol carries the rate in whole hertz, got {control.rate!r}")


# --------------------------------------------------------------------------- entry point


def resolve_path(name_or_path: str | Path) -> Path:
    """A robot name in :data:`DESCRIPTION_DIR` (``"manip3"``) or the path of a file."""
    return robot_path(name_or_path, (DESCRIPTION_DIR,))


def load_params(name_or_path: str | Path = "manip3") -> RobotParams:
    """Load and validate a parameter file; raises :class:`ParameterError` on bad input."""
    path = resolve_path(name_or_path)
    if not os.path.lexists(path):
        known = sorted(p.stem for p in DESCRIPTION_DIR.glob("*.yaml"))
        raise ParameterError(path, "", f"no such parameter file (robots shipped: {', '.join(known)})")
    data, text = read_yaml(path)
    provenance: dict[str, str] = {}
    top = Node(data, "", str(path), provenance)

    version = top.raw("schema_version")
    if version != SCHEMA_VERSION or isinstance(version, bool):
        raise top.error("schema_version", f"this manip reads schema version {SCHEMA_VERSION}, got {version!r}")
    name = top.name("name")
    kind = top.string("kind", allowed=kind_names("arm"))
    arm_kind = kind_named(kind)
    assert isinstance(arm_kind, ArmKind)
    n = arm_kind.joints
    description = top.string("description")
    gravity = top.quantity("gravity", "m/s^2", positive=True)
    geometry = _read_geometry(top.child("geometry"), arm_kind)
    dh = _read_dh(top, geometry) if isinstance(geometry, ArmGeometry) else ()

    drives_node = top.child("drives")
    drives = {dn: _read_drive(drives_node.child(dn), dn) for dn in drives_node.keys()}
    drives_node.done()
    if not drives:
        raise drives_node.error(None, "at least one drive is needed")

    joints = _named_list(top, "joints", n, lambda node: _read_joint(node, drives))
    links = _named_list(top, "links", n, _read_link)
    friction_sets, plant_friction, width = _read_friction(top.child("friction"), joints)
    control = _read_control(top.child("control"))
    visual = _read_visual(top.child("visual"))
    movements = _read_movements(top.child("movements"), joints)
    collision = _read_collision(top, links)
    top.done()
    _check_field_widths(top, joints, control)

    return RobotParams(
        name=name,
        kind=kind,
        description=description,
        gravity=gravity,
        geometry=geometry,
        dh=dh,
        joints=joints,
        links=links,
        drives=drives,
        friction_sets=friction_sets,
        plant_friction=plant_friction,
        smooth_sign_width=width,
        control=control,
        visual=visual,
        movements=movements,
        collision=collision,
        source_file=str(path),
        digest=hashlib.sha256(text.encode()).hexdigest(),
        provenance=provenance,
    )
