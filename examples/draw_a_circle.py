"""Draw a circle of 3 cm radius on the tablet's plane with the tool point, from Python, on
the simulated arm as fast as it computes, and say how closely the arm followed it.

The pen comes down onto the tablet from 30 mm above the circle's start: the runner eases
in to that point from wherever the arm is (through the world's ready pose when the
straight way would run into the tablet), and refuses any plan that collides.

    .venv/bin/python examples/draw_a_circle.py

On a real arm, open it at its port instead: ``manip.open_arm(robot.params, "/dev/ttyUSB0")``.
"""

import numpy as np

import manip
from manip.motion.cartesian import Arc, Line, cartesian_trajectory
from manip.run.runner import Runner, RunOptions

if __name__ == "__main__":
    robot = manip.Robot.load("manip3")
    centre, start = np.array([0.25, 0.0, 0.27]), np.array([0.28, 0.0, 0.27])  # [m]
    above = start + [0.0, 0.0, 0.03]
    lower = cartesian_trajectory(robot, [Line(above, start)], 1.0)  # the pen down onto the tablet
    circle = cartesian_trajectory(robot, [Arc(centre, start, 2 * np.pi)], 6.0, q_start=lower.q[-1])  # one turn in 6 s
    with manip.open_arm(robot.params, manip.Simulated(realtime=False)) as arm:
        for plan in (lower, circle):
            result = Runner(arm, robot, RunOptions()).run(plan)
            if not result.completed:
                raise SystemExit(f"stopped: {result.cause}")
        drawn = np.array([robot.fk(q) for q in result.q])
    radius_error = np.abs(np.linalg.norm((drawn - centre)[:, :2], axis=1) - 0.03)
    print(
        f"circle drawn: radius within {radius_error.max() * 1e3:.2f} mm of 30 mm, plane within "
        f"{np.abs(drawn[:, 2] - centre[2]).max() * 1e3:.2f} mm"
    )
