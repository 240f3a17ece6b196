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
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .errors import InputError, UnknownName

SCHEMA_VERSION = 1

DESCRIPTION_DIR = Path(
    os.environ.get("MANIP_DESCRIPTION_DIR") or Path(__file__).resolve().parent / "robot_description"
).resolve()
"""Folder of the shipped parameter files and URDFs (``$MANIP_DESCRIPTION_DIR`` overrides):
the repository's top-level ``robot_description/``, which the package links to and a wheel
carries as package data."""

KINDS = {"rrr_arm": 3, "single_link": 1}
"""Supported kinematic structures and their number of joints."""

DRIVE_FRICTION_SET = "drive"

#: The plausible range of each quantity, by unit: (smallest positive value, largest
#: magnitude). Wider than any small arm needs and narrower than any typo: 1e300 V, a mass
#: of 1e-300 kg or 1 count per revolution are refused. Listed in the parameter files' header.
PLAUSIBLE: dict[str, tuple[float, float]] = {
    "m": (1e-9, 10.0),
    "kg": (1e-4, 1e3),
    "kg m^2": (1e-9, 1e2),
    "rad": (1e-6, 100.0),
    "rad/s": (1e-6, 100.0),
    "rad/s^2": (1e-3, 1e4),
    "counts/rev": (4, 1 << 24),
    "m/s^2": (0.1, 100.0),
    "N m/A": (1e-4, 100.0),
    "V s/rad": (1e-4, 100.0),
    "ohm": (1e-3, 1e4),
    "N m s/rad": (1e-6, 1e3),
    "N m": (1e-6, 1e3),
    "1": (1e-3, 1e4),
    "Hz": (10.0, 10_000.0),
    "V": (0.1, 32.767),  # the protocol carries volts as int16 millivolts
    "s": (1e-6, 3600.0),
    "V/rad, V/(rad s), V s/rad": (1e-9, 1e6),
}

#: What a name may be (robot, joint, link, drive, friction set, movement): it becomes part
#: of file names, CSV columns and URDF, so never a path, a newline or a quote.
NAME_RULE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
NAME_RULE_TEXT = "1-64 letters, digits, '_', '-' or '.', starting with a letter or digit"


def is_name(value: object) -> bool:
    """Whether ``value`` is a string that follows :data:`NAME_RULE` (the whole string)."""
    return isinstance(value, str) and NAME_RULE.fullmatch(value) is not None


"""Name of the friction set built from each joint's drive (viscous b, Coulomb T)."""


class ParameterError(InputError):
    """A parameter file is malformed: says which file, which key, and what is allowed."""

    def __init__(self, file: str | Path, key: str, message: str, line: int | None = None):
        self.file, self.key, self.line = str(file), key, line
        where = f"{self.file}:{line}" if line is not None else self.file
        super().__init__(f"{where}: {key or '<top>'}: {message}")


# --------------------------------------------------------------------------- dataclasses


@dataclass(frozen=True)
class DriveParams:
    """A DC gear-motor, joint-side values (eq. 3.18-3.20, 5.1-5.13).

    ``I ddphi = k_phi (u - c_phi dphi)/R - b dphi - T sign(dphi) + M_load``.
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


@dataclass(frozen=True)
class VisualParams:
    """Display-only sizes of the URDF's visual geometry [m]."""

    base_radius: float
    base_height: float
    column_radius: float
    arm_radius: float
    joint_radius: float
    tool_radius: float
    tablet_x: float = 0.0  #: centre of the drawing tablet along x [m] (0 size: no tablet)
    tablet_height: float = 0.0  #: its top surface z [m]
    tablet_size: float = 0.0  #: its edge [m]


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


# --------------------------------------------------------------------------- YAML reading


class _StrictLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):  # type: ignore[misc]
    """SafeLoader (libyaml's when PyYAML has it: ~10x faster) that refuses duplicate keys
    and remembers each mapping's line."""


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        if key in seen:
            raise ParameterError(
                loader.name,
                str(key),
                f"duplicate key (first at line {seen[key] + 1}); each key may appear once",
                key_node.start_mark.line + 1,
            )
        seen[key] = key_node.start_mark.line
    mapping = _LineDict(loader.construct_pairs(node, deep=True))
    mapping.line = node.start_mark.line + 1
    mapping.key_lines = {k: seen[k] + 1 for k in seen}
    return mapping


