"""The arm profile (issue 24, 2): written atomically, read back key by key, refused with the
file, key and line when wrong, taken by default by every command, and worth what it
claims: on a simulated arm heavier, more inert and with more friction than its file, with
a cable's spring, the profile identified on that arm brings demo_square's tracking to
within 2x the nominal arm's."""

from __future__ import annotations

import os
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from manip.arm.profile import ArmProfile, choose, default_path
from manip.errors import InputError
from manip.model.dynamics.gravity import GravityModel
from manip.model.params import ParameterError
from manip_apps import cli

MISMATCH = ["--mass", "1.15", "--inertia", "1.15", "--friction", "1.3", "--cable-spring", "1.5"]
GAINS = [[30.0, 2.0, 0.05], [12.0, 1.0, 0.03], [20.0, 0.5, 0.01]]


@pytest.fixture
def config(tmp_path, monkeypatch):
    """A config folder of the test's own."""
    monkeypatch.setenv("MANIP_CONFIG", str(tmp_path / "config"))
    return tmp_path / "config"


def test_a_profile_round_trips_and_gives_its_gains_to_the_parameters(robot, config):
    profile = ArmProfile.new(robot, "a test", gains=GAINS).save()
    assert profile.path == default_path("manip3") == config / "profiles" / "manip3.yaml"
    back = choose(robot, None)  # the default
    assert back is not None and back.path == profile.path
    np.testing.assert_array_equal(back.gains, GAINS)
    params = back.params(robot.params)
    assert [(j.pid.kp, j.pid.ki, j.pid.kd) for j in params.joints] == [tuple(g) for g in GAINS]
    assert robot.params.joints[0].pid.kp == 25.0  # the file's own are untouched
    assert "gains" in back.describe() and "a test" in back.describe()
    assert any("PID 25 -> 30 V/rad" in line for line in back.diff(robot.params))
    assert choose(robot, "none") is None
    assert choose(robot, str(profile.path)).gains is not None


def test_no_profile_is_none_and_says_where_one_would_be(robot, config, capsys):
    assert choose(robot, None) is None
    assert cli.main(["profile", "show"]) == 0
    out = capsys.readouterr().out
    assert "no arm profile" in out and str(config / "profiles" / "manip3.yaml") in out


@pytest.mark.parametrize(
    "text, says",
    [
        ("kind: identified_model\n", "not an arm profile"),
        ("kind: arm_profile\nschema_version: 9\nrobot: manip3\n", "reads version 1"),
        ("kind: arm_profile\nschema_version: 1\nrobot: test_rig\ncreated: x\nsource: y\n", "profile is of 'test_rig'"),
        (
            "kind: arm_profile\nschema_version: 1\nrobot: manip3\ncreated: x\nsource: y\ngains: {unit: [V/rad, V/(rad s), V s/rad], value: [[1, 2, 3], [1, 2], [1, 2, 3]]}\n",
            "value[1]",
        ),
        (
            "kind: arm_profile\nschema_version: 1\nrobot: manip3\ncreated: x\nsource: y\ngains: {unit: [V/rad, V/(rad s), V s/rad], value: [[1, 2, 3], [1, 2, 3], [-1, 2, 3]]}\n",
            "Kp must be finite and >= 0",
        ),
        (  # Kd 3 V s/rad on a Kp of 1 V/rad: a derivative time of 3 s, no device takes it
            "kind: arm_profile\nschema_version: 1\nrobot: manip3\ncreated: x\nsource: y\ngains: {unit: [V/rad, V/(rad s), V s/rad], value: [[1, 2, 3], [1, 2, 3], [1, 2, 3]]}\n",
            "what a device takes: of joint 1",
        ),
        (
            "kind: arm_profile\nschema_version: 1\nrobot: manip3\ncreated: x\nsource: y\ngains: {unit: [V/rad, V/(rad s), V s/rad], value: [[1, 2, 3], [1, 2, 3], [.nan, 2, 3]]}\n",
            "gains",
        ),
        (  # issue 40, 3: gains in other units were read as V/rad
            "kind: arm_profile\nschema_version: 1\nrobot: manip3\ncreated: x\nsource: y\ngains: {unit: [mV/rad, V/(rad s), V s/rad], value: [[1, 0, 0], [1, 0, 0], [1, 0, 0]]}\n",
            "gains.unit: the values are read in ['V/rad'",
        ),
        ("kind: [arm_profile\n", "not valid YAML"),
    ],
)
def test_a_bad_profile_is_refused_saying_what_and_where(robot, tmp_path, text, says):
    path = tmp_path / "bad.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises((ParameterError, InputError)) as err:
        choose(robot, str(path))
    assert says in str(err.value) and str(path) in str(err.value)


