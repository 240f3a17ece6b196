"""The movement library: one human-readable YAML file per taught movement.

A movement file (schema version 1)::

    schema_version: 1
    name: square
    robot: manip3
    joints: [column, shoulder, elbow]
    units: {angle: rad, time: s, length: m}
    created: "2026-12-12T08:00:00+00:00"
    taught: waypoints            # waypoints | recording | demo | import
    description: "..."           # optional
    via: stop                    # stop at each waypoint, or pass through them
    waypoints:                   # joint poses with the time to reach each, and a dwell
      - {q: [0.0, 0.9, -1.2], duration: 2.0, dwell: 0.5, cartesian: [0.2, 0.0, 0.27]}
    path:                        # and/or a recorded path
      rate: 100.0
      q: [[...], ...]

Saves are atomic (temporary file, fsync, rename): a crash never leaves half a file.
Loading validates everything and names the file, the key and the problem; a bad file
is reported beside the good ones, never hiding them. The package ships demo movements
(``demo_*``) so a new user can execute something at once.
"""

from __future__ import annotations

import datetime as _dt
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import yaml

from manip.errors import InputError
from manip.errors import MovementError as MovementError
from manip.files import LIMITS, MiB, remove_stale_temporaries, write_atomically
from manip.folders import library_folder
from manip.model import limits
from manip.model.collision import CollisionModel
from manip.model.params import RobotParams
from manip.model.robot import Robot
from manip.model.schema import NAME_RULE_TEXT, Node, ParameterError, describe, is_name, load_yaml, read_yaml
from manip.motion.cartesian import Hold, Line, cartesian_trajectory
from manip.motion.trajectory import MAX_DURATION, MAX_RATE, Trajectory, via_points

SCHEMA_VERSION = 1
TAUGHT = ("waypoints", "recording", "demo", "import")
DEMO_DIR = Path(__file__).resolve().parent / "demos"


def _now() -> str:
    """The time a movement is created, as ISO 8601 in UTC to the second."""
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


@dataclass(frozen=True)
class Waypoint:
    q: tuple[float, ...]  #: joint pose [rad]
    duration: float  #: [s] to reach it from the previous one (or from the start pose)
    dwell: float = 0.0  #: [s] held there
    cartesian: tuple[float, ...] | None = None  #: the tool point taught (3,) [m], for reference


@dataclass(frozen=True)
class RecordedPath:
    rate: float  #: [Hz]
    q: np.ndarray  #: (K, n) [rad]


@dataclass(frozen=True)
class Movement:
    name: str
    robot: str
    joints: tuple[str, ...]
    taught: str = "waypoints"
    created: str = field(default_factory=_now)
    description: str = ""
    via: str = "stop"
    space: str = "joint"  #: interpolate waypoints in joint space, or along straight tool lines
    waypoints: tuple[Waypoint, ...] = ()
    path: RecordedPath | None = None
    source: str = ""  #: the file it was read from ('' when new)

    @property
    def duration(self) -> float:
        """[s] of the planned motion (from the first waypoint or the path's start)."""
        if self.waypoints:
            return sum(w.duration + w.dwell for w in self.waypoints[1:]) + self.waypoints[0].dwell
        return (len(self.path.q) - 1) / self.path.rate if self.path is not None else 0.0

    @property
    def is_demo(self) -> bool:
        return self.taught == "demo"

    def to_dict(self) -> dict:
        out: dict = {
            "schema_version": SCHEMA_VERSION,
            "name": self.name,
            "robot": self.robot,
            "joints": list(self.joints),
            "units": {"angle": "rad", "time": "s", "length": "m"},
            "created": self.created,
            "taught": self.taught,
        }
        if self.description:
            out["description"] = self.description
        if self.waypoints:
            out["via"] = self.via
            out["space"] = self.space
            out["waypoints"] = []
            for w in self.waypoints:
                item: dict = {
                    "q": [round(float(v), 9) for v in w.q],
                    "duration": float(w.duration),
                    "dwell": float(w.dwell),
                }
                if w.cartesian is not None:
                    item["cartesian"] = [round(float(v), 9) for v in w.cartesian]
                out["waypoints"].append(item)
        if self.path is not None:
            out["path"] = {
                "rate": float(self.path.rate),
                "q": [[round(float(v), 9) for v in row] for row in self.path.q],
            }
        return out


