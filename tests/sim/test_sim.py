"""The simulated arm against Pinocchio, the PID, the feedforward, and the experiments."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from manip.control.controllers import PID, Feedforward
from manip.model.robot import Robot
from manip.motion.trajectory import movement, rest_to_rest
from manip.sim import Mismatch, Plant, SimOptions, simulate
from manip.sim.plant import true_params

RNG = np.random.default_rng(11)


def pinocchio_acceleration(robot, plant, q, dq, u):
    """The plant's acceleration written independently: Pinocchio ABA with armature + the drive torques."""
    model = robot.model.copy()
    model.armature = plant.P[4]
    data = model.createData()
    gain, emf, visc, coul, _, k, rest, width = plant.P
    tau = gain * u - emf * dq - (visc * dq + coul * np.tanh(dq / width)) - k * (q - rest)
    return pin.aba(model, data, q, dq, tau)


@pytest.mark.parametrize(
    "mismatch", [Mismatch(), Mismatch(mass=1.3, inertia=0.8, friction=2.0, cable_spring=3.0, cable_rest=0.2)]
)
def test_plant_acceleration_equals_pinocchio_aba(robot, mismatch):
    plant = Plant.build(robot.params, mismatch)
    truth = Robot(true_params(robot.params, mismatch))
    for _ in range(200):
        q, dq, u = RNG.uniform(-2, 2, 3), RNG.uniform(-3, 3, 3), RNG.uniform(-24, 24, 3)
        assert np.abs(plant.acceleration(q, dq, u) - pinocchio_acceleration(truth, plant, q, dq, u)).max() < 1e-9


def test_rig_plant_equals_pinocchio_aba(rig):
    plant = Plant.build(rig.params)
    for _ in range(50):
        q, dq, u = RNG.uniform(-3, 3, 1), RNG.uniform(-3, 3, 1), RNG.uniform(-24, 24, 1)
        assert np.abs(plant.acceleration(q, dq, u) - pinocchio_acceleration(rig, plant, q, dq, u)).max() < 1e-10


def test_zero_gains_and_perfect_feedforward_track_the_plant(robot):
    # no mismatch, no quantization, and the model's friction with the plant's own smooth sign
    traj = movement(robot.params, "comparison", robot.params.control.rate)
    perfect = Feedforward(robot, "dynamic", sign_width=robot.params.smooth_sign_width)
    result = simulate(robot, traj, perfect, options=SimOptions(quantize=False), gains=np.zeros((3, 3)))
    assert result.mse.max() < 1e-6, result.mse
    # the thesis's exact-sign feedforward differs only around zero speed
    exact_sign = Feedforward(robot, "dynamic", sign_width=0.0)
    exact = simulate(robot, traj, exact_sign, options=SimOptions(quantize=False), gains=np.zeros((3, 3)))
    assert exact.mse.max() < 1e-4


def test_the_feedforward_ramps_through_a_reversal_and_tracks_the_demo_within_2_mrad(robot):
    from manip.movements import library

    traj = library.plan(library.read(library.DEMO_DIR / "demo_square.yaml", robot.params), robot)
    width = robot.params.control.feedforward_sign_width
    assert width > 0
    smooth = simulate(robot, traj, "dynamic")  # the file's width
    exact = simulate(robot, traj, Feedforward(robot, "dynamic", sign_width=0.0))
    step = {name: np.abs(np.diff(r.u_ff, axis=0)).max() for name, r in (("smooth", smooth), ("exact", exact))}
    assert step["exact"] > 3.0, step  # [V]: the exact sign steps by 2 T_c at a reversal, in one period
    assert step["smooth"] < 0.2, step  # [V] per 1 ms period
    rms = np.sqrt(smooth.mse) * 1e3
    assert rms.max() <= 2.0, rms  # [mrad]; the exact sign: 3.9 on the shoulder
    assert np.sqrt(exact.mse[1]) * 1e3 > 2.0
    with pytest.raises(Exception, match="sign width"):
        Feedforward(robot, "dynamic", sign_width=-1.0)


