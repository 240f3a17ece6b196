"""The arm profile: what was measured on one arm, which every command then uses.

No arm matches its parameter file. A profile holds what was found on the arm itself — its
identified dynamics, friction and springs (:class:`~manip.model.dynamics.identified.IdentifiedModel`),
PID gains tuned on that model, and the device it was measured on (the HELLO fields) —
with the date and what wrote it. It lives in the user's configuration folder, one per
robot (``<config>/profiles/<robot>.yaml``, :func:`default_path`); ``play``, ``goto``,
``app``, ``identify --excite`` and ``tune`` take it by default and name it in their first
line, and ``--profile PATH|none`` chooses another or none (:func:`choose`).

What it changes: the runs' feedforward is built on the identified model instead of the
parameter file's; the host's PID (direct mode) and every device's loops run on the
profile's gains (:func:`arm_settings`, sent at connect as GAINS, protocol 5); the device holds
and stops with the identified gravity (:meth:`ArmProfile.hold_model`, sent at connect as
HOLD_MODEL).
"""

from __future__ import annotations

import datetime as _dt
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import yaml

from manip.constants import (
    GAINS_COUNT_V,
    GAINS_KP_MAX,
    GAINS_KP_MIN,
    GAINS_MARGIN,
    GAINS_TD_MAX_S,
    GAINS_TI_MIN_S,
    HOLD_MODEL_CHANGE,
    HOLD_MODEL_FLOOR,
)
from manip.control.stability import JointLoop, stiffening_taken
from manip.errors import InputError
from manip.files import write_atomically
from manip.folders import config_folder
from manip.model.dynamics.gravity import GravityModel
from manip.model.dynamics.identified import IdentifiedModel
from manip.model.params import PIDGains
from manip.model.schema import Node, read_yaml

if TYPE_CHECKING:
    from manip.arm.protocol import Hello
    from manip.model.dynamics.gravity import GravityModel
    from manip.model.dynamics.identified import IdentifiedModel
    from manip.model.params import RobotParams
    from manip.model.robot import Robot

SCHEMA_VERSION = 1
GAIN_UNITS = ("V/rad", "V/(rad s)", "V s/rad")
#: [N m] the worst residual of an identified G(q) as the device's chain form: an identified
#: model of the same arm fits it to rounding (1e-12); anything near this is another structure
HOLD_MODEL_FIT_NM = 1e-6


def default_path(robot_name: str) -> Path:
    """Where the profile of a robot's arm lives: ``<config>/profiles/<robot>.yaml``."""
    return config_folder() / "profiles" / f"{robot_name}.yaml"


