"""The serial link over a pseudo-terminal to the device emulator (issue 5 targets).

- round-trip time of one frame pair (HEARTBEAT -> STATE);
- streaming for 60 s with host stalls of 50, 100 and 150 ms injected every 5 s:
  target zero buffer underruns and zero watchdog trips;
- direct voltage at 1 kHz for 60 s: median and p99 period error, overruns; goal p99 <= 0.3 ms.
Set BENCH_SECONDS to shorten the two long runs, BENCH_DEVICE=host to run them against the C
firmware's host build instead of `manip emulator` (the same core, in-process). The long
movements are turned away from the tablet, and checked against the arm's body and world. Direct mode takes one round trip per
cycle (the VOLTAGES reply's state).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
from _util import SMOKE

from manip import Robot
from manip.arm.protocol import Flag, Mode
from manip.arm.serial_arm import SerialArm
from manip.motion.trajectory import via_points
from manip.run.runner import Runner, RunOptions

SECONDS = float(os.environ.get("BENCH_SECONDS", "4" if SMOKE else "60"))


DEVICE = os.environ.get("BENCH_DEVICE", "emulator")  #: emulator (manip emulator) or host (the firmware's host build)


def start_emulator():
    extra = ["--firmware", "host"] if DEVICE == "host" else []
    proc = subprocess.Popen(
        [sys.executable, "-m", "manip_apps.cli", "emulator", *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    return proc, proc.stdout.readline().strip()


def long_movement(robot: Robot, seconds: float, seed: int = 1):
    """Random poses turned away from the tablet (the column at 1.2-2.6 rad), from and back to
    the ready pose, drawn again until the plan keeps clear of the arm's body and its world."""
    from manip.model.collision import CollisionModel

    model = CollisionModel.of(robot)
    ready = np.array(model.world.ready)
    away = np.array([1.9, ready[1], ready[2]])
    n = max(1, int(seconds / 2.0) - 3)  # 2 s a segment, within the acceleration limits
    lo, hi = np.array([1.2, -0.5, -1.0]), np.array([2.6, 0.8, 0.4])
    for attempt in range(50):
        rng = np.random.default_rng(seed + attempt)
        poses = np.vstack([ready, away, rng.uniform(lo, hi, (n, 3)), away, ready])
        traj = via_points(poses, 2.0, mode="stop")
        if model.check_trajectory(traj) is None:
            return traj
    raise RuntimeError("no random movement kept clear of the world in 50 draws")


def main() -> None:
    robot = Robot.load("manip3")
    proc, port = start_emulator()
    try:
        with SerialArm(port, robot.params) as arm:
            rtt = []
            for _ in range(200 if SMOKE else 2000):
                t = time.perf_counter()
                arm.read_state()
                rtt.append(time.perf_counter() - t)
            rtt = np.array(rtt) * 1e6
            print(
                f"\nround trip HEARTBEAT -> STATE over the pty: median {np.median(rtt):.0f} us, p99 {np.percentile(rtt, 99):.0f} us, max {rtt.max():.0f} us"
            )

            traj = long_movement(robot, SECONDS)
            stalls = {"next": 5.0, "sizes": [0.05, 0.10, 0.15], "done": [], "flags": Flag(0)}

            def stall(state, reference):
                stalls["flags"] |= state.flags
                if state.time - stalls.setdefault("t0", state.time) >= stalls["next"]:
                    size = stalls["sizes"][len(stalls["done"]) % 3]
                    time.sleep(size)
                    stalls["done"].append(size)
                    stalls["next"] += 5.0

            result = Runner(arm, robot, RunOptions(mode=Mode.STREAMING)).run(traj, on_cycle=stall)
            flags = stalls["flags"]
            print(
                f"streaming {traj.duration:.0f} s with {len(stalls['done'])} host stalls (max {max(stalls['done'], default=0) * 1e3:.0f} ms): "
                f"completed={result.completed} {result.cause}; underruns {int(bool(flags & Flag.UNDERRUN))}, "
                f"watchdog trips {int(bool(flags & Flag.WATCHDOG))} (target 0 and 0); RMS tracking "
                + ", ".join(f"{v * 1e3:.2f}" for v in np.sqrt(result.mse))
                + " mrad"
            )
            arm.reset()

            direct = long_movement(robot, SECONDS)
            result = Runner(arm, robot, RunOptions(mode=Mode.DIRECT)).run(direct)
            periods = np.array(result.periods)
            error = np.abs(periods - 1e-3) * 1e3
            ticks = np.round(np.diff(result.t) * 1e3).astype(int)  # device ticks between the fresh readings acted on
            print(
                f"direct voltage at 1 kHz for {direct.duration:.0f} s: completed={result.completed} {result.cause}; period median "
                f"{np.median(periods) * 1e3:.3f} ms, |period error| median {np.median(error):.3f} ms, p99 {np.percentile(error, 99):.3f} ms "
                f"(goal <= 0.3 ms), max {error.max():.1f} ms, overruns {result.overruns} of {len(periods)} cycles"
            )
            print(
                f"  device ticks acted on: {np.mean(ticks == 1) * 100:.1f} % one tick after the previous, longest gap {ticks.max()} ticks; "
                "RMS tracking " + ", ".join(f"{v * 1e3:.2f}" for v in np.sqrt(result.mse)) + " mrad"
            )
    finally:
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=10)
        print("  emulator: " + err.strip().splitlines()[-1])


if __name__ == "__main__":
    main()
