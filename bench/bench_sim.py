"""Closed-loop simulation of the 6 s comparison movement with dynamic feedforward at 1 kHz.

Target (issue 4): >= 100x faster than real time. Peer in the same run: the
straightforward Python loop over Pinocchio (pin.aba in an RK4 at the same plant
rate, a numpy PID), computing the same closed loop.
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin
from _util import per_call, report

from manip import Robot
from manip.control.controllers import Feedforward, gains_matrix
from manip.motion.trajectory import movement
from manip.sim import Mismatch, Plant, plant_kernels, simulate
from manip.sim.simulate import SimOptions, closed_loop_arguments


def python_pinocchio_loop(robot: Robot, plant: Plant, traj, u_ff: np.ndarray, substeps: int = 2) -> np.ndarray:
    """The peer: the same closed loop written plainly in Python with Pinocchio's ABA."""
    model = robot.model.copy()
    model.armature = plant.P[plant_kernels.ROW_ARMATURE]
    data = model.createData()
    gain, emf, visc, coul, _, k, rest, width = plant.P
    gains = gains_matrix(robot.params)
    kp, ki, kd = gains[:, 0], gains[:, 1], gains[:, 2]
    dt = 1.0 / robot.params.control.rate
    h = dt / substeps
    alpha = dt / (robot.params.control.derivative_filter_time_constant + dt)
    limit = robot.params.control.supply_voltage

    def accel(q, dq, u):
        tau = gain * u - emf * dq - (visc * dq + coul * np.tanh(dq / width)) - k * (q - rest)
        return pin.aba(model, data, q, dq, tau)

    q, dq = traj.q[0].copy(), np.zeros(3)
    integral, speed, previous = np.zeros(3), np.zeros(3), q.copy()
    log = np.empty_like(traj.q)
    for step in range(len(traj.t)):
        y = np.round(q / plant.resolution) * plant.resolution
        speed += alpha * ((y - previous) / dt - speed)
        previous = y
        e = traj.q[step] - y
        unsat = (
            kp * e + ki * integral + kd * (traj.dq[step] - speed) + u_ff[step]
        )  # D on the planned minus the measured speed
        u = np.clip(unsat, -limit, limit)
        integral += np.where((u == unsat) | (unsat * e < 0), e * dt, 0.0)
        log[step] = q
        for _ in range(substeps):
            a1 = accel(q, dq, u)
            a2 = accel(q + 0.5 * h * dq, dq + 0.5 * h * a1, u)
            a3 = accel(q + 0.5 * h * (dq + 0.5 * h * a1), dq + 0.5 * h * a2, u)
            a4 = accel(q + h * (dq + 0.5 * h * a2), dq + h * a3, u)
            q = q + h / 6 * (dq + 2 * (dq + 0.5 * h * a1) + 2 * (dq + 0.5 * h * a2) + (dq + h * a3))
            dq = dq + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    return log