@dataclass(frozen=True)
class ArmProfile:
    """One arm's measured model. ``gains`` (n, 3): Kp [V/rad], Ki [V/(rad s)], Kd [V s/rad]
    per joint, or None (the parameter file's); ``device``: the HELLO fields of the device it
    was measured on, or None; ``created``: ISO date and time; ``path``: the file it was
    read from or written to."""

    robot: str
    created: str
    source: str
    identified: IdentifiedModel | None = None
    gains: np.ndarray | None = None
    device: dict | None = None
    path: Path | None = None

    def __post_init__(self):
        if self.gains is not None:
            gains = np.asarray(self.gains, dtype=float)
            if gains.ndim != 2 or gains.shape[1] != 3:
                raise InputError(f"a profile's gains are (joints, 3): Kp, Ki, Kd per joint; got shape {gains.shape}")
            for k, unit in enumerate(GAIN_UNITS):
                column = gains[:, k]
                if not (np.isfinite(column).all() and (column >= 0).all()):
                    raise InputError(
                        f"a profile's {('Kp', 'Ki', 'Kd')[k]} must be finite and >= 0 {unit}, got {column.tolist()}"
                    )
            object.__setattr__(self, "gains", gains)

    def _check_gains(self, robot: Robot) -> ArmProfile:
        """This profile, if a device of ``robot`` takes its gains (:func:`gains_problem`)."""
        if self.gains is not None:
            if len(self.gains) != robot.nq:
                raise InputError(f"gains for {len(self.gains)} joints; {robot.name} has {robot.nq}")
            problem = gains_problem(self.gains, robot.params)
            if problem is not None:
                raise InputError(f"a profile's gains must be what a device takes: {problem}")
        return self

    # ------------------------------------------------------------------ making one

    @classmethod
    def new(
        cls,
        robot: Robot,
        source: str,
        identified: IdentifiedModel | None = None,
        gains=None,
        hello: Hello | None = None,
    ) -> ArmProfile:
        """A profile made now, of the device that answered ``hello`` (None: not known)."""
        device = None if hello is None else device_fields(hello)
        created = _dt.datetime.now().astimezone().isoformat(timespec="seconds")
        return cls(robot.name, created, source, identified, gains, device)._check_gains(robot)

    # ------------------------------------------------------------------ using it

    def params(self, params: RobotParams) -> RobotParams:
        """The parameter file's parameters with this profile's gains (for a PID the host or a
        simulated device runs)."""
        if self.gains is None:
            return params

        joints = tuple(replace(j, pid=PIDGains(*map(float, g))) for j, g in zip(params.joints, self.gains))
        return replace(params, joints=joints)

    def hold_model(self, params: RobotParams) -> GravityModel | None:
        """The gravity model a device is to hold with: the identified dynamics' G(q) in the
        device's form (:meth:`GravityModel.fitted`); None without identified dynamics. A fit
        whose residual passes HOLD_MODEL_FIT_NM is not the chain's and is refused."""
        if self.identified is None:
            return None

        built_in = GravityModel.from_params(params)
        fit, residual = built_in.fitted(self.identified.gravity)
        if residual > HOLD_MODEL_FIT_NM:
            raise InputError(
                f"the profile's identified gravity is no planar chain of {params.name}'s loaded joints "
                f"(worst residual {residual:.3g} N m): it cannot be the device's hold model"
            )
        problem = hold_model_problem(fit, built_in)
        if problem is not None:
            raise InputError(f"the profile's identified gravity is not what a device holds with: {problem}")
        return fit

    def describe(self) -> str:
        """One line: the file, when it was made, what it holds."""
        held = [
            part
            for part, present in (("identified dynamics", self.identified), ("gains", self.gains is not None))
            if present is not None and present is not False
        ]
        where = str(self.path) if self.path else "(not saved)"
        return f"arm profile {where} ({self.created[:10]}, {self.source}): {', '.join(held) or 'nothing measured'}"

    def diff(self, params: RobotParams) -> list[str]:
        """What it changes against the parameter file, one line per quantity and joint."""
        lines = []
        names = params.joint_names
        if self.identified is not None:
            model = self.identified
            file_friction = params.friction(None)
            for j, name in enumerate(names):
                lines.append(
                    f"  {name}: viscous {file_friction.viscous[j]:.4g} -> {model.viscous[j]:.4g} N m s/rad, "
                    f"Coulomb {file_friction.coulomb[j]:.4g} -> {model.coulomb[j]:.4g} N m"
                )
                if model.stiffness[j] != 0.0:
                    lines.append(
                        f"  {name}: spring {model.stiffness[j]:+.4g} N m/rad, offset {model.spring_offset[j]:+.4g} N m (none in the file)"
                    )

            built_in, held = GravityModel.from_params(params), self.hold_model(params)
            assert held is not None  # identified dynamics give one
            lines.append(
                "  the device's hold model (gravity, HOLD_MODEL): "
                + ", ".join(
                    f"{names[j]} a {a0:.4g} -> {a1:.4g}, b {b0:.4g} -> {b1:.4g} N m"
                    for j, a0, a1, b0, b1 in zip(built_in.joints, built_in.sin, held.sin, built_in.cos, held.cos)
                )
            )
        if self.gains is not None:
            for name, joint, gains in zip(names, params.joints, self.gains):
                old = (joint.pid.kp, joint.pid.ki, joint.pid.kd)
                if tuple(gains) != old:
                    lines.append(
                        f"  {name}: PID "
                        + ", ".join(f"{a:.4g} -> {b:.4g} {u}" for a, b, u in zip(old, gains, GAIN_UNITS))
                    )
        return lines or ["  nothing differs from the parameter file"]

    # ------------------------------------------------------------------ the file

    def as_dict(self) -> dict:
        data: dict = {
            "schema_version": SCHEMA_VERSION,
            "kind": "arm_profile",
            "robot": self.robot,
            "created": self.created,
            "source": self.source,
        }
        if self.device is not None:
            data["device"] = dict(self.device)
        if self.identified is not None:
            data["identified"] = self.identified.as_dict()
        if self.gains is not None:
            data["gains"] = {"value": self.gains.tolist(), "unit": list(GAIN_UNITS)}
        return data

    def save(self, path: Path | None = None) -> ArmProfile:
        """Write it atomically (default: :func:`default_path`); the profile as saved."""
        target = Path(path) if path is not None else default_path(self.robot)
        write_atomically(target, yaml.safe_dump(self.as_dict(), sort_keys=False))
        return replace(self, path=target)

    @classmethod
    def load(cls, robot: Robot, path: Path) -> ArmProfile:
        """Read a profile, checked key by key; a clear error (file, key, line) otherwise."""
        path = Path(path).expanduser()
        problem = _not_a_file(path)
        if problem:
            raise InputError(f"no arm profile at {path}: {problem}")
        data, _ = read_yaml(path, "arm profile")
        top = Node(data, "", str(path), {})
        if top.data.get("kind") != "arm_profile":
            raise top.error("kind", "not an arm profile (manip profile and manip bringup write them)")
        version = top.raw("schema_version")
        if version != SCHEMA_VERSION:
            raise top.error("schema_version", f"this manip reads version {SCHEMA_VERSION}, the file is {version!r}")
        if top.string("robot") != robot.name:
            raise top.error("robot", f"the profile is of {top.string('robot')!r}, this robot is {robot.name!r}")
        identified = IdentifiedModel.from_node(robot, top.child("identified")) if "identified" in top.data else None
        if identified is not None:
            wrong = identified.physical_problems()
            if wrong:
                raise top.error("identified", f"no arm is like this: {'; '.join(wrong)}")
        gains = None
        if "gains" in top.data:
            node = top.child("gains")
            node.unit(list(GAIN_UNITS))
            rows = node.list("value", length=robot.nq)
            for i, row in enumerate(rows):
                if not isinstance(row, list) or len(row) != 3:
                    raise node.error(f"value[{i}]", "expected [Kp, Ki, Kd]")
            gains = np.array(
                [[node.number(v, f"value[{i}][{k}]") for k, v in enumerate(row)] for i, row in enumerate(rows)]
            )
        device = _device_of(top, robot.params) if "device" in top.data else None
        try:
            profile = cls(robot.name, top.string("created"), top.string("source"), identified, gains, device, path)
            return profile._check_gains(robot)
        except InputError as exc:
            raise top.error("gains", str(exc)) from None


