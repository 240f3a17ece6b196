"""The shipped examples (examples/): every script reads and plays to the end on the
simulated arm, the movement file is a valid library movement, and the Python example runs."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from manip.movements.library import Library, read
from manip.movements.playback import PlayStep, play, read_script

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
SCRIPTS = sorted(p for p in EXAMPLES.glob("*.yaml"))


def test_the_examples_are_there():
    assert {p.name for p in SCRIPTS} >= {"show.yaml", "nod.yaml"}
    assert (EXAMPLES / "README.md").is_file() and (EXAMPLES / "movements" / "nod.yaml").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_every_example_script_plays_to_the_end(script, tmp_path, monkeypatch):
    monkeypatch.setenv("MANIP_LOGS", str(tmp_path / "logs"))
    steps = read_script(script)
    plays = [s for s in steps if isinstance(s, PlayStep)]
    results = play(script=script, library=tmp_path / "lib", realtime=False)
    assert len(results) == len(plays) and all(r.result.completed for r in results)
    for result in results:
        assert (result.result.mse**0.5 < 5e-3).all(), (result.movement, result.result.mse)  # [rad]


def test_a_script_reads_movement_files_from_its_own_folder(tmp_path, robot, monkeypatch):
    monkeypatch.chdir(tmp_path)  # not the examples' folder
    steps = read_script(EXAMPLES / "nod.yaml")
    assert [s.movement for s in steps if isinstance(s, PlayStep)] == ["movements/nod.yaml"] * 2
    movement = read(EXAMPLES / "movements" / "nod.yaml", robot.params)
    library = Library(robot.params, tmp_path / "lib")
    assert library.import_file(EXAMPLES / "movements" / "nod.yaml").name == "nod.yaml"
    assert library.load("nod").waypoints == movement.waypoints


def _run_example(name: str, **folders) -> str:
    """What ``examples/<name>`` prints, run as a user runs it, with manip's ``folders`` set."""
    env = os.environ | {key: str(value) for key, value in folders.items()}
    command = [sys.executable, str(EXAMPLES / name)]
    return subprocess.run(command, capture_output=True, text=True, timeout=300, env=env, check=True).stdout


@pytest.mark.slow
def test_the_python_example_runs(tmp_path):
    out = _run_example("play_from_python.py", MANIP_LOGS=tmp_path / "logs", MANIP_LIBRARY=tmp_path / "lib")
    assert out.count("completed") == 4, out  # square, wave twice, pick and place


@pytest.mark.slow
def test_the_circle_example_draws_a_circle(tmp_path):
    """examples/draw_a_circle.py: a Cartesian arc (manip.motion.cartesian.Arc) through
    manip.open_arm and the runner; the drawn radius within 1 mm of 30 mm, on its plane."""
    import re

    out = _run_example("draw_a_circle.py", MANIP_LOGS=tmp_path / "logs")
    radius, plane = (float(v) for v in re.findall(r"within (\d+\.\d+) mm", out))
    assert radius < 1.0 and plane < 1.0, out
