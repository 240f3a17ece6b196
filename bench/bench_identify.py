"""Identification accuracy, and its cost, on the simulated arm with known "true" parameters.

Three 20 s excitations (seeds 0, 1, 2) recorded in direct mode on a SimArm whose masses
and inertias are x1.15 and friction x1.3 of the parameter file (encoder counts, no added
noise), each identified on its own; then the same with the thesis's stiff cable on the
column (1.5 N m/rad), identified with and without the spring term. Reported: friction
and base-parameter errors against the truth, errors in standard errors, condition and
residual, the identification time, and the comparison movement's MSE with identified
vs nominal feedforward on the mismatched plant (the issue's targets: friction 5 %, base
parameters 10 %).

``serial``: three 10 s excitations in real time through `manip emulator` (a real pty), as
`manip identify --excite --port` runs them, each identified against the emulator's nominal
parameters; reported with the log's late host cycles, since the log assumes each command
acts from the device's next tick. ``python bench/bench_identify.py [sim] [serial]``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _util import size

from manip import Robot
from manip.analysis.identify import IdentifiedModel, base_parameters, excitation, identify_logs
from manip.arm.protocol import Mode
from manip.arm.simulated import SimArm
from manip.control.controllers import Feedforward
from manip.motion.trajectory import movement
from manip.run.log import read_log
from manip.run.runner import Runner, RunOptions
from manip.sim import Mismatch, plant_kernels, simulate
from manip.sim.plant import Plant, true_params

MISMATCH = Mismatch(mass=1.15, inertia=1.15, friction=1.3)
CABLE = Mismatch(mass=1.15, inertia=1.15, friction=1.3, cable_spring=1.5)


def record(robot: Robot, seed: int, mismatch: Mismatch, path: Path) -> Path:
    traj, _ = excitation(robot, size(20.0, 6.0), seed=seed)
    with SimArm(robot.params, q0=traj.q[0], mismatch=mismatch) as arm:
        Runner(arm, robot, RunOptions(mode=Mode.DIRECT, log_path=path, tracking_tolerance=1.0)).run(traj)
    return path


def truth(robot: Robot, mismatch: Mismatch) -> tuple[np.ndarray, np.ndarray]:
    """The plant's regressor column vector (inertial, armature, friction) and its P constants."""
    plant = Plant.build(robot.params, mismatch)
    true = Robot(true_params(robot.params, mismatch))
    theta = np.concatenate([true.model.inertias[i].toDynamicParameters() for i in range(1, len(true.model.inertias))])
    full = np.concatenate(
        [
            theta,
            true.armature * mismatch.inertia,
            plant.P[plant_kernels.ROW_VISCOUS],
            plant.P[plant_kernels.ROW_COULOMB],
        ]
    )
    return full, plant.P


def main() -> None:
    robot = Robot.load("manip3")
    full, P = truth(robot, MISMATCH)
    comparison = movement(robot.params, "comparison", robot.params.control.rate)
    nominal = simulate(robot, comparison, "dynamic", MISMATCH).mse
    print(
        "\nidentification, 20 s excitations on the mismatched simulated arm (targets: friction 5 %, base parameters 10 %)"
    )
    with tempfile.TemporaryDirectory() as folder:
        for seed in size((0, 1, 2), (0,)):
            log = record(robot, seed, MISMATCH, Path(folder) / f"seed{seed}.csv")
            start = time.perf_counter()
            est = identify_logs(robot, [log])
            seconds = time.perf_counter() - start
            base_true = base_parameters(robot).of(full)[: len(est.base)]
            error = np.abs(est.base - base_true)
            dominant = np.abs(base_true) > 0.01
            determined = est.base_se < 0.05 * np.abs(est.base)
            relative = error / np.maximum(np.abs(base_true), 1e-300)
            identified = simulate(
                robot,
                comparison,
                Feedforward(robot, "dynamic", identified=IdentifiedModel.from_estimate(robot, est)),
                MISMATCH,
            ).mse
            print(
                f"  seed {seed}: friction B {np.abs(est.viscous / P[plant_kernels.ROW_VISCOUS] - 1).max() * 100:.2f} %, "
                f"Qc {np.abs(est.coulomb / P[plant_kernels.ROW_COULOMB] - 1).max() * 100:.2f} %; "
                f"dominant base ({dominant.sum()}) {relative[dominant].max() * 100:.2f} %, "
                f"well-determined ({determined.sum()}) {relative[determined].max() * 100:.2f} %, "
                f"largest error {(error / est.base_se).max():.1f} standard errors; condition {est.condition:.1f}, "
                f"residual {est.residual_rms:.4f} N m; identify {seconds:.2f} s; "
                "MSE identified/nominal feedforward "
                + " / ".join(f"1/{m / i:.0f}" for m, i in zip(nominal, identified))
            )
        log = record(robot, 0, CABLE, Path(folder) / "cable.csv")
        with_spring = identify_logs(robot, [log], springs=["column"])
        without = identify_logs(robot, [log])
        print(
            f"  cable 1.5 N m/rad on the column: stiffness {with_spring.stiffness[0]:.4f} +- {with_spring.stiffness_se[0]:.4f} N m/rad; "
            f"residual {with_spring.residual_rms:.4f} N m with the spring term, {without.residual_rms:.3f} N m without"
        )


def serial(runs: int = 3) -> None:
    robot = Robot.load("manip3")
    nominal = Plant.build(robot.params).P  # the emulator runs the nominal parameters
    print("\nidentification over the serial link, 10 s excitations in real time through the emulator")
    cli = [sys.executable, "-m", "manip_apps.cli"]
    with tempfile.TemporaryDirectory() as folder:
        for run in range(runs):
            emulator = subprocess.Popen(
                [*cli, "emulator"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True
            )
            try:
                port = emulator.stdout.readline().strip()
                log = Path(folder) / f"serial{run}.csv"
                subprocess.run(
                    [*cli, "identify", "--excite", "--port", port, "--duration", str(size(10, 4)), str(log)],
                    check=True,
                    capture_output=True,
                )
            finally:
                emulator.terminate()
                emulator.wait(timeout=10)
            out = json.loads(
                subprocess.run(
                    [*cli, "identify", str(log), "--json"], check=True, capture_output=True, text=True
                ).stdout
            )
            viscous = np.array([out["friction"][j]["viscous"] for j in robot.joint_names])
            coulomb = np.array([out["friction"][j]["coulomb"] for j in robot.joint_names])
            steps = np.round(np.diff(read_log(log)["t"]) * 1e3)
            print(
                f"  run {run}: friction B {np.abs(viscous / nominal[plant_kernels.ROW_VISCOUS] - 1).max() * 100:.2f} %, "
                f"Qc {np.abs(coulomb / nominal[plant_kernels.ROW_COULOMB] - 1).max() * 100:.2f} %; "
                f"{(steps > 1).sum()} of {len(steps)} host cycles late (longest {steps.max():.0f} ms)"
            )


if __name__ == "__main__":
    parts = [a for a in sys.argv[1:] if a in ("sim", "serial")] or ["sim", "serial"]
    if "sim" in parts:
        main()
    if "serial" in parts:
        serial(size(3, 1))