class _FlowList(list):
    """A list YAML writes on one line (joint vectors stay readable)."""


class _Dumper(getattr(yaml, "CSafeDumper", yaml.SafeDumper)):  # type: ignore[misc]
    """The safe dumper (libyaml's when there), writing :class:`_FlowList` on one line."""


_Dumper.add_representer(_FlowList, lambda d, v: d.represent_sequence("tag:yaml.org,2002:seq", v, flow_style=True))


def dump(movement: Movement) -> str:
    data = movement.to_dict()
    for w in data.get("waypoints", []):
        w["q"] = _FlowList(w["q"])
        if "cartesian" in w:
            w["cartesian"] = _FlowList(w["cartesian"])
    if "path" in data:
        data["path"]["q"] = [_FlowList(row) for row in data["path"]["q"]]
    data["joints"] = _FlowList(data["joints"])
    return yaml.dump(data, Dumper=_Dumper, sort_keys=False, allow_unicode=True, width=120)


def check_name(name: str) -> str:
    if not is_name(name):
        raise MovementError("", "name", f"{name!r} is not a usable movement name: {NAME_RULE_TEXT}")
    return name


def parse(data, path: str, params: RobotParams) -> Movement:
    """Validate a loaded YAML document as a movement of the robot ``params``."""
    top = Node(data, "", path, {}, MovementError)
    version = top.raw("schema_version")
    if version != SCHEMA_VERSION or isinstance(version, bool):
        raise MovementError(
            path, "schema_version", f"this manip reads movement schema {SCHEMA_VERSION}, got {version!r}"
        )
    name = top.string("name")
    if not is_name(name):
        raise MovementError(path, "name", f"{name!r} is not a usable movement name: {NAME_RULE_TEXT}")
    robot = top.string("robot")
    if robot != params.name:
        raise MovementError(path, "robot", f"the movement is for {robot!r}, this robot is {params.name!r}")
    joints = top.list("joints")
    if tuple(joints) != params.joint_names:
        raise MovementError(path, "joints", f"expected the joints {list(params.joint_names)}, got {joints}")
    units = top.child("units")
    for key, unit in (("angle", "rad"), ("time", "s"), ("length", "m")):
        if units.string(key) != unit:
            raise MovementError(path, f"units.{key}", f"must be {unit!r}")
    units.done()
    created = top.raw("created")
    created = created.isoformat() if isinstance(created, (_dt.datetime, _dt.date)) else str(created)
    taught = top.string("taught", allowed=TAUGHT)
    description = top.string("description") if "description" in top.data else ""
    n = params.n_joints
    waypoints = []
    via = "stop"
    space = "joint"
    if "waypoints" in top.data:
        via = top.string("via", allowed=("stop", "pass")) if "via" in top.data else "stop"
        space = top.string("space", allowed=("joint", "cartesian")) if "space" in top.data else "joint"
        for i, raw in enumerate(top.list("waypoints")):
            node = top.item("waypoints", i, raw)
            q = _vector(node, "q", n)
            _within_limits(node, "q", q, params)
            duration = node.number(node.raw("duration"), "duration", nonnegative=True, plausible=(0.0, MAX_DURATION))
            if i > 0 and duration <= 0:
                raise MovementError(
                    path,
                    f"waypoints[{i}].duration",
                    "must be > 0: times must strictly increase",
                    node.line("duration"),
                )
            dwell = (
                node.number(node.raw("dwell"), "dwell", nonnegative=True, plausible=(0.0, MAX_DURATION))
                if "dwell" in node.data
                else 0.0
            )
            cartesian = tuple(_vector(node, "cartesian", 3)) if "cartesian" in node.data else None
            node.done()
            waypoints.append(Waypoint(tuple(q), duration, dwell, cartesian))
    if space == "cartesian" and any(w.cartesian is None for w in waypoints):
        raise MovementError(path, "space", "a Cartesian movement needs a cartesian target on every waypoint")
    recorded = None
    if "path" in top.data:
        node = top.child("path")
        rate = node.number(node.raw("rate"), "rate", positive=True, plausible=(1.0, MAX_RATE))
        rows = node.list("q")
        if len(rows) < 2:
            raise MovementError(path, "path.q", f"a recorded path needs at least 2 samples, got {len(rows)}")
        samples = np.empty((len(rows), n))
        for k, row in enumerate(rows):
            if not isinstance(row, list) or len(row) != n:
                raise MovementError(path, f"path.q[{k}]", f"expected {n} joint angles, got {describe(row)}")
            samples[k] = [node.number(v, f"q[{k}][{j}]") for j, v in enumerate(row)]
        _within_limits(node, "q", samples, params)
        node.done()
        recorded = RecordedPath(rate, samples)
    top.done()
    total = sum(w.duration + w.dwell for w in waypoints) + (
        len(recorded.q) / recorded.rate if recorded is not None else 0.0
    )
    if total > MAX_DURATION:
        raise MovementError(
            path, "", f"the movement lasts {total:.0f} s, more than the {MAX_DURATION:.0f} s any plan may"
        )
    if not waypoints and recorded is None:
        raise MovementError(path, "", "a movement needs waypoints or a recorded path")
    if len(waypoints) == 1 and recorded is None:
        raise MovementError(path, "waypoints", "a movement needs at least 2 waypoints")
    return Movement(
        name, robot, tuple(joints), taught, created, description, via, space, tuple(waypoints), recorded, path
    )


