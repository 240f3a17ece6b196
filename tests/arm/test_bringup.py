"""``manip bringup`` (issue 24, 1) on the simulated arm: a new arm's wiring faults are found
and refused before any loop closes on them; an arm heavier, more inert and with more
friction than its file, with a cable on its column, is identified (the spring found when
a fit without it is not physical), validated and profiled, after which it tracks within
2x the nominal arm's RMS."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from manip.arm.profile import choose, default_path
from manip.arm.protocol import Flag
from manip_apps import cli

MISMATCH = ["--mass", "1.15", "--inertia", "1.15", "--friction", "1.3", "--cable-spring", "1.5"]


@pytest.fixture
def config(tmp_path, monkeypatch):
    monkeypatch.setenv("MANIP_CONFIG", str(tmp_path / "config"))
    monkeypatch.setenv("MANIP_LOGS", str(tmp_path / "logs"))
    return tmp_path / "config"


@pytest.mark.parametrize(
    "fault, joint, says",
    [
        (["--reverse-encoder", "shoulder"], "shoulder", "WRONG WAY: its motor or its encoder is reversed"),
        (["--reverse-motor", "elbow"], "elbow", "WRONG WAY: its motor or its encoder is reversed"),
        (["--encoder-scale", "column=4"], "column", "its encoder does not count 63488 per revolution"),
    ],
)
def test_a_miswired_joint_is_refused_before_any_loop_closes_on_it(robot, config, capsys, fault, joint, says):
    assert cli.main(["bringup", "--fast", "--yes", *fault]) == 1
    out = capsys.readouterr().out
    line = next(line for line in out.splitlines() if line.strip().startswith(f"{joint}:"))
    assert says in line, line
    others = [
        line
        for line in out.splitlines()
        if line.strip().startswith(("column:", "shoulder:", "elbow:")) and joint not in line
    ]
    assert len(others) == 2 and all("the right way" in line for line in others), others
    assert "drives off" in out and "REFUSED at wiring" in out and "bring-up not done" in out
    assert not default_path("manip3").exists()  # nothing written
    assert "== gravity" not in out  # nothing more ran


@pytest.mark.parametrize(
    "fault, refused, says",
    [
        (["--friction", "3"], ("column", "shoulder", "elbow"), "less and stopped sooner than its model"),
        (["--mass", "2", "--inertia", "2"], ("elbow",), "less and stopped sooner than its model"),
        (["--encoder-scale", "shoulder=0.25"], ("shoulder",), "its encoder does not count 63488 per revolution"),
        (["--encoder-scale", "elbow=0.125"], ("elbow",), "its encoder does not count 63488 per revolution"),
    ],
)
def test_a_joint_that_moves_too_little_is_told_an_encoders_scale_from_a_heavier_stickier_arm(
    robot, config, capsys, fault, refused, says
):
    """Issue 40, 4: an arm with 3x its file's friction, or twice its masses, was refused at
    wiring with "correct encoder_resolution", the wrong fix. A wrong scale shrinks the reading
    and keeps the motion's timing; more friction or mass changes the timing (a pulse reaches 90 %
    of its travel in 0.48-0.78x the model's time, against 0.91-1.00 for a wrong scale)."""
    assert cli.main(["bringup", "--fast", "--yes", *fault]) == 1
    out = capsys.readouterr().out
    assert "REFUSED at wiring" in out and "drives off" in out
    for joint in refused:
        line = next(line for line in out.splitlines() if line.strip().startswith(f"{joint}:"))
        assert says in line, line
        scale = "encoder does not count" in says
        assert ("correct encoder_resolution" in line) == scale, line  # the fix named only for a scale
        assert ("before encoder_resolution" in line) != scale, line  # else named last, to check after


@pytest.mark.parametrize(
    "joint, refused_at",
    [("shoulder", "gravity"), ("elbow", "gravity"), pytest.param("column", "identify", marks=pytest.mark.slow)],
)
def test_an_encoder_counting_twice_is_refused_and_named(robot, config, capsys, joint, refused_at):
    """Issue 24 §1.2: a x2 encoder moves a pulse 1.6-2.0x the model's, inside what the wiring
    step lets pass (a freer arm's); the gravity step (shoulder, elbow: half the holding voltage)
    or the fit (the column carries no weight) refuses the arm, and the refusal names the
    encoder the wiring step read as moving too far, not only the masses."""
    assert cli.main(["bringup", "--fast", "--yes", "--encoder-scale", f"{joint}=2"]) == 1
    out = capsys.readouterr().out
    assert f"REFUSED at {refused_at}" in out and not default_path("manip3").exists()
    assert f"{joint} moved" in out and "its encoder may count twice what the file says" in out, out


