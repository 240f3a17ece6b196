"""The meshcat preview: the scene tree, server reuse, the command, and a real headless browser."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from manip.movements.library import Library, plan
from manip_apps.preview import Preview, connect

ROOT = Path(__file__).resolve().parents[2]
ARTIFACT = ROOT / "artifacts" / "preview_screenshot.png"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
COLUMN_RGB = (204, 115, 25)  # the URDF's column colour, 0.80 0.45 0.10


@pytest.fixture(scope="module")
def preview(robot):
    p = Preview(robot)
    m = Library(robot.params).load("demo_square")
    p.show_movement(plan(m, robot, 100.0), np.array([w.cartesian for w in m.waypoints]))
    p.show_workspace()
    p.display([0.3, 1.1, -1.2])
    return p


def test_scene_holds_the_arm_and_the_path(preview):
    paths = set(preview.scene_paths())
    for link in ("base", "column", "upper_arm", "forearm", "tool"):
        assert any(f"/manip3/visuals/{link}_" in p for p in paths), link
    for item in ("path", "table", "tablet", "workspace"):
        assert f"/meshcat/manip/{item}" in paths
    assert sum(p.startswith("/meshcat/manip/waypoints/") for p in paths) >= 5


def test_a_second_preview_reuses_the_running_server(preview):
    vis, url, reused = connect()
    assert reused and url == preview.url


def test_live_offers_never_block(preview):
    start = time.perf_counter()
    for k in range(1000):
        preview.offer([0.001 * k, 1.0, -1.0])
    assert time.perf_counter() - start < 0.1  # the control side only swaps a reference
    assert preview._thread is not None and preview._thread.is_alive()


def test_preview_command_without_a_browser():
    out = subprocess.run(
        [sys.executable, "-m", "manip_apps.cli", "preview", "demo_wave", "--no-browser", "--once", "--speed", "20"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert "meshcat preview at http://127.0.0.1:" in out.stdout and "demo_wave" in out.stdout


def screenshot(url: str, path: Path, profile: Path) -> int:
    """Headless Chromium screenshot of the page; returns how many pixels show the column's colour."""
    from PIL import Image

    subprocess.run(
        [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-quic",
            "--no-first-run",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={profile}",
            "--enable-unsafe-swiftshader",
            "--use-angle=swiftshader",
            "--window-size=900,700",
            "--virtual-time-budget=8000",
            f"--screenshot={path}",
            url,
        ],
        capture_output=True,
        timeout=90,
        check=False,
    )
    if not path.is_file():
        return 0
    rgb = np.asarray(Image.open(path).convert("RGB")).astype(int)
    return int((np.abs(rgb - np.array(COLUMN_RGB)).max(axis=2) < 40).sum())


@pytest.mark.skipif(
    CHROMIUM is None, reason="no Chromium on this machine: `sudo sh scripts/ensure-browser.sh` installs it (CI does)"
)
def test_browser_shows_the_arm(preview, tmp_path):
    ARTIFACT.parent.mkdir(exist_ok=True)
    shown = 0
    for attempt in range(3):  # the scene streams in over a websocket: give it a few chances
        shown = screenshot(preview.url, ARTIFACT, tmp_path / f"profile{attempt}")
        if shown > 150:
            break
    assert shown > 150, f"the screenshot {ARTIFACT} shows {shown} pixels of the arm's colour"
