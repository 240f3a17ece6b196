"""Inputs that must not crash, hang, escape or pass silently: names, files, values, sizes, NaN."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from manip.dynamics import lagrange
from manip.library import Library, Movement, MovementError, Waypoint, check_name
from manip.params import ParameterError, load_params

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


def test_generated_code_is_named_by_its_hash_and_read_only_from_its_own_folder(tmp_path, monkeypatch):
    """A model's cache file is found by the hash of its numbers: whatever the robot is
    called, nothing is written or executed outside the cache folder."""
    params = load_params("manip3")
    cache = tmp_path / "cache"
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
    return Movement(name, "manip3", robot.joint_names, waypoints=(Waypoint((0, 0, 0), 0.0), Waypoint((0.3, 0.5, -0.4), 2.0)))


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


def test_the_cli_lists_and_plays_good_movements_beside_bad_files(tmp_path):
    folder = tmp_path / "lib"
    folder.mkdir()
    _bad_files(folder)
    env = dict(os.environ, MANIP_LIBRARY=str(folder), MANIP_LOGS=str(tmp_path / "logs"))
    run = lambda *a: subprocess.run([sys.executable, "-m", "manip.cli", *a], capture_output=True, text=True, env=env, timeout=120)  # noqa: E731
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
        ("play script", lambda path: __import__("manip.play", fromlist=["read_script"]).read_script(path)),
    ],
)
def test_every_reader_refuses_special_and_oversized_files(tmp_path, kind, reader):
    os.mkfifo(tmp_path / "fifo.yaml")
    (tmp_path / "zero.yaml").symlink_to("/dev/zero")
    with open(tmp_path / "huge.yaml", "wb") as handle:
        handle.truncate(2 << 20)
    for name, message in (("fifo", "not a regular file"), ("zero", "not a regular file"), ("huge", f"more than a {kind} may be")):
        with pytest.raises(ParameterError, match=message):
            reader(tmp_path / f"{name}.yaml")


def test_run_logs_that_are_not_text_are_refused(tmp_path):
    from manip.runner import read_log

    header = "t,q_ref_a,q_a,dq_a,u_a,u_pid_a,u_ff_a,flags\n"
    (tmp_path / "nul.csv").write_text(header + "0,0,0\0,0,0,0,0,1\n")
    (tmp_path / "binary.csv").write_bytes(header.encode() + bytes(range(128, 256)))
    (tmp_path / "nan.csv").write_text(header + "0,0,nan,0,0,0,0,1\n")
    (tmp_path / "long.csv").write_text(header + "0,0," + "x" * 5000 + ",0,0,0,0,1\n")
    os.mkfifo(tmp_path / "fifo.csv")
    for name, message in (("nul", "q_a .* is not a number"), ("binary", "not a run log"), ("nan", "q_a is not finite"), ("long", "q_a is not a number"), ("fifo", "not a regular file")):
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
    from manip.arm.sim import SimArm
    from manip.runner import RunOptions, Runner
    from manip.trajectory import rest_to_rest

    for mode in (Mode.STREAMING, Mode.DIRECT):
        with SimArm(robot.params) as arm:

            def fail(state, reference):
                if state.time > 0.5:
                    raise RuntimeError("a bug in the caller")

            with pytest.raises(RuntimeError):
                Runner(arm, robot, RunOptions(mode=mode)).run(rest_to_rest([[0, 0, 0], [0.8, 0.4, -0.3]], 2.0), on_cycle=fail)
            arm.clock.sleep_until(arm.clock.now() + 1.5)
            state = arm.read_state()
            assert state.enabled and state.stopped, (mode, state.flags)
            assert np.abs(state.dq).max() < 1e-2


def test_a_run_log_that_cannot_be_written_is_refused_before_the_arm_moves(robot):
    from manip.arm.sim import SimArm
    from manip.runner import RunOptions, Runner
    from manip.trajectory import rest_to_rest

    with SimArm(robot.params) as arm:
        before = arm.read_state().q
        with pytest.raises(OSError, match="/dev/full.*run log|run log.*/dev/full|No space") as info:
            Runner(arm, robot, RunOptions(log_path=Path("/dev/full"))).run(rest_to_rest([[0, 0, 0], [0.5, 0, 0]], 1.0))
        assert info.value.filename == "/dev/full"
        assert np.abs(arm.read_state().q - before).max() < 1e-3
