"""The bring-up's sequence: each step over an arm, what it found, its checks (the plan of
the steps and their settings: :mod:`manip.bringup`)."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from manip.analysis import identify as ident
from manip.analysis.tune import tune
from manip.arm.base import Arm, ArmRefused
from manip.arm.profile import ArmProfile, device_fields
from manip.arm.protocol import Flag, Hello, Mode
from manip.arm.simulated import SimArm
from manip.bringup import (
    COAST_S,
    ENCODER_SUSPECT,
    ENCODER_UNDER,
    EXCITATION_S,
    FIT_RANGE,
    GRAVITY_HOLD_S,
    GRAVITY_POSES,
    GRAVITY_SIDE,
    GRAVITY_WINDOW,
    LIFT_M,
    PULSE_S,
    PULSE_TARGET,
    PULSE_WINDOW,
    SCALE_WINDOW,
    STEP_MOVES,
    STEP_TEXT,
    STEPS,
    TIMING_WINDOW,
    TUNE_ITERATIONS,
    VALIDATION_LIFT,
    VALIDATION_MOVEMENT,
)
from manip.control.controllers import gains_matrix
from manip.errors import CollisionError, InputError
from manip.files import write_atomically
from manip.model.collision import Hit
from manip.model.drive import HoldingVoltage
from manip.model.dynamics.identified import IdentifiedModel
from manip.model.robot import Robot
from manip.motion.trajectory import Trajectory, rest_to_rest
from manip.movements import library as movement_library
from manip.movements.library import Library
from manip.run.runner import Runner, RunOptions
from manip.sim.plant import Mismatch, Plant
from manip.sim.plant_kernels import ROW_COULOMB, ROW_VISCOUS


@dataclass
class Outcome:
    """What a step found: ``ok``, its report's lines, and what later steps need (JSON)."""

    step: str
    ok: bool
    lines: list[str] = field(default_factory=list)
    data: dict = field(default_factory=dict)


def hello_of(arm: Arm) -> Hello:
    """The device's HELLO: a serial arm's reply, the simulated device's own."""
    hello = getattr(arm, "hello", None)
    if hello is not None:
        return hello
    device = getattr(arm, "device", None)
    if device is None:
        raise TypeError(f"{arm.description} tells no HELLO")
    return Hello.unpack(device.hello_body())


