"""Identification from execution logs, and PID tuning, on the simulated arm with known truth."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

from manip import Robot
from manip.analysis.identify import Filtering, IdentifiedModel, base_parameters, excitation, identify_logs, regressor
from manip.analysis.tune import tune
from manip.arm.protocol import Mode
from manip.arm.simulated import SimArm
from manip.control.controllers import Feedforward
from manip.motion.trajectory import movement, rest_to_rest
from manip.run.log import read_log
from manip.run.runner import Runner, RunOptions
from manip.sim import Mismatch, plant_kernels, simulate
from manip.sim.plant import Plant, true_params

MISMATCH = Mismatch(mass=1.15, inertia=1.15, friction=1.3)
_PLANT = Plant.build(Robot.load("manip3").params, MISMATCH)
TRUE_VISCOUS, TRUE_COULOMB = (
    _PLANT.P[plant_kernels.ROW_VISCOUS],
    _PLANT.P[plant_kernels.ROW_COULOMB],
)  # what the simulated arm feels


@pytest.fixture(scope="module")
def excitation_log(tmp_path_factory):
    robot = Robot.load("manip3")
    traj, condition = excitation(robot, 20.0)
    assert condition < 500
    traj.check(robot.params)
    path = tmp_path_factory.mktemp("ident") / "excitation.csv"
    assert _record(robot, traj, path, MISMATCH).completed  # no added noise: encoder counts only
    return path


def _record(robot, traj, path, mismatch, late_host=None):
    """Run ``traj`` in direct mode on a SimArm under ``mismatch``, logging to ``path``;
    ``late_host(arm)`` may give the runner a per-cycle callback (a host that is late)."""
    with SimArm(robot.params, q0=traj.q[0], mismatch=mismatch) as arm:
        options = RunOptions(mode=Mode.DIRECT, log_path=path, tracking_tolerance=1.0)
        return Runner(arm, robot, options).run(traj, on_cycle=late_host(arm) if late_host else None)


@pytest.fixture(scope="module")
def identified(robot, excitation_log):
    return identify_logs(robot, [excitation_log])


@pytest.mark.slow
def test_friction_recovered_within_5_percent(identified):
    est = identified
    assert np.abs(est.viscous / TRUE_VISCOUS - 1).max() < 0.05, est.viscous
    assert np.abs(est.coulomb / TRUE_COULOMB - 1).max() < 0.05, est.coulomb
    assert est.condition < 100 and est.residual_rms < 0.05
    assert (est.viscous_se > 0).all() and (est.viscous_se < 0.2 * TRUE_VISCOUS).all()


def _true_column_vector():
    """The simulated arm's own values of every regressor column (inertial, armature, friction)."""
    truth = Robot(true_params(Robot.load("manip3").params, MISMATCH))
    theta_true = np.concatenate([truth.model.inertias[i].toDynamicParameters() for i in range(1, 4)])
    return np.concatenate([theta_true, truth.armature * MISMATCH.inertia, TRUE_VISCOUS, TRUE_COULOMB])


def _base_comparison(robot, est):
    """Estimated and true base parameters (the true column vector through the base definitions)."""
    return est, base_parameters(robot).of(_true_column_vector())[: len(est.base)]


def test_base_parameters_reproduce_every_column(robot):
    """Any parameter vector's torques equal those of its base parameters, at states never used to find them."""
    base = base_parameters(robot)
    rng = np.random.default_rng(7)
    W = regressor(robot, *rng.uniform(-3, 3, (3, 20, 3)))
    full = rng.normal(size=W.shape[1])
    assert len(base.columns) < W.shape[1]  # some columns are not identifiable and were merged
    assert np.allclose(W @ full, W[:, base.columns] @ base.of(full), atol=1e-9 * np.abs(W @ full).max())
    inertial = W[:, : base.to_inertial.shape[0]] @ (base.to_inertial @ base.of(full))
    n_inertial = base.to_inertial.shape[0]
    is_inertial = base.columns < n_inertial
    assert np.allclose(
        inertial, W[:, base.columns[is_inertial]] @ base.of(full)[is_inertial], atol=1e-9 * np.abs(inertial).max()
    )