def test_a_missing_profile_is_refused(robot, tmp_path):
    with pytest.raises(InputError, match="no arm profile at"):
        choose(robot, str(tmp_path / "nowhere.yaml"))


def _play(args, capsys, stopped: bool = False) -> tuple[str, np.ndarray]:
    """`manip play demo_square --fast ARGS`: its first line and RMS per joint [mrad] (with
    ``stopped``: of a run the device stopped, its pen pressed into the tablet)."""
    assert cli.main(["play", "demo_square", "--fast", *args]) == (1 if stopped else 0)
    out = capsys.readouterr().out.splitlines()
    if stopped:
        assert any("keep-out: the tool pressed" in line and "into the tablet" in line for line in out), out
    rms_line = next(line for line in out if "RMS tracking error" in line)
    rms = np.array([float(part.split()[-2]) for part in rms_line.split(":", 1)[1].split(",")])
    return out[0], rms


@pytest.fixture(scope="module")
def excitation(tmp_path_factory):
    """An excitation log recorded on the mismatched simulated arm."""
    folder = tmp_path_factory.mktemp("excitation")
    log = folder / "excitation.csv"
    assert cli.main(["identify", "--excite", str(log), "--profile", "none", *MISMATCH]) == 0
    return log


@pytest.mark.slow
def test_the_profile_identified_on_a_mismatched_arm_brings_its_tracking_to_the_nominal(
    robot, config, excitation, capsys, tmp_path, monkeypatch
):
    monkeypatch.setenv("MANIP_LOGS", str(tmp_path / "logs"))
    monkeypatch.chdir(tmp_path)
    _, nominal = _play(["--profile", "none"], capsys)
    # the parameter file is not this arm: it sags, the pen digs into the tablet, the device stops it
    first, before = _play(MISMATCH, capsys, stopped=True)
    assert first.startswith("no arm profile")
    assert (before > 10 * nominal).any()

    # without the cable's spring in the fit the result is not physical: refused, nothing written
    assert cli.main(["identify", str(excitation), "--write-profile", "--out", str(tmp_path / "a.yaml")]) != 0
    err = capsys.readouterr().err
    assert "not physical, so nothing was written" in err and "--spring column" in err
    assert re.search(r"column: (viscous|Coulomb) friction -\d", err), err  # a negative friction: the cable's pull
    assert not default_path("manip3").exists() and not (tmp_path / "a.yaml").exists()

    assert cli.main(["identify", str(excitation), "--spring", "column", "--write-profile"]) == 0
    written = capsys.readouterr().out
    assert "wrote the arm profile" in written and "column: spring +1.5" in written
    assert "the device's hold model" in written
    # the device holds with the identified gravity: the plant's own, its masses x1.15
    held = ArmProfile.load(robot, default_path("manip3")).hold_model(robot.params)
    built_in = GravityModel.from_params(robot.params)
    # (atol 3e-3 N m: the excitation clear of the tablet, centred at q1 = 1.7, recovers the
    # shoulder chain's small cos term to 2.9e-3 N m of 0.071; centred at q1 = 0 it was within 2e-3)
    np.testing.assert_allclose(held.sin + held.cos, 1.15 * np.array(built_in.sin + built_in.cos), rtol=0.01, atol=3e-3)
    first, after = _play(MISMATCH, capsys)
    assert first.startswith(f"arm profile {default_path('manip3')}")
    assert (after <= 2.0 * nominal).all(), f"with the profile {after} mrad, nominal {nominal} mrad"
    _, ignored = _play([*MISMATCH, "--profile", "none"], capsys, stopped=True)
    np.testing.assert_allclose(ignored, before, rtol=0.02)