class Bringup:
    """The sequence on one connected ``arm`` of ``robot``. ``ask(question)`` -> whether to go
    on (the user, or always yes); ``say(line)`` prints; ``state_path``: where what the steps
    found is kept."""

    def __init__(
        self,
        arm: Arm,
        robot: Robot,
        ask: Callable[[str], bool],
        say: Callable[[str], None],
        state_path: Path,
        profile_path: Path | None = None,
        excitation_s: float = EXCITATION_S,
        library=None,
    ):
        self.arm, self.robot, self.ask, self.say = arm, robot, ask, say
        self.state_path, self.profile_path = state_path, profile_path
        self.excitation_s = excitation_s
        self.library = library
        self.found: dict = json.loads(state_path.read_text()) if state_path.is_file() else {}
        self.checked: set[str] = set()  #: the steps that passed on the arm in this run

    # ------------------------------------------------------------------ the sequence

    def run(self, steps=STEPS) -> bool:
        """Run ``steps`` in order; False at the first refusal (the arm is left held or, when
        no loop may be closed on it, with its drives off)."""
        for step in steps:
            self.say(f"\n== {step}: {STEP_TEXT[step]}")
            if STEP_MOVES[step] and not self.ask(f"{STEP_MOVES[step]} Go on?"):
                self.say("  skipped: not confirmed")
                return False
            try:
                outcome: Outcome = getattr(self, f"_{step}")()
            except ArmRefused as refused:
                outcome = self._stopped_by_the_device(step, refused)
            for line in outcome.lines:
                self.say(f"  {line}")
            if not outcome.ok:
                self.say(
                    f"  REFUSED at {step}: nothing further runs; fix it and run `manip bringup --step {step}` again"
                )
                return False
            self.found[step] = outcome.data
            self.checked.add(step)
            self._save()
        return True

    def _stopped_by_the_device(self, step: str, refused: ArmRefused) -> Outcome:
        """The step's refusal when the device latched a stop while it ran (its next command
        then refused): the stop's cause, and the way back. From a pen pressed into a drawing
        surface the wiring's pulse down is stopped by the device's keep-out."""
        state = self.arm.read_state()
        if not state.stopped:
            raise refused
        return Outcome(
            step,
            False,
            [
                f"the device stopped the arm during this step: {state.stop_cause}",
                "move the arm clear (`manip goto`, or by hand in free drive), `manip reset`, and run the step again",
            ],
        )

    def _save(self) -> None:
        write_atomically(self.state_path, json.dumps(self.found, indent=1))

    def _needs(self, step: str) -> dict:
        if step not in self.found:
            raise InputError(f"this step needs what the {step} step finds: run `manip bringup --step {step}` first")
        return self.found[step]

    def _wiring_checked(self, step: str) -> Outcome | None:
        """A step that closes loops on the encoders relies on the wiring step: when that was
        found by an earlier run (the arm may have been rewired since, an encoder reversed), its
        pulses are given again first. None when every joint still moves the right way, else
        the refusal of ``step``, the drives off."""
        self._needs("wiring")
        if "wiring" in self.checked:
            return None
        self.say("  the wiring was found by an earlier run: each joint's sign is checked again first")
        outcome = self._wiring()
        if outcome.ok:
            for line in outcome.lines:
                self.say(f"  {line}")
            self.found["wiring"] = outcome.data
            self.checked.add("wiring")
            return None
        return Outcome(step, False, outcome.lines + ["the arm is not wired as when the wiring step passed"])

    # ------------------------------------------------------------------ 1. link

    def _link(self) -> Outcome:
        hello = hello_of(self.arm)
        params = self.robot.params
        lines = [
            f"protocol version {hello.version}, {hello.n_joints} joints at {hello.rate_hz} Hz, "
            f"buffer {hello.buffer_capacity} setpoints, supply {hello.supply_mv / 1000:g} V",
            "counts per revolution "
            + ", ".join(f"{n} {c}" for n, c in zip(params.joint_names, hello.counts_per_rev))
            + " (as the parameter file)",
        ]
        expected = tuple(j.encoder_resolution for j in params.joints)
        ok = hello.n_joints == params.n_joints and tuple(hello.counts_per_rev) == expected
        if not ok:
            lines.append(f"the parameter file says {params.n_joints} joints with counts {list(expected)}")
        return Outcome("link", ok, lines, {"hello": _hello_dict(hello)})

    # ------------------------------------------------------------------ 2. wiring

    def _wiring(self) -> Outcome:
        arm, robot = self.arm, self.robot
        lines: list[str] = []
        ratios: list[float] = []
        ok = True
        state = arm.read_state()
        # every pulse is planned before the first: between pulses the arm is in direct mode,
        # where the host must send voltages every few ms (the watchdog cuts the drives at 100 ms)
        pulses = [_calibrated_pulse(robot.params, state.q, j) for j in range(robot.nq)]
        timings: list[float] = []
        for j, name in enumerate(robot.joint_names):
            volts, predicted, predicted_t90 = pulses[j]
            measured, t90 = _pulse(arm, j, volts)
            ratio = measured[j] / predicted[j]
            timing = t90 / predicted_t90
            ratios.append(float(ratio))
            timings.append(float(timing))
            words = f"{name}: {volts:+.2f} V for {PULSE_S:g} s moved it {measured[j] * 1e3:+.1f} mrad; the model says {predicted[j] * 1e3:+.1f} mrad"
            if ratio < 0:
                ok = False
                lines.append(
                    f"{words}: it moved the WRONG WAY: its motor or its encoder is reversed. Swap the motor's two "
                    "leads (or the encoder's A and B channels) and run this step again"
                )
            elif ratio < SCALE_WINDOW[0] and not TIMING_WINDOW[0] <= timing <= TIMING_WINDOW[1]:
                ok = False
                lines.append(
                    f"{words}: {ratio:.2f}x, reaching 90 % of it in {timing:.2f}x the model's time: the joint moved "
                    f"{'less and stopped sooner' if timing < 1 else 'less and later'} than its model, as an arm with much "
                    "more friction or mass than its file moves (or one that something holds); an encoder counting "
                    "differently keeps the model's timing. Check that the joint turns freely, and the file's friction "
                    "and masses, before encoder_resolution"
                )
            elif not SCALE_WINDOW[0] <= ratio <= SCALE_WINDOW[1]:
                ok = False
                lines.append(
                    f"{words}: {ratio:.2f}x: its encoder does not count {robot.params.joints[j].encoder_resolution} "
                    "per revolution of the joint, as the parameter file says (lines x 4 edges x the gear "
                    "behind it): correct encoder_resolution, or the wiring"
                )
            elif ratio > ENCODER_SUSPECT:
                lines.append(
                    f"{words}: the right way, {ratio:.2f}x: more than a lighter or freer arm moves; if its encoder "
                    "counts twice what the file says, the gravity and identify steps will refuse it"
                )
            else:
                lines.append(f"{words}: the right way, {ratio:.2f}x (friction explains up to {SCALE_WINDOW[1]:g}x)")
            state = arm.read_state()
        if ok:
            state = arm.enable(Mode.STREAMING)  # every joint's sign is right: the device may hold now
            lines.append(f"the device holds the arm at {np.round(state.q, 3).tolist()} rad")
        else:
            arm.disable()
            lines.append(
                "drives off: the device's hold closes its loops on these encoders, and on a reversed one it runs away"
            )
        return Outcome("wiring", ok, lines, {"ratios": ratios, "timings": timings})

    def _excitation_reach(self) -> tuple[np.ndarray | None, list[str]]:
        """The share of each joint's limits the excitation may use, and why: a joint the wiring
        step read as moving less than ENCODER_UNDER x the model's, in the model's time (as a
        half-counting encoder reads it; a heavier arm moves otherwise), is kept within half
        its limits as it reads them: the joint itself may be at twice that."""
        wiring = self.found.get("wiring", {})
        ratios, timings = wiring.get("ratios", []), wiring.get("timings", [])
        if not timings:
            return None, []
        reach = np.ones(self.robot.nq)
        lines = []
        for j, (r, t) in enumerate(zip(ratios, timings)):
            if 0 < r < ENCODER_UNDER and TIMING_WINDOW[0] <= t <= TIMING_WINDOW[1]:
                reach[j] = 0.5
                lines.append(
                    f"{self.robot.joint_names[j]} moved {r:.2f}x the model's in {t:.2f}x its time in the wiring step, "
                    "as an encoder counting half reads it: its excitation is kept within half its limits"
                )
        return (reach if lines else None), lines

    def _suspect_encoders(self) -> list[str]:
        """What the wiring step's pulses say of a refusal that follows: each joint that moved
        more than ENCODER_SUSPECT x the model's."""
        ratios = self.found.get("wiring", {}).get("ratios", [])
        lines = []
        for j, r in enumerate(ratios):
            if not (r > ENCODER_SUSPECT or r < ENCODER_UNDER):
                continue
            how = "twice" if r > ENCODER_SUSPECT else "half"
            lines.append(
                f"{self.robot.joint_names[j]} moved {r:.2f}x the model's in the wiring step: its encoder may count "
                f"{how} what the file says ({self.robot.params.joints[j].encoder_resolution} per revolution: "
                "decoded differently, or a gear behind it): check encoder_resolution before the masses and springs"
            )
        return lines

    # ------------------------------------------------------------------ 3. gravity

    def _gravity(self) -> Outcome:
        """Each pose is reached once from below and once from above (every joint GRAVITY_SIDE
        away): friction holds part of the weight, on the side the arm came from, so the mean
        of the two holding voltages is the weight's."""
        refused = self._wiring_checked("gravity")
        if refused:
            return refused
        arm, robot = self.arm, self.robot
        model_gravity = HoldingVoltage(robot.params)
        lines: list[str] = []
        ratios: list[list[float | None]] = []
        ok = True
        moving = Runner(arm, robot, RunOptions(mode=Mode.STREAMING, settle=0.1))
        holding = Runner(arm, robot, RunOptions(mode=Mode.STREAMING, settle=GRAVITY_HOLD_S))
        for pose in map(np.array, GRAVITY_POSES):
            held = []
            for side in (-1.0, 1.0):
                for runner, goal in ((moving, pose + side * GRAVITY_SIDE), (holding, pose)):
                    try:
                        plans = self._clear_way(moving, goal, lines)
                    except CollisionError as exc:
                        return Outcome(
                            "gravity", False, lines + [f"no clear way to {np.round(goal, 2).tolist()}: {exc}"]
                        )
                    for plan in plans:
                        result = (runner if plan is plans[-1] else moving).run(plan)
                        if not result.completed:
                            return Outcome(
                                "gravity",
                                False,
                                lines + [f"the move to {np.round(goal, 2).tolist()} stopped: {result.cause}"],
                            )
                held.append(arm.read_state())
            q = np.mean([s.q for s in held], axis=0)
            u = np.mean([s.u for s in held], axis=0)
            expected = model_gravity(q)
            loaded = np.abs(expected) > 0.3  # [V] where the weight shows
            ratio = np.where(loaded, u / np.where(loaded, expected, 1.0), np.nan)
            ratios.append([None if np.isnan(r) else float(r) for r in ratio])
            cells = ", ".join(
                f"{n} {v:+.2f} V (model {e:+.2f} V{f', x{r:.2f}' if np.isfinite(r) else ''})"
                for n, v, e, r in zip(robot.joint_names, u, expected, ratio)
            )
            lines.append(f"held at {np.round(q, 2).tolist()}: {cells}")
            bad = loaded & ~((ratio >= GRAVITY_WINDOW[0]) & (ratio <= GRAVITY_WINDOW[1]))
            if bad.any():
                ok = False
                j = int(np.argmax(bad))
                lines.append(
                    f"{robot.joint_names[j]} holds with {ratio[j]:.2f}x the model's voltage: the arm's weight is not "
                    "its file's (masses, centres of mass) or the drive's constants are wrong"
                )
        if not ok:
            lines += self._suspect_encoders()
        return Outcome("gravity", ok, lines, {"ratios": ratios})

    def _clear_way(self, runner, goal: np.ndarray, lines: list[str]) -> list:
        """The moves from where the arm is to ``goal`` [rad]: straight in joint space, or, when
        that way would collide (from where a drawing left the arm, the pen dips through the
        tablet), through the world's ready pose; from a pen pressed into a drawing surface
        (where a stop left it), each after lifting the tool LIFT_M straight up. The way taken
        is said in ``lines``. Raises CollisionError when no way is clear."""
        start = self.arm.read_state().q
        ready = runner.collisions.world.ready
        starts: list[tuple[str, np.ndarray, list[Trajectory]]] = [("", start, [])]
        lifted = self.robot.ik(self.robot.fk(start) + np.array([0.0, 0.0, LIFT_M]), q_near=start)
        if lifted.success:
            lift = rest_to_rest([start, lifted.q], _move_duration(self.robot, start, lifted.q))
            starts.append((f"the tool lifted {LIFT_M * 1e3:.0f} mm first, then ", lifted.q, [lift]))
        tried: list[tuple[str, Hit]] = []
        for first_words, origin, before in starts:
            ways = [("straight", [origin, goal])]
            if ready is not None:
                ways.append(("through the ready pose", [origin, np.array(ready), goal]))
            for name, poses in ways:
                plans = before + [
                    rest_to_rest([a, b], _move_duration(self.robot, a, b)) for a, b in zip(poses, poses[1:])
                ]
                hit = next(
                    (h for h in (runner.collisions.check_trajectory(p, coming_back=True) for p in plans) if h), None
                )
                if hit is None:
                    where = np.round(goal, 2).tolist()
                    if len(tried) == 1 and not first_words:
                        lines.append(
                            f"the straight way to {where} is not clear ({tried[0][1].describe()}): "
                            f"through the ready pose {np.round(ready, 2).tolist()} first"
                        )
                    elif tried:
                        lines.append(
                            f"no way from here to {where} is clear "
                            f"({'; '.join(f'{way}: {h.describe()}' for way, h in tried)}): {first_words}{name}"
                        )
                    return plans
                tried.append((first_words + name, hit))
        raise CollisionError("; ".join(f"{way}: {hit.describe()}" for way, hit in tried), tried[0][1])

    # ------------------------------------------------------------------ 4. identify

    def _identify(self) -> Outcome:
        refused = self._wiring_checked("identify")
        if refused:
            return refused
        robot = self.robot
        reach, lines = self._excitation_reach()
        try:
            traj, condition = ident.excitation(robot, self.excitation_s, reach=reach)
        except InputError as exc:
            return Outcome("identify", False, [*lines, f"no excitation: {exc}", *self._suspect_encoders()])
        log = self.state_path.with_name(f"{robot.name}.excitation.csv")
        options = RunOptions(mode=Mode.DIRECT, log_path=log, tracking_tolerance=0.5)
        result = Runner(self.arm, robot, options).run(traj)
        lines.append(
            f"excitation: {traj.duration:g} s, regressor condition {condition:.1f}: {'completed' if result.completed else result.cause}"
        )
        if not result.completed:
            return Outcome("identify", False, lines)
        springs: tuple[str, ...] = ()
        estimate = ident.identify_logs(robot, [log])
        problems = estimate.physical_problems(robot.joint_names)
        if problems and any("--spring column" in p for p in problems):
            lines += [f"without a spring: {p}" for p in problems]
            springs = ("column",)
            estimate = ident.identify_logs(robot, [log], springs=springs)
            problems = estimate.physical_problems(robot.joint_names, springs)
            lines.append("so the fit takes a spring on the column (a cable pulling it)")
        model = ident.IdentifiedModel.from_estimate(robot, estimate)
        # held to what every command checks a profile by, and to the fit's own residual
        problems += model.physical_problems() if not problems else []
        problems += estimate.fit_problems()
        if problems:
            return Outcome(
                "identify", False, lines + problems + self._suspect_encoders() + ["not physical: nothing is written"]
            )
        overlay = model.save(self.state_path.with_name(f"{robot.name}.identified.yaml"))
        lines.append(
            f"residual {estimate.residual_rms:.4f} N m rms of {estimate.torque_rms:.3f} N m rms over "
            f"{estimate.samples} rows; model: {overlay}"
        )
        for j, name in enumerate(robot.joint_names):
            spring = f", spring {estimate.stiffness[j]:.3f} N m/rad" if name in springs else ""
            lines.append(
                f"{name}: viscous {estimate.viscous[j]:.4f} ± {estimate.viscous_se[j]:.4f} N m s/rad, "
                f"Coulomb {estimate.coulomb[j]:.4f} ± {estimate.coulomb_se[j]:.4f} N m{spring}"
            )
        return Outcome("identify", True, lines, {"overlay": str(overlay), "springs": list(springs)})

    def _identified(self):
        return IdentifiedModel.load(self.robot, Path(self._needs("identify")["overlay"]))

    # ------------------------------------------------------------------ 5. tune

    def _tune(self) -> Outcome:
        """PID gains tuned in simulation (:func:`manip.analysis.tune.tune`) on the parameter
        file's arm scaled to what identification found (:func:`fitted_mismatch`), on the
        validation movement with the dynamic feedforward. Nothing moves; the validation step
        then runs them on the arm and the profile keeps them only if they track better."""
        robot = self.robot
        mismatch, lines = fitted_mismatch(robot, self._identified())
        result = tune(robot, self._validation_movement(), "dynamic", mismatch, TUNE_ITERATIONS)
        for j, name in enumerate(robot.joint_names):
            old, new = result.old_gains[j], result.new_gains[j]
            lines.append(
                f"{name}: Kp {old[0]:.4g} -> {new[0]:.4g} V/rad, Ki {old[1]:.4g} -> {new[1]:.4g} V/(rad s), "
                f"Kd {old[2]:.4g} -> {new[2]:.4g} V s/rad; simulated RMS {np.sqrt(result.old.mse[j]) * 1e3:.2f} -> "
                f"{np.sqrt(result.new.mse[j]) * 1e3:.2f} mrad"
            )
        lines += [f"on a bound of the search: {b}" for b in result.at_bounds]
        fitted = {k: getattr(mismatch, k) for k in ("mass", "inertia", "friction", "cable_spring", "cable_rest")}
        return Outcome("tune", True, lines, {"gains": result.new_gains.tolist(), "arm": fitted})

    # ------------------------------------------------------------------ 6. validate

    def _validation_movement(self):
        """VALIDATION_MOVEMENT's plan, from the library's (or the shipped) movements, its tool
        path lifted by VALIDATION_LIFT (a Cartesian movement's targets; a joint one as it is)."""
        import dataclasses

        library = self.library or Library(self.robot.params)
        movement = library.load(VALIDATION_MOVEMENT)
        if movement.space == "cartesian" and movement.waypoints:
            lifted = []
            for w in movement.waypoints:
                target = np.asarray(w.cartesian, dtype=float) + [0.0, 0.0, VALIDATION_LIFT]
                solution = self.robot.ik(target, q_near=np.asarray(w.q))
                if not solution.success:
                    raise InputError(f"{VALIDATION_MOVEMENT} lifted by {VALIDATION_LIFT} m: {solution.reason}")
                lifted.append(dataclasses.replace(w, q=tuple(solution.q), cartesian=tuple(target)))
            movement = dataclasses.replace(movement, waypoints=tuple(lifted))
        return movement_library.plan(movement, self.robot, self.robot.params.control.rate)

    def _validate(self) -> Outcome:
        identified = self._identified()
        tuned = np.array(self.found["tune"]["gains"]) if "tune" in self.found else None
        robot = self.robot
        trajectory = self._validation_movement()
        rms = {}
        # the identified model first: a run leaves the device's hold a bias learned on the
        # model it ran with (it fades as the next run starts), which the better model should
        # not inherit from the worse
        runs: list[tuple[str, IdentifiedModel | None, np.ndarray | None]] = [
            ("identified", identified, None),
            ("parameter file", None, None),
        ]
        if tuned is not None:
            runs.insert(0, ("identified, tuned gains", identified, tuned))
        for label, model, gains in runs:
            self.arm.set_gains(gains)
            result = Runner(self.arm, robot, RunOptions(mode=Mode.STREAMING, identified=model)).run(trajectory)
            if not result.completed:
                self.arm.set_gains(None)
                return Outcome("validate", False, [f"{VALIDATION_MOVEMENT} with the {label} stopped: {result.cause}"])
            rms[label] = np.sqrt(result.mse) * 1e3
        self.arm.set_gains(None)
        before, after = rms["parameter file"], rms["identified"]
        lines = [
            f"{VALIDATION_MOVEMENT}, RMS tracking [mrad]: "
            + ", ".join(f"{n} {b:.2f} -> {a:.2f}" for n, b, a in zip(robot.joint_names, before, after))
            + " (the parameter file's feedforward -> the identified one)"
        ]
        better = bool(after.sum() < before.sum())
        if not better:
            lines.append(
                "the parameter file's model tracks this arm better than the identified one: the profile keeps it"
            )
        keep_gains = [False] * robot.nq
        if tuned is not None:
            # per joint, only where they track better on that joint (a better sum once kept gains
            # that doubled the column's error)
            with_gains = rms["identified, tuned gains"]
            keep_gains = [bool(better and g < a) for a, g in zip(after, with_gains)]
            kept = [n for n, k in zip(robot.joint_names, keep_gains) if k]
            lines.append(
                "with the tuned gains: "
                + ", ".join(f"{n} {a:.2f} -> {g:.2f}" for n, a, g in zip(robot.joint_names, after, with_gains))
                + (
                    f" mrad: the profile keeps them for {', '.join(kept)}, the file's elsewhere"
                    if kept
                    else " mrad: no better on any joint, the profile keeps the file's"
                )
            )
        data = {"before": before.tolist(), "after": after.tolist(), "better": better, "keep_gains": keep_gains}
        if tuned is not None:
            data["tuned"] = rms["identified, tuned gains"].tolist()
        return Outcome("validate", True, lines, data)

    # ------------------------------------------------------------------ 6. profile

    def _profile(self) -> Outcome:
        validated = self._needs("validate")
        identified = self._identified() if validated["better"] else None
        keep = validated.get("keep_gains") or []
        keep = [bool(keep)] * self.robot.nq if isinstance(keep, bool) else [bool(k) for k in keep]  # older state files
        gains = None
        if any(keep):
            file_gains = gains_matrix(self.robot.params)
            gains = np.where(np.array(keep)[:, None], np.array(self.found["tune"]["gains"]), file_gains)
        profile = ArmProfile.new(
            self.robot, "manip bringup", identified=identified, gains=gains, hello=hello_of(self.arm)
        )
        saved = profile.save(self.profile_path)
        lines = [f"wrote {saved.path}; against the parameter file:"] + [
            line.strip() for line in saved.diff(self.robot.params)
        ]
        if gains is None:
            lines.append("PID gains: the parameter file's")
        else:
            self.arm.set_gains(gains)
            lines.append("PID gains: the tuned ones; the device now runs on them (every command sends them again)")
        hold = saved.hold_model(self.robot.params)
        if hold is not None:
            self.arm.set_hold_model(hold)
            lines.append(
                "the device now holds with the identified gravity (until it powers up; every command sends it "
                "again): "
                + ", ".join(f"a{k} {a:.4g}, b{k} {b:.4g} N m" for k, (a, b) in enumerate(zip(hold.sin, hold.cos), 1))
            )
        return Outcome("profile", True, lines, {"path": str(saved.path)})