def _device_of(top, params: RobotParams) -> dict:
    """A profile's ``device`` entry: the HELLO fields :func:`device_fields` writes, of a
    device of the parameter file's arm (its joints, rate and encoders)."""
    node = top.child("device")
    device = dict(node.data)
    if set(device) != set(DEVICE_FIELDS):
        raise top.error(
            "device", f"expected the HELLO fields {', '.join(DEVICE_FIELDS)}, got {', '.join(map(str, device))}"
        )
    file_device = {
        "joints": params.n_joints,
        "rate_hz": int(params.control.rate),
        "counts_per_rev": [j.encoder_resolution for j in params.joints],
    }
    for key, expected in file_device.items():
        if device[key] != expected:
            raise node.error(
                key,
                f"measured on a device with {key} {device[key]!r}; {params.name}'s parameter file gives {expected!r}: "
                "the profile is of another arm",
            )
    return device


#: the HELLO fields a profile records of the device it was measured on (:func:`device_fields`)
DEVICE_FIELDS = ("protocol_version", "joints", "rate_hz", "counts_per_rev", "supply_mv")


def device_fields(hello: Hello) -> dict:
    """The HELLO fields that identify a device, as a profile records them."""
    values = (hello.version, hello.n_joints, hello.rate_hz, list(hello.counts_per_rev), hello.supply_mv)
    return dict(zip(DEVICE_FIELDS, values, strict=True))


