"""The meshcat view of a plant's run: its URDF's links (rods and balls, docs/plants.md) moved
through a trace of :func:`manip.sim.sampled_plant.simulate_plant` in (scaled) real time, on the same
meshcat server as the arm's preview (:func:`manip_apps.preview.connect`)."""

from __future__ import annotations

import threading
import time

import numpy as np

from manip_apps.preview import DISPLAY_RATE, _with_timeouts, connect, scene_messages


class PlantPreview:
    """``plant`` (a :class:`manip.model.plant.Plant`) in a meshcat scene under its name."""

    def __init__(self, plant, vis=None):
        import pinocchio as pin
        from pinocchio.visualize import MeshcatVisualizer

        from manip.arm.simulated_plant import rest_pose

        self.plant = plant
        if vis is None:
            vis, self.url, self.reused = connect()
        else:
            self.url, self.reused = vis.url(), False
        _with_timeouts(vis)
        self.vis = vis
        visual = pin.buildGeomFromUrdfString(plant.model, plant.urdf, pin.GeometryType.VISUAL)
        self.viz = MeshcatVisualizer(plant.model, pin.GeometryModel(), visual)
        self.viz.initViewer(viewer=vis)
        self.viz.loadViewerModel(rootNodeName=plant.name)
        self.vis["/Grid"].set_property("visible", True)
        self.display(rest_pose(plant))

    def display(self, z) -> None:
        """The plant at coordinates ``z`` (nz,) [rad, m]."""
        self.viz.display(self.plant.q_of(np.asarray(z, dtype=float)))

    def play(self, trace, speed: float = 1.0, stop: threading.Event | None = None) -> None:
        """The run ``trace`` (its ``t`` [s] and ``z``) at ``speed`` x real time, then its last pose."""
        start = time.perf_counter()
        while stop is None or not stop.is_set():
            t = (time.perf_counter() - start) * speed
            if t > trace.t[-1]:
                break
            self.display(trace.z[min(int(np.searchsorted(trace.t, t)), len(trace.t) - 1)])
            time.sleep(1.0 / DISPLAY_RATE)
        self.display(trace.z[-1])

    def scene_paths(self) -> list[str]:
        """Paths of every object the server's scene holds."""
        return [m.get("path", "") for m in scene_messages(self.vis)]

    def link_transforms(self) -> dict[str, np.ndarray]:
        """The (4, 4) transforms the server holds for the plant's visuals, by path."""
        out = {}
        for message in scene_messages(self.vis):
            if message.get("type") == "set_transform" and f"/{self.plant.name}/" in message.get("path", ""):
                out[message["path"]] = np.array(message["matrix"], dtype=float).reshape(4, 4).T
        return out
