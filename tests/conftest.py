"""Shared fixtures: the robots, and a helper that writes edited copies of a parameter file."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from manip.model.params import DESCRIPTION_DIR

ROOT = Path(__file__).resolve().parents[1]

# the user's own folders never reach a test: their arm profile (every command takes it by
# default), their movements, and their run logs (a module fixture that played a demo before
# its test set MANIP_LOGS wrote into the user's data folder, issue 27, 5.1). A test that needs
# one writes it here, or sets its own.
_SCRATCH = Path(tempfile.mkdtemp(prefix="manip-test-"))
for _variable, _part in (("MANIP_CONFIG", "config"), ("MANIP_LOGS", "logs"), ("MANIP_LIBRARY", "movements")):
    os.environ[_variable] = str(_SCRATCH / _part)


@pytest.fixture(scope="session")
def robot():
    from manip import Robot

    return Robot.load("manip3")


@pytest.fixture(scope="session")
def rig():
    from manip import Robot

    return Robot.load("test_rig")


@pytest.fixture
def edited_params(tmp_path):
    """``edited_params(old, new, name="manip3")`` -> path of a copy with one text replaced."""

    def make(old: str, new: str, name: str = "manip3", count: int = 1) -> Path:
        text = (DESCRIPTION_DIR / f"{name}.yaml").read_text(encoding="utf-8")
        assert text.count(old) >= count, f"{old!r} not in {name}.yaml"
        path = tmp_path / f"{name}.yaml"
        path.write_text(text.replace(old, new, count), encoding="utf-8")
        return path

    return make


@pytest.fixture
def lagrange_cache(tmp_path) -> Path:
    """An empty cache folder but for the symbolic derivation of the arm's kind (the same for
    every parameter set), copied from the user's cache where it is derived once per machine:
    a test of the generated models then derives no equations (half a minute each)."""
    import shutil

    from manip.model.dynamics import lagrange

    lagrange.derive_cached(kind="rrr_arm")
    name = f"derivation-rrr_arm-v{lagrange.DERIVATION_VERSION}.json"
    folder = tmp_path / "lagrange-cache"
    folder.mkdir()
    shutil.copy(lagrange.cache_dir() / name, folder / name)
    return folder


@pytest.fixture
def emulator():
    """A real `manip emulator` process on a pseudo-terminal; yields (port path, process)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "manip_apps.cli", "emulator"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    port = proc.stdout.readline().strip()
    assert port.startswith("/dev/"), proc.stderr.read()
    yield port, proc
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=10)
