"""The movement library, teaching and scripted playback."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

from manip.arm.simulated import SimArm
from manip.movements.library import Library, Movement, MovementError, Waypoint, dump, plan
from manip.movements.playback import PlayStep, WaitStep, play, read_script
from manip.movements.teach import Teacher, filtered_path, free_drive, thin
from manip.run.runner import RunControl


@pytest.fixture
def lib(robot, tmp_path):
    return Library(robot.params, tmp_path / "movements")


def square(robot, name="mine"):
    return Movement(
        name,
        "manip3",
        robot.joint_names,
        waypoints=(Waypoint((0, 0, 0), 0.0), Waypoint((0.3, 0.5, -0.4), 2.0, 0.5), Waypoint((0, 0, 0), 2.0)),
    )


def test_demos_are_shipped_and_plan_within_the_limits(robot, lib):
    movements, problems = lib.scan()
    assert {"demo_square", "demo_pick_place", "demo_wave"} <= set(movements) and problems == []
    for m in movements.values():
        plan(m, robot).check(robot.params)
    draw = plan(movements["demo_square"], robot)
    z = robot.fk(draw.q)[:, 2]
    drawing = (draw.t >= 1.3) & (draw.t <= draw.duration - 1.0)  # after hovering and lowering, before lifting
    assert np.abs(z[drawing] - 0.27).max() < 1e-9  # the pen stays on the tablet
    assert np.abs(z[[0, -1]] - 0.30).max() < 1e-9  # and hovers 30 mm above it before and after


def test_the_demos_pass_the_collision_check_from_the_hanging_pose_and_from_ready(robot, lib):
    from manip.model.collision import CollisionModel
    from manip.run.runner import RunOptions
    from manip.run.timeline import ease_in

    model = CollisionModel.of(robot)
    speed = RunOptions().ease_in_speed
    for name in ("demo_square", "demo_pick_place", "demo_wave"):
        trajectory = plan(lib.load(name), robot)
        assert model.check_trajectory(trajectory) is None, name
        via_ready = ease_in(np.zeros(3), ease_in(np.array(model.world.ready), trajectory, speed), speed)
        assert model.check_trajectory(via_ready, coming_back=True) is None, name
    # the pen touches the tablet on purpose while drawing, within the pen's give
    square_plan = plan(lib.load("demo_square"), robot)
    d = model.distances(square_plan.q)
    pen_tablet = model.pairs.index(next(p for p in model.pairs if str(p) == "pen and tablet"))
    assert -0.003 <= d[:, pen_tablet].min() < 0.0005


def test_save_load_round_trip_and_management(robot, lib, tmp_path):
    m = square(robot)
    path = lib.save(m)
    assert path.read_text().startswith("schema_version: 1")
    loaded = lib.load("mine")
    assert loaded.waypoints == m.waypoints and loaded.taught == "waypoints"
    with pytest.raises(MovementError, match="exists already"):
        lib.save(m)
    lib.rename("mine", "mine2")
    lib.duplicate("mine2", "mine3")
    assert {"mine2", "mine3"} <= set(lib.names()) and "mine" not in lib.names()
    with pytest.raises(MovementError, match="confirmation"):
        lib.erase("mine2")
    lib.erase("mine2", confirm=True)
    exported = lib.export("mine3", tmp_path)
    other = Library(robot.params, tmp_path / "elsewhere")
    other.import_file(exported, "copied")
    assert other.load("copied").waypoints == m.waypoints
    with pytest.raises(MovementError, match="shipped demo"):
        lib.erase("demo_wave", confirm=True)
    with pytest.raises(MovementError, match="not a usable movement name"):
        lib.save(square(robot, "../evil"))


def test_importing_a_taken_name_asks_and_never_replaces_a_demo(robot, lib, tmp_path):
    from manip.movements.library import DEMO_DIR

    demo = DEMO_DIR / "demo_pick_place.yaml"
    with pytest.raises(MovementError, match="shipped demo named 'demo_pick_place' exists already"):
        lib.import_file(demo)
    with pytest.raises(MovementError, match="shipped demo"):
        lib.import_file(demo, existing="replace")  # not even when asked
    assert not (lib.folder / "demo_pick_place.yaml").exists()
    kept = lib.import_file(demo, existing="keep_both")
    assert kept.name == "demo_pick_place_2.yaml" and lib.load("demo_pick_place").is_demo
    assert lib.import_file(demo, existing="keep_both").name == "demo_pick_place_3.yaml"
    # a user's own movement: refused by default, replaced or kept beside on request
    lib.save(square(robot))
    other = square(robot)
    other = Movement(other.name, other.robot, other.joints, waypoints=other.waypoints[:2])
    source = tmp_path / "mine.yaml"
    source.write_text(dump(other))
    with pytest.raises(MovementError, match="exists already: keep both, or import under another name, or replace"):
        lib.import_file(source)
    assert len(lib.load("mine").waypoints) == 3
    lib.import_file(source, existing="replace")
    assert len(lib.load("mine").waypoints) == 2
    assert lib.import_file(source, existing="keep_both").name == "mine_2.yaml"
    with pytest.raises(MovementError, match="shipped demo"):
        lib.save(square(robot, "demo_wave"))  # no user movement takes a demo's name
    with pytest.raises(MovementError, match="shipped demo"):
        lib.rename("mine", "demo_wave")


def test_a_movement_the_player_would_refuse_is_not_imported_and_is_marked_in_the_list(robot, lib, tmp_path, capsys):
    """Issue 27, 4.4: `library import` took a movement that `play` then refused (2.5 rad in
    1e-9 s): the library's check is the player's."""
    from manip_apps import cli

    jump = Movement(
        "jump", "manip3", robot.joint_names, waypoints=(Waypoint((0, 0, 0), 0.0), Waypoint((2.5, 0, 0), 1e-9))
    )
    source = tmp_path / "jump.yaml"
    source.write_text(dump(jump))
    with pytest.raises(MovementError, match="cannot be played, so it is not imported: .*limit exceeded"):
        lib.import_file(source)
    assert not lib.exists("jump")
    (lib.folder / "jump.yaml").parent.mkdir(parents=True, exist_ok=True)
    (lib.folder / "jump.yaml").write_text(dump(jump))  # put there by hand
    assert cli.main(["library", "list", "--library", str(lib.folder)]) == 0
    assert "jump: cannot be played: velocity limit exceeded" in capsys.readouterr().err


def test_saved_and_exported_files_follow_the_umask(robot, lib, tmp_path):
    old = os.umask(0o022)
    try:
        path = lib.save(square(robot))
        assert (path.stat().st_mode & 0o777) == 0o644
        os.umask(0o077)
        exported = lib.export("mine", tmp_path / "out.yaml")
        assert (exported.stat().st_mode & 0o777) == 0o600
        os.chmod(exported, 0o640)
        lib.export("mine", exported)  # replacing a file keeps its mode
        assert (exported.stat().st_mode & 0o777) == 0o640
    finally:
        os.umask(old)


def test_saves_are_atomic(robot, lib, monkeypatch):
    lib.save(square(robot))
    before = (lib.folder / "mine.yaml").read_text()
    import manip.files as L

    def crash(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(L.os, "fsync", crash)
    with pytest.raises(OSError):
        lib.save(square(robot), overwrite=True)
    assert (lib.folder / "mine.yaml").read_text() == before  # the old file is whole
    assert [p.name for p in lib.folder.iterdir()] == ["mine.yaml"]  # no temporary left


BAD = [
    ("duration: 2.0\n  dwell: 0.5", "duration: 0.0\n  dwell: 0.5", "waypoints[1].duration", "strictly increase"),
    ("robot: manip3", "robot: other_arm", "robot", "this robot is 'manip3'"),
    ("joints: [column, shoulder, elbow]", "joints: [a, b, c]", "joints", "expected the joints"),
    ("q: [0.3, 0.5, -0.4]", "q: [0.3, 2.5, -0.4]", "waypoints[1].q[1]", "outside its limits"),
    ("q: [0.3, 0.5, -0.4]", "q: [0.3, .nan, -0.4]", "waypoints[1].q[1]", "finite"),
    ("taught: waypoints", "taught: waypoints\ncolour: blue", "colour", "unknown key"),
]


@pytest.mark.parametrize("old,new,key,message", BAD, ids=[b[2] for b in BAD])
def test_bad_files_name_file_key_and_problem_without_hiding_the_others(robot, lib, old, new, key, message):
    lib.save(square(robot, "good"))
    text = dump(square(robot, "bad"))
    assert old in text, text
    lib.folder.joinpath("bad.yaml").write_text(text.replace(old, new))
    movements, problems = lib.scan()
    assert "good" in movements and "bad" not in movements
    assert (
        len(problems) == 1
        and "bad.yaml" in problems[0].message
        and key in problems[0].message
        and message in problems[0].message
    )
    with pytest.raises(MovementError, match=message):
        lib.load("bad")


def test_teach_by_jogging_and_replay_tracks_within_2_mrad(robot, lib):
    with SimArm(robot.params) as arm:
        teacher = Teacher(arm, robot)
        teacher.capture()
        teacher.jog_joint(1, 1.0)
        teacher.jog_joint(2, -1.2)  # bend the elbow: Cartesian jogs need a bent arm
        teacher.jog_tool(0, 0.03)
        teacher.capture(dwell=0.3)
        teacher.jog_joint(0, -0.4)
        teacher.jog_tool(2, -0.03)
        teacher.capture()
        taught = teacher.movement("taught", "jogged")
        lib.save(taught)
        from manip.movements.playback import play_movement

        outcome = play_movement(lib.load("taught"), arm, robot, controller="ff", log=False)
    assert outcome.result.completed
    rms = np.sqrt(outcome.result.mse)
    assert (rms < 2e-3).all(), rms


def test_teaching_speed_is_capped_at_the_tool(robot):
    with SimArm(robot.params, q0=[0.0, 1.2, -0.6]) as arm:
        teacher = Teacher(arm, robot, tool_speed=0.1)
        result = teacher.jog_joint(0, 1.0)
        assert result.completed
        q = result.q
        t = result.t
        tool = robot.fk(q)
        speed = np.linalg.norm(np.diff(tool, axis=0), axis=1) / np.diff(t)
        assert speed.max() < 0.1 * 1.15  # the tool stayed under the cap (measured, with tracking)


def test_cartesian_jog_from_a_stretched_arm_is_refused(robot):
    from manip.motion.trajectory import TrajectoryError

    with SimArm(robot.params, q0=[0.0, 0.6, 0.0]) as arm:  # elbow straight: a singularity
        with pytest.raises(TrajectoryError, match="singularity|not reachable"):
            Teacher(arm, robot).jog_tool(0, -0.02)


def test_recording_is_filtered_and_thinned(robot):
    with SimArm(robot.params) as arm:
        teacher = Teacher(arm, robot)
        teacher.start_recording()
        teacher.jog_joint(1, 0.5)
        teacher.jog_joint(2, -0.4)
        path = teacher.stop_recording(rate=100.0)
    assert path.q.shape[1] == 3 and len(path.q) > 100
    waypoints = thin(path, tolerance=0.01)
    assert 2 <= len(waypoints) < 15
    m = Movement("recorded", "manip3", robot.joint_names, "recording", path=path)
    traj = plan(m, robot)
    traj.check(robot.params)
    assert np.abs(traj.q[-1] - path.q[-1]).max() < 1e-6


def test_filter_removes_the_encoder_staircase_without_delay():
    from manip.movements.teach import Recording

    rng = np.random.default_rng(4)
    t = np.arange(0.0, 3.0, 0.01)
    truth = np.column_stack([0.5 * np.sin(1.5 * t), 0.3 * (1 - np.cos(t)), -0.2 * t])
    resolution = 2 * np.pi / 63488  # manip3's encoders
    readings = np.round(truth / resolution) * resolution + rng.normal(0, 5e-4, truth.shape)  # encoder + noise
    rec = Recording(list(t), list(readings))
    path = filtered_path(rec, rate=100.0, cutoff=4.0)
    raw_error = np.sqrt(np.mean((readings - truth) ** 2))
    filtered_error = np.sqrt(np.mean((path.q - truth) ** 2))
    interior = np.sqrt(np.mean((path.q - truth)[20:-20] ** 2))  # 0.2 s from the ends: no edge transient
    assert interior < raw_error / 3, (interior, raw_error)
    assert filtered_error < raw_error / 1.8, (filtered_error, raw_error)
    lag = np.argmax(np.correlate(path.q[:, 0] - path.q[:, 0].mean(), truth[:, 0] - truth[:, 0].mean(), "full")) - (
        len(t) - 1
    )
    assert lag == 0  # zero-phase: no delay


def test_free_drive_holds_the_weight_and_follows_a_hand(robot):
    with SimArm(robot.params, q0=[1.5, 0.8, -0.5]) as arm:  # turned away from the tablet
        control = RunControl()
        states = free_drive(arm, robot, control, duration=0.5)
        held = states[-1].q
        assert np.abs(held - [1.5, 0.8, -0.5]).max() < 0.01  # the arm does not sag
        arm.push([0.0, 1.5, 0.0])  # a hand lifts the upper arm
        moved = free_drive(arm, robot, control, duration=0.5)[-1].q
        assert moved[1] > held[1] + 0.05


def test_free_drive_reports_the_nearest_bodies_and_the_device_stops_a_hand_that_pushes_into_the_tablet(robot):
    """Free-drive hears the nearest pair at 20 Hz and whether it is too close; the device's
    own keep-out stops a hand pushing the tool up into the tablet (and holds the arm)."""
    heard = []
    with SimArm(robot.params, q0=[0.0, 0.5, -0.4]) as arm:  # the tool 3 cm in front of the stand
        control = RunControl()
        free_drive(arm, robot, control, duration=0.3, on_clearance=lambda *seen: heard.append(seen))
        assert len(heard) >= 4 and "tablet" in heard[-1][0] and not heard[-1][2]
        arm.push([0.0, 2.0, 0.0])  # a hand swings the arm out and up, into the tablet
        free_drive(arm, robot, control, duration=1.0)
        state = arm.read_state()
        assert state.stopped and "keep-out" in state.stop_cause and "tablet" in state.stop_cause


def test_playback_script_and_python_api(robot, tmp_path, monkeypatch):
    monkeypatch.setenv("MANIP_LOGS", str(tmp_path / "logs"))
    script = tmp_path / "show.yaml"
    script.write_text(
        yaml.safe_dump(
            {
                "schema_version": 1,
                "steps": [
                    {"play": "demo_wave", "speed": 1.5},
                    {"wait": 0.2},
                    {"repeat": 2, "steps": [{"play": "demo_wave", "controller": "ff"}]},  # the older word
                ],
            }
        )
    )
    assert read_script(script) == [
        PlayStep("demo_wave", speed=1.5),
        WaitStep(0.2),
        PlayStep("demo_wave", controller="dynamic"),
        PlayStep("demo_wave", controller="dynamic"),
    ]
    results = play(script=script, library=tmp_path / "lib")
    assert len(results) == 3 and all(r.result.completed for r in results)
    assert results[0].result.log_path.is_file()
    one_word = tmp_path / "one_word.yaml"  # every command's words: none | static | dynamic
    one_word.write_text("schema_version: 1\nsteps:\n  - play: demo_wave\n    feedforward: static\n")
    assert read_script(one_word) == [PlayStep("demo_wave", controller="static")]
    one_word.write_text("schema_version: 1\nsteps:\n  - play: demo_wave\n    feedforward: ff\n")
    with pytest.raises(MovementError, match="feedforward"):
        read_script(one_word)
    bad = tmp_path / "bad.yaml"
    bad.write_text("schema_version: 1\nsteps:\n  - dance: demo_wave\n")
    with pytest.raises(MovementError, match=r"steps\[0\]"):
        read_script(bad)
    with pytest.raises(MovementError, match="no movement named 'nope'"):
        play("nope", library=tmp_path / "lib")


@pytest.mark.slow
def test_play_and_library_commands(tmp_path):
    env = dict(os.environ, MANIP_LIBRARY=str(tmp_path / "lib"), MANIP_LOGS=str(tmp_path / "logs"))
    run = lambda *a: subprocess.run(
        [sys.executable, "-m", "manip_apps.cli", *a], capture_output=True, text=True, env=env, timeout=120
    )  # noqa: E731
    out = run("play", "demo_wave", "--fast")
    assert (
        out.returncode == 0
        and "demo_wave: completed" in out.stdout
        and "RMS tracking error" in out.stdout
        and "log:" in out.stdout
    )
    assert "demo_square" in run("library", "list").stdout
    assert run("library", "duplicate", "demo_wave", "wave2").returncode == 0
    assert "name: wave2" in run("library", "show", "wave2").stdout
    assert run("library", "erase", "wave2").returncode == 2  # no terminal to confirm on
    assert run("library", "erase", "wave2", "--yes").returncode == 0


def test_a_recording_too_long_to_read_back_is_refused_before_anything_is_written(robot, lib):
    """Issue 27 §4.2: the loader's cap (1 MiB, about 5 minutes of a 100 Hz recording) is
    what the tools read in seconds; saving past it would leave a file that cannot be read."""
    from manip.movements.library import RecordedPath

    t = np.arange(0.0, 8 * 60.0, 0.01)  # 8 minutes at 100 Hz
    q = np.column_stack([0.3 * np.sin(0.2 * t), 0.5 + 0.3 * np.sin(0.3 * t), -0.5 + 0.2 * np.sin(0.5 * t)])
    long = Movement("long", "manip3", robot.joint_names, taught="recording", path=RecordedPath(100.0, q))
    with pytest.raises(MovementError, match=r"more than a movement may be \(1 MiB.*shorter parts"):
        lib.save(long)
    assert not list(lib.folder.glob("*")) if lib.folder.exists() else True
    short = Movement("short", "manip3", robot.joint_names, taught="recording", path=RecordedPath(100.0, q[:5000]))
    assert lib.load(lib.save(short).stem).path.q.shape == (5000, 3)


def test_a_run_the_arm_refused_says_no_cycle_ran_not_nan():
    """Issue 40, 6: `manip play` of a run the arm refused printed "RMS tracking error: column
    nan mrad ..."; it now says that no cycle ran (and the command exits non-zero, as for any
    run that did not complete)."""
    from manip.movements.playback import PlayResult
    from manip.run.runner import RunResult

    empty = np.zeros((0, 3))
    refused = RunResult(
        False, "the arm refused a command: setpoint due 0.501 s in the past", None, np.zeros(0), empty, empty, empty
    )
    text = PlayResult("demo_wave", refused).summary(["column", "shoulder", "elbow"])
    assert "nan" not in text.lower() and "No cycle ran" in text and "stopped: the arm refused" in text