@pytest.mark.slow
def test_the_wiring_step_through_the_emulator_keeps_the_link_alive_and_ends_held(emulator, config, capsys):
    """Over a port the device runs on its own clock: between two joints' pulses the arm is in
    direct mode, and a host that stopped sending to plan the next pulse (it did, for
    seconds) had the watchdog cut the drives. Each pulse is planned first; the step ends
    with the device holding the arm."""
    from manip.arm.serial_arm import SerialArm
    from manip.model.params import load_params

    port, _ = emulator
    assert cli.main(["bringup", "--port", port, "--yes", "--step", "link", "--step", "wiring"]) == 0, (
        capsys.readouterr()
    )
    out = capsys.readouterr().out
    assert out.count("the right way") == 3 and "the device holds the arm" in out
    with SerialArm(port, load_params("manip3")) as arm:
        state = arm.read_state()
        assert state.enabled and not state.stopped and state.flags & Flag.STREAMING


def test_bringup_asks_before_it_moves_and_a_no_moves_nothing(robot, config, capsys, monkeypatch):
    monkeypatch.setattr("sys.stdin.isatty", lambda: False)
    assert cli.main(["bringup", "--fast"]) == 1
    out = capsys.readouterr().out
    assert "not a terminal to ask on" in out and "skipped: not confirmed" in out and "moved it" not in out


def test_a_step_that_needs_an_earlier_one_says_so(robot, config, capsys):
    assert cli.main(["bringup", "--fast", "--yes", "--step", "validate"]) == 2
    assert "needs what the identify step finds" in capsys.readouterr().err


@pytest.mark.slow
def test_bringup_of_a_mismatched_arm_writes_a_profile_that_tracks_like_the_nominal_arm(
    robot, config, capsys, tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["play", "demo_square", "--fast", "--profile", "none"]) == 0
    nominal = _rms(capsys.readouterr().out)

    # a 10 s excitation: the default 20 s took 79 s beside busy loops
    assert cli.main(["bringup", "--fast", "--yes", "--excitation", "10", *MISMATCH]) == 0
    out = capsys.readouterr().out
    assert "bring-up done" in out
    found = json.loads((config / "profiles" / "manip3.bringup.json").read_text())
    shoulder = [pose[1] for pose in found["gravity"]["ratios"]]
    assert all(1.05 < r < 1.3 for r in shoulder), shoulder  # the arm is 15 % heavier than its file
    assert found["identify"]["springs"] == ["column"] and re.search(
        r"without a spring: column: (viscous|Coulomb) friction -", out
    )
    before, after = np.array(found["validate"]["before"]), np.array(found["validate"]["after"])
    assert (after < before / 5).all(), (before, after)
    arm = found["tune"]["arm"]  # the arm the gains were tuned on: what identification found
    assert 1.05 < arm["mass"] < 1.3 and 1.05 < arm["inertia"] < 1.3 and 1.1 < arm["friction"] < 1.5, arm
    assert 1.2 < arm["cable_spring"] < 1.8, arm
    # issue 40, 4: the tuned gains are kept per joint, only where they track better on that joint
    validate = found["validate"]
    keep = validate["keep_gains"]
    assert "with the tuned gains:" in out and len(keep) == 3
    assert all(t < a for t, a, k in zip(validate["tuned"], validate["after"], keep) if k)
    assert all(t >= a for t, a, k in zip(validate["tuned"], validate["after"], keep) if not k)
    profile = choose(robot, None)
    assert profile is not None and profile.identified is not None and profile.device["counts_per_rev"] == [63488] * 3
    file_gains = np.array([[j.pid.kp, j.pid.ki, j.pid.kd] for j in robot.params.joints])
    kept = profile.gains if profile.gains is not None else file_gains
    for j, k in enumerate(keep):
        expected = np.array(found["tune"]["gains"])[j] if k else file_gains[j]
        assert np.allclose(kept[j], expected), (j, k, kept[j], expected)

    assert cli.main(["play", "demo_square", "--fast", *MISMATCH]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"arm profile {default_path('manip3')}")
    assert (_rms(out) <= 2.0 * nominal).all(), (_rms(out), nominal)


def _rms(out: str) -> np.ndarray:
    line = next(line for line in out.splitlines() if "RMS tracking error" in line)
    return np.array([float(part.split()[-2]) for part in line.split(":", 1)[1].split(",")])