def test_dominant_base_parameters_within_2_percent(robot, identified):
    est, base_true = _base_comparison(robot, identified)
    assert len(est.base) >= 12
    large = np.abs(base_true) > 0.01  # the dominant ones: masses, first moments, main inertias
    assert large.sum() >= 6
    assert (np.abs(est.base - base_true)[large] / np.abs(base_true)[large]).max() < 0.02


def test_well_determined_base_parameters_within_10_percent(robot, identified):
    est, base_true = _base_comparison(robot, identified)
    determined = est.base_se < 0.05 * np.abs(est.base)
    assert determined.sum() >= 8
    relative = np.abs(est.base - base_true)[determined] / np.abs(base_true)[determined]
    assert relative.max() < 0.10, dict(zip(np.array(est.base_columns)[determined], relative.round(3)))
    # the standard errors are honest: no estimate, determined or not, is off by more than 4 of them
    z = (est.base - base_true) / est.base_se
    assert np.abs(z).max() < 4, dict(zip(est.base_columns, z.round(1)))


def test_identified_feedforward_beats_the_mismatched_nominal_model(robot, identified, tmp_path):
    est = identified
    overlay = IdentifiedModel.from_estimate(robot, est).save(tmp_path / "identified.yaml")
    identified = Feedforward(robot, "dynamic", identified=IdentifiedModel.load(robot, overlay))
    traj = movement(robot.params, "comparison", robot.params.control.rate)
    nominal = simulate(robot, traj, "dynamic", MISMATCH)
    better = simulate(robot, traj, identified, MISMATCH)
    assert (better.mse <= nominal.mse).all(), (better.mse, nominal.mse)
    assert better.mse.sum() < 0.2 * nominal.mse.sum()


@pytest.mark.slow
def test_ticks_the_host_missed_are_filled_in_as_the_device_held_them(robot, tmp_path):
    """A late host cycle (the device held the last voltage for a few ticks) leaves gaps in a
    direct-mode log: identification fills them in rather than refusing the log."""
    path = tmp_path / "late.csv"

    def late_now_and_then(arm):
        def on_cycle(state, reference):
            if int(round(state.time * 1e3)) % 37 == 0:
                arm.clock.sleep_until(arm.clock.now() + 0.0025)  # the host wakes 2.5 ms late

        return on_cycle

    result = _record(robot, excitation(robot, 12.0)[0], path, MISMATCH, late_now_and_then)
    assert result.completed and result.overruns > 100
    steps = np.round(np.diff(read_log(path)["t"]) * 1e3)
    assert (steps > 1).sum() > 100  # the log has gaps
    est = identify_logs(robot, [path])
    assert np.abs(est.viscous / TRUE_VISCOUS - 1).max() < 0.05 and np.abs(est.coulomb / TRUE_COULOMB - 1).max() < 0.05
    base_true = base_parameters(robot).of(_true_column_vector())[: len(est.base)]
    large = np.abs(base_true) > 0.01
    assert (np.abs(est.base - base_true)[large] / np.abs(base_true)[large]).max() < 0.02


