"""Every subcommand, fed bad arguments and bad paths: one clear line on stderr, a non-zero
exit, never a traceback or a hang.

The cases run in this process through ``manip_apps.cli.main`` (a subprocess each would cost a
second of imports); ``faulthandler`` ends the run if one of them hangs. Each case names a
fragment its last stderr line must hold.
"""

from __future__ import annotations

import faulthandler
import os
import subprocess
import sys
from pathlib import Path

import pytest

from manip_apps import cli

HANG = 120  # [s] a case that takes longer is a hang: the whole run is ended with tracebacks


@pytest.fixture(scope="module")
def paths(tmp_path_factory):
    """Bad paths of every kind, by name."""
    root = tmp_path_factory.mktemp("bad")
    fifo = root / "fifo.yaml"
    os.mkfifo(fifo)
    broken = root / "broken.yaml"
    broken.write_text("kind: [unclosed\n")
    binary = root / "binary.csv"
    binary.write_bytes(bytes(range(256)))
    return {
        "missing": str(root / "nowhere" / "x.yaml"),
        "folder": str(root),
        "fifo": str(fifo),
        "zero": "/dev/zero",
        "broken": str(broken),
        "binary": str(binary),
        "proc": "/proc/version",  # exists, cannot be written
    }


def cases(p):
    """(argv, fragment of the last stderr line)."""
    return [
        # robots and parameter files
        (["info", "--robot", p["missing"]], "no such parameter file"),
        (["info", "--robot", p["folder"]], "is a folder"),
        (["info", "--robot", p["fifo"]], "not a regular file"),
        (["info", "--robot", p["zero"]], "not a regular file"),
        (["info", "--robot", p["broken"]], "not valid YAML"),
        (["urdf", p["missing"]], "no such parameter file"),
        # kinematics
        (["fk", "a", "b", "c"], "must be numbers"),
        (["fk", "nan", "0", "0"], "finite"),
        (["fk", "1e400", "0", "0"], "finite"),
        (["fk", "0", "0"], "arguments are required"),
        (["ik", "nan", "0", "0"], "finite"),
        (["ik", "0.2", "0", "0.3", "--near", "nan", "0", "0", "--method", "placo"], "finite"),
        (["ik", "0.2", "0", "0.3", "--elbow", "sideways"], "invalid choice"),
        # dynamics and drives
        (["dynamics", "compare", "--rate", "0"], "outside"),
        (["dynamics", "compare", "--rate", "nan"], "outside"),
        (["dynamics", "compare", "--reference", p["missing"]], "cannot read"),
        (["dynamics", "compare", "--reference", p["folder"]], "is a folder"),
        (["dynamics", "compare", "--reference", p["binary"]], "not UTF-8"),
        (["drive", "identify", p["missing"]], "no such file"),
        (["drive", "identify", p["zero"]], "not a regular file"),
        (["drive", "identify", p["folder"]], "is a folder"),
        (["drive", "identify", "x", "--k-phi", "nan"], "outside"),
        (["drive", "speeds", "nan"], "outside"),
        (["drive", "speeds", "--drive", "nosuch"], "nosuch"),
        # experiments
        (["experiment", "arm", "--runs", "0"], "outside"),
        (["experiment", "arm", "--runs", "1e9"], "not an integer"),
        (["experiment", "arm", "--runs", "1", "--model-params", p["missing"]], "cannot read"),
        (["experiment", "arm", "--runs", "1", "--model-params", p["broken"]], "not valid YAML"),
        (["experiment", "arm", "--runs", "1", "--model-params", p["folder"]], "is a folder"),
        # the emulator
        (["emulator", "--port", "/nonexistent/tty"], "/nonexistent/tty"),
        (["emulator", "--watchdog-direct", "nan"], "outside"),
        (["emulator", "--duration", "inf"], "outside"),
        (["emulator", "--mass", "0"], "outside"),
        # goto
        (["goto", "nan", "0", "0", "--fast"], "outside"),
        (["goto", "0", "0", "--fast"], "needs 3 joint angles"),
        (["goto", "0.5", "0", "0", "--fast", "--duration", "0"], "outside"),
        (["goto", "0.5", "0", "0", "--fast", "--duration", "inf"], "outside"),
        (["goto", "0.5", "0", "0", "--fast", "--duration", "0.0004"], "; nothing was sent: the arm has not moved"),
        (["goto", "9", "0", "0", "--fast"], "is outside its limits [-3, +3]: nothing moved"),
        (["goto", "0.5", "0", "0", "--fast", "--log", p["fifo"]], "not a regular file"),
        (["goto", "0.5", "0", "0", "--fast", "--log", p["proc"]], "/proc/version"),
        (["goto", "0.5", "0", "0", "--fast", "--log", p["folder"]], "Is a directory"),
        (["goto", "0.5", "0", "0", "--port", "/nonexistent/tty"], "/nonexistent/tty"),
        # play and the library
        (["play", "nosuch", "--fast"], "no movement named 'nosuch'"),
        (["play", "--script", p["missing"], "--fast"], "cannot read"),
        (["play", "--script", p["folder"], "--fast"], "is a folder"),
        (["play", "--script", p["zero"], "--fast"], "not a regular file"),
        (["play", "demo_wave", "--speed", "0", "--fast"], "outside"),
        (["play", "demo_wave", "--speed", "1e-9", "--fast"], "outside"),
        (["play", "demo_wave", "--speed", "nan", "--fast"], "outside"),
        (["library", "show", "nosuch"], "no movement named 'nosuch'"),
        (["library", "show", "../../etc/passwd"], "not a usable movement name"),
        (["library", "rename", "demo_wave", "bad/name"], "not a usable movement name"),
        (["library", "export", "demo_wave", p["proc"]], "/proc/version"),
        (["library", "export", "demo_wave", p["broken"] + "/x.yaml"], "broken.yaml is not a folder"),
        (["library", "import", p["missing"]], "cannot read"),
        (["library", "import", p["zero"]], "not a regular file"),
        (["library", "import", p["folder"]], "is a folder"),
        (["library", "import", p["binary"]], "not UTF-8"),
        # the app and the preview (refused before anything starts)
        (["app", "--port", "/nonexistent/tty"], "/nonexistent/tty"),
        (["app", "--robot", p["zero"]], "not a regular file"),
        (["preview", "--port", "/nonexistent/tty", "--no-browser"], "/nonexistent/tty"),
        (["preview", "nosuch", "--no-browser", "--once"], "nosuch"),
        (["preview", "--speed", "0", "--no-browser"], "outside"),
        # identification and tuning
        (["identify", p["missing"]], "cannot read"),
        (["identify", p["folder"]], "is a folder"),
        (["identify", p["binary"]], "not a run log"),
        (["identify"], "log"),
        (["identify", "--excite", "--duration", "0", "x.csv"], "outside"),
        (["identify", p["binary"], "--spring", "nosuch"], "nosuch"),
        (["tune", "--iterations", "0"], "outside"),
        (["tune", "--mass", "nan"], "outside"),
        (["tune", "--movement", "nosuch", "--iterations", "1"], "nosuch"),
    ]


