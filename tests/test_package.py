"""The package as a user meets it: its public names, its version."""

from __future__ import annotations

import importlib
import pkgutil
import types

import pytest

import manip


def test_no_public_name_is_shadowed_by_a_module():
    """`import manip.<module>` binds the module as an attribute of manip: a public name
    that is also a module's name would then be the module (`manip.play` was)."""
    for info in pkgutil.walk_packages(manip.__path__, "manip."):
        importlib.import_module(info.name)
    for name in manip.__all__:
        assert not isinstance(getattr(manip, name), types.ModuleType), name
    assert callable(manip.play)


def test_nothing_in_the_repo_reaches_outside_it():
    """A user's clone has only the repo: no file may use the project's folder beside it."""
    import subprocess
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    files = subprocess.run(["git", "ls-files"], cwd=root, capture_output=True, text=True, check=True).stdout.split()
    offenders = []
    for name in files:
        path = root / name
        if path.suffix in {".py", ".md", ".yaml", ".toml", ".sh", ".cfg", ".txt", ""} and path.is_file():
            text = path.read_text(encoding="utf-8", errors="replace")
            if any(outside in text for outside in ("../" + "shared", "shared" + "/thesis")):
                offenders.append(name)
    assert offenders == [], offenders


@pytest.mark.slow
def test_a_wheel_install_loads_the_robot_and_plays_a_demo(tmp_path):
    """`pip install .` (not editable): the wheel carries the robot files and the demos, and
    plays a demo through the Python API (the `manip` command is the apps' distribution).

    The wheel goes into a fresh venv; its dependencies come from this environment (a .pth
    adds its site folder after the venv's own), so nothing is downloaded but the build
    backend."""
    import subprocess
    import sys
    import sysconfig
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(tmp_path / "wheel"), str(root)],
        check=True,
        timeout=600,
    )
    (wheel,) = (tmp_path / "wheel").glob("manip-*.whl")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    purelib = Path(
        subprocess.run(
            [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    )
    (purelib / "deps.pth").write_text(f"import site; site.addsitedir({sysconfig.get_paths()['purelib']!r})\n")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "--python",
            str(python),
            "install",
            "--quiet",
            "--no-deps",
            "--no-index",
            str(wheel),
        ],
        check=True,
        timeout=300,
    )
    script = "import manip; r = manip.Robot.load('manip3'); print(manip.__file__); print(r.params.source_file); print(manip.__version__)"
    out = subprocess.run(
        [str(python), "-c", script], capture_output=True, text=True, cwd=tmp_path, check=True
    ).stdout.split()
    assert all(str(purelib) in line for line in out[:2]), out  # the wheel's files, not the checkout's
    play = "import manip; (result,) = manip.play('demo_wave'); print(result.result.completed)"
    env = {"MANIP_LOGS": str(tmp_path / "logs"), "PATH": "/usr/bin:/bin"}
    played = subprocess.run([str(python), "-c", play], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert played.returncode == 0 and played.stdout.strip() == "True", played.stderr


def test_every_error_manip_raises_on_purpose_is_a_manip_error():
    from manip.arm.base import ArmLinkError, ArmRefused
    from manip.arm.protocol import ProtocolError
    from manip.errors import InputError, ManipError, RunLogError, UnknownName
    from manip.files import UnreadableFile
    from manip.model.params import ParameterError
    from manip.motion.trajectory import TrajectoryError
    from manip.movements.library import MovementError

    for error in (
        InputError,
        RunLogError,
        UnknownName,
        ParameterError,
        MovementError,
        TrajectoryError,
        UnreadableFile,
        ProtocolError,
        ArmLinkError,
        ArmRefused,
    ):
        assert issubclass(error, ManipError), error
    assert issubclass(UnknownName, KeyError) and str(UnknownName("no drive 'x'")) == "no drive 'x'"
    with pytest.raises(ManipError):
        manip.Robot.load("manip3").fk([float("nan"), 0, 0])


def test_the_library_loads_neither_textual_nor_meshcat():
    """The applications (apps/: the app, the preview) depend on the library, never the
    other way: importing every module of manip loads neither of their toolkits."""
    import subprocess
    import sys

    script = (
        "import importlib, pkgutil, sys, manip\n"
        "for info in pkgutil.walk_packages(manip.__path__, 'manip.'):\n"
        "    importlib.import_module(info.name)\n"
        "print(sorted({m.split('.')[0] for m in sys.modules} & {'textual', 'meshcat', 'manip_apps'}))\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[]", out


def test_every_error_class_is_defined_in_manip_errors_and_in_its_table():
    """Issue 26: one home for the errors — every ManipError subclass of the library lives in
    manip.errors (its old homes re-export it) and its docstring's table names it."""
    import manip.errors
    from manip.errors import ManipError

    for info in pkgutil.walk_packages(manip.__path__, "manip."):
        importlib.import_module(info.name)
    found, todo = set(), [ManipError]
    while todo:
        cls = todo.pop()
        for sub in cls.__subclasses__():
            if sub.__module__.startswith("manip."):
                found.add(sub)
                todo.append(sub)
    assert len(found) >= 10
    for cls in found:
        assert cls.__module__ == "manip.errors", f"{cls.__name__} is defined in {cls.__module__}"
        assert f":class:`{cls.__name__}`" in manip.errors.__doc__, f"{cls.__name__} is missing from the table"
    assert manip.ManipError is ManipError and manip.open_arm and manip.SimArm