@pytest.mark.slow
def test_excitation_and_identification_over_the_serial_link(robot, emulator, tmp_path):
    """`manip identify --excite --port`: the excitation in real time through the emulator (a
    real pty), then identified from that log. How accurate that is depends on how late the
    host's cycles come (the log assumes each command acts from the next tick): that figure is
    measured by `bench/bench_identify.py serial`; the accuracy on the device's own clock is
    asserted above (`test_ticks_the_host_missed_are_filled_in_as_the_device_held_them`)."""
    port, _ = emulator
    log = tmp_path / "serial.csv"

    def run(*a, check=True):
        return subprocess.run(
            [sys.executable, "-m", "manip_apps.cli", *a], capture_output=True, text=True, timeout=120, check=check
        )

    excite = run("identify", "--excite", "--port", port, "--duration", "10", str(log), check=False)
    if excite.returncode and "watchdog (the host went silent)" in excite.stdout:
        # a host stalled past the 100 ms direct-mode watchdog (two busy loops beside the suite
        # do that now and then); the device cut the drives as it must: nothing to identify
        pytest.skip(f"inconclusive: the host stalled and the watchdog stopped the excitation: {excite.stdout.strip()}")
    assert excite.returncode == 0, excite.stdout + excite.stderr
    rows = read_log(log)
    assert rows["t"][-1] - rows["t"][0] > 10.0  # the whole excitation, on the device's clock
    identified = run("identify", str(log), "--out", str(tmp_path / "serial.yaml"), "--json", check=False)
    if identified.returncode and "the log misses" in identified.stderr:
        # identification refuses a log with a gap longer than it may fill in (a stalled host)
        pytest.skip(f"inconclusive: the host stalled: {identified.stderr.strip()}")
    assert identified.returncode == 0, identified.stderr
    out = json.loads(identified.stdout)
    assert set(out["friction"]) == set(robot.joint_names)
    IdentifiedModel.load(robot, tmp_path / "serial.yaml")  # the overlay it wrote loads
    nominal = Plant.build(robot.params).P  # the emulator runs the nominal parameters
    viscous = np.array([out["friction"][j]["viscous"] for j in robot.joint_names])
    coulomb = np.array([out["friction"][j]["coulomb"] for j in robot.joint_names])
    assert np.all(viscous > 0) and np.all(coulomb > 0), (viscous, coulomb)
    # order of magnitude only: a model this far off would come from a broken log, not a late host
    assert np.all(np.abs(np.log(viscous / nominal[plant_kernels.ROW_VISCOUS])) < np.log(2)), viscous
    assert np.all(np.abs(np.log(coulomb / nominal[plant_kernels.ROW_COULOMB])) < np.log(2)), coulomb


@pytest.mark.slow
def test_a_cable_spring_is_identified_and_its_feedforward_fixes_the_column(robot, tmp_path):
    """The thesis blames its joint-1 result on a stiff cable the model lacked: identify it."""
    cable = Mismatch(mass=1.15, inertia=1.15, friction=1.3, cable_spring=1.5, cable_rest=0.2)
    log = tmp_path / "cable.csv"
    assert _record(robot, excitation(robot, 20.0)[0], log, cable).completed
    with_spring = identify_logs(robot, [log], springs=["column"])
    without = identify_logs(robot, [log])
    k, c = with_spring.stiffness[0], with_spring.spring_offset[0]
    assert abs(k / 1.5 - 1) < 0.02 and abs(-c / k - 0.2) < 0.01, (k, c)  # stiffness and rest angle
    assert (with_spring.stiffness[1:] == 0).all() and np.isnan(with_spring.stiffness_se[1:]).all()
    assert without.residual_rms > 20 * with_spring.residual_rms  # the missing term shows in the residual
    overlay = IdentifiedModel.load(
        robot, IdentifiedModel.from_estimate(robot, with_spring).save(tmp_path / "cable.yaml")
    )
    assert overlay.stiffness[0] == k and overlay.spring_offset[0] == c
    traj = movement(robot.params, "comparison", robot.params.control.rate)
    nominal = simulate(robot, traj, "dynamic", cable)
    identified = simulate(robot, traj, Feedforward(robot, "dynamic", identified=overlay), cable)
    assert identified.mse[0] < 0.01 * nominal.mse[0], (identified.mse, nominal.mse)


