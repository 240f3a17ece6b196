"""The collision check, always on (issue 25 §5): a 10 s plan and one jog step, with the plain
per-sample Pinocchio + coal loop beside it.

Targets: a 10 s plan checked in <= 20 ms; one jog step's check <= 0.2 ms (median).

- plan: demo_square (12.2 s, the pen on the tablet for 8 s: every pair near, the hardest case
  for passing samples over) and demo_wave (9.6 s, clear of everything), as the runner checks
  them (``CollisionModel.check_trajectory``: 1 kHz samples, pairs checked when they could
  have closed their gap); the peer: ``pinocchio.computeDistances`` at every 1 kHz sample;
- jog step: one pose (``CollisionModel.closest``: every pair's distance, the nearest named),
  and ``first_hit`` of one pose; the peer: one ``computeDistances``.

    .venv/bin/python bench/bench_collision.py
"""

from __future__ import annotations

import numpy as np
from _util import per_call, report

from manip import Robot
from manip.model.collision import CoalChecker, CollisionModel
from manip.movements.library import Library, plan


def main() -> None:
    robot = Robot.load("manip3")
    model = CollisionModel.of(robot)
    coal = CoalChecker(robot, model)
    library = Library(robot.params)
    rows = []
    for name in ("demo_square", "demo_wave"):
        trajectory = plan(library.load(name), robot)
        q = trajectory.q
        ours = per_call(lambda trajectory=trajectory: model.check_trajectory(trajectory), 1, repeat=21)
        peer = per_call(lambda q=q: [coal.distances(pose) for pose in q], 1, repeat=3)
        per_10s = 10.0 / trajectory.duration
        rows.append(
            (
                f"{name} ({trajectory.duration:.1f} s, {len(q)} samples): kernel",
                ours,
                f"{ours * per_10s * 1e3:.1f} ms per 10 s (target 20)",
            )
        )
        rows.append((f"{name}: computeDistances per sample", peer, f"x{peer / ours:.0f} the kernel"))
    pose = np.array(model.world.ready)
    close = per_call(lambda: model.closest(pose), 2000)
    first = per_call(lambda: model.first_hit(pose[None]), 2000)
    one = per_call(lambda: coal.distances(pose), 500)
    rows.append(("one jog step: closest (every pair, the nearest)", close, "target 0.2 ms"))
    rows.append(("one jog step: first_hit of one pose", first, "target 0.2 ms"))
    rows.append(("one pose: computeDistances", one, f"x{one / close:.1f} closest"))
    report(f"collision check, {len(model.pairs)} pairs (medians)", rows)


if __name__ == "__main__":
    main()