class _LineDict(dict):
    line: int | None = None
    key_lines: dict = {}


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
# YAML 1.1 (PyYAML) reads 1e3, 1.0e3 and 485e-3 as text: a number needs a dot and a signed
# exponent there. Read them as YAML 1.2 and every reader of numbers does.
_StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def _read_yaml(path: Path, kind: str = "parameter file") -> Any:
    """The YAML document of a ``kind`` of file (see :mod:`manip.files`), and its text."""
    from .files import UnreadableFile, read_text

    try:
        text = read_text(path, kind)
    except UnreadableFile as exc:
        raise ParameterError(path, "", exc.reason) from None
    loader = _StrictLoader(text)
    loader.name = str(path)
    try:
        return loader.get_single_data(), text
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise ParameterError(
            path, "", f"not valid YAML: {getattr(exc, 'problem', exc)}", mark.line + 1 if mark else None
        ) from None
    except RecursionError:
        raise ParameterError(path, "", "not a usable YAML document: nested too deeply") from None
    finally:
        loader.dispose()


class _Node:
    """A mapping being read: tracks its key path, and which keys were consumed."""

    def __init__(self, data: Any, path: str, file: str, provenance: dict[str, str]):
        self.file, self.path, self.provenance = file, path, provenance
        if not isinstance(data, dict):
            raise ParameterError(file, path, f"expected a mapping, got {_describe(data)}", self._line(data))
        self.data = data
        self._used: set[str] = set()

    def _line(self, data: Any = None, key: str | None = None) -> int | None:
        if data is None:
            data = getattr(self, "data", None)
        if key is not None and isinstance(data, _LineDict):
            return data.key_lines.get(key, data.line)
        return getattr(data, "line", None)

    def error(self, key: str | None, message: str) -> ParameterError:
        return ParameterError(self.file, self._join(key), message, self._line(key=key))

    def _join(self, key: str | None) -> str:
        if key is None:
            return self.path
        return f"{self.path}.{key}" if self.path else key

    def raw(self, key: str) -> Any:
        if key not in self.data:
            raise self.error(key, "missing key")
        self._used.add(key)
        return self.data[key]

    def child(self, key: str) -> _Node:
        return _Node(self.raw(key), self._join(key), self.file, self.provenance)

    def string(self, key: str, allowed: tuple[str, ...] | None = None) -> str:
        value = self.raw(key)
        if not isinstance(value, str) or not value:
            raise self.error(key, f"expected a non-empty string, got {_describe(value)}")
        if allowed is not None and value not in allowed:
            raise self.error(key, f"{value!r} is not allowed; allowed: {', '.join(allowed)}")
        return value

    def keys(self) -> list[str]:
        """The keys of a mapping whose keys are names (drives, friction sets, movements)."""
        for key in self.data:
            if not is_name(key):
                raise self.error(str(key), f"{key!r} is not a usable name: {NAME_RULE_TEXT}")
        return list(self.data)

    def name(self, key: str) -> str:
        """A string that is a usable name (:data:`NAME_RULE`)."""
        value = self.string(key)
        if not is_name(value):
            raise self.error(key, f"{value!r} is not a usable name: {NAME_RULE_TEXT}")
        return value

    def quantity(
        self,
        key: str,
        unit: str,
        *,
        length: int | None = None,
        positive: bool = False,
        nonnegative: bool = False,
        integer: bool = False,
        allow_estimated: bool = False,
        optional: tuple[str, ...] = (),
    ) -> Any:
        """Read ``{value, unit, source[, estimated]}``; a scalar, or a list of ``length``.

        ``optional`` names extra numeric keys the mapping may carry (>= 0); with them the
        result is ``(value, {key: number})``.
        """
        node = self.child(key)
        extras = {name: node.number(node.raw(name), name, nonnegative=True) for name in optional if name in node.data}
        source = node.string("source")
        got_unit = node.raw("unit")
        if str(got_unit) != unit:
            raise node.error("unit", f"unit must be {unit!r}, got {got_unit!r}")
        estimated = False
        if allow_estimated:
            est = node.raw("estimated")
            if not isinstance(est, bool):
                raise node.error("estimated", f"expected true or false, got {_describe(est)}")
            estimated = est
        raw = node.raw("value")
        plausible = PLAUSIBLE[unit]
        if length is None:
            value: Any = node.number(
                raw, "value", positive=positive, nonnegative=nonnegative, integer=integer, plausible=plausible
            )
        else:
            if not isinstance(raw, list) or len(raw) != length:
                raise node.error("value", f"expected a list of {length} numbers, got {_describe(raw)}")
            value = tuple(
                node.number(
                    v, f"value[{i}]", positive=positive, nonnegative=nonnegative, integer=integer, plausible=plausible
                )
                for i, v in enumerate(raw)
            )
        node.done()
        self.provenance[node.path] = source
        if optional:
            return value, extras
        return (value, estimated) if allow_estimated else value

    def number(
        self,
        value: Any,
        key: str,
        *,
        positive: bool = False,
        nonnegative: bool = False,
        integer: bool = False,
        plausible: tuple[float, float] | None = None,
    ) -> float | int:
        """A finite number; ``plausible`` = (smallest positive, largest magnitude) bounds it."""
        if isinstance(value, bool):
            raise self.error(
                key, f"expected a number, got the boolean {value!r} (YAML reads yes/no/on/off as booleans)"
            )
        if isinstance(value, str):
            hint = " (a number in quotes is text: write it without them)" if _looks_numeric(value) else ""
            raise self.error(key, f"expected a number, got the string {value!r}{hint}")
        if not isinstance(value, (int, float)):
            raise self.error(key, f"expected a number, got {_describe(value)}")
        if not math.isfinite(value):
            raise self.error(key, f"expected a finite number, got {value!r}")
        if integer and (not isinstance(value, int) or value <= 0):
            raise self.error(key, f"expected a positive whole number, got {value!r}")
        if positive and value <= 0:
            raise self.error(key, f"must be > 0, got {value!r}")
        if nonnegative and value < 0:
            raise self.error(key, f"must be >= 0, got {value!r}")
        if plausible is not None:
            smallest, largest = plausible
            if abs(value) > largest:
                raise self.error(key, f"{value!r} is implausible: at most {largest:g} in magnitude")
            if (positive or integer) and value < smallest:
                raise self.error(key, f"{value!r} is implausibly small: at least {smallest:g}")
        return value if integer else float(value)

    def list(self, key: str, length: int | None = None) -> list:
        value = self.raw(key)
        if not isinstance(value, list):
            raise self.error(key, f"expected a list, got {_describe(value)}")
        if length is not None and len(value) != length:
            raise self.error(key, f"expected {length} entries, got {len(value)}")
        return value

    def item(self, key: str, index: int, data: Any) -> _Node:
        return _Node(data, f"{self._join(key)}[{index}]", self.file, self.provenance)

    def done(self) -> None:
        unknown = [k for k in self.data if k not in self._used]
        if unknown:
            known = ", ".join(sorted(self._used))
            raise self.error(str(unknown[0]), f"unknown key; allowed here: {known}")