def test_bad_logs_and_overlays_are_refused(robot, excitation_log, tmp_path):
    from manip.model.params import ParameterError

    short = tmp_path / "short.csv"
    short.write_text("t,q_ref_a,q_a,dq_a,u_a,u_pid_a,u_ff_a,flags\n0,0,0,0,0,0,0,0\n")
    with pytest.raises(ValueError):
        identify_logs(Robot.load("test_rig"), [short])
    header = "t,q_ref_a,q_a,dq_a,u_a,u_pid_a,u_ff_a,flags\n"
    for name, text, message in (
        ("other.csv", "time,x\n1,2\n", "other.csv: not a run log"),
        ("broken.csv", header + "0,0,0,0,0,0,0,1\n0.001,0,x,0,0,0,0,1\n", r"broken.csv:3: broken row .*'x'"),
        (
            "ragged.csv",
            header + "0,0,0,0,0,0,0,1\n0.001,0,0\n",
            "ragged.csv:3: broken row .*3 fields, the header has 8",
        ),
        ("rig.csv", header + "0,0,0,0,0,0,0,1\n", "positions of 1 joint.*manip3 has 3"),
    ):
        (tmp_path / name).write_text(text)
        with pytest.raises(ValueError, match=message):
            identify_logs(robot, [tmp_path / name])
    from manip_apps.cli import main

    assert (
        main(
            [
                "identify",
                "--excite",
                "--duration",
                "2",
                "--port",
                str(tmp_path / "no-such-port"),
                str(tmp_path / "x.csv"),
            ]
        )
        == 1
    )
    assert not (tmp_path / "x.csv").exists()
    with pytest.raises(ValueError, match="regressor_cutoff 600 Hz must lie in"):
        identify_logs(robot, [excitation_log], Filtering(regressor_cutoff=600.0))
    streamed = tmp_path / "streamed.csv"
    with SimArm(robot.params) as arm:
        Runner(arm, robot, RunOptions(mode=Mode.STREAMING, log_path=streamed)).run(
            rest_to_rest([[0, 0, 0], [-1.5, 0.3, 0.3]], 1.0)  # turned away from the tablet
        )
    with pytest.raises(ValueError, match="streaming-mode log"):
        identify_logs(robot, [streamed])
    with pytest.raises(ValueError, match="no joint named 'wrist'"):
        identify_logs(robot, [excitation_log], springs=["wrist"])
    bad = tmp_path / "bad.yaml"
    bad.write_text("kind: something_else\n")
    with pytest.raises(ParameterError, match="model overlay"):
        IdentifiedModel.load(robot, bad)
    good = IdentifiedModel(robot, np.zeros(30), np.zeros(3), np.ones(3), np.ones(3)).save(tmp_path / "good.yaml")
    text = good.read_text()
    old = yaml.safe_load(text)
    del old["springs"]  # an overlay written before springs existed still loads, without springs
    (tmp_path / "old.yaml").write_text(yaml.safe_dump(old))
    assert (IdentifiedModel.load(robot, tmp_path / "old.yaml").stiffness == 0).all()
    (tmp_path / "nan.yaml").write_text(text.replace("viscous:\n  - 1.0", "viscous:\n  - .nan"))
    with pytest.raises(ParameterError, match="friction"):
        IdentifiedModel.load(robot, tmp_path / "nan.yaml")
    short = yaml.safe_load(text)
    short["regressor_theta"] = short["regressor_theta"][:29]
    (tmp_path / "short.yaml").write_text(yaml.safe_dump(short))
    with pytest.raises(ParameterError, match="regressor_theta: expected 30 entries, got 29") as info:
        IdentifiedModel.load(robot, tmp_path / "short.yaml")
    assert info.value.line is not None  # the schema reader names the line


def test_tuned_gains_lower_the_cost_on_a_real_encoder_and_stay_inside_the_bounds(robot):
    from manip.analysis.tune import KP_RANGE, TD_RANGE, TI_RANGE

    traj = movement(robot.params, "comparison", robot.params.control.rate)
    result = tune(robot, traj, iterations=80)
    assert result.evaluations <= 80
    assert result.new.cost < 0.1 * result.old.cost and result.new_mse.sum() < result.old_mse.sum()
    kp, ki, kd = result.new_gains.T
    ratio = kp / result.old_gains[:, 0]
    assert (ratio >= KP_RANGE[0] - 1e-9).all() and (ratio <= KP_RANGE[1] + 1e-9).all()
    assert (kp / ki >= TI_RANGE[0] * (1 - 1e-9)).all() and (kd / kp <= TD_RANGE[1] * (1 + 1e-9)).all()
    assert not any("Kp at" in line for line in result.at_bounds), result.at_bounds  # noise and delay cap the gain
    assert (result.new.chatter > result.old.chatter).all()  # what the gain costs, shown