def test_feedforward_lowers_the_error_several_fold_under_mismatch(robot):
    traj = movement(robot.params, "comparison", robot.params.control.rate)
    mismatch = Mismatch(mass=1.15, inertia=1.15, friction=1.3)
    pid = simulate(robot, traj, "none", mismatch)
    ff = simulate(robot, traj, "dynamic", mismatch)
    assert (pid.mse / ff.mse > 3).all(), (pid.mse, ff.mse)
    static = simulate(robot, traj, "static", mismatch)
    assert static.mse[1] < pid.mse[1]  # gravity compensation helps the shoulder


def test_pid_saturates_and_does_not_wind_up(robot):
    pid = PID(robot.params)
    u, parts = pid.update([10.0, -10.0, 0.0], [0.0, 0.0, 0.0])
    assert u.tolist() == [24.0, -24.0, 0.0] and parts[0] == 250.0
    integral = pid.state[:, 0].copy()
    for _ in range(1000):  # held in saturation for a second: the integral must not grow
        pid.update([10.0, -10.0, 0.0], [0.0, 0.0, 0.0])
    assert np.array_equal(pid.state[:, 0], integral)
    # unsaturated: it integrates the error
    pid.reset()
    for _ in range(1000):
        pid.update([0.01, 0.0, 0.0], [0.0, 0.0, 0.0])
    assert pid.state[0, 0] == pytest.approx(0.01, rel=1e-9)


def test_pid_derivative_acts_on_the_measurement(robot):
    pid = PID(robot.params)
    pid.update([0.0] * 3, [0.0] * 3)
    u_step, _ = pid.update([0.5, 0.0, 0.0], [0.0, 0.0, 0.0])  # a reference step: no derivative kick
    assert u_step[0] == pytest.approx(25.0 * 0.5, abs=1e-12)
    pid.reset()
    pid.update([0.0] * 3, [0.0] * 3)
    u_move, _ = pid.update([0.0] * 3, [0.001, 0.0, 0.0])  # the arm moves: the D term opposes it
    assert u_move[0] < -25.0 * 0.001


def test_quantization_noise_and_delay_options(robot):
    traj = rest_to_rest([[0, 0, 0], [0.3, 0.2, -0.2]], 1.0, rate=1000.0)
    exact = simulate(robot, traj, "dynamic", options=SimOptions(quantize=False))
    counts = simulate(robot, traj, "dynamic")
    resolution = 2 * np.pi / 63488
    readings = counts.q_measured / resolution
    assert np.abs(readings - np.round(readings)).max() < 1e-6  # whole encoder counts
    assert np.abs(counts.q - exact.q).max() < 1e-3
    noisy = simulate(robot, traj, "dynamic", options=SimOptions(noise_std=1e-3, seed=1))
    again = simulate(robot, traj, "dynamic", options=SimOptions(noise_std=1e-3, seed=1))
    assert np.array_equal(noisy.q, again.q) and not np.array_equal(noisy.q, counts.q)
    delayed = simulate(robot, traj, "dynamic", options=SimOptions(delay=True))
    previous_readings = np.round(delayed.q[:-1] / resolution) * resolution
    assert np.abs(delayed.q_measured[1:] - previous_readings).max() < 1e-12  # one sample late


def test_integration_converges(robot):
    traj = movement(robot.params, "comparison", robot.params.control.rate)
    coarse = simulate(robot, traj, "none", options=SimOptions(plant_rate=1000.0))
    fine = simulate(robot, traj, "none", options=SimOptions(plant_rate=8000.0))
    default = simulate(robot, traj, "none")
    assert np.abs(default.q - fine.q).max() < 1e-6
    assert np.abs(coarse.q - fine.q).max() < 1e-4
    with pytest.raises(ValueError, match="whole multiple"):
        simulate(robot, traj, "none", options=SimOptions(plant_rate=1500.0))