def _looks_numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _describe(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    text = repr(value)
    return f"{type(value).__name__} {text if len(text) <= 60 else text[:50] + '...'}"  # never a whole foreign file


# --------------------------------------------------------------------------- sections


def _read_drive(node: _Node, name: str) -> DriveParams:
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


def _read_joint(node: _Node, drives: Mapping[str, DriveParams]) -> JointParams:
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


def _read_link(node: _Node) -> LinkParams:
    name = node.name("name")
    mass, estimated = node.quantity("mass", "kg", positive=True, allow_estimated=True)
    com = node.quantity("com", "m", length=3)
    inertia, extras = node.quantity("inertia", "kg m^2", length=6, optional=("printed_precision",))
    _check_inertia(node, inertia, extras.get("printed_precision", 0.0))
    node.done()
    return LinkParams(name, mass, estimated, com, inertia)


def _check_inertia(node: _Node, inertia: tuple[float, ...], precision: float) -> None:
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


def _read_friction(node: _Node, joints: tuple[JointParams, ...]) -> tuple[dict[str, FrictionSet], str, float]:
    n = len(joints)
    sets: dict[str, FrictionSet] = {
        DRIVE_FRICTION_SET: FrictionSet(
            DRIVE_FRICTION_SET,
            tuple(j.drive.viscous for j in joints),
            tuple(j.drive.coulomb for j in joints),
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


def _read_geometry(node: _Node, kind: str) -> ArmGeometry | SingleLinkGeometry:
    q = node.quantity
    if kind == "rrr_arm":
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


def _read_dh(top: _Node, geometry: ArmGeometry) -> tuple[DHRow, ...]:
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


def _check_dh_matches_geometry(top: _Node, rows: tuple[DHRow, ...], g: ArmGeometry) -> None:
    from .kinematics import dh_tool_point, tool_point

    rng = np.random.default_rng(0)
    for q in [np.zeros(3), *rng.uniform(-math.pi, math.pi, (8, 3))]:
        err = np.linalg.norm(dh_tool_point(rows, q) - tool_point(g.L1, g.L2, g.L3, q))
        if err > 1e-9:
            raise top.error(
                "dh",
                f"the DH table does not reproduce the joint convention of the geometry: at q = "
                f"{np.round(q, 3).tolist()} its tool point is {err:.3g} m away (parameters.md §3 gives a table that does)",
            )


def _read_control(node: _Node) -> ControlParams:
    control = ControlParams(
        rate=node.quantity("rate", "Hz", positive=True),
        supply_voltage=node.quantity("supply_voltage", "V", positive=True),
        derivative_filter_time_constant=node.quantity("derivative_filter_time_constant", "s", nonnegative=True),
    )
    node.done()
    return control


def _read_visual(node: _Node) -> VisualParams:
    names = VisualParams.__dataclass_fields__
    visual = VisualParams(
        **{
            name: node.quantity(
                name, "m", positive=not name.startswith("tablet"), nonnegative=name.startswith("tablet")
            )
            for name in names
        }
    )
    node.done()
    return visual


def _read_movements(node: _Node, joints: tuple[JointParams, ...]) -> dict[str, MovementParams]:
    movements = {}
    for name in node.keys():
        m = node.child(name)
        pose_node = m.child("poses")
        raw = pose_node.raw("value")
        if not isinstance(raw, list) or len(raw) < 2:
            raise pose_node.error("value", f"expected a list of at least 2 poses, got {_describe(raw)}")
        poses = []
        for k, pose in enumerate(raw):
            if not isinstance(pose, list) or len(pose) != len(joints):
                raise pose_node.error("value", f"pose {k} must list {len(joints)} joint angles, got {_describe(pose)}")
            values = tuple(pose_node.number(v, f"value[{k}][{j}]") for j, v in enumerate(pose))
            for joint, v in zip(joints, values):
                if not joint.lower <= v <= joint.upper:
                    raise pose_node.error(
                        "value",
                        f"pose {k}: {joint.name} = {v} rad is outside its limits [{joint.lower}, {joint.upper}]",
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


def _named_list(top: _Node, key: str, n: int, reader) -> tuple:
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


def _check_field_widths(top: _Node, joints: tuple[JointParams, ...], control: ControlParams) -> None:
    """Refuse a robot whose numbers the protocol's fields cannot carry. Positions and speeds
    (int32 counts and counts/s) always fit within :data:`PLAUSIBLE` (a test shows it); the
    rate travels as a uint16 of whole hertz."""
    if control.rate != int(control.rate):
        raise top.error("control.rate", f"the protocol carries the rate in whole hertz, got {control.rate!r}")


# --------------------------------------------------------------------------- entry point


def resolve_path(name_or_path: str | Path) -> Path:
    """A robot name in :data:`DESCRIPTION_DIR` (``"manip3"``) or the path of a file."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml") or candidate.parent != Path("."):
        return candidate
    return DESCRIPTION_DIR / f"{name_or_path}.yaml"


def load_params(name_or_path: str | Path = "manip3") -> RobotParams:
    """Load and validate a parameter file; raises :class:`ParameterError` on bad input."""
    path = resolve_path(name_or_path)
    if not os.path.lexists(path):
        known = sorted(p.stem for p in DESCRIPTION_DIR.glob("*.yaml"))
        raise ParameterError(path, "", f"no such parameter file (robots shipped: {', '.join(known)})")
    data, text = _read_yaml(path)
    provenance: dict[str, str] = {}
    top = _Node(data, "", str(path), provenance)

    version = top.raw("schema_version")
    if version != SCHEMA_VERSION or isinstance(version, bool):
        raise top.error("schema_version", f"this manip reads schema version {SCHEMA_VERSION}, got {version!r}")
    name = top.name("name")
    kind = top.string("kind", allowed=tuple(KINDS))
    n = KINDS[kind]
    description = top.string("description")
    gravity = top.quantity("gravity", "m/s^2", positive=True)
    geometry = _read_geometry(top.child("geometry"), kind)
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
        source_file=str(path),
        digest=hashlib.sha256(text.encode()).hexdigest(),
        provenance=provenance,
    )
