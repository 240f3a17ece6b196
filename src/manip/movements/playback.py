"""Scripted playback: movements and playback scripts, headless, on any arm.

A playback script (YAML; ``examples/`` holds some, and ``examples/README.md`` the format)::

    schema_version: 1
    steps:
      - play: demo_square        # a movement by name (library) or a file (relative: from the script's folder)
        speed: 1.0               # optional time scaling
        feedforward: dynamic     # optional: none | static | dynamic (the older controller: pid | ff, still read)
      - wait: 1.5                # seconds, holding the pose
      - repeat: 2
        steps:
          - play: demo_wave

From Python: ``manip.play("demo_square")`` or ``manip.play(script="show.yaml")``.
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from manip.arm import open_arm, place_of
from manip.arm.base import Arm
from manip.arm.profile import ArmProfile, arm_settings, choose
from manip.arm.protocol import Mode
from manip.control.feedforwards import CONTROLLERS, FEEDFORWARDS, feedforward_of
from manip.errors import InputError
from manip.folders import logs_folder
from manip.model.robot import Robot
from manip.model.schema import Node, ParameterError, read_yaml
from manip.movements.library import Library, Movement, MovementError, plan, read
from manip.run.runner import RunControl, Runner, RunOptions, RunResult
from manip.run.signals import stop_on_signals
from manip.run.timeline import SPEED_RANGE

if TYPE_CHECKING:
    from manip.arm.profile import ArmProfile
    from manip.model.dynamics.identified import IdentifiedModel
    from manip.sim.plant import Mismatch


@dataclass
class PlayResult:
    movement: str
    result: RunResult

    def summary(self, joint_names) -> str:
        r = self.result
        rms = np.sqrt(r.mse) * 1e3
        status = "completed" if r.completed else f"stopped: {r.cause}"
        lines = [f"{self.movement}: {status}"]
        if len(r.t) == 0 or not np.isfinite(rms).all():  # refused before its first cycle: nothing to measure
            lines.append("  No cycle ran: no tracking error to report")
        else:
            lines.append("  RMS tracking error: " + ", ".join(f"{n} {v:.2f} mrad" for n, v in zip(joint_names, rms)))
            lines.append("  MSE [rad^2]: " + ", ".join(f"{n} {v:.3e}" for n, v in zip(joint_names, r.mse)))
        if r.log_path:
            lines.append(f"  log: {r.log_path}")
        return "\n".join(lines)


def resolve_movement(name_or_file: str, library: Library, folder: Path | None = None) -> Movement:
    """A movement file (``.yaml``; a relative path is read from ``folder``, the script's, if
    given) or a library movement by name."""
    path = Path(name_or_file).expanduser()
    if path.suffix in (".yaml", ".yml"):
        if folder is not None and not path.is_absolute():
            path = folder / path
        if not path.is_file():
            raise MovementError(str(path), "", "no such movement file")
        return read(path, library.params)
    return library.load(name_or_file)


def play_movement(
    movement: Movement,
    arm: Arm,
    robot: Robot,
    speed: float = 1.0,
    controller: str = "ff",
    log: bool = True,
    on_cycle: Callable | None = None,
    control: RunControl | None = None,
    identified: IdentifiedModel | None = None,
) -> PlayResult:
    """Ease in, then play the movement's plan with the PID and the feedforward ``controller``
    names (:func:`feedforward_of`: none, static, dynamic; or pid, ff), the feedforward built on
    ``identified`` (an arm profile's model) when given."""
    feedforward = feedforward_of(controller)
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S-%f")
    log_path = logs_folder() / f"{movement.name}-{stamp}.csv" if log else None
    options = RunOptions(
        mode=Mode.STREAMING, feedforward=feedforward, speed=speed, log_path=log_path, identified=identified
    )
    result = Runner(arm, robot, options).run(
        plan(movement, robot, robot.params.control.rate), on_cycle=on_cycle, control=control
    )
    return PlayResult(movement.name, result)


@dataclass(frozen=True)
class PlayStep:
    """Play a movement (a library name or a file), at the step's speed and controller if it sets them."""

    movement: str
    speed: float | None = None
    controller: str | None = None


@dataclass(frozen=True)
class WaitStep:
    """Hold the pose for ``seconds`` [s]."""

    seconds: float


Step = PlayStep | WaitStep


def read_script(path: Path) -> list[Step]:
    """Validate a playback script into a flat list of steps (repeats unrolled)."""
    data, _ = read_yaml(Path(path), "play script")
    top = Node(data, "", str(path), {}, MovementError)
    if top.raw("schema_version") != 1:
        raise top.error("schema_version", "this manip reads playback scripts of schema 1")
    steps = _read_steps(top, "steps", depth=0)
    top.done()
    return steps


#: Bounds of a script: a wait of an hour at most, 1000 repeats, 10 000 steps once unrolled.
MAX_WAIT, MAX_REPEAT, MAX_STEPS = 3600.0, 1000, 10_000
_MAX_DEPTH = 4
_STEP_FORMS = "{play: NAME}, {wait: SECONDS} or {repeat: N, steps: [...]}"


def _read_steps(node: Node, key: str, depth: int) -> list[Step]:
    if depth > _MAX_DEPTH:
        raise node.error(key, f"repeats nest more than {_MAX_DEPTH} deep")
    out: list[Step] = []
    items = node.list(key)
    if not items:
        raise node.error(key, f"needs at least one step ({_STEP_FORMS})")
    for i, raw in enumerate(items):
        item = node.item(key, i, raw)
        if "play" in item.data:
            out.append(_read_play(item))
        elif "wait" in item.data:
            out.append(WaitStep(item.number(item.raw("wait"), "wait", nonnegative=True, plausible=(0.0, MAX_WAIT))))
        elif "repeat" in item.data:
            times = int(item.number(item.raw("repeat"), "repeat", integer=True, plausible=(1, MAX_REPEAT)))
            inner = _read_steps(item, "steps", depth + 1)
            if len(inner) * times + len(out) > MAX_STEPS:
                raise item.error("repeat", f"the script would run more than {MAX_STEPS} steps")
            out += inner * times
        else:
            raise item.error(None, f"a step is {_STEP_FORMS}")
        item.done()
        if len(out) > MAX_STEPS:
            raise node.error(key, f"the script would run more than {MAX_STEPS} steps")
    return out


def _read_play(item: Node) -> PlayStep:
    speed = None
    if "speed" in item.data:
        speed = item.number(item.raw("speed"), "speed", positive=True)
        if not SPEED_RANGE[0] <= speed <= SPEED_RANGE[1]:
            raise item.error("speed", f"must be within {SPEED_RANGE[0]:g} .. {SPEED_RANGE[1]:g}, got {speed!r}")
    if "feedforward" in item.data and "controller" in item.data:
        raise item.error("controller", "a step sets its feedforward once: feedforward (or the older controller)")
    controller = None
    if "feedforward" in item.data:
        controller = item.string("feedforward", allowed=FEEDFORWARDS)
    elif "controller" in item.data:
        controller = CONTROLLERS[item.string("controller", allowed=tuple(CONTROLLERS))]
    return PlayStep(item.string("play"), speed, controller)


def play(
    name_or_file: str | None = None,
    script: str | Path | None = None,
    port: str | None = None,
    speed: float = 1.0,
    controller: str = "ff",
    library: str | Path | None = None,
    robot: str = "manip3",
    realtime: bool = False,
    on_cycle: Callable | None = None,
    profile: ArmProfile | str | None = "default",
    mismatch: Mismatch | None = None,
) -> list[PlayResult]:
    """Play a movement (by name or file) or a playback script, on the simulated arm (its plant
    under ``mismatch``) or ``port``. ``profile``: the arm profile to use — ``"default"`` the
    robot's own if it has one (:func:`manip.arm.profile.choose`), a path, ``"none"`` or None
    for none, or an :class:`~manip.arm.profile.ArmProfile`."""
    robot_model = Robot.load(robot)
    if isinstance(profile, str):
        profile = choose(robot_model, None if profile == "default" else profile)
    assert profile is None or isinstance(profile, ArmProfile)
    params, settings = arm_settings(profile, robot_model.params)
    identified = profile.identified if profile else None
    lib = Library(robot_model.params, Path(library) if library else None)
    steps: list[Step]
    folder = None
    if script is not None and name_or_file is None:
        steps = read_script(Path(script))
        folder = Path(script).expanduser().resolve().parent
    elif name_or_file is not None and script is None:
        steps = [PlayStep(name_or_file)]
    else:
        raise InputError("give a movement or a script (one of them)")
    # every movement is read and checked before the arm moves
    movements = {s.movement: resolve_movement(s.movement, lib, folder) for s in steps if isinstance(s, PlayStep)}

    results = []
    control = RunControl()
    with (
        stop_on_signals(control),
        open_arm(params, place_of(port, realtime=realtime, mismatch=mismatch), **settings) as arm,
    ):
        for step in steps:
            if control.ended:
                break
            if isinstance(step, WaitStep):
                end = arm.clock.now() + step.seconds
                while arm.clock.now() < end and not control.ended:
                    arm.clock.sleep_until(min(end, arm.clock.now() + 0.01))
                    arm.read_state()
                continue
            outcome = play_movement(
                movements[step.movement],
                arm,
                robot_model,
                speed if step.speed is None else step.speed,
                controller if step.controller is None else step.controller,
                on_cycle=on_cycle,
                control=control,
                identified=identified,
            )
            results.append(outcome)
            if not outcome.result.completed:
                break
    return results


__all__ = ["play", "play_movement", "read_script", "PlayResult", "PlayStep", "WaitStep", "Step", "ParameterError"]