def fitted_mismatch(robot: Robot, identified) -> tuple[Mismatch, list[str]]:
    """How the identified arm differs from its parameter file, as the simulated plant's
    :class:`~manip.sim.plant.Mismatch` (least-squares factors, each within FIT_RANGE): the
    mass from the gravity at sample poses, the inertia from the mass matrix there (the rotors'
    included), the friction from the viscous and Coulomb terms, and the column's spring as
    identified. With the lines that say so."""

    def factor(found, nominal) -> float:
        found, nominal = np.ravel(found), np.ravel(nominal)
        k = float(found @ nominal / (nominal @ nominal)) if nominal @ nominal > 0 else 1.0
        return float(np.clip(k, *FIT_RANGE))

    plant = Plant.build(robot.params)
    poses = np.array(GRAVITY_POSES)
    mass = factor(identified.gravity(poses), [robot.gravity(q) for q in poses])
    # M(q), the rotors' inertia included: the identified one's columns are its torque at rest
    # for a unit acceleration, less its torque at rest (gravity and springs)
    eye, zero = np.eye(robot.nq), np.zeros(robot.nq)
    found_m = [
        identified.torque(np.tile(q, (robot.nq, 1)), np.zeros((robot.nq, robot.nq)), eye)
        - identified.torque(q, zero, zero)
        for q in poses
    ]
    inertia = factor(found_m, [robot.mass_matrix(q, armature=True) for q in poses])
    friction = factor(
        np.concatenate([identified.viscous, identified.coulomb]),
        np.concatenate([plant.P[ROW_VISCOUS], plant.P[ROW_COULOMB]]),
    )
    spring = float(max(identified.stiffness[0], 0.0))
    rest = float(-identified.spring_offset[0] / spring) if spring > 0 else 0.0
    mismatch = Mismatch(mass=mass, inertia=inertia, friction=friction, cable_spring=spring, cable_rest=rest)
    return mismatch, [f"the arm, as identification found it: {mismatch.describe()} (against its parameter file)"]