def test_feedforward_mode_checked(robot):
    with pytest.raises(ValueError, match="feedforward mode"):
        Feedforward(robot, "magic")
    with pytest.raises(ValueError, match="mismatch mass"):
        Mismatch(mass=0.0)


def _experiment(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "manip_apps.cli", "experiment", *args],
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )


@pytest.mark.parametrize("which,controllers", [("arm", ["pid", "ff"]), ("rig", ["pid", "static", "dynamic"])])
def test_experiment_commands(tmp_path, which, controllers):
    result = json.loads(_experiment(which, "--runs", "3", "--json", "--out", str(tmp_path)).stdout)
    for name in controllers:
        assert len(result[name]["mse"]) == 3 and len(result[name]["mean_mse"]) == (3 if which == "arm" else 1)
        # the runs differ as a real arm's would (friction, cable preload, start pose), not by noise alone
        assert min(result[name]["relative_spread"]) > 0.005, result[name]["relative_spread"]
    for path in result["figures"]:
        assert open(path, "rb").read(8) == b"\x89PNG\r\n\x1a\n"
    # the agreement says what the numbers say
    for a in result["agreement"]:
        j = 0 if which == "rig" else ["column", "shoulder", "elbow"].index(a["joint"])
        sim = result[a["worse"]]["mean_mse"][j] / result[a["better"]]["mean_mse"][j]
        thesis = result["thesis_mean_mse"][a["worse"]][j] / result["thesis_mean_mse"][a["better"]][j]
        assert sim == pytest.approx(a["simulation_ratio"]) and thesis == pytest.approx(a["thesis_ratio"])
        assert thesis > 1
        assert a["agrees"] == (sim > 1)
    verdicts = {(a["joint"], a["better"], a["worse"]): a["agrees"] for a in result["agreement"]}
    if which == "rig":  # the thesis's ranking, every pair
        assert len(verdicts) == 3 and all(verdicts.values())
    else:  # the thesis ranks PID first on the column; the simulation does not (docs/fidelity.md)
        assert verdicts == {
            ("column", "pid", "ff"): False,
            ("shoulder", "ff", "pid"): True,
            ("elbow", "ff", "pid"): True,
        }


@pytest.mark.slow
def test_the_table18_friction_variant_reproduces_the_thesis_column_and_says_so(tmp_path):
    text = _experiment("arm", "--runs", "2", "--variant", "table18-friction", "--out", str(tmp_path)).stdout
    lines = {line.split()[0]: line for line in text.splitlines() if line.rstrip().endswith(("agrees", "DISAGREES"))}
    assert lines["column"].endswith("-> agrees") and "pid better than ff" in lines["column"]
    assert lines["elbow"].endswith("-> DISAGREES")  # the price: Table 18's elbow friction is far off its drive's
    assert "Variant table18-friction" in text and "2 of 3 rankings agree" in text


@pytest.mark.slow
@pytest.mark.parametrize("which", ["arm", "rig"])
def test_the_duty_cycle_variant_runs_the_thesis_feedforward_beside_the_drive_models(tmp_path, which):
    """Issue 29: gains x24 (a duty cycle of the 24 V supply) and every feedforward twice: as
    the thesis built it (torque / 31, the gravity of the rig's dynamic one x5.6, under the
    thesis's name and figure) and the drive model's exact voltage beside it (*_model, no thesis figure)."""
    result = json.loads(
        _experiment(which, "--runs", "2", "--variant", "duty-cycle", "--json", "--out", str(tmp_path)).stdout
    )
    n = 3 if which == "arm" else 1
    assert result["setup"]["gain_scale"] == [24.0] * n
    built = ["ff"] if which == "arm" else ["static", "dynamic"]
    for name in built:
        assert (
            "as the thesis built it" in result["setup"]["feedforward"][name]
            and "/ 31" in result["setup"]["feedforward"][name]
        )
        assert result["setup"]["feedforward"][f"{name}_model"] in ("static", "dynamic")
        assert result["thesis_mean_mse"][f"{name}_model"] == [None] * n
    if which == "rig":
        assert "gravity x 5.6" in result["setup"]["feedforward"]["dynamic"]
        assert "x 5.6" not in result["setup"]["feedforward"]["static"]
    compared = {(a["better"], a["worse"]) for a in result["agreement"]}
    assert not any(name.endswith("_model") for pair in compared for name in pair)  # only the thesis's own figures
    text = _experiment(which, "--runs", "2", "--variant", "duty-cycle", "--out", str(tmp_path)).stdout
    assert "Variant duty-cycle" in text and "rankings agree with the thesis" in text


