"""The feedforward's Coulomb sign: exact (the thesis's) against tanh(dq_ref / w) (issue 16).

Not a speed benchmark: the effect of the width w (``control.feedforward_sign_width``) on
the tracking of the shipped demos and on the feedforward voltage's largest step from one
control period to the next, on three plants:

- nominal: the parameter file's plant, whose friction sign is tanh(dq / 0.01 rad/s);
- sharp Coulomb: the same with a 0.001 rad/s sign, closer to a real gearbox's;
- mismatched: masses and inertias x1.15, friction x1.3 (the model is the nominal one).

RMS tracking error per joint [mrad]; the step [V] is max |u_ff[k+1] - u_ff[k]| over the
movement and the joints. The file's width is the one marked ``*``.
"""

from __future__ import annotations

import numpy as np

from manip import Robot
from manip.control.controllers import Feedforward
from manip.movements import library
from manip.sim import Mismatch, Plant, plant_kernels, simulate

WIDTHS = (0.0, 0.002, 0.005, 0.01, 0.02)  #: [rad/s]; 0 is the exact sign
SHARP_PLANT_WIDTH = 0.001  #: [rad/s]


def plants(robot: Robot) -> dict[str, Plant]:
    sharp = Plant.build(robot.params)
    sharp.P[plant_kernels.ROW_SIGN_WIDTH] = SHARP_PLANT_WIDTH
    return {
        "nominal": Plant.build(robot.params),
        "sharp Coulomb": sharp,
        "mismatched": Plant.build(robot.params, Mismatch(mass=1.15, inertia=1.15, friction=1.3)),
    }


def main() -> None:
    robot = Robot.load("manip3")
    chosen = robot.params.control.feedforward_sign_width
    print(__doc__.split("\n\n")[0])
    for name in ("demo_square", "demo_pick_place", "demo_wave"):
        traj = library.plan(library.read(library.DEMO_DIR / f"{name}.yaml", robot.params), robot)
        print(f"\n{name}: RMS error per joint [mrad] / largest feedforward step [V]")
        header = "  sign width        " + "".join(f"{label:>30}" for label in plants(robot))
        print(header)
        for width in WIDTHS:
            ff = Feedforward(robot, "dynamic", sign_width=width)
            label = "exact" if width == 0 else f"{width:g} rad/s"
            cells = []
            for plant in plants(robot).values():
                result = simulate(robot, traj, ff, plant=plant)
                rms = np.sqrt(result.mse) * 1e3
                step = np.abs(np.diff(result.u_ff, axis=0)).max()
                cells.append(" / ".join(f"{v:5.2f}" for v in rms) + f"  {step:4.2f} V")
            mark = "*" if width == chosen else " "
            print(f"  {mark}{label:<17}" + "".join(f"{c:>30}" for c in cells))


if __name__ == "__main__":
    main()