@pytest.mark.parametrize("step", ["gravity", "identify"])
def test_a_later_step_checks_the_wiring_again_before_it_moves(robot, config, capsys, step):
    """Issue 40, 4: `--step identify` reused the saved wiring finding without looking at the
    arm: on an arm whose elbow encoder was reversed since, it ran the direct-mode excitation,
    stopped on a 0.502 rad tracking error and left the elbow at -14.9 rad, drives on. A step
    run on its own now checks each joint's sign first, and refuses with the drives off."""
    assert cli.main(["bringup", "--fast", "--yes", "--step", "link", "--step", "wiring"]) == 0
    capsys.readouterr()
    assert cli.main(["bringup", "--fast", "--yes", "--step", step, "--reverse-encoder", "elbow"]) == 1
    out = capsys.readouterr().out
    assert "found by an earlier run: each joint's sign is checked again first" in out
    elbow = next(line for line in out.splitlines() if line.strip().startswith("elbow:"))
    assert "WRONG WAY" in elbow
    assert f"REFUSED at {step}" in out and "drives off" in out
    assert "excitation:" not in out and "held at" not in out  # nothing of the step itself ran
    # the same step on the arm as it was wired passes its check and goes on
    if step == "gravity":
        assert cli.main(["bringup", "--fast", "--yes", "--step", step]) == 0
        out = capsys.readouterr().out
        assert out.count("the right way") == 3 and "held at" in out


@pytest.mark.slow
def test_a_fit_of_a_log_that_is_not_one_arms_excitation_is_refused(robot, tmp_path, capsys):
    """Issue 40, 4: a resumed identify step fitted a log with a residual of 1.13 N m (0.0024 in
    one go), an elbow viscous friction of -0.247 +- 0.245 N m s/rad, and bring-up wrote a
    profile no command could then read. A fit is now held to its residual against the torques
    it explains and to what every command checks a profile by: rows of two arms (the file's
    and one twice as heavy) pooled in one fit are refused, nothing written."""
    from manip.analysis import identify as ident

    logs = []
    for name, mismatch in (("nominal", []), ("heavy", ["--mass", "2"])):
        log = tmp_path / f"{name}.csv"
        assert cli.main(["identify", "--excite", str(log), "--duration", "10", "--profile", "none", *mismatch]) == 0
        logs.append(log)
    capsys.readouterr()
    one = ident.identify_logs(robot, logs[:1])
    assert one.fit_problems() == [] and one.residual_rms < 0.01 * one.torque_rms
    both = ident.identify_logs(robot, logs)
    assert both.fit_problems() and "is not one arm's excitation" in both.fit_problems()[0]
    out = tmp_path / "model.yaml"
    assert cli.main(["identify", *map(str, logs), "--out", str(out)]) == 2
    assert "is not one arm's excitation" in capsys.readouterr().err and not out.exists()


def test_the_gravity_step_from_where_a_drawing_leaves_the_arm_goes_round_the_tablet(robot, tmp_path):
    """Issue 40, 4: from where demo_square leaves the arm (the pen 3 cm above the tablet), on an
    arm of mass x0.9, friction x1.5 and a cable's spring, the gravity step stopped on "the plan:
    collision at t = 1.460 s into the plan: pen and tablet overlap by 3.0 mm": its straight way
    to the first pose dips the pen through the tablet. A step whose way is not clear goes
    through the world's ready pose, saying so."""
    from manip.arm.simulated import SimArm
    from manip.bringup.sequence import Bringup
    from manip.sim import Mismatch

    after_drawing = np.array([-0.231091, 1.542584, -1.571954])  # demo_square's last waypoint
    mismatch = Mismatch(mass=0.9, friction=1.5, cable_spring=0.8)
    said: list[str] = []
    with SimArm(robot.params, q0=after_drawing, mismatch=mismatch, held=False, hold_model=None, gains=None) as arm:
        bringup = Bringup(arm, robot, lambda question: True, said.append, tmp_path / "found.json")
        assert bringup.run(("link", "wiring", "gravity")), "\n".join(said)
    text = "\n".join(said)
    assert "is not clear (collision at t = " in text and "through the ready pose [0.0, 1.4, -2.4] first" in text
    assert "stopped" not in text and "no clear way" not in text and text.count("held at") == 3