def device_changes(measured_on: dict, hello: Hello) -> list[str]:
    """How the device that answered ``hello`` differs from the one a profile was measured on
    (``measured_on``, its :func:`device_fields`): one "field old -> new" each (empty: the same)."""
    return [f"{k} {measured_on.get(k)} -> {v}" for k, v in device_fields(hello).items() if measured_on.get(k) != v]


def choose(robot: Robot, option: str | None) -> ArmProfile | None:
    """The profile a command uses: ``option`` None takes the robot's default one if there is
    one, ``"none"`` takes none, anything else is the path of one."""
    if option is not None and option.strip().lower() == "none":
        return None
    if option is None:
        path = default_path(robot.name)
        # absent: no profile; anything there that is not a readable file is an error, never a
        # silent fall-back to the parameter file's model
        return ArmProfile.load(robot, path) if os.path.lexists(path) else None
    return ArmProfile.load(robot, Path(option))


def _not_a_file(path: Path) -> str:
    """Why ``path`` is no readable profile file ('' when it is one)."""
    if not os.path.lexists(path):
        return "it does not exist"
    if path.is_symlink() and not path.exists():
        return f"a link to {os.readlink(path)}, which does not exist"
    if path.is_dir():
        return "a directory, not a file"
    if not path.is_file():
        return "not a regular file (a FIFO, a device or a socket)"
    if not os.access(path, os.R_OK):
        return "not readable by this user"
    return ""


def arm_settings(profile: ArmProfile | None, params: RobotParams) -> tuple[RobotParams, dict]:
    """What a command that uses ``profile`` opens its arm with (:func:`manip.arm.open_arm`):
    the parameters with the profile's gains (for a PID the host runs), and the keywords —
    ``hold_model``, the gravity the device is to hold with (the profile's identified one, or
    None: the device's built-in one), ``gains`` (n, 3) its loops run with (the profile's, or
    None: the built-in ones) and ``measured_on``, the device the profile was measured on (the
    arm refuses to connect to another)."""
    if profile is None:
        return params, {"hold_model": None, "gains": None, "measured_on": None}
    return profile.params(params), {
        "hold_model": profile.hold_model(params),
        "gains": profile.gains,
        "measured_on": profile.device,
    }


def describe_choice(profile: ArmProfile | None, robot: Robot, option: str | None = None) -> str:
    """The first line of a command: the profile it uses, or that it uses none and why."""
    if profile is not None:
        return profile.describe()
    why = (
        "--profile none"
        if option is not None
        else f"{default_path(robot.name)} does not exist: `manip identify --write-profile` and `manip tune --write-profile` write one"
    )
    return f"no arm profile: the parameter file's model and gains ({why})"


def updated(
    robot: Robot, path: Path | None, source: str, identified=None, gains=None, hello=None
) -> tuple[ArmProfile, ArmProfile | None]:
    """The profile at ``path`` (default :func:`default_path`) with ``identified`` and/or
    ``gains`` replaced (a new one if there is none), and the one it replaces (None)."""
    target = Path(path) if path is not None else default_path(robot.name)
    old = ArmProfile.load(robot, target) if target.is_file() else None
    fresh = ArmProfile.new(
        robot,
        source if old is None else f"{old.source}; {source}",
        identified if identified is not None else (old.identified if old else None),
        gains if gains is not None else (old.gains if old else None),
        hello,
    )
    if hello is None and old is not None:
        fresh = replace(fresh, device=old.device)
    return replace(fresh, path=target), old


