"""The parameter loader: what it reads, and every kind of bad input it must refuse."""

from __future__ import annotations

import math

import pytest

from manip.model.params import DESCRIPTION_DIR, ParameterError, load_params


def test_manip3_values_and_provenance():
    p = load_params("manip3")
    assert (p.geometry.L1, p.geometry.L2, p.geometry.L3) == (0.485, 0.18, 0.18)
    assert p.joint_names == ("column", "shoulder", "elbow")
    assert [link.mass_estimated for link in p.links] == [True, True, True]
    # masses by the decision m = 12 * mean(Ixx, Iyy) / L^2 (parameters.md §4)
    for link, length in zip(p.links, (0.485, 0.18, 0.18)):
        ixx, iyy = link.inertia[:2]
        assert link.mass == pytest.approx(12 * (ixx + iyy) / 2 / length**2, rel=1e-15)
    assert p.joints[2].drive.coulomb == 0.278  # decision, parameters.md §6
    assert p.friction("drive").viscous == (0.025, 0.025, 0.018)
    assert p.friction("table18_coulomb_viscous").coulomb == (1.48, 0.86, 2.3)
    assert p.source_of("joints[0].pid") == "Table 19"
    assert p.source_of("links[1].mass").startswith("decision")
    # every quantity read carries a provenance
    assert len(p.provenance) > 60 and all(p.provenance.values())


def test_rig_loads():
    p = load_params("test_rig")
    assert p.kind == "single_link" and p.n_joints == 1 and p.dh == ()
    assert p.links[0].mass == 0.884 and p.joints[0].pid.kp == 10.0


def test_params_are_immutable():
    p = load_params("manip3")
    with pytest.raises(AttributeError):
        p.gravity = 1.0  # type: ignore[misc]


def test_unknown_friction_set_names_the_known_ones():
    with pytest.raises(KeyError, match="table18_viscous"):
        load_params("manip3").friction("nope")


def test_missing_file_lists_shipped_robots(tmp_path):
    with pytest.raises(ParameterError, match="manip3"):
        load_params(tmp_path / "absent.yaml")


BAD = [
    # (old text, new text, expected key path, expected message fragment)
    ("  L2: {value: 0.180,", "  L2x: {value: 0.180,", "geometry.L2", "missing key"),
    ("kind: rrr_arm\n", "kind: rrr_arm\ncolour: red\n", "colour", "unknown key"),
    ("gravity: {value: 9.81,", "gravity: {value: 9.81, value: 9.8,", "value", "duplicate key"),
    ("  L1: {value: 0.485,", "  L1: {value: yes,", "geometry.L1.value", "boolean"),
    ("  L1: {value: 0.485,", "  L1: {value: .nan,", "geometry.L1.value", "finite"),
    ("  L1: {value: 0.485,", "  L1: {value: .inf,", "geometry.L1.value", "finite"),
    ("  L1: {value: 0.485,", "  L1: {value: -0.485,", "geometry.L1.value", "must be > 0"),
    ("  L1: {value: 0.485, unit: m,", "  L1: {value: 0.485, unit: mm,", "geometry.L1.unit", "unit must be 'm'"),
    ("mass: {value: 0.9074074074074074,", "mass: {value: 0.0,", "links[1].mass.value", "must be > 0"),
    ("[-2.0, 2.0], unit: rad", "[2.0, -2.0], unit: rad", "joints[1].position_limits", "must be below"),
    ("[-2.0, 2.0], unit: rad", "[1.0, 1.0], unit: rad", "joints[1].position_limits", "must be below"),
    ("[-2.0, 2.0], unit: rad", "-2.0, unit: rad", "joints[1].position_limits.value", "list of 2"),
    ("drive: P3\n", "drive: P4\n", "joints[2].drive", "unknown drive"),
    ("plant_set: drive", "plant_set: table17", "friction.plant_set", "allowed"),
    (
        'counts/rev, source: "decision: as the column"}\n    drive: P1P2_refined',
        'counts/rev, source: "decision: as the column"}\n    drive: [P1]',
        "joints[1].drive",
        "string",
    ),
    ("value: 63488,", "value: 63488.5,", "joints[0].encoder_resolution.value", "whole number"),
    ("schema_version: 1", "schema_version: 2", "schema_version", "schema version 1"),
    ("kind: rrr_arm", "kind: scara", "kind", "allowed: rrr_arm, single_link"),
    ('a: {value: 0.180, unit: m, source: "= L2"}', 'a: {value: 0.185, unit: m, source: "= L2"}', "dh", "DH table"),
]


