"""FK and IK: single call and a batch of 100,000, with peers in the same run.

Peers: Pinocchio's framesForwardKinematics for FK (what a generic model gives), and
PlaCo's numeric IK for IK. Targets (issue 2): analytic IK single call <= 5 us, batch
of 100,000 <= 20 ms, ``import manip`` <= 0.5 s.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time

import numpy as np
import pinocchio as pin
from _util import per_call, report

from manip import Robot


def import_time(repeat: int = 11) -> float:
    runs = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import manip"], check=True)
        runs.append(time.perf_counter() - start)
    return statistics.median(runs)


def main() -> None:
    robot = Robot.load("manip3")
    rng = np.random.default_rng(0)
    q = rng.uniform(robot.params.lower_limits, robot.params.upper_limits, (100_000, 3))
    points = robot.fk(q)
    q0, p0 = q[0].copy(), points[0].tolist()
    model, data = robot.model, robot.data
    fid = robot.tool_frame_id

    def pin_fk():
        pin.framesForwardKinematics(model, data, q0)
        return data.oMf[fid].translation

    fk_single = per_call(lambda: robot.fk(q0), 20_000)
    fk_pin = per_call(pin_fk, 20_000)
    fk_batch = per_call(lambda: robot.fk(q), 5)
    ik_single = per_call(lambda: robot.ik(p0), 20_000)
    ik_single_near = per_call(lambda: robot.ik(p0, q_near=q0), 20_000)
    ik_batch = per_call(lambda: robot.ik(points), 5)
    ik_batch_near = per_call(lambda: robot.ik(points, q_near=q), 5)
    placo_single = per_call(lambda: robot.ik(points[0], q_near=q0 + 0.1, method="placo"), 200)
    report(
        "kinematics (median per call)",
        [
            ("fk single, analytic", fk_single, f"peer Pinocchio FK {fk_pin * 1e6:.2f} us: x{fk_pin / fk_single:.1f}"),
            ("fk batch 100,000, analytic (numpy)", fk_batch, ""),
            ("ik single, analytic (all 4 solutions)", ik_single, "target <= 3 us (issue 18)"),
            ("ik single, analytic, nearest to q_near", ik_single_near, ""),
            ("ik batch 100,000, analytic", ik_batch, "target <= 8 ms (issue 18)"),
            ("ik batch 100,000, analytic, nearest to q_near (N, 3)", ik_batch_near, "target <= 8 ms (issue 18)"),
            ("ik single, PlaCo numeric (peer)", placo_single, f"analytic is x{placo_single / ik_single:.0f} faster"),
            ("import manip (fresh interpreter, incl. start-up)", import_time(), "target <= 0.5 s"),
        ],
    )


if __name__ == "__main__":
    main()