def gains_problem(gains: np.ndarray, params: RobotParams) -> str | None:
    """What is wrong with PID gains (n, 3) [Kp V/rad, Ki V/(rad s), Kd V s/rad] for a device
    of ``params``, or None: the device's own rule for GAINS (``take_gains`` in
    firmware/core/device.c), so that what ``manip tune`` finds a device takes — each finite,
    GAINS_KP_MIN <= Kp / the built-in <= GAINS_KP_MAX, 0 <= Ki <= Kp / GAINS_TI_MIN_S, 0 <= Kd
    <= Kp x GAINS_TD_MAX_S, judged as the device judges, in single precision: the values as the
    wire carries them (float32), the bounds computed in float32 (docs/protocol.md, GAINS); and
    each joint's loop stable at the device's rate with a margin, and quiet, with some
    stiffening of its hold (:func:`manip.control.stability.stiffening_taken`)."""
    built_in_kp = np.array([j.pid.kp for j in params.joints])
    f = np.float32
    g = np.asarray(gains, dtype=np.float64).astype(f)
    built = built_in_kp.astype(f)
    kp, ki, kd = g[:, 0], g[:, 1], g[:, 2]
    with np.errstate(invalid="ignore", over="ignore"):
        within = (
            (kp >= f(GAINS_KP_MIN) * built)
            & (kp <= f(GAINS_KP_MAX) * built)
            & (ki >= f(0.0))
            & (ki <= kp / f(GAINS_TI_MIN_S))
            & (kd >= f(0.0))
            & (kd <= kp * f(GAINS_TD_MAX_S))
        )  # NaN fails too
    if not within.all():
        j = int(np.flatnonzero(~within)[0])
        return (
            f"of joint {j + 1} {np.round(np.asarray(gains, dtype=float)[j], 4).tolist()}: each finite, "
            f"{GAINS_KP_MIN:g} <= Kp / the built-in {built_in_kp[j]:g} V/rad <= {GAINS_KP_MAX:g}, "
            f"0 <= Ki <= Kp / {GAINS_TI_MIN_S:g} s, 0 <= Kd <= Kp x {GAINS_TD_MAX_S:g} s"
        )
    for j, joint in enumerate(params.joints):
        taken = stiffening_taken(JointLoop.of(params, j), float(kp[j]), float(ki[j]), float(kd[j]))
        if taken < 1.0:
            return (
                f"of joint {joint.name} {np.round(np.asarray(gains, dtype=float)[j], 4).tolist()}: its loop at "
                f"{params.control.rate:g} Hz would not be stable with every gain x{GAINS_MARGIN:g}, or one encoder "
                f"count would move its hold by more than {GAINS_COUNT_V:g} V"
            )
    return None


def hold_model_problem(model: GravityModel, built_in: GravityModel) -> str | None:
    """What is wrong with a hold model for a device whose built-in one is ``built_in``, or None:
    the device's rule for HOLD_MODEL (``take_hold_model``), in single precision — each
    coefficient within HOLD_MODEL_CHANGE of its own size plus HOLD_MODEL_FLOOR x the largest."""
    f = np.float32
    new = np.concatenate([model.sin, model.cos]).astype(f)
    old = np.concatenate([built_in.sin, built_in.cos]).astype(f)
    floor = f(HOLD_MODEL_FLOOR) * np.abs(old).max()
    allowed = f(HOLD_MODEL_CHANGE) * np.abs(old) + floor
    with np.errstate(invalid="ignore"):
        within = np.abs(new - old) <= allowed  # NaN fails too
    if within.all():
        return None
    k = int(np.flatnonzero(~within)[0])
    return (
        f"coefficient {k + 1} is {float(new[k]):.4g} N m, the device's own {float(old[k]):.4g}: each must lie within "
        f"{HOLD_MODEL_CHANGE:g} x its own size + {float(floor):.3g} N m of the built-in one (a weight flipped, "
        "zeroed or in other units is no arm's)"
    )