def _vector(node: Node, key: str, n: int) -> list[float]:
    raw = node.raw(key)
    if not isinstance(raw, list) or len(raw) != n:
        raise MovementError(node.file, node.where(key), f"expected {n} numbers, got {raw!r}", node.line(key))
    return [node.number(v, f"{key}[{j}]") for j, v in enumerate(raw)]


def _within_limits(node: Node, key: str, q, params: RobotParams) -> None:
    q = np.atleast_2d(q)
    bad = limits.first_violation(q, params.lower_limits, params.upper_limits)
    if bad is not None:
        k, j = bad.row, bad.joint
        joint = params.joints[j]
        where = f"{key}[{j}]" if q.shape[0] == 1 else f"{key}[{k}][{j}]"
        raise MovementError(
            node.file,
            node.where(where),
            f"{joint.name} = {bad.value:+.4f} rad is outside its limits [{joint.lower:g}, {joint.upper:g}]",
            node.line(key),
        )


def read(path: Path, params: RobotParams) -> Movement:
    data, _ = read_yaml(Path(path), "movement")
    try:
        return parse(data, str(path), params)
    except ParameterError as exc:
        if isinstance(exc, MovementError):
            raise
        raise MovementError(exc.file, exc.key, str(exc).split(": ", 2)[-1], exc.line) from None


@dataclass(frozen=True)
class Problem:
    """A file the library could not load, and why."""

    file: str
    message: str


IMPORT_CHOICES = ("refuse", "replace", "keep_both")