def _ids():
    return [
        " ".join(argv)
        for argv, _ in cases({k: k.upper() for k in ("missing", "folder", "fifo", "zero", "broken", "binary", "proc")})
    ]


@pytest.mark.parametrize("index", range(len(_ids())), ids=_ids())
def test_a_bad_argument_gets_one_clear_line_and_a_non_zero_exit(paths, index, capsys, tmp_path, monkeypatch):
    argv, fragment = cases(paths)[index]
    monkeypatch.chdir(tmp_path)  # relative outputs (x.csv, artifacts/) land here
    monkeypatch.setenv("MANIP_LIBRARY", str(tmp_path / "lib"))
    monkeypatch.setenv("MANIP_LOGS", str(tmp_path / "logs"))
    faulthandler.dump_traceback_later(HANG, exit=True, file=sys.__stderr__)
    try:
        code = cli.main(argv)
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    finally:
        faulthandler.cancel_dump_traceback_later()
    err = capsys.readouterr().err
    assert code not in (0, None), (argv, err)
    assert "Traceback" not in err and "internal error" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines, f"{argv}: nothing on stderr"
    ours = [line for line in lines if not line.startswith(("usage:", " "))]  # argparse prints its usage first
    assert len(ours) == 1, err
    assert fragment in ours[0], (fragment, ours[0])