def test_the_duty_cycle_feedforward_is_the_thesis_path(robot):
    """u_ff = (model torque, its gravity x strengthening) / 31 x volts per unit: no drive model."""
    from manip.control.controllers import DutyCycle, Feedforward

    q = np.array([[0.3, 0.9, -0.4], [0.0, 0.5, 0.2]])
    rest = 0 * q
    static = Feedforward(robot, "static", duty=DutyCycle((24.0, 24.0, 24.0), 31.0)).voltages(q, rest, rest)
    assert np.allclose(static, robot.gravity(q) / 31.0 * 24.0, rtol=1e-12, atol=1e-15)
    duty = DutyCycle((24.0, 24.0, 24.0), 31.0, 5.6)
    dynamic = Feedforward(robot, "dynamic", sign_width=0.0, duty=duty).voltages(q, rest, rest)  # at rest: gravity
    assert np.allclose(dynamic, 5.6 * robot.gravity(q) / 31.0 * 24.0, rtol=1e-9, atol=1e-12)
    assert not np.allclose(static, Feedforward(robot, "static").voltages(q, rest, rest))


def test_the_calibration_says_how_well_the_scale_is_determined_and_the_duty_cycle_reading(robot):
    """Issue 29: within 10 % of the best score the scale is pinned to a grid step; a duty cycle
    of 24 V puts the column, the elbow and the rig within 1.4x of the thesis (the shoulder
    is off in every reading), at a worst factor below V/rad's and V/deg's."""
    from manip.analysis.calibration import Reading, determined_range, named_readings

    made = [
        Reading(k, 1.0, 1.0, np.array([w, 1.0, 1.0, 1.0]))
        for k, w in ((5.0, 2.9), (10.0, 2.05), (12.0, 2.0), (20.0, 2.5))
    ]
    assert determined_range(made, 0.10) == (10.0, 12.0) and determined_range(made, 0.5) == (5.0, 20.0)
    by_name = {r.name.split(" (")[0]: r.best for r in named_readings(segments=(1.0, 2.0))}
    duty = by_name["duty cycle of 24 V"]
    column, shoulder, elbow, rig = duty.ratios
    assert all(1 / 1.4 < v < 1.4 for v in (column, elbow, rig)), duty.ratios
    assert shoulder < 0.3
    assert duty.worst < min(by_name["V/rad"].worst, by_name["V/deg"].worst) / 5


def test_one_reading_puts_both_tables_pid_figures_within_3x(robot):
    from manip.analysis.calibration import search
    from manip.analysis.experiments import CALIBRATED_GAIN_SCALE, CALIBRATED_SEGMENTS

    readings = search(gain_scales=(1.0, CALIBRATED_GAIN_SCALE, 180 / np.pi), segments=(1.5, 2.0, 4.0))
    best = readings[0]
    assert (best.gain_scale, best.arm_segment, best.rig_segment) == (
        CALIBRATED_GAIN_SCALE,
        CALIBRATED_SEGMENTS["manip3"],
        CALIBRATED_SEGMENTS["test_rig"],
    )
    assert best.worst < 3.0, best.ratios  # docs/fidelity.md: 2.56x
    volts_per_rad = min(r.worst for r in readings if r.gain_scale == 1.0)
    volts_per_degree = min(r.worst for r in readings if r.gain_scale > 50)
    assert volts_per_rad > 100 and volts_per_degree > 10  # neither natural unit comes near