def _hello_dict(hello: Hello) -> dict:
    return device_fields(hello)


def _move_duration(robot: Robot, start: np.ndarray, goal: np.ndarray) -> float:
    """[s] of a quintic move at a quarter of the slowest joint's velocity limit at its peak
    (1 s at least)."""
    return max(1.0, 1.875 * float(np.abs(goal - start).max()) / (0.25 * robot.params.velocity_limits.min()))


def _pulse(arm: Arm, joint: int, volts: float, period: float = 0.005) -> tuple[np.ndarray, float]:
    """Open loop from where the arm is: the voltage that holds it there (the device's, when
    it holds the arm; else the model's gravity voltage), following the model's gravity as
    it moves, plus ``volts`` on ``joint`` for PULSE_S, then COAST_S more; once the joint is
    PULSE_WINDOW away, no voltage on it at all (its back-EMF and friction brake it).
    The displacement (n,) [rad] it made, and the time [s] from the pulse's start to 90 % of
    the joint's displacement (its encoder's scale does not change it)."""
    model_gravity = HoldingVoltage(arm.params)
    offset = _holding_offset(arm, model_gravity)

    def gravity(q: np.ndarray) -> np.ndarray:
        return model_gravity(q) + offset

    state = arm.enable(Mode.DIRECT)
    q0, t0 = state.q.copy(), state.time
    pulsing, released = True, False
    times, travel = [], []
    while state.time - t0 < PULSE_S + COAST_S:
        if state.time - t0 >= PULSE_S:
            pulsing = False
        if abs(state.q[joint] - q0[joint]) > PULSE_WINDOW:  # too far: no voltage on it at all
            pulsing, released = False, True  # (a reversed motor turns any voltage against it)
        u = gravity(state.q)
        if pulsing:
            u[joint] += volts
        if released:
            u[joint] = 0.0
        _, state = arm.drive(u)
        arm.clock.sleep_until(arm.clock.now() + period)
        times.append(state.time - t0)
        travel.append(abs(state.q[joint] - q0[joint]))
    moved = state.q - q0
    t90 = times[int(np.argmax(np.array(travel) >= 0.9 * abs(moved[joint])))]
    return moved, float(t90)