@pytest.mark.parametrize("old,new,key,message", BAD, ids=[b[3] + ":" + b[2] for b in BAD])
def test_bad_input_is_refused_with_file_key_and_reason(edited_params, old, new, key, message):
    path = edited_params(old, new)
    with pytest.raises(ParameterError) as info:
        load_params(path)
    err = info.value
    assert err.file == str(path)
    assert err.key == key
    assert message in str(err)
    assert str(path) in str(err)
    assert err.line is not None and err.line > 0


@pytest.mark.parametrize(
    "old, new, says, key",
    [
        # Table 17 prints Ixx = -0.00001 for arms 2 and 3: a negative principal moment
        ("[0.0021, 0.0021, 0.00001,", "[-0.00001, 0.0021, 0.00001,", "positive definite.*Table 17", "links[2].inertia"),
        (
            "[0.0021, 0.0021, 0.00001, 0.0, 0.0, 0.0]",
            "[0.0021, 0.0021, 0.00001, 0.003, 0.0, 0.0]",
            "positive definite",
            None,
        ),
        # Table 13's upper arm as published: 0.0024 + 0.00001 < 0.0025 ...
        (", printed_precision: 5.0e-5", "", "triangle inequality", "links[1].inertia"),
        # ... is accepted only within its printed precision, never beyond
        ("[0.0025, 0.0024, 0.00001,", "[0.0035, 0.0024, 0.00001,", "even within the declared printed_precision", None),
    ],
    ids=["table17-negative-moment", "products-not-positive-definite", "triangle-strict", "triangle-beyond-precision"],
)
def test_an_inertia_no_body_can_have_is_refused(edited_params, old, new, says, key):
    with pytest.raises(ParameterError, match=says) as info:
        load_params(edited_params(old, new))
    if key is not None:
        assert info.value.key == key


def test_duplicate_key_error_says_where_the_first_one_was(edited_params):
    path = edited_params("  L3: {value: 0.180,", "  L2: {value: 0.1, unit: m, source: x}\n  L3: {value: 0.180,")
    with pytest.raises(ParameterError, match=r"duplicate key \(first at line \d+\)"):
        load_params(path)


def test_not_yaml_is_refused(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("name: [unclosed\n", encoding="utf-8")
    with pytest.raises(ParameterError, match="not valid YAML"):
        load_params(path)


def test_top_level_not_a_mapping(tmp_path):
    path = tmp_path / "list.yaml"
    path.write_text("- 1\n- 2\n", encoding="utf-8")
    with pytest.raises(ParameterError, match="expected a mapping"):
        load_params(path)


def test_every_shipped_file_loads():
    for path in DESCRIPTION_DIR.glob("*.yaml"):
        p = load_params(path)
        assert math.isfinite(p.gravity)


def test_a_motion_may_come_back_inside_the_limits_never_go_farther_out():
    import numpy as np

    from manip.model.limits import first_violation_coming_back

    lower, upper = np.array([-1.0]), np.array([1.0])
    assert first_violation_coming_back([[1.05], [1.04], [1.0], [0.5]], lower, upper) is None
    assert first_violation_coming_back([[1.05], [1.04], [1.045]], lower, upper).row == 2  # out again
    assert first_violation_coming_back([[0.5], [1.01]], lower, upper).row == 1  # inside: the limits hold
