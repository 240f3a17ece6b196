"""Play the example script from Python on the simulated arm, as fast as it computes.

    .venv/bin/python examples/play_from_python.py

On a real arm, pass ``port="/dev/ttyUSB0"`` (and drop ``realtime=False``: a real arm
runs in real time anyway).
"""

from pathlib import Path

import manip

HERE = Path(__file__).resolve().parent

if __name__ == "__main__":
    robot = manip.Robot.load("manip3")
    for outcome in manip.play(script=HERE / "show.yaml", realtime=False):
        print(outcome.summary(robot.joint_names))
