"""The DC drive model and its identification from the thesis's raw measurements."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from manip.model.drive import Drive, identify, read_motor_tests
from manip.model.params import ParameterError, load_params

DATA = Path(__file__).resolve().parents[2] / "data" / "thesis"  # the thesis's measurements, in the repo

TESTS = DATA / "motor_tests_p1p2.yaml"
THESIS_PAIRS = [(14.5, 21.3), (12.8, 16.2), (12.8, 9.4), (17.9, 21.3)]  # Table 5


@pytest.fixture(scope="module")
def tests():
    return read_motor_tests(TESTS)


def test_k_phi_and_c_phi_reproduce_the_thesis(tests):
    estimate = identify(tests)
    assert estimate.k_phi == pytest.approx(0.907, abs=0.005)
    assert estimate.c_phi == pytest.approx(1.184, abs=0.005)


def test_pairwise_b_and_T_within_5_percent_of_table_5(tests):
    estimate = identify(tests, pairs=THESIS_PAIRS)
    assert estimate.method == "pairwise"
    assert estimate.b == pytest.approx(0.032, rel=0.05)
    assert estimate.T == pytest.approx(0.479, rel=0.05)


def test_least_squares_fits_all_rows_better_than_the_pairs(tests):
    ls, pairwise = identify(tests), identify(tests, pairs=THESIS_PAIRS)
    assert ls.method == "least squares" and ls.residual_rms < pairwise.residual_rms
    assert 0.02 < ls.b < 0.05 and 0.3 < ls.T < 0.6


def test_steady_speeds_of_table_7_with_the_original_parameters():
    drive = Drive(load_params("manip3").drives["P1P2_original"])
    rows = {14: (11.0, 11.2), 18: (14.5, 14.6), 22: (17.9, 18.0), 26: (21.3, 21.3), 28: (23.2, 23.0)}
    for volts, (measured, model) in rows.items():
        speed = drive.steady_speed(volts)
        assert abs(speed - model) <= 0.2, volts
        assert abs(speed - measured) <= 0.4, volts


def test_both_p1p2_sets_beside_table_7():
    """Issue 17: the simulated arm's refined set is 0.24 rad/s off Table 7's model column at
    14 V (the test above passed with the original set only); both are shown, with the numbers."""
    from manip.model.drive import THESIS_TABLE_7 as T7
    from manip_apps.commands.drive_cmd import table_7_lines

    params = load_params("manip3")
    refined = [Drive(params.drives["P1P2_refined"]).steady_speed(u) for u in T7["voltage"]]
    off = [a - b for a, b in zip(refined, T7["model"])]
    assert 0.1 < min(off) and max(off) < 0.25  # above the model column by 0.12-0.24, as the note says
    text = "\n".join(table_7_lines([params.drives["P1P2_original"], params.drives["P1P2_refined"]]))
    assert "P1P2_original      11.24" in text and "P1P2_refined       11.44" in text
    assert "0.17 / 0.37" in text and "0.24 / 0.44" in text and "0.12-0.24 rad/s" in text


def test_forward_and_inverse_drive_models_are_consistent():
    drive = Drive(load_params("manip3").drives["P3"])
    rng = np.random.default_rng(5)
    for torque, speed, accel in rng.uniform(-2, 2, (50, 3)):
        u = drive.voltage(torque, speed, accel)
        # with that voltage and the load -torque, the drive accelerates exactly as asked
        assert drive.acceleration(u, speed, load=-torque) == pytest.approx(accel, abs=1e-12)
    assert drive.steady_speed(0.1) == 0.0  # too little voltage to overcome the Coulomb friction
    assert drive.voltage(0.0, drive.steady_speed(24.0)) == pytest.approx(24.0)


def test_identify_command_json(tmp_path):
    args = [sys.executable, "-m", "manip_apps.cli", "drive", "identify", str(TESTS), "--json"]
    for a, b in THESIS_PAIRS:
        args += ["--pair", str(a), str(b)]
    out = json.loads(subprocess.run(args, capture_output=True, text=True, check=True).stdout)
    assert set(out) >= {"k_phi", "c_phi", "b", "T"}
    assert out["k_phi"] == pytest.approx(0.907, abs=0.005) and out["pairwise"]["b"] == pytest.approx(0.032, rel=0.05)


def write(tmp_path, text):
    path = tmp_path / "motor.yaml"
    path.write_text(text)
    return path


GOOD_STALL = "stall_test:\n  lever_m: 0.72\n  gravity_m_s2: 9.81\n  rows:\n    - {current_A: 2.1, press_g: 272}\n"


def test_missing_column_is_named(tmp_path):
    path = write(
        tmp_path,
        GOOD_STALL + "no_load_runs:\n  resistance_ohm: 0.8\n  rows:\n    - {speed_rad_s: 9.4, voltage_V: 12}\n",
    )
    with pytest.raises(ParameterError, match=r"no_load_runs.rows\[0\].current_A: missing key"):
        read_motor_tests(path)


def test_fewer_rows_than_unknowns(tmp_path):
    path = write(
        tmp_path,
        GOOD_STALL
        + "no_load_runs:\n  resistance_ohm: 0.8\n  rows:\n    - {speed_rad_s: 9.4, current_A: 0.85, voltage_V: 12}\n",
    )
    with pytest.raises(ParameterError, match="at least 2 no-load rows"):
        read_motor_tests(path)


def test_unknown_pair_speed(tests):
    with pytest.raises(ValueError, match="no no-load row at 99.0 rad/s"):
        identify(tests, pairs=[(99.0, 12.8)])


def test_bad_number_in_measurements(tmp_path):
    text = GOOD_STALL.replace("press_g: 272", "press_g: .nan")
    path = write(tmp_path, text + "no_load_runs:\n  resistance_ohm: 0.8\n  rows: []\n")
    with pytest.raises(ParameterError, match="finite"):
        read_motor_tests(path)


def test_one_reading_of_the_drives_friction_through_a_gear_of_1_5(tmp_path):
    """Issue 24, 8: the plant read b and T as joint-side values, Drive, the device's stopping
    voltage and the firmware as drive-side ones (x N^2, x N): with a transmission of 1.5 they
    differed. Now, at rest speed excepted, the voltage the device feeds forward to hold a
    moving joint against gravity and friction makes the plant's drives deliver exactly that
    load, and the plant's friction is Drive's."""
    from manip.arm.core import CoreDevice
    from manip.model.dynamics.gravity import GravityModel
    from manip.model.params import DESCRIPTION_DIR
    from manip.sim import plant_kernels
    from manip.sim.plant import Plant

    text = (DESCRIPTION_DIR / "manip3.yaml").read_text(encoding="utf-8")
    geared = text.replace("gear_ratio: {value: 1.0,", "gear_ratio: {value: 1.5,")
    assert geared.count("value: 1.5,") == 3
    (tmp_path / "geared.yaml").write_text(geared, encoding="utf-8")
    params = load_params(tmp_path / "geared.yaml")
    plant, device = Plant.build(params), CoreDevice([0, 0, 0], params=params)  # the firmware's core, geared
    gravity = GravityModel.from_params(params)
    rng = np.random.default_rng(15)
    P = plant.P
    for _ in range(20):
        q = rng.uniform(-1.0, 1.0, 3)
        dq = rng.choice([-1, 1], 3) * rng.uniform(0.3, 2.0, 3)  # far from the smooth sign's 0.01 rad/s
        u = device.stopping_voltage(q, dq, np.zeros(3))
        drive_torque = P[plant_kernels.ROW_MOTOR_GAIN] * u - P[plant_kernels.ROW_EMF_DAMPING] * dq
        friction = P[plant_kernels.ROW_VISCOUS] * dq + P[plant_kernels.ROW_COULOMB] * np.tanh(dq / 0.01)
        assert np.allclose(drive_torque - friction, gravity.torque(q), atol=2e-5)  # the core's single precision
        for j, joint in enumerate(params.joints):
            assert Drive(joint.drive).friction_torque(dq[j]) == pytest.approx(friction[j], abs=1e-9)
