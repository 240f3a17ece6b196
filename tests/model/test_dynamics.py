"""The three inverse-dynamics formulations, against each other and the outside reference."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from manip import Robot
from manip.analysis.dynamics_compare import compare, load_reference
from manip.model.dynamics import lagrange
from manip.model.params import load_params
from manip.motion.trajectory import movement

DATA = Path(__file__).resolve().parents[2] / "data" / "thesis"  # the thesis's data, in the repo

RNG = np.random.default_rng(3)
REFERENCE = DATA / "reference_torques.csv"


def random_states(n):
    return RNG.uniform(-math.pi, math.pi, (n, 3)), RNG.uniform(-3, 3, (n, 3)), RNG.uniform(-10, 10, (n, 3))


@pytest.mark.parametrize("method", ["lagrange", "dh", "compiled", "auto"])
def test_methods_agree_with_rnea_on_1000_random_states(robot, method):
    q, dq, ddq = random_states(1000)
    rnea = robot.inverse_dynamics(q, dq, ddq, method="rnea")
    other = robot.inverse_dynamics(q, dq, ddq, method=method)
    assert np.abs(rnea - other).max() < 1e-9
    for i in range(0, 1000, 97):  # the single-state path too
        assert np.abs(robot.inverse_dynamics(q[i], dq[i], ddq[i], method=method) - rnea[i]).max() < 1e-9


@pytest.mark.parametrize("name", ["manip3", "test_rig"])
def test_the_compiled_batch_equals_pinocchio_to_1e12_with_friction_and_rotors(name):
    """Issue 18: batches go through one compiled kernel by default; the same torques."""
    from manip.model.robot import COMPILED_BATCH

    robot = Robot.load(name)
    n = robot.nq
    q, dq, ddq = (RNG.uniform(-3, 3, (5000, n)) for _ in range(3))
    for friction in (None, "drive"):
        for armature in (False, True):
            rnea = robot.inverse_dynamics(q, dq, ddq, method="rnea", friction=friction, armature=armature)
            compiled = robot.inverse_dynamics(q, dq, ddq, method="compiled", friction=friction, armature=armature)
            assert np.abs(compiled - rnea).max() < 1e-12 * max(1.0, np.abs(rnea).max()), (friction, armature)
    assert robot._compiled is not None  # the kernel is loaded once, kept by the robot
    small = robot.inverse_dynamics(q[: COMPILED_BATCH - 1], dq[: COMPILED_BATCH - 1], ddq[: COMPILED_BATCH - 1])
    assert np.abs(small - robot.inverse_dynamics(q[:7], dq[:7], ddq[:7], method="rnea")).max() < 1e-12
    bad = q.copy()
    bad[17, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        robot.inverse_dynamics(bad, dq, ddq)  # a NaN is not lost in the compiled loop


def test_methods_agree_along_the_comparison_movement(robot):
    result = compare(robot, rate=100.0)
    for pair, diff in result["max_difference"].items():
        assert max(diff) < 1e-9, pair


def test_all_methods_match_the_outside_reference(robot):
    ref = load_reference(REFERENCE)
    traj = movement(robot.params, "comparison", rate=100.0)
    # our quintic planner reproduces the reference's states (to its printed digits) ...
    assert np.abs(traj.q - ref["q"]).max() < 1e-10 and np.abs(traj.ddq - ref["ddq"]).max() < 1e-10
    # ... and every formulation its torques (the CSV carries 12 significant digits)
    for method in ("rnea", "lagrange", "dh"):
        tau = robot.inverse_dynamics(ref["q"], ref["dq"], ref["ddq"], method=method)
        assert np.abs(tau - ref["tau"]).max() < 1e-10, method
    assert robot.gravity(np.zeros(3)) == pytest.approx([0.0, 0.1232245, 0.184646], abs=1e-7)


def test_mass_matrix_coriolis_gravity_compose_the_torque(robot):
    q, dq, ddq = (a[0] for a in random_states(1))
    M, C, G = robot.mass_matrix(q), robot.coriolis(q, dq), robot.gravity(q)
    assert np.abs(M - M.T).max() == 0 and np.linalg.eigvalsh(M).min() > 0
    assert np.abs(M @ ddq + C @ dq + G - robot.inverse_dynamics(q, dq, ddq)).max() < 1e-12
    lm = robot.lagrange
    assert np.abs(lm.mass_matrix(q) - M).max() < 1e-12
    assert np.abs(lm.coriolis(q, dq) - C).max() < 1e-12
    assert np.abs(lm.gravity(q) - G).max() < 1e-12


def test_coriolis_is_the_christoffel_form(robot):
    # dM/dt - 2C is skew-symmetric (eq. 3.16.2), with dM/dt by central differences
    for q, dq, _ in zip(*random_states(20)):
        h = 1e-6
        dM = (robot.mass_matrix(q + h * dq) - robot.mass_matrix(q - h * dq)) / (2 * h)
        N = dM - 2 * robot.coriolis(q, dq)
        assert np.abs(N + N.T).max() < 1e-8


def test_armature_adds_rotor_inertia_only_when_asked(robot):
    q, dq, ddq = (a[0] for a in random_states(1))
    extra = robot.inverse_dynamics(q, dq, ddq, armature=True) - robot.inverse_dynamics(q, dq, ddq)
    expected = np.array([0.45, 0.45, 0.05]) * ddq
    assert np.abs(extra - expected).max() < 1e-12
    for method in ("lagrange", "dh"):
        assert (
            np.abs(
                robot.inverse_dynamics(q, dq, ddq, method=method, armature=True)
                - robot.inverse_dynamics(q, dq, ddq, armature=True)
            ).max()
            < 1e-9
        )
    assert (
        np.abs(robot.mass_matrix(q, armature=True) - robot.mass_matrix(q) - np.diag([0.45, 0.45, 0.05])).max() < 1e-15
    )


def test_friction_by_name_exact_sign(robot):
    q, dq, ddq = np.zeros(3), np.array([0.5, -0.2, 0.0]), np.zeros(3)
    base = robot.inverse_dynamics(q, dq, ddq)
    with_friction = robot.inverse_dynamics(q, dq, ddq, friction="table18_coulomb_viscous")
    expected = np.array([2.6 * 0.5 + 1.48, 0.77 * -0.2 - 0.86, 0.0])
    assert np.abs(with_friction - base - expected).max() < 1e-12
    drive = robot.inverse_dynamics(q, dq, ddq, friction="drive") - base
    assert drive == pytest.approx([0.025 * 0.5 + 0.38, 0.025 * -0.2 - 0.38, 0.0])
    with pytest.raises(KeyError, match="known: drive, table18"):
        robot.inverse_dynamics(q, dq, ddq, friction="table17")


def test_smooth_friction_sign(robot):
    width = robot.params.smooth_sign_width
    smooth = robot.friction_torque(np.array([width, 0.0, -3 * width]), smooth=True)
    assert smooth[0] == pytest.approx(0.025 * width + 0.38 * math.tanh(1.0))
    assert smooth[1] == 0.0 and smooth[2] == pytest.approx(-0.018 * 3 * width - 0.278 * math.tanh(3.0))


def test_bad_inputs_are_refused(robot):
    z = np.zeros(3)
    with pytest.raises(ValueError, match="dq holds a non-finite value"):
        robot.inverse_dynamics(z, [0.0, math.nan, 0.0], z)
    with pytest.raises(ValueError, match=r"ddq must have shape \(3,\)"):
        robot.inverse_dynamics(z, z, [0.0, 0.0])
    with pytest.raises(ValueError, match="same shape"):
        robot.inverse_dynamics(np.zeros((4, 3)), np.zeros((5, 3)), np.zeros((4, 3)))
    with pytest.raises(ValueError, match="unknown dynamics method"):
        robot.inverse_dynamics(z, z, z, method="newton")
    for method in ("lagrange", "dh"):
        with pytest.raises(ValueError, match="non-finite"):
            robot.inverse_dynamics(z, z, [math.inf, 0, 0], method=method)


def test_rig_dynamics_is_a_pendulum_on_its_drive(rig):
    # tau = (I_cog + m x_T^2) ddq + m g x_T sin q for the holder hanging down at q = 0
    m, x_t, inertia = 0.884, 0.075, 0.0044
    tau = rig.inverse_dynamics([0.7], [0.3], [2.0])
    assert tau[0] == pytest.approx((inertia + m * x_t**2) * 2.0 + m * 9.81 * x_t * math.sin(0.7), rel=1e-12)


@pytest.mark.slow
def test_lagrange_cache_skips_the_derivation_and_follows_the_parameters(lagrange_cache, edited_params):
    params = load_params("manip3")
    tmp_path = lagrange_cache  # the model of each parameter set is what is cached and tested here
    derived = []
    model = lagrange.load(params, tmp_path, on_derive=lambda: derived.append(1))
    assert derived == [1] and model.path is not None and model.path.is_file()
    again = lagrange.load(params, tmp_path, on_derive=lambda: derived.append(2))
    assert derived == [1] and again.path == model.path
    assert "sympy" not in again.source and "subs" not in again.source
    # a changed number gives a new file and new torques, matching Pinocchio on the new robot
    heavier = load_params(edited_params("mass: {value: 0.7777777777777778,", "mass: {value: 0.9,"))
    changed = lagrange.load(heavier, tmp_path, on_derive=lambda: derived.append(3))
    assert derived == [1, 3] and changed.path != model.path
    q, dq, ddq = (a[0] for a in random_states(1))
    other = Robot(heavier)
    assert np.abs(changed.tau(q, dq, ddq) - pin.rnea(other.model, other.data, q, dq, ddq)).max() < 1e-12
    assert np.abs(changed.tau(q, dq, ddq) - model.tau(q, dq, ddq)).max() > 1e-3


def test_cached_lagrange_loads_without_sympy(robot):
    assert robot.lagrange is not None  # loading it fills the user cache
    code = (
        "import sys, time; from manip import Robot; r = Robot.load(); t = time.perf_counter(); "
        "r.inverse_dynamics([0.1, 0.2, 0.3], [0, 0, 0], [0, 0, 0], method='lagrange'); "
        "print('sympy' in sys.modules, time.perf_counter() - t)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out[0] == "False" and float(out[1]) < 1.0


@pytest.mark.slow
def test_equations_command_prints_text_and_latex():
    out = subprocess.run(
        [sys.executable, "-m", "manip_apps.cli", "dynamics", "equations", "--latex"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "M[1,1] = " in out and "G[3] = " in out and "\\left[" in out and "m3" in out


@pytest.mark.slow
def test_printed_equations_are_compact_and_the_same_equations(robot):
    """Issue 17: M[2,2] printed q2 terms that cancel; the printed form is as compact as the
    thesis's eq. 3.16 (the shoulder-elbow block depends on q3 alone) and equal to M(q)."""
    import sympy as sp

    out = subprocess.run(
        [sys.executable, "-m", "manip_apps.cli", "dynamics", "equations", "--numeric"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    rows = dict(line.split(" = ", 1) for line in out.splitlines() if " = " in line)
    for key in ("M[2,2]", "M[2,3]", "M[3,2]", "M[3,3]"):
        assert "q2" not in rows[key] and "q1" not in rows[key], rows[key]
    assert rows["C[3,3]"] == "0" and rows["G[1]"] == "0"
    q1, q2, q3 = sp.symbols("q1 q2 q3")
    printed = sp.Matrix(3, 3, lambda i, j: sp.sympify(rows[f"M[{i + 1},{j + 1}]"]))
    f = sp.lambdify((q1, q2, q3), printed, "numpy")
    for q in np.random.default_rng(4).uniform(-2, 2, (20, 3)):
        assert np.abs(np.array(f(*q), dtype=float) - robot.mass_matrix(q)).max() < 1e-5  # 6 digits printed


@pytest.mark.slow
def test_compare_command_writes_the_figure(tmp_path):
    png = tmp_path / "fig25.png"
    args = ["dynamics", "compare", "--out", str(png), "--json"]
    args += ["--reference", str(REFERENCE)]
    out = subprocess.run(
        [sys.executable, "-m", "manip_apps.cli", *args], capture_output=True, text=True, check=True
    ).stdout
    import json

    result = json.loads(out)
    assert max(max(d) for d in result["max_difference"].values()) < 1e-9
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


@pytest.mark.slow
def test_the_fig25_figure_shows_the_reference_and_the_differences(robot, tmp_path):
    from manip.analysis.dynamics_compare import SHIPPED_REFERENCE, compare, figure
    from manip.analysis.plotting import pyplot

    fig = figure(compare(robot, 100.0, SHIPPED_REFERENCE), robot.joint_names)
    torques, differences = fig.axes[0::2], fig.axes[1::2]
    assert len(torques) == len(differences) == 3
    assert all(ax.get_yscale() == "log" for ax in differences)
    assert "outside reference (RTB rne)" in [line.get_label() for line in torques[0].get_lines()]
    labels = [line.get_label() for line in differences[0].get_lines()]
    assert labels == ["Lagrange - RNEA", "DH - RNEA", "RNEA - reference"]
    for ax in differences:  # every difference is drawn, and all are tiny
        for line in ax.get_lines():
            assert 0 < line.get_ydata().max() < 1e-10
    pyplot().close(fig)
    import json

    out = subprocess.run(  # the command compares with the shipped reference by default
        [sys.executable, "-m", "manip_apps.cli", "dynamics", "compare", "--json", "--out", str(tmp_path / "f.png")],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert max(json.loads(out)["reference"]["rnea"]) < 1e-10


@pytest.mark.parametrize("name", ["manip3", "test_rig"])
def test_closed_form_gravity_of_the_device_equals_pinocchio(name):
    from manip.model.dynamics.gravity import GravityModel

    params = load_params(name)
    gravity, robot = GravityModel.from_params(params), Robot(params)
    for q in RNG.uniform(-math.pi, math.pi, (500, params.n_joints)):
        assert np.abs(gravity.torque(q) - robot.gravity(q)).max() < 1e-12


def test_the_compiled_batch_takes_read_only_arrays(robot):
    """A trajectory's arrays are read-only: the kernel's declared signature must not refuse them."""
    q = RNG.uniform(-1, 1, (20, 3))
    frozen = q.copy()
    frozen.flags.writeable = False
    tau = robot.inverse_dynamics(frozen, frozen, frozen, method="compiled")
    assert np.abs(tau - robot.inverse_dynamics(q, q, q, method="rnea")).max() < 1e-12