def test_an_ideal_encoder_drives_the_gain_to_its_bound_and_says_so(robot):
    from manip.analysis.tune import KP_RANGE
    from manip.sim import SimOptions

    traj = movement(robot.params, "comparison", robot.params.control.rate)
    ideal = tune(robot, traj, iterations=20, options=SimOptions(quantize=False), chatter_weight=0.0)
    top = [line for line in ideal.at_bounds if "Kp at its upper bound" in line]
    assert top, ideal.at_bounds  # more gain always wins on a noiseless, delay-free plant
    assert np.allclose(ideal.new_gains[:, 0], ideal.old_gains[:, 0] * KP_RANGE[1])


def _cli(*args, check=True):
    return subprocess.run(
        [sys.executable, "-m", "manip_apps.cli", *args], capture_output=True, text=True, timeout=300, check=check
    )


@pytest.mark.slow
def test_tune_command_prints_units_and_bounds(tmp_path):
    run = _cli
    text = run("tune", "--iterations", "20", "--movement", "demo_wave").stdout
    for unit in ("Kp [V/rad]", "Ki [V/(rad s)]", "Kd [V s/rad]", "RMS error [mrad]", "chatter [V]"):
        assert unit in text
    assert "on a bound of the search" in text or "the optimum is inside them" in text
    bad = run("tune", "--movement", "no_such", check=False)
    assert bad.returncode == 2 and "no movement 'no_such'" in bad.stderr and "demo_square" in bad.stderr


def _mean_mses(table: str, controller: str) -> list[float]:
    """The simulation's mean MSE per joint [rad^2] of ``controller`` in the experiment's table."""
    line = next(line for line in table.splitlines() if line.split()[:2] == [controller, "simulation"])
    figures = [float(word) for word in line.split()[2:] if "e" in word]
    assert len(figures) == 3, line
    return figures


@pytest.mark.slow
def test_documented_command_sequence(tmp_path):
    """README: record an excitation, identify, and compare the feedforwards (manip CLI)."""
    run = lambda *a: subprocess.run(
        [sys.executable, "-m", "manip_apps.cli", *a], capture_output=True, text=True, timeout=300, check=True
    )  # noqa: E731
    log = tmp_path / "excitation.csv"
    overlay = tmp_path / "identified.yaml"
    run(
        "identify",
        "--excite",
        "--mass",
        "1.15",
        "--inertia",
        "1.15",
        "--friction",
        "1.3",
        "--cable-spring",
        "1.5",
        str(log),
    )
    out = json.loads(run("identify", str(log), "--spring", "column", "--out", str(overlay), "--json").stdout)
    assert abs(out["springs"]["column"]["stiffness"] - 1.5) < 0.03 and set(out["springs"]) == {"column"}
    assert set(out["friction"]) == {"column", "shoulder", "elbow"} and overlay.is_file()
    assert out["base_parameters"]["forearm.mcx"]["definition"] == {"forearm.mcx": 1.0}
    table = run("identify", str(log), "--spring", "column", "--out", str(overlay)).stdout
    assert "column     " in table and "in base parameter column.Izz" in table  # its rotor merges with the link
    # the text table: no nan where the thesis has no figure, within 100 columns, units stated
    text = run("experiment", "arm", "--runs", "2", "--model-params", str(overlay), "--out", str(tmp_path)).stdout
    assert "nan" not in text.lower(), text
    prose = [
        line for line in text.splitlines() if not line.strip().startswith("figures: ")
    ]  # a path is as long as it is
    assert max(len(line) for line in prose) <= 100, text
    assert "MSE per joint [rad^2]" in text and "ff_identified simulation" in text
    identified_rows = [line for line in text.splitlines() if line.split()[:1] == ["ff_identified"]]
    assert len(identified_rows) == 2 and "none" not in identified_rows[0]  # the simulation has a figure
    # the identified feedforward tracks 20x better than the file's on every joint, the column
    # too (its cable is identified): the table's first block, the mean MSE per joint
    nominal = _mean_mses(text, "ff")
    identified = _mean_mses(text, "ff_identified")
    assert all(i < 0.05 * m for i, m in zip(identified, nominal)), (identified, nominal)