def test_tune_writes_its_gains_into_the_profile_and_starts_from_them(robot, config, capsys):
    ArmProfile.new(robot, "a test", gains=GAINS).save()
    assert cli.main(["tune", "--iterations", "3", "--write-profile"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("arm profile") and "updated the arm profile" in out
    profile = choose(robot, None)
    assert profile is not None and profile.gains is not None and "manip tune" in profile.source
    assert os.path.getsize(Path(profile.path)) > 0


def _nominal_identified(robot):
    """An identified model equal to the parameter file's arm (what identification would find on it)."""
    from manip.model.dynamics.identified import IdentifiedModel

    theta = np.concatenate([robot.model.inertias[i].toDynamicParameters() for i in range(1, robot.nq + 1)])
    drives = [j.drive for j in robot.params.joints]
    return IdentifiedModel(
        robot,
        theta,
        [d.rotor_inertia * d.gear_ratio**2 for d in drives],
        [d.viscous * d.gear_ratio**2 for d in drives],
        [d.coulomb * d.gear_ratio for d in drives],
    )


@pytest.mark.parametrize(
    "field, joint, value, says",
    [
        ("coulomb", 2, -0.5, "Coulomb friction -0.5 N m is negative"),
        ("armature", 1, -0.01, "rotor inertia -0.01 kg m^2 is negative"),
        ("viscous", 0, 1e30, "takes more than the drive's"),
        ("viscous", 1, -0.247, "viscous friction -0.247 N m s/rad is negative"),  # issue 40, 4's resumed fit
        ("stiffness", 0, -1.5, "spring -1.5 N m/rad is negative"),
    ],
)
def test_a_profile_no_arm_could_have_is_refused_before_anything_moves(robot, tmp_path, field, joint, value, says):
    """Issue 40, 3: profiles with a negative Coulomb or viscous friction, a negative rotor
    inertia or spring, a viscous friction of 1e30 were taken, and goto ran on them until the
    tracking-error stop. A profile is checked as identification checks its own result."""
    identified = _nominal_identified(robot)
    assert identified.physical_problems() == []
    getattr(identified, {"stiffness": "stiffness"}.get(field, field))[joint] = value
    path = ArmProfile.new(robot, "a test", identified=identified).save(tmp_path / "profile.yaml").path
    with pytest.raises(ParameterError, match="no arm is like this") as err:
        choose(robot, str(path))
    assert says in str(err.value) and str(path) in str(err.value)


@pytest.mark.parametrize("kind", ["directory", "fifo", "dangling link"])
def test_a_profile_path_that_is_not_a_readable_file_is_an_error(robot, config, kind):
    """Issue 40, 3: a directory, a FIFO or a dangling link at the profile path gave "no arm
    profile ... does not exist" and the command ran on the parameter file's model: now an error
    that says what is there, for the default path as for a given one (a FIFO is never opened)."""
    import os

    path = default_path(robot.name)
    path.parent.mkdir(parents=True, exist_ok=True)
    if kind == "directory":
        path.mkdir()
    elif kind == "fifo":
        os.mkfifo(path)
    else:
        path.symlink_to(path.parent / "gone.yaml")
    says = {"directory": "a directory", "fifo": "not a regular file", "dangling link": "which does not exist"}[kind]
    for option in (None, str(path)):
        with pytest.raises(InputError, match=says):
            choose(robot, option)


def test_a_profile_in_other_units_is_refused(robot, tmp_path):
    """Issue 40, 3: an identified model whose friction is in other units was read as N m."""
    import yaml

    path = ArmProfile.new(robot, "a test", identified=_nominal_identified(robot)).save(tmp_path / "p.yaml").path
    data = yaml.safe_load(path.read_text())
    data["identified"]["friction"]["unit"]["coulomb"] = "kgf cm"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ParameterError, match=r"identified\.friction\.unit: the values are read in .*'N m'.*kgf cm"):
        choose(robot, str(path))


def _measured_on(robot, **changed) -> dict:
    """The HELLO fields of the simulated arm's device, with ``changed`` ones."""
    from manip.arm.simulated import SimArm

    with SimArm(robot.params) as arm:
        from manip.arm.profile import device_fields

        assert arm.hello is not None
        return {**device_fields(arm.hello), **changed}


def test_a_profile_of_another_arms_device_is_refused_on_reading(robot, tmp_path):
    """Issue 40, 3: a profile recorded on a device with other encoders was taken."""
    counts = [2 * c for c in _measured_on(robot)["counts_per_rev"]]
    profile = ArmProfile.new(robot, "a test", gains=GAINS)
    path = replace(profile, device=_measured_on(robot, counts_per_rev=counts)).save(tmp_path / "p.yaml").path
    with pytest.raises(ParameterError, match="device.counts_per_rev: measured on a device with counts_per_rev") as err:
        choose(robot, str(path))
    assert "the profile is of another arm" in str(err.value)


def test_a_profile_measured_on_another_device_is_refused_before_anything_moves(robot, config, capsys):
    """Issue 40, 3: the profile's device (its HELLO fields) was never compared with the one a
    command connects to; a profile of a device at another supply voltage drove this one with
    gains and a hold model made for another. Now every command that takes a profile refuses."""
    fields = _measured_on(robot, supply_mv=12000)
    profile = replace(ArmProfile.new(robot, "a test", gains=GAINS), device=fields).save()
    assert choose(robot, None) is not None  # the file itself is fine
    assert cli.main(["goto", "0.1", "0.2", "0.2", "--fast"]) == 1
    err = capsys.readouterr().err
    assert "measured on another device" in err and "supply_mv 12000 -> 24000" in err and "--profile none" in err
    assert cli.main(["play", "demo_wave", "--fast"]) == 1
    assert "measured on another device" in capsys.readouterr().err
    # the same profile on its own device connects
    same = replace(profile, device=_measured_on(robot)).save()
    assert same.path == profile.path
    assert cli.main(["goto", "0.1", "0.2", "0.2", "--fast"]) == 0
