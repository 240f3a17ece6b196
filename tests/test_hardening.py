"""Inputs that must not crash, hang, escape or pass silently: names, files, values, sizes, NaN."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from manip.model.dynamics import lagrange
from manip.model.params import ParameterError, load_params
from manip.movements.library import Library, Movement, MovementError, Waypoint, check_name

# --------------------------------------------------------------------------- names


@pytest.mark.parametrize("name", ["../../x/evil", "/tmp/evil", "a/b", "evil\n", "", ".hidden", "a b", "x" * 65, "é"])
def test_a_parameter_file_name_that_is_not_a_name_is_refused(edited_params, name):
    path = edited_params("name: manip3\n", f"name: {json.dumps(name)}\n")  # a YAML double-quoted string
    with pytest.raises(ParameterError, match="name: .*(not a usable name|non-empty string)"):
        load_params(path)


@pytest.mark.parametrize(
    "old,new,key",
    [
        ("  - name: column\n    position_limits", "  - name: 'col/umn'\n    position_limits", "joints[0].name"),
        ("  P3:\n", "  'P3/x':\n", "drives.P3/x"),
        ("  comparison:\n", "  'compar ison':\n", "movements.compar ison"),
    ],
)
def test_every_name_in_a_parameter_file_follows_the_rule(edited_params, old, new, key):
    path = edited_params(old, new)
    with pytest.raises(ParameterError, match="not a usable name") as info:
        load_params(path)
    assert info.value.key == key


def test_generated_code_is_named_by_its_hash_and_read_only_from_its_own_folder(tmp_path, lagrange_cache):
    """A model's cache file is found by the hash of its numbers: whatever the robot is
    called, nothing is written or executed outside the cache folder."""
    params = load_params("manip3")
    cache = lagrange_cache
    model = lagrange.load(params, cache)
    assert model.path.parent == cache and model.path.name == f"model-{lagrange.cache_key(params)}.py"
    # a link planted where the model would be is not followed, and the model is derived again
    model.path.unlink()
    planted = tmp_path / "planted.py"
    planted.write_text("raise SystemExit('foreign code ran')\n")
    model.path.symlink_to(planted)
    again = lagrange.load(params, cache)
    assert again.gravity(np.zeros(3)).shape == (3,)
    assert not model.path.is_symlink() and "foreign" not in model.path.read_text()


def test_movement_names_ending_in_a_newline_are_refused():
    with pytest.raises(MovementError):
        check_name("good\n")


# --------------------------------------------------------------------------- files


def _good(robot, name="good"):
    return Movement(
        name, "manip3", robot.joint_names, waypoints=(Waypoint((0, 0, 0), 0.0), Waypoint((0.3, 0.5, -0.4), 2.0))
    )


def _bad_files(folder: Path) -> dict[str, str]:
    """Every kind of bad file in a movements folder, each with what its error must say."""
    (folder / "binary.yaml").write_bytes(bytes(range(256)) * 4)
    (folder / "nul.yaml").write_text("schema_version: 1\nname: nul\0\n")
    (folder / "nested.yaml").write_text("[" * 50_000)
    os.mkfifo(folder / "fifo.yaml")
    (folder / "zero.yaml").symlink_to("/dev/zero")
    (folder / "folder.yaml").mkdir()
    big = folder / "huge.yaml"
    with open(big, "wb") as handle:
        handle.truncate(17 << 20)  # sparse: 17 MiB of nothing
    return {
        "binary": "not UTF-8",
        "nul": "NUL byte",
        "nested": "nest",  # "nested too deeply", or libyaml's "exceeded maximum nesting depth"
        "fifo": "not a regular file",
        "zero": "not a regular file",
        "folder": "is a folder",
        "huge": "more than a movement may be",
    }


def test_bad_files_in_the_library_are_listed_beside_the_good_ones(robot, tmp_path):
    lib = Library(robot.params, tmp_path / "movements")
    lib.save(_good(robot))
    expected = _bad_files(lib.folder)
    movements, problems = lib.scan()  # returns: the FIFO did not hang it
    assert "good" in movements
    by_stem = {Path(p.file).stem: p.message for p in problems}
    assert set(by_stem) == set(expected)
    for stem, message in expected.items():
        assert message in by_stem[stem], (stem, by_stem[stem])
        assert len(by_stem[stem]) < 300  # the reason, never the file's contents
    assert lib.load("good").name == "good"
    with pytest.raises(MovementError, match="not UTF-8"):
        lib.load("binary")


@pytest.mark.slow
def test_the_cli_lists_and_plays_good_movements_beside_bad_files(tmp_path):
    folder = tmp_path / "lib"
    folder.mkdir()
    _bad_files(folder)
    env = dict(os.environ, MANIP_LIBRARY=str(folder), MANIP_LOGS=str(tmp_path / "logs"))
    run = lambda *a: subprocess.run(
        [sys.executable, "-m", "manip_apps.cli", *a], capture_output=True, text=True, env=env, timeout=120
    )  # noqa: E731
    listed = run("library", "list")
    assert listed.returncode == 0 and "demo_wave" in listed.stdout, listed.stderr
    assert "nested.yaml" in listed.stdout + listed.stderr and "Traceback" not in listed.stderr
    shown = run("library", "show", "demo_wave")
    assert shown.returncode == 0 and "name: demo_wave" in shown.stdout
    bad = run("library", "show", "zero")
    assert bad.returncode != 0 and "not a regular file" in bad.stderr and "Traceback" not in bad.stderr


@pytest.mark.parametrize(
    "kind,reader",
    [
        ("parameter file", lambda path: load_params(path)),
        (
            "play script",
            lambda path: __import__("manip.movements.playback", fromlist=["read_script"]).read_script(path),
        ),
    ],
)
def test_every_reader_refuses_special_and_oversized_files(tmp_path, kind, reader):
    os.mkfifo(tmp_path / "fifo.yaml")
    (tmp_path / "zero.yaml").symlink_to("/dev/zero")
    with open(tmp_path / "huge.yaml", "wb") as handle:
        handle.truncate(2 << 20)
    for name, message in (
        ("fifo", "not a regular file"),
        ("zero", "not a regular file"),
        ("huge", f"more than a {kind} may be"),
    ):
        with pytest.raises(ParameterError, match=message):
            reader(tmp_path / f"{name}.yaml")


def test_run_logs_that_are_not_text_are_refused(tmp_path):
    from manip.run.log import read_log

    header = "t,q_ref_a,q_a,dq_a,u_a,u_pid_a,u_ff_a,flags\n"
    (tmp_path / "nul.csv").write_text(header + "0,0,0\0,0,0,0,0,1\n")
    (tmp_path / "binary.csv").write_bytes(header.encode() + bytes(range(128, 256)))
    (tmp_path / "nan.csv").write_text(header + "0,0,nan,0,0,0,0,1\n")
    (tmp_path / "long.csv").write_text(header + "0,0," + "x" * 5000 + ",0,0,0,0,1\n")
    os.mkfifo(tmp_path / "fifo.csv")
    for name, message in (
        ("nul", "q_a .* is not a number"),
        ("binary", "not a run log"),
        ("nan", "q_a is not finite"),
        ("long", "q_a is not a number"),
        ("fifo", "not a regular file"),
    ):
        with pytest.raises(ValueError, match=message) as info:
            read_log(tmp_path / f"{name}.csv")
        assert len(str(info.value)) < 300


# --------------------------------------------------------------------------- numbers in YAML


def test_yaml_1_2_exponents_are_numbers(edited_params):
    path = edited_params("  L1: {value: 0.485,", "  L1: {value: 485e-3,")
    assert load_params(path).geometry.L1 == pytest.approx(0.485)


def test_a_quoted_number_is_refused_with_the_right_hint(edited_params):
    path = edited_params("  L1: {value: 0.485,", "  L1: {value: '0.485',")
    with pytest.raises(ParameterError, match="without them"):
        load_params(path)


# --------------------------------------------------------------------------- runs that fail


def test_an_error_mid_run_stops_the_arm_and_it_holds(robot):
    """Whatever goes wrong in the host mid-run (here a callback's error), the arm is stopped
    before the error propagates, and it holds: drives on, latched."""
    from manip.arm.protocol import Mode
    from manip.arm.simulated import SimArm
    from manip.motion.trajectory import rest_to_rest
    from manip.run.runner import Runner, RunOptions

    for mode in (Mode.STREAMING, Mode.DIRECT):
        with SimArm(robot.params) as arm:

            def fail(state, reference):
                if state.time > 0.5:
                    raise RuntimeError("a bug in the caller")

            with pytest.raises(RuntimeError):
                Runner(arm, robot, RunOptions(mode=mode)).run(
                    rest_to_rest([[0, 0, 0], [0.8, 0.4, -0.3]], 2.0), on_cycle=fail
                )
            arm.clock.sleep_until(arm.clock.now() + 1.5)
            state = arm.read_state()
            assert state.enabled and state.stopped, (mode, state.flags)
            assert np.abs(state.dq).max() < 1e-2


def test_a_run_log_that_cannot_be_written_is_refused_before_the_arm_moves(robot):
    from manip.arm.simulated import SimArm
    from manip.motion.trajectory import rest_to_rest
    from manip.run.runner import Runner, RunOptions

    with SimArm(robot.params) as arm:
        before = arm.read_state().q
        with pytest.raises(OSError, match="/dev/full.*run log|run log.*/dev/full|No space") as info:
            Runner(arm, robot, RunOptions(log_path=Path("/dev/full"))).run(rest_to_rest([[0, 0, 0], [0.5, 0, 0]], 1.0))
        assert info.value.filename == "/dev/full"
        assert np.abs(arm.read_state().q - before).max() < 1e-3


# --------------------------------------------------------------------------- absurd values


@pytest.mark.parametrize(
    "old,new,key,message",
    [
        (
            "supply_voltage: {value: 24.0,",
            "supply_voltage: {value: 1.0e+300,",
            "control.supply_voltage.value",
            "implausible",
        ),
        (
            "supply_voltage: {value: 24.0,",
            "supply_voltage: {value: 40.0,",
            "control.supply_voltage.value",
            "at most 32.767",
        ),
        (
            "encoder_resolution: {value: 63488,",
            "encoder_resolution: {value: 1099511627776,",
            "joints[0].encoder_resolution.value",
            "implausible",
        ),
        (
            "encoder_resolution: {value: 63488,",
            "encoder_resolution: {value: 1,",
            "joints[0].encoder_resolution.value",
            "implausibly small",
        ),
        ("rate: {value: 1000.0,", "rate: {value: 1.0e+300,", "control.rate.value", "implausible"),
        ("rate: {value: 1000.0,", "rate: {value: 999.5,", "control.rate", "whole hertz"),
        ("mass: {value: 11.947709639706664,", "mass: {value: 1.0e+300,", "links[0].mass.value", "implausible"),
        ("mass: {value: 11.947709639706664,", "mass: {value: 1.0e-300,", "links[0].mass.value", "implausibly small"),
        (
            "position_limits: {value: [-3.0, 3.0],",
            "position_limits: {value: [-1.0e+300, 1.0e+300],",
            "joints[0].position_limits.value[0]",
            "implausible",
        ),
    ],
)
def test_absurd_values_are_refused_by_the_loader(edited_params, old, new, key, message):
    path = edited_params(old, new)
    with pytest.raises(ParameterError, match=message) as info:
        load_params(path)
    assert info.value.key == key


def test_the_plausible_ranges_fit_the_protocol_and_are_listed_in_the_files():
    from manip.model.params import DESCRIPTION_DIR, PLAUSIBLE

    lowest, highest = PLAUSIBLE["counts/rev"]
    per_rad = highest / (2 * np.pi)
    # positions and speeds travel as int32 counts and counts/s, with room for twice the worst
    assert 2 * PLAUSIBLE["rad"][1] * per_rad < 2**31 and 2 * PLAUSIBLE["rad/s"][1] * per_rad < 2**31
    assert round(PLAUSIBLE["V"][1] * 1000) <= 32767 and PLAUSIBLE["Hz"][1] <= 0xFFFF  # int16 mV, uint16 Hz
    for path in DESCRIPTION_DIR.glob("*.yaml"):
        header = " ".join(line.lstrip("# ") for line in path.read_text().splitlines() if line.startswith("#"))
        for unit, (small, large) in PLAUSIBLE.items():
            shown = lambda v: str(v) if isinstance(v, int) else f"{v:g}"  # noqa: E731
            assert f"{unit}: {shown(small)} .. {shown(large)}" in header, (path.name, unit)


@pytest.mark.slow
def test_the_host_refuses_a_device_that_is_not_the_arm_of_its_parameter_file(edited_params):
    """An emulator of an arm with other encoders: the host says so at connect."""
    from manip.arm.base import ArmLinkError
    from manip.arm.serial_arm import SerialArm

    other = edited_params("encoder_resolution: {value: 63488,", "encoder_resolution: {value: 4096,")
    proc = subprocess.Popen(
        [sys.executable, "-m", "manip_apps.cli", "emulator", "--robot", str(other)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        port = proc.stdout.readline().strip()
        with pytest.raises(ArmLinkError, match=r"counts \[4096, 63488, 63488\] per revolution"):
            SerialArm(port, load_params("manip3")).connect()
    finally:
        proc.terminate()
        proc.wait(timeout=10)


# --------------------------------------------------------------------------- sizes and durations


def test_plans_are_bounded_before_anything_is_allocated():
    from manip.motion.trajectory import hold, rest_to_rest

    for make in (
        lambda: rest_to_rest([[0, 0, 0], [0.1, 0, 0]], 1e6),
        lambda: hold([0, 0, 0], 1e300),
        lambda: rest_to_rest([[0, 0, 0], [0.1, 0, 0]], 1.0, rate=1e9),
    ):
        with pytest.raises(ValueError, match="3600|10000"):
            make()


def test_limits_are_checked_between_samples(robot):
    """A plan shorter than a sample period, or sampled coarsely, cannot hide its peak."""
    from manip.motion.trajectory import TrajectoryError, rest_to_rest

    with pytest.raises(TrajectoryError, match="velocity limit"):
        rest_to_rest([[0, 0, 0], [0.3, 0.2, 0.1]], 1e-12).check(robot.params)
    # at 2 Hz the samples (t = 0 and 0.5 s, both at rest) miss the acceleration peak at 0.106 s
    coarse = rest_to_rest([[0, 0, 0], [0, 0, 0.5]], 0.5, rate=2.0)
    sampled = np.abs(coarse.ddq[:, 2]).max()
    peak = 10 / np.sqrt(3) * 0.5 / 0.5**2  # a quintic's peak acceleration: 10/sqrt(3) h / T^2
    limit = robot.params.acceleration_limits[2]
    assert sampled <= limit < peak, (sampled, limit, peak)
    with pytest.raises(TrajectoryError, match="acceleration limit"):
        coarse.check(robot.params)


@pytest.mark.parametrize(
    "steps,message",
    [
        ("steps: []", "at least one step"),
        ("steps:\n  - wait: 1.0e+300", "implausible"),
        ("steps:\n  - repeat: 1000000000\n    steps:\n      - wait: 1", "implausible"),
        (
            "steps:\n  - repeat: 1000\n    steps:\n      - repeat: 1000\n        steps:\n          - wait: 1",
            "more than 10000 steps",
        ),
        ("steps:\n  - play: demo_wave\n    speed: 1.0e-9", "must be within"),
    ],
)
def test_scripts_are_bounded(tmp_path, steps, message):
    from manip.movements.playback import read_script

    path = tmp_path / "show.yaml"
    path.write_text(f"schema_version: 1\n{steps}\n")
    with pytest.raises(ParameterError, match=message):
        read_script(path)


def test_movements_are_bounded(robot):
    from manip.movements.library import parse

    data = {
        "schema_version": 1,
        "name": "long",
        "robot": "manip3",
        "joints": list(robot.joint_names),
        "units": {"angle": "rad", "time": "s", "length": "m"},
        "created": "2026-12-14",
        "taught": "waypoints",
        "waypoints": [{"q": [0, 0, 0], "duration": 0.0}, {"q": [0.1, 0, 0], "duration": 1e6}],
    }
    with pytest.raises(ParameterError, match="implausible"):
        parse(data, "long.yaml", robot.params)
    data["waypoints"] = [{"q": [0, 0, 0], "duration": 0.0}] + [
        {"q": [0.1 * (k % 2), 0, 0], "duration": 3000.0} for k in range(1, 3)
    ]
    with pytest.raises(MovementError, match="more than the 3600 s"):
        parse(data, "long.yaml", robot.params)


# --------------------------------------------------------------------------- saves


def test_two_saves_of_one_new_name_never_both_succeed(robot, tmp_path):
    import threading

    lib = Library(robot.params, tmp_path / "movements")
    lib.folder.mkdir()
    outcomes = []
    barrier = threading.Barrier(8)

    def save(k):
        barrier.wait()
        try:
            lib.save(
                Movement(
                    "same",
                    "manip3",
                    robot.joint_names,
                    description=f"writer {k}",
                    waypoints=(Waypoint((0, 0, 0), 0.0), Waypoint((0.1 * k, 0, 0), 1.0)),
                )
            )
            outcomes.append(k)
        except MovementError:
            pass

    threads = [threading.Thread(target=save, args=(k,)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(outcomes) == 1
    assert lib.load("same").description == f"writer {outcomes[0]}"
    assert not list(lib.folder.glob(".*.tmp"))


def test_temporaries_of_killed_saves_are_cleaned(robot, tmp_path):
    from manip.files import STALE_TEMPORARY

    lib = Library(robot.params, tmp_path / "movements")
    lib.folder.mkdir()
    old, fresh = lib.folder / ".x.yaml.abc.tmp", lib.folder / ".y.yaml.def.tmp"
    old.write_text("half a movement")
    fresh.write_text("a save in progress")
    os.utime(old, (0, os.path.getmtime(old) - STALE_TEMPORARY - 1))
    lib.save(_good(robot))
    assert not old.exists() and fresh.exists()  # another process's save is left alone


# --------------------------------------------------------------------------- non-finite input

NAN = float("nan")


@pytest.mark.parametrize(
    "call",
    [
        lambda r: r.fk([NAN, 0, 0]),
        lambda r: r.fk(np.array([[0, 0, 0], [0, np.inf, 0]])),
        lambda r: r.fk([NAN, 0, 0], method="dh"),
        lambda r: r.jacobian([0, NAN, 0]),
        lambda r: r.gravity([0, 0, NAN]),
        lambda r: r.coriolis([0, 0, 0], [NAN, 0, 0]),
        lambda r: r.mass_matrix([NAN, 0, 0]),
        lambda r: r.inverse_dynamics([NAN, 0, 0], [0, 0, 0], [0, 0, 0]),
        lambda r: r.friction_torque([NAN, 0, 0]),
        lambda r: r.ik(np.array([[0.2, 0.0, 0.3]]), q_near=[NAN, 0, 0]),
        lambda r: r.ik([0.2, 0.0, 0.3], q_near=[0, NAN, 0], method="placo"),
        lambda r: r.within_limits([NAN, 0, 0]),
        lambda r: __import__("manip.motion.trajectory", fromlist=["hold"]).hold([NAN, 0, 0], 1.0),
        lambda r: (
            __import__("manip.motion.trajectory", fromlist=["rest_to_rest"])
            .rest_to_rest([[0, 0, 0], [1, 0, 0]], 1.0)
            .at([NAN])
        ),
    ],
    ids=[
        "fk",
        "fk batch",
        "fk dh",
        "jacobian",
        "gravity",
        "coriolis",
        "mass matrix",
        "inverse dynamics",
        "friction",
        "ik q_near batch",
        "placo q_near",
        "within_limits",
        "hold",
        "at",
    ],
)
def test_non_finite_input_is_refused_at_the_public_api(robot, call):
    with pytest.raises(ValueError, match="non-finite|finite|NaN"):
        call(robot)


def test_a_non_finite_ik_target_is_reported_not_solved(robot):
    assert not robot.ik([NAN, 0.0, 0.3]).success and "not finite" in robot.ik([NAN, 0.0, 0.3]).reason
    assert not robot.ik(np.array([[NAN, 0.0, 0.3], [0.2, 0.0, 0.3]])).success[0]


def test_a_library_that_is_a_file_and_a_log_that_is_a_fifo_are_refused(tmp_path):
    """Issue 27, 4.1: MANIP_LIBRARY naming a file listed the demos without a word (and
    `duplicate` said the name existed); `goto --log FIFO` blocked for ever in its open."""
    env = os.environ | {"MANIP_LIBRARY": str(tmp_path / "a-file")}
    (tmp_path / "a-file").write_text("not a folder\n")
    listed = subprocess.run(
        [sys.executable, "-m", "manip_apps.cli", "library", "list"], capture_output=True, text=True, env=env, timeout=60
    )
    assert listed.returncode == 2 and "is a file, not a folder" in listed.stderr
    os.mkfifo(tmp_path / "log.csv")
    went = subprocess.run(
        [sys.executable, "-m", "manip_apps.cli", "goto", "0.1", "0", "0", "--fast", "--log", str(tmp_path / "log.csv")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert went.returncode == 1 and "not a regular file" in went.stderr


def test_sigterm_ends_a_command_that_is_still_planning(tmp_path):
    """Issue 27 §4.2: `play` of a long movement ignored SIGTERM while it planned (the signal
    only asked the run, not yet under way, for a protective stop). Outside a run it ends
    the command now, saying so: nothing moves then, the device holds the arm."""
    import signal

    folder = tmp_path / "lib"
    folder.mkdir()
    demo = (Path(__file__).parents[1] / "src/manip/movements/demos/demo_pick_place.yaml").read_text()
    header = demo.split("waypoints:")[0].replace("name: demo_pick_place", "name: long")
    (folder / "long.yaml").write_text(
        header + "waypoints:\n- q: [0.0, 0.0, 0.0]\n  duration: 0.0\n- q: [0.5, 0.5, -0.5]\n  duration: 3000.0\n"
    )
    env = dict(os.environ, MANIP_LIBRARY=str(folder), MANIP_LOGS=str(tmp_path / "logs"))
    play = subprocess.Popen(
        [sys.executable, "-m", "manip_apps.cli", "play", "long", "--fast"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    line = play.stdout.readline()  # the profile it plays with, said before the movements are read
    assert "profile" in line, line
    play.send_signal(signal.SIGTERM)
    _, err = play.communicate(timeout=60)
    assert play.returncode == 128 + signal.SIGTERM, err
    assert "ended: the process was asked to end (SIGTERM)" in err and "Traceback" not in err


def _processes_marked(mark: str) -> list[int]:
    """Living processes whose environment carries ``mark`` (a command's and its children's)."""
    found = []
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            with open(f"/proc/{entry.name}/environ", "rb") as f:
                environ = f.read()
            with open(f"/proc/{entry.name}/stat") as f:
                state = f.read().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if mark.encode() in environ and state != "Z":
            found.append(int(entry.name))
    return found


@pytest.mark.slow
@pytest.mark.parametrize("moment", ["importing", "starting its server", "previewing"])
def test_sigterm_ends_a_preview_at_any_point_of_its_start_and_takes_its_children(moment):
    """Issue 40, 6: `manip preview --no-browser` sent SIGTERM while it started did not end (the
    signal's exception came inside an import that trimesh wraps in `except BaseException`),
    and its meshcat server was left running, orphaned. Now a lost ending signal still ends the
    command (FORCE_END_AFTER_S), and a command ended by a signal ends its children."""
    import signal
    import time
    import uuid

    from manip.run.signals import FORCE_END_AFTER_S

    mark = f"MANIP_TEST_MARK_{uuid.uuid4().hex}"
    env = dict(os.environ, **{mark: "1"})
    # "importing": the signal comes while trimesh imports scipy.spatial inside its `except
    # BaseException` (as SIGTERM on a loaded machine did, 2.5 s into the start)
    signal_inside_import = """
import importlib.abc, os, signal, sys
class SignalOnImport(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name == "scipy.spatial":
            sys.meta_path.remove(self)
            os.kill(os.getpid(), signal.SIGTERM)
        return None
if sys.argv[1] == "importing":
    sys.meta_path.insert(0, SignalOnImport())
from manip_apps.cli import main
sys.exit(main(sys.argv[2:]))
"""
    preview = subprocess.Popen(
        [sys.executable, "-c", signal_inside_import, moment, "preview", "demo_square", "--no-browser"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        if moment != "importing":
            wanted = "the visualizer" if moment == "starting its server" else "demo_square"
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                line = preview.stdout.readline()  # type: ignore[union-attr]
                if wanted in line or not line:
                    break
            preview.send_signal(signal.SIGTERM)
        _, err = preview.communicate(timeout=FORCE_END_AFTER_S + 30)
    finally:
        if preview.poll() is None:
            preview.kill()
            preview.wait()
    assert preview.returncode in (128 + signal.SIGTERM, -signal.SIGTERM), err
    time.sleep(0.5)
    left = _processes_marked(mark)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert not left, f"left running: {left}"