class Library:
    """The movements of one robot in one folder, plus the shipped demos (read-only)."""

    def __init__(self, params: RobotParams, folder: Path | None = None):
        """``folder``: the library's (default :func:`manip.folders.library_folder`, which
        ``MANIP_LIBRARY`` sets); one that exists as something else than a folder is refused."""
        self.params = params
        self.folder = Path(folder).expanduser() if folder is not None else library_folder()
        if self.folder.exists() and not self.folder.is_dir():
            import os

            where = (
                "--library"
                if folder is not None
                else "MANIP_LIBRARY"
                if os.environ.get("MANIP_LIBRARY")
                else "the default"
            )
            raise InputError(f"the movement library {self.folder} (from {where}) is a file, not a folder")

    def _path(self, name: str) -> Path:
        return self.folder / f"{check_name(name)}.yaml"

    def files(self) -> list[Path]:
        """The movement files, demos first (the user's own shadow them by name)."""
        sources = [DEMO_DIR] if DEMO_DIR.is_dir() else []
        if self.folder.is_dir():
            sources.append(self.folder)
        return [path for folder in sources for path in sorted(folder.glob("*.yaml"))]

    def scan(self, on_file=None) -> tuple[dict[str, Movement], list[Problem]]:
        """Every movement by name (demos first, the user's own shadowing them) and the files
        that failed; ``on_file(path)`` is called as each is read (a progress display)."""
        movements: dict[str, Movement] = {}
        problems: list[Problem] = []
        for path in self.files():
            if on_file is not None:
                on_file(path)
            try:
                m = read(path, self.params)
            except ParameterError as exc:
                problems.append(Problem(str(path), str(exc)))
                continue
            if m.name != path.stem:
                problems.append(
                    Problem(str(path), f"{path}: name: the file is named {path.stem!r} but holds {m.name!r}")
                )
                continue
            movements[m.name] = m
        return movements, problems

    def names(self) -> list[str]:
        return sorted(self.scan()[0])

    def load(self, name: str) -> Movement:
        check_name(name)
        movements, problems = self.scan()
        if name in movements:
            return movements[name]
        for p in problems:
            if Path(p.file).stem == name:
                raise MovementError(p.file, "", p.message.split(": ", 1)[-1])
        raise MovementError(
            str(self.folder), "", f"no movement named {name!r}; movements: {', '.join(sorted(movements)) or 'none'}"
        )

    def exists(self, name: str) -> bool:
        return self._path(name).is_file() or self.is_shipped(name)

    @staticmethod
    def is_shipped(name: str) -> bool:
        """A demo that ships with manip: its name is never taken by a user's movement."""
        return (DEMO_DIR / f"{name}.yaml").is_file()

    def free_name(self, name: str) -> str:
        """``name``, or ``name_2``, ``name_3``... the first that no movement has."""
        if not self.exists(name):
            return name
        stem = re.sub(r"_\d+$", "", name)
        k = 2
        while self.exists(f"{stem}_{k}"):
            k += 1
        return check_name(f"{stem}_{k}")

    def save(self, movement: Movement, overwrite: bool = False) -> Path:
        path = self._path(movement.name)
        if self.is_shipped(movement.name):
            raise MovementError(
                str(path),
                "name",
                f"{movement.name!r} is a shipped demo: choose another name (a demo is never replaced)",
            )
        if path.exists() and not overwrite:
            raise MovementError(str(path), "name", f"a movement named {movement.name!r} exists already")
        text = dump(movement)
        size, limit = len(text.encode()), LIMITS["movement"]
        if size > limit:  # never write what cannot be read back
            raise MovementError(
                str(path),
                "",
                f"the movement would be {size / MiB:.1f} MiB, more than a movement may be ({limit / MiB:.0f} MiB, "
                "about 20 000 waypoints or 5 minutes of recording): save it in shorter parts",
            )
        parse(load_yaml(text, str(path)), str(path), self.params)
        if self.folder.is_dir():
            remove_stale_temporaries(self.folder)
        try:
            write_atomically(path, text, exclusive=not overwrite)
        except FileExistsError:
            raise MovementError(str(path), "name", f"a movement named {movement.name!r} exists already") from None
        return path

    def rename(self, old: str, new: str) -> Path:
        check_name(new)
        m = self.load(old)
        if m.is_demo and not self._path(old).is_file():
            raise MovementError(m.source, "name", f"{old!r} is a shipped demo: duplicate it to change it")
        target = self.save(replace(m, name=check_name(new)))
        self._path(old).unlink()
        return target

    def duplicate(self, name: str, new: str) -> Path:
        m = self.load(name)
        taught = "waypoints" if m.is_demo else m.taught
        return self.save(
            replace(
                m,
                name=check_name(new),
                taught=taught,
                created=_now(),
            )
        )

    def erase(self, name: str, confirm: bool = False) -> None:
        """Delete a movement file; ``confirm=True`` is required (the UI asks first)."""
        path = self._path(name)
        if not path.is_file():
            if (DEMO_DIR / f"{name}.yaml").is_file():
                raise MovementError(
                    str(DEMO_DIR / f"{name}.yaml"), "name", f"{name!r} is a shipped demo and cannot be erased"
                )
            raise MovementError(str(path), "name", f"no movement named {name!r} in {self.folder}")
        if not confirm:
            raise MovementError(str(path), "", "erasing needs confirmation")
        path.unlink()

    def import_file(self, source: Path, name: str | None = None, existing: str = "refuse") -> Path:
        """Copy a movement file into the library, under ``name`` (default: the file's).

        ``existing``: what to do when the name is taken — ``refuse`` (a MovementError),
        ``replace`` (the user's movement of that name; never a shipped demo) or
        ``keep_both`` (store it as ``name_2``, ``name_3``...)."""
        if existing not in IMPORT_CHOICES:
            raise MovementError(str(source), "", f"existing must be one of {IMPORT_CHOICES}, got {existing!r}")
        m = read(Path(source), self.params)

        problem = playable_problem(m, Robot(self.params))
        if problem is not None:
            raise MovementError(str(source), "", f"it cannot be played, so it is not imported: {problem}")
        target = check_name(name or m.name)
        if self.exists(target):
            if existing == "keep_both":
                target = self.free_name(target)
            elif existing == "refuse" or self.is_shipped(target):
                what = "a shipped demo" if self.is_shipped(target) else "a movement"
                raise MovementError(
                    str(source),
                    "name",
                    f"{what} named {target!r} exists already: keep both, or import under another name"
                    + ("" if self.is_shipped(target) else ", or replace it"),
                )
        taught = "import" if m.is_demo else m.taught
        return self.save(replace(m, name=target, taught=taught), overwrite=existing == "replace")

    def import_name(self, source: Path) -> str:
        """The name a movement file would be imported under (its own), checked readable."""
        return read(Path(source), self.params).name

    def export(self, name: str, target: Path) -> Path:
        target = Path(target)
        if target.is_dir():
            target = target / f"{name}.yaml"
        write_atomically(target, dump(self.load(name)))
        return target