def _holding_offset(arm: Arm, model_gravity, samples: int = 20) -> np.ndarray:
    """[V] (n,) what the device's hold applies beyond the model's gravity voltage (an arm
    heavier than its file, a cable's spring), the mean over ``samples`` readings; zeros when
    nothing holds the arm (a new arm, its drives off: it hangs where gravity pulls least)."""
    state = arm.read_state()
    held = state.enabled and state.flags & Flag.STREAMING and not state.buffer_level
    if not held:
        return np.zeros(arm.params.n_joints)
    readings = []
    for _ in range(samples):
        readings.append(state.u - model_gravity(state.q))
        arm.clock.sleep_until(arm.clock.now() + 0.002)
        state = arm.read_state()
    return np.mean(readings, axis=0)


def _calibrated_pulse(params, q0: np.ndarray, joint: int) -> tuple[float, np.ndarray, float]:
    """The smallest pulse voltage [V] the model (the nominal simulated arm, at rest at ``q0``)
    says moves ``joint`` PULSE_TARGET (from 0.5 V up, x1.4 a step, a third of the supply at
    most), the displacement (n,) [rad] it makes and its time to 90 % of it [s]."""
    supply = params.control.supply_voltage
    volts = 0.5
    while True:
        with SimArm(params, q0=q0, held=False) as trial:
            moved, t90 = _pulse(trial, joint, volts)
        if abs(moved[joint]) >= PULSE_TARGET or volts * 1.4 > supply / 3:
            return volts, moved, t90
        volts *= 1.4