def step_by_step(robot: Robot, plant: Plant) -> None:
    """The simulated arm one control period at a time (SimArm, the emulator): the firmware's
    C core's tick on the simulated motors (issue 36: <= 20 us; the Python device it replaced
    took about 275 us on a quiet machine), and the motors' RK4 step alone, against the same
    step handed numba's dispatcher (the address looked up in every call, as before
    TermsAddress)."""
    from manip.arm.protocol import Mode
    from manip.arm.simulated import SimulatedDevice
    from manip.sim.motors import SimulatedMotors

    device = SimulatedDevice(robot.params, q0=[0.3, 0.6, -0.5])
    device.enable(Mode.STREAMING)
    motors = SimulatedMotors(plant, np.zeros(3))
    u = np.zeros(3)
    q, dq, ext = np.zeros(3), np.zeros(3), np.zeros(3)
    tick_time = per_call(device.tick, 2000, repeat=7)
    batched = per_call(lambda: device.run(1000), 5, repeat=7) / 1000
    core_time = per_call(lambda: device.core.tick(device.motors.counts()), 2000, repeat=7)
    step = per_call(lambda: motors.advance(u, 1e-3), 2000, repeat=7)
    peer = per_call(
        lambda: plant_kernels.advance(plant.terms, q, dq, u, ext, 1e-3, 2, plant.theta, plant.P), 500, repeat=7
    )
    report(
        "step by step, one 1 kHz period per call (SimArm, the emulator)",
        [
            (
                "C core tick on the simulated motors",
                tick_time,
                f"{1e-3 / tick_time:.0f}x real time (target <= 20 us; the Python device: 275 us)",
            ),
            ("  of which the core's tick (ctypes) and the counts", core_time, ""),
            (
                "the same periods in one compiled loop (device.run: SimArm's catching up, the idle emulator)",
                batched,
                f"x{tick_time / batched:.1f} faster than one per call",
            ),
            ("  the motors' RK4 step (TermsAddress)", step, ""),
            ("  peer: the same step handed the dispatcher", peer, f"ours x{peer / step:.1f} faster"),
        ],
    )


def main() -> None:
    robot = Robot.load("manip3")
    traj = movement(robot.params, "comparison", robot.params.control.rate)
    duration = traj.duration
    steps = len(traj.t)
    plant = Plant.build(robot.params)
    simulate(robot, traj, "dynamic")  # compile / load the kernels
    whole = per_call(lambda: simulate(robot, traj, "dynamic"), 1, repeat=15)
    dt = 1.0 / robot.params.control.rate
    q_mid, dq_mid, ddq_mid = traj.at(traj.t + 0.5 * dt)
    u_ff = np.ascontiguousarray(Feedforward(robot, "dynamic").voltages(q_mid, dq_mid, ddq_mid))
    args = closed_loop_arguments(robot, traj, u_ff, plant)
    loop_only = per_call(lambda: plant_kernels.closed_loop(*args), 1, repeat=15)
    start = time.perf_counter()
    substeps = int(round(SimOptions().plant_rate / robot.params.control.rate))
    peer_q = python_pinocchio_loop(robot, plant, traj, u_ff, substeps)
    peer = time.perf_counter() - start
    ours = simulate(robot, traj, "dynamic")
    agreement = np.abs(peer_q - ours.q).max()
    report(
        f"closed loop, comparison movement ({duration:g} s, {steps} control steps at 1 kHz, "
        f"RK4 plant at {SimOptions().plant_rate / 1e3:g} kHz)",
        [
            (
                "simulate(), dynamic feedforward, everything",
                whole,
                f"{duration / whole:.0f}x real time (target >= 500x)",
            ),
            ("  of which the compiled loop", loop_only, f"{loop_only / steps * 1e6:.2f} us per control step"),
            (
                "peer: plain Python loop over pin.aba (same loop)",
                peer,
                f"{duration / peer:.0f}x real time; ours x{peer / whole:.0f} faster",
            ),
        ],
    )
    print(f"  max |q| difference ours vs peer over the run: {agreement:.1e} rad (same plant, same PID)")
    step_by_step(robot, plant)
    print(
        "\ntracking of the shipped demos, PID + dynamic feedforward, RMS per joint [mrad] (issue 6: a taught movement <= 2)"
    )
    from manip.movements import library

    for name in ("demo_wave", "demo_square", "demo_pick_place"):
        traj = library.plan(library.read(library.DEMO_DIR / f"{name}.yaml", robot.params), robot)
        for label, mismatch in (
            ("nominal plant", Mismatch()),
            ("mass, inertia x1.15, friction x1.3", Mismatch(mass=1.15, inertia=1.15, friction=1.3)),
        ):
            rms = np.sqrt(simulate(robot, traj, "dynamic", mismatch).mse) * 1e3
            print(f"  {name:<16} {label:<36} " + " / ".join(f"{v:.2f}" for v in rms))


if __name__ == "__main__":
    main()