def test_an_unwritable_cache_folder_is_one_line_too(tmp_path):
    """The compiled dynamics kernel cannot be written: said in one line (in a fresh process:
    this one has its kernel loaded already)."""
    env = dict(os.environ, MANIP_CACHE_DIR="/proc/manip-cache", MANIP_LOGS=str(tmp_path / "logs"))
    out = subprocess.run(
        [sys.executable, "-m", "manip_apps.cli", "goto", "0.3", "0", "0", "--fast"],
        capture_output=True,
        text=True,
        env=env,
        timeout=HANG,
    )
    assert out.returncode != 0 and "Traceback" not in out.stderr, out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "/proc/manip-cache" in out.stderr, out.stderr


def test_the_debug_switch_shows_a_traceback_of_ours(monkeypatch, capsys):
    """An unexpected error is one line; MANIP_DEBUG=1 lets it through for a bug report."""

    def broken(args):
        raise RuntimeError("a bug")

    parser = cli.build_parser
    monkeypatch.setattr(cli, "build_parser", lambda: _with(parser(), broken))
    assert cli.main(["info"]) == 70 and "internal error: RuntimeError: a bug" in capsys.readouterr().err
    monkeypatch.setenv("MANIP_DEBUG", "1")
    with pytest.raises(RuntimeError):
        cli.main(["info"])


def _with(parser, func):
    parser._subparsers._group_actions[0].choices["info"].set_defaults(func=func)
    return parser


def test_the_paths_are_what_they_claim(paths):
    assert Path(paths["fifo"]).is_fifo() and Path(paths["folder"]).is_dir() and not Path(paths["missing"]).exists()


def test_the_first_use_on_a_machine_says_it_compiles(tmp_path, monkeypatch, capsys):
    """Issue 27, 4.6: the first play on a fresh cache was a minute of blank screen (the
    kernels derived and compiled). It says so first; once the kernel is there, nothing."""
    from manip.model.dynamics.lagrange import kernel_path
    from manip_apps.cli import _say_if_first_run

    monkeypatch.setenv("MANIP_CACHE_DIR", str(tmp_path))
    _say_if_first_run("play")
    assert "deriving and compiling the dynamics kernels" in capsys.readouterr().err
    _say_if_first_run("info")  # no dynamics: nothing to say
    assert capsys.readouterr().err == ""
    kernel_path("rrr_arm").parent.mkdir(parents=True, exist_ok=True)
    kernel_path("rrr_arm").write_text("")
    _say_if_first_run("play")
    assert capsys.readouterr().err == ""


def test_firmware_config_of_another_arm_never_overwrites_the_checkouts(tmp_path, capsys):
    """Issue 27, 4.8: `manip firmware config --robot X` without --out overwrote manip3's
    generated files in the checkout. It refuses, naming --out; with --out it writes there."""
    from manip.arm.firmware_device import FIRMWARE_DIR
    from manip_apps import cli

    mine = tmp_path / "myarm.yaml"
    text = (Path(__file__).resolve().parents[2] / "robot_description" / "manip3.yaml").read_text()
    mine.write_text(text.replace("\nname: manip3\n", "\nname: myarm\n"))
    before = {p.name: p.read_bytes() for p in (FIRMWARE_DIR / "generated").iterdir()}
    assert cli.main(["firmware", "config", "--robot", str(mine)]) == 2
    assert "--out" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in (FIRMWARE_DIR / "generated").iterdir()} == before
    assert cli.main(["firmware", "config", "--robot", str(mine), "--out", str(tmp_path / "gen")]) == 0
    assert 'MANIP_ROBOT_NAME "myarm"' in (tmp_path / "gen" / "manip_config.h").read_text()
