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
#: the URDF's colours (src/manip/model/urdf.py) as 8-bit RGB: every link must show in the screenshot
LINK_RGB = {
    "base": (64, 64, 71),
    "column": (204, 115, 25),
    "upper arm and forearm": (38, 115, 204),
    "joints": (25, 25, 25),
    "tool": (217, 25, 25),
}
CONTROLS_BAR = 25  #: [px] meshcat's "Open Controls" bar at the top, black like the joints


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


def test_meshcat_grid_is_hidden_and_the_preview_starts_in_a_pose_showing_every_link(preview, robot):
    import base64
    import re

    import umsgpack

    from manip_apps.preview import show_pose

    blobs = re.findall(r'"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"', preview.scene_html())
    commands = [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]
    grid = [c for c in commands if c.get("path") == "/Grid" and c.get("property") == "visible"]
    assert grid and grid[-1]["value"] is False  # the grey band across the top of the view
    pose = show_pose(robot)
    points = robot.fk(pose)
    assert pose[1] > 0.3 and points[2] > 0.27  # out of the column, above the tablet (its top at 0.27 m)


def test_a_second_preview_reuses_the_running_server(preview):
    vis, url, reused = connect()
    assert reused and url == preview.url


def test_live_offers_never_block(preview):
    start = time.perf_counter()
    for k in range(1000):
        preview.offer([0.001 * k, 1.0, -1.0])
    # the control side only swaps a reference: 1000 offers in well under 2 s even on a loaded
    # machine (one that waited for the display's next frame, 30 Hz, would take 33 s)
    assert time.perf_counter() - start < 2.0
    assert preview._thread is not None and preview._thread.is_alive()


@pytest.mark.slow
def test_preview_command_without_a_browser():
    out = subprocess.run(
        [sys.executable, "-m", "manip_apps.cli", "preview", "demo_wave", "--no-browser", "--once", "--speed", "20"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert "meshcat preview at http://127.0.0.1:" in out.stdout and "demo_wave" in out.stdout


@pytest.mark.slow
def test_following_an_arm_names_the_profile_it_is_held_with(emulator):
    """Issue 24 §2: `preview --port` opened the arm without a word of its profile; like every
    command on a live arm it names it first and takes --profile (none: the built-in hold)."""
    port, _ = emulator
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "manip_apps.cli",
            "preview",
            "--port",
            port,
            "--no-browser",
            "--once",
            "--profile",
            "none",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    first = out.stdout.splitlines()[0]
    assert first.startswith("no arm profile") and "--profile none" in first, out.stdout
    refused = subprocess.run(
        [sys.executable, "-m", "manip_apps.cli", "preview", "demo_wave", "--no-browser", "--profile", "none"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert refused.returncode == 2 and "--profile goes with --port" in refused.stderr


#: counts the scene's meshes in meshcat's page (its script keeps the viewer in a global)
MESH_COUNT = "(() => { let n = 0; viewer.scene.traverse(o => { if (o.isMesh) n += 1; }); return n; })()"


def screenshot(url: str, path: Path, profile: Path, meshes: int, patience: float = 120.0) -> dict[str, int]:
    """Headless Chromium's screenshot of the page once its scene holds ``meshes`` meshes (the
    scene streams in over meshcat's websocket: a fixed virtual-time budget took the picture
    before it came, on a loaded machine); how many pixels show each link's colour.

    Driven through the DevTools protocol (tornado, meshcat's own dependency, is the
    websocket client); ``patience`` [s] bounds the wait, as liveness, not speed."""
    import asyncio
    import base64
    import io
    import json

    from PIL import Image
    from tornado.websocket import websocket_connect

    browser = subprocess.Popen(
        [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--no-first-run",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={profile}",
            "--enable-unsafe-swiftshader",
            "--use-angle=swiftshader",
            "--remote-debugging-port=0",
            "about:blank",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )

    async def capture() -> bytes:
        endpoint = ""
        while not endpoint.startswith("ws://"):  # Chromium names its DevTools address first thing
            line = await asyncio.to_thread(browser.stderr.readline)
            assert line or browser.poll() is None, "Chromium ended before it offered its DevTools"
            endpoint = line.partition("DevTools listening on ")[2].strip()
        socket = await websocket_connect(endpoint, max_message_size=64 << 20)
        ids = iter(range(1, 1 << 30))

        async def call(method: str, session: str | None = None, **params):
            request = {"id": next(ids), "method": method, "params": params}
            if session:
                request["sessionId"] = session
            await socket.write_message(json.dumps(request))
            while True:
                reply = json.loads(await socket.read_message())
                if reply.get("id") == request["id"]:
                    assert "error" not in reply, reply
                    return reply["result"]

        target = (await call("Target.createTarget", url="about:blank"))["targetId"]
        session = (await call("Target.attachToTarget", targetId=target, flatten=True))["sessionId"]
        await call(
            "Emulation.setDeviceMetricsOverride", session, width=900, height=700, deviceScaleFactor=1, mobile=False
        )
        await call("Page.navigate", session, url=url)
        end = time.monotonic() + patience
        while True:
            found = await call("Runtime.evaluate", session, expression=MESH_COUNT, returnByValue=True)
            if found["result"].get("value", 0) >= meshes:
                break
            assert time.monotonic() < end, f"the page's scene never held {meshes} meshes: {found['result']}"
            await asyncio.sleep(0.2)
        await asyncio.sleep(1.0)  # a few frames drawn with the whole scene
        shot = await call("Page.captureScreenshot", session, format="png")
        socket.close()
        return base64.b64decode(shot["data"])

    try:
        png = asyncio.run(capture())
    finally:
        browser.kill()
        browser.wait(timeout=30)
    path.write_bytes(png)
    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)[CONTROLS_BAR:]
    # within 60 per channel: the links are lit (Lambert shading), the column is translucent
    return {name: int((np.abs(rgb - np.array(c)).max(axis=2) < 60).sum()) for name, c in LINK_RGB.items()}


@pytest.mark.slow
@pytest.mark.skipif(
    CHROMIUM is None, reason="no Chromium on this machine: `sudo sh scripts/ensure-browser.sh` installs it (CI does)"
)
def test_browser_shows_every_link_of_the_arm(preview, tmp_path):
    """Issue 16: at q = 0 the links hung inside the column and only the column showed; the
    preview's own pose shows every link (the column is translucent for q = 0 too)."""
    from manip_apps.preview import show_pose

    preview.display(show_pose(preview.robot))  # other tests (the command) may have moved it
    ARTIFACT.parent.mkdir(exist_ok=True)
    arm = len(preview.viz.visual_model.geometryObjects)  # the arm's meshes, at least, in the page
    shown = screenshot(preview.url, ARTIFACT, tmp_path / "profile", arm)
    assert min(shown.values()) > 30, f"the screenshot {ARTIFACT} shows these pixels of each link's colour: {shown}"


def test_the_world_the_collision_shapes_and_a_refused_pose_are_in_the_scene(preview):
    """Issue 25, 4: the world file's objects, the links' collision capsules (hidden until
    asked for) and a refused plan's first colliding pose, in red."""
    preview.show_refused([0.0, 0.6, 0.0])
    preview.show_collisions(True)
    paths = set(preview.scene_paths())
    assert {"/meshcat/manip/base", "/meshcat/manip/tablet", "/meshcat/manip/table"} <= paths
    assert any(p.startswith("/meshcat/manip/refused/forearm/") for p in paths)
    assert any("/manip3/collisions/" in p for p in paths)
    preview.show_collisions(False)
