"""The URDF is generated from the YAML, committed, and checked in sync."""

from __future__ import annotations

import shutil
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from manip.model.params import DESCRIPTION_DIR, load_params
from manip.model.urdf import generate_urdf, urdf_in_sync, urdf_path, write_urdf


@pytest.mark.parametrize("name", ["manip3", "test_rig"])
def test_committed_urdf_is_what_the_yaml_generates(name):
    params = load_params(name)
    assert urdf_path(params).read_text(encoding="utf-8") == generate_urdf(params), (
        f"{urdf_path(params)} is stale: run `manip urdf`"
    )


def test_check_command_detects_a_stale_urdf(tmp_path):
    for suffix in (".yaml", ".urdf"):
        shutil.copy(DESCRIPTION_DIR / f"manip3{suffix}", tmp_path / f"manip3{suffix}")
    yaml_path = tmp_path / "manip3.yaml"
    cmd = [sys.executable, "-m", "manip_apps.cli", "urdf", "--check", str(yaml_path)]
    assert subprocess.run(cmd, capture_output=True).returncode == 0
    yaml_path.write_text(yaml_path.read_text().replace("value: 0.485", "value: 0.5", 1))
    yaml_path.write_text(yaml_path.read_text().replace("d: {value: 0.485", "d: {value: 0.5", 1))
    result = subprocess.run(cmd, capture_output=True, text=True)
    assert result.returncode == 1 and "STALE" in result.stdout
    write_urdf(load_params(yaml_path))
    assert urdf_in_sync(load_params(yaml_path))


def test_urdf_round_trips_every_inertial_number():
    params = load_params("manip3")
    model = pin.buildModelFromXML(generate_urdf(params))
    assert model.nq == 3 and [model.names[i] for i in range(1, 4)] == list(params.joint_names)
    for i, link in enumerate(params.links, start=1):
        inertia = model.inertias[i]
        assert inertia.mass == link.mass
        assert np.abs(inertia.lever - np.array(link.com)).max() < 1e-16  # parser composes frames
        assert np.abs(inertia.inertia - link.inertia_matrix).max() < 1e-18
    assert np.array_equal(model.lowerPositionLimit, params.lower_limits)
    assert np.array_equal(model.upperPositionLimit, params.upper_limits)


def test_urdf_has_visual_geometry_for_every_link():
    text = generate_urdf(load_params("manip3"))
    for link in ("base", "column", "upper_arm", "forearm", "tool"):
        start = text.index(f'<link name="{link}">')
        assert "<visual>" in text[start : text.index("</link>", start)]


def test_an_outside_urdf_loader_reads_our_kinematics(robot):
    """Interop: yourdfpy (an independent URDF reader) puts every frame of the committed URDF
    where manip's kinematics and Pinocchio do, -y joint axes included (docs/conventions.md:
    roboticstoolbox-python's URDF loader does not)."""
    yourdfpy = pytest.importorskip("yourdfpy")
    urdf = yourdfpy.URDF.load(str(urdf_path(robot.params)), load_meshes=False, build_scene_graph=True)
    assert urdf.actuated_joint_names == list(robot.joint_names)
    g = robot.params.geometry
    for q in np.random.default_rng(8).uniform(-2.0, 2.0, (50, 3)):
        urdf.update_cfg(q)
        tool = urdf.get_transform(frame_to="tool", frame_from=urdf.base_link)[:3, 3]
        assert np.abs(tool - robot.fk(q)).max() < 1e-12
        elbow = urdf.get_transform(frame_to="forearm", frame_from=urdf.base_link)[:3, 3]
        p = g.L2 * np.sin(q[1])
        expected = [p * np.cos(q[0]), p * np.sin(q[0]), g.L1 - g.L2 * np.cos(q[1])]
        assert np.abs(elbow - expected).max() < 1e-12