def test_a_step_whose_every_way_slides_the_pen_into_the_tablet_lifts_it_first(robot, tmp_path):
    """Where the device stopped demo_square on an arm 15 % heavier than its file (the pen a few
    millimetres above the tablet; `bench/bench_bringup.py` before bring-up), both ways to the
    gravity step's first pose, straight and through the ready pose, brought the forearm or the
    pen into the tablet, and bring-up refused "no clear way". A step that finds no way clear
    from where the arm is lifts the tool straight up first, saying so."""
    from manip.arm.simulated import SimArm
    from manip.bringup.sequence import Bringup
    from manip.model.collision import CollisionModel
    from manip.sim import Mismatch

    stopped = np.array([0.205, 1.311, -0.880])  # where that stop left it, to the millimetre
    pair, distance = CollisionModel.of(robot).closest(stopped)
    assert "tablet" in str(pair) and 0.0 < distance < 0.01, (pair, distance)
    said: list[str] = []
    mismatch = Mismatch(mass=1.15, inertia=1.15, friction=1.3, cable_spring=1.5)
    with SimArm(
        robot.params, q0=stopped, mismatch=mismatch, realtime=False, held=False, hold_model=None, gains=None
    ) as arm:
        bringup = Bringup(arm, robot, lambda question: True, said.append, tmp_path / "found.json")
        assert bringup.run(("link", "wiring", "gravity")), "\n".join(said)
    text = "\n".join(said)
    assert "straight: collision" in text and "through the ready pose: collision" in text, text
    assert "the tool lifted 20 mm first, then straight" in text and text.count("held at") == 3, text


def test_a_step_the_device_stops_says_why_and_the_way_back(robot, tmp_path):
    """The wiring step moves nothing but its open-loop pulses (the encoders are not known to be
    right yet); from a pen pressed 2.5 mm into the tablet a pulse downward is stopped by the
    device's keep-out. Bring-up raised the next command's refusal ("a stop is latched") from
    inside the step; it now refuses the step with the device's cause and the way back."""
    from manip.arm.simulated import SimArm
    from manip.bringup.sequence import Bringup
    from manip.model.collision import CollisionModel
    from manip.sim import Mismatch

    near = np.array([0.205, 1.311, -0.880])
    _, above = CollisionModel.of(robot).closest(near)
    pressed = robot.ik(robot.fk(near) - np.array([0.0, 0.0, above + 0.0025]), q_near=near).q
    said: list[str] = []
    mismatch = Mismatch(mass=1.15, inertia=1.15, friction=1.3, cable_spring=1.5)  # its weight pulls it down
    with SimArm(
        robot.params, q0=pressed, mismatch=mismatch, realtime=False, held=False, hold_model=None, gains=None
    ) as arm:
        bringup = Bringup(arm, robot, lambda question: True, said.append, tmp_path / "found.json")
        assert not bringup.run(("link", "wiring"))
        assert arm.read_state().enabled  # a protective stop: held, drives on
    text = "\n".join(said)
    assert "the device stopped the arm during this step: keep-out: the tool" in text and "tablet" in text, text
    assert "`manip reset`" in text and "REFUSED at wiring" in text, text


@pytest.mark.slow
def test_an_encoder_counting_half_is_named_and_its_joint_kept_within_its_limits(robot, tmp_path):
    """Issue 40, 4: an elbow encoder reading x0.5 passes wiring (0.47x, as an arm with 1.3x
    the friction reads 0.38-0.45) and gravity; the excitation then drove the real elbow to
    -2.578 rad against its -2.6 rad limit, and the refusal blamed "--spring shoulder" alone.
    The pulse's timing tells the two apart (the x0.5 elbow moves in 0.96x the model's time, the
    heavier arm's in 0.85x): a joint read so is excited only within half its limits, where a
    half-counting encoder keeps the joint itself inside them; the refusal names the encoder."""
    from manip.arm.simulated import SimArm
    from manip.bringup.sequence import Bringup
    from manip.sim import Mismatch

    said: list[str] = []
    lowest = [0.0]
    mismatch = Mismatch(encoder_scale=(1.0, 1.0, 0.5))
    with SimArm(robot.params, mismatch=mismatch, realtime=False, held=False, hold_model=None, gains=None) as arm:
        drive = arm.drive

        def watched(u):  # the elbow itself, at every cycle the host drives
            lowest[0] = min(lowest[0], float(arm.true_q[2]))
            return drive(u)

        arm.drive = watched  # type: ignore[method-assign]
        bringup = Bringup(arm, robot, lambda question: True, said.append, tmp_path / "found.json", excitation_s=10.0)
        assert not bringup.run(("link", "wiring", "gravity", "identify")), "\n".join(said)
    text = "\n".join(said)
    assert "REFUSED at" in text
    assert "elbow moved 0.47x the model's in 0.96x its time in the wiring step" in text, text
    assert "its excitation is kept within half its limits" in text
    assert "elbow moved 0.47x the model's in the wiring step: its encoder may count half" in text, text
    lower = robot.params.lower_limits[2]
    assert lowest[0] > lower + 0.25, (lowest[0], lower)  # -2.25 rad; it was -2.578 against -2.6