@pytest.mark.slow
def test_compiled_plant_is_cached_across_processes(tmp_path):
    """A second process loads the plant kernels from numba's cache instead of compiling them
    again (kernels typed from the ``terms`` dispatcher were recompiled, and their cache index
    grew, in every process until numba could no longer write it)."""
    import os

    script = (
        "import time; from manip import Robot; from manip.arm.simulated import SimArm; from manip.sim import simulate;"
        "from manip.motion.trajectory import rest_to_rest; r = Robot.load('manip3'); t = time.perf_counter();"
        "SimArm(r.params); simulate(r, rest_to_rest([[0, 0, 0], [0.1, 0.1, 0.1]], 0.2)); print(time.perf_counter() - t)"
    )
    env = os.environ | {"NUMBA_CACHE_DIR": str(tmp_path)}
    runs = [
        float(
            subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True).stdout
        )
        for _ in range(3)
    ]
    entries = {
        k: len(list(tmp_path.rglob(f"plant_kernels.{k}-*.nbc"))) for k in ("acceleration", "advance", "closed_loop")
    }
    assert entries == dict.fromkeys(entries, 1), entries  # one compiled overload each, whatever the number of processes
    assert max(runs[1:]) < 0.5 * runs[0], runs  # the later processes did not compile


@pytest.mark.parametrize("which", ["arm", "rig"])
def test_experiment_figure_text_overlaps_nothing(which):
    """Issue 16: the rig figure's title lay over the panel titles, and the error axis labels
    crowded the panels to their left. Every text's box must stay clear of the others and of
    the axes it does not belong to."""
    from manip.analysis import experiments
    from manip.analysis.plotting import pyplot

    fig = experiments.figure(experiments.run(experiments.SETUPS[which], runs=1))
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    boxes = [("suptitle", fig._suptitle.get_window_extent(renderer))]  # matplotlib keeps it there
    for k, ax in enumerate(fig.axes):
        boxes += [(f"axes {k} title", ax.title.get_window_extent(renderer))]
        boxes += [(f"axes {k} y label", ax.yaxis.label.get_window_extent(renderer))]
    texts = [(name, box) for name, box in boxes if box.width > 0]
    for i, (a, box_a) in enumerate(texts):
        for b, box_b in texts[i + 1 :]:
            assert not box_a.overlaps(box_b), f"{a} overlaps {b}"
    for name, box in texts:
        for k, ax in enumerate(fig.axes):
            if name.startswith(f"axes {k} "):
                continue
            assert not box.overlaps(ax.get_window_extent(renderer)), f"{name} overlaps axes {k}"
    pyplot().close(fig)


def test_the_motors_step_with_the_cached_address_is_the_dispatchers_step():
    """SimulatedMotors hands the RK4 kernel a TermsAddress (the compiled terms' address
    looked up once) instead of the dispatcher: bit for bit the same plant."""
    from manip.model.params import load_params
    from manip.sim import plant_kernels
    from manip.sim.motors import SimulatedMotors
    from manip.sim.plant import Mismatch, Plant

    plant = Plant.build(load_params("manip3"), Mismatch(mass=1.15, friction=1.3, cable_spring=1.5))
    motors = SimulatedMotors(plant, [0.2, 0.9, -0.5])
    q, dq, ext = motors.q.copy(), motors.dq.copy(), np.zeros(3)
    rng = np.random.default_rng(3)
    for _ in range(200):
        u = rng.uniform(-24, 24, 3)
        motors.advance(u, 1e-3)
        plant_kernels.advance(plant.terms, q, dq, u, ext, 1e-3, motors.substeps, plant.theta, plant.P)
    assert np.array_equal(motors.q, q) and np.array_equal(motors.dq, dq)