# --------------------------------------------------------------------------- planning


def playable_problem(movement: Movement, robot) -> str | None:
    """Why the player would refuse ``movement`` (its plan past a position, velocity or
    acceleration limit, a Cartesian target out of reach, a collision with the arm's body or
    its world: when, which bodies, how close), or None: the library's check is the player's
    (the ease-in from wherever the arm is excepted)."""
    try:
        trajectory = plan(movement, robot, robot.params.control.rate)
        trajectory.check(robot.params)
        CollisionModel.of(robot).refuse(trajectory)
    except InputError as exc:  # a TrajectoryError, a MovementError (a Cartesian target out of reach)
        return str(exc)
    return None


def plan(movement: Movement, robot, rate: float = 1000.0):
    """The movement as a trajectory (from its first waypoint or sample; the runner eases in).

    Joint waypoints: quintic segments (stopping at each, or passing through with
    ``via: pass``), dwells held. Cartesian waypoints: straight tool lines through the
    analytic IK (the drawing task). A recorded path: a clamped cubic spline through
    the recorded samples thinned to 20 Hz knots, which smooths the encoder steps.
    """
    if movement.waypoints:
        ws = movement.waypoints
        if movement.space == "cartesian":
            points = [w.cartesian for w in ws if w.cartesian is not None]
            if len(points) != len(ws):
                raise MovementError(
                    movement.source, "space", "a Cartesian movement needs a cartesian target on every waypoint"
                )
            paths: list[Line | Hold] = []
            durations = []
            if ws[0].dwell:
                paths.append(Hold(points[0]))
                durations.append(ws[0].dwell)
            for a, b, w in zip(points[:-1], points[1:], ws[1:]):
                paths.append(Line(a, b))
                durations.append(w.duration)
                if w.dwell:
                    paths.append(Hold(b))
                    durations.append(w.dwell)
            return cartesian_trajectory(robot, paths, durations, rate, q_start=ws[0].q)
        poses, durations = [ws[0].q], []
        if ws[0].dwell:
            poses.append(ws[0].q)
            durations.append(ws[0].dwell)
        for w in ws[1:]:
            poses.append(w.q)
            durations.append(w.duration)
            if w.dwell:
                poses.append(w.q)
                durations.append(w.dwell)
        return via_points(poses, durations, mode=movement.via, rate=rate)
    recorded = movement.path
    if recorded is None:
        raise MovementError(movement.source, "", "the movement has neither waypoints nor a recorded path")
    return Trajectory(_SplinePath(recorded), (len(recorded.q) - 1) / recorded.rate, rate, recorded.q.shape[1])


class _SplinePath:
    def __init__(self, recorded: RecordedPath, knot_rate: float = 20.0):
        from scipy.interpolate import CubicSpline

        t = np.arange(len(recorded.q)) / recorded.rate
        step = max(1, int(round(recorded.rate / knot_rate)))
        index = np.unique(np.r_[np.arange(0, len(t), step), len(t) - 1])
        self.spline = CubicSpline(t[index], recorded.q[index], axis=0, bc_type="clamped")
        self.d1, self.d2 = self.spline.derivative(1), self.spline.derivative(2)

    def __call__(self, t):
        return self.spline(t), self.d1(t), self.d2(t)
