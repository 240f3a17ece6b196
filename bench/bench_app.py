"""The app: first screen after launch, and key-to-screen latency while a movement executes.

Latency is measured from the key event entering the app (as a terminal delivers it)
to the widget showing the change; Pilot.press is not used for timing, since it waits
for the app to go idle, which a live screen rarely does.

Targets (issue 6): first screen <= 2 s after `make run` on an installed checkout; a key
press reflected on screen within 50 ms while a movement executes.
"""

from __future__ import annotations

import asyncio
import os
import statistics
import subprocess
import sys
import tempfile
import time

from _util import size

FIRST_SCREEN = """
import asyncio, sys, time
from manip_apps.tui.app import build
app = build(library=sys.argv[1])
start = time.perf_counter()
async def main():
    async with app.run_test(size=(150, 42)) as pilot:
        await pilot.pause(0)  # mounted and drawn once
        print("screen", time.perf_counter(), flush=True)
        while app.worker.snapshot.message != "ready":
            await pilot.pause(0.01)
        print("ready", time.perf_counter(), flush=True)
        await pilot.press("ctrl+q")
asyncio.run(main())
"""


def first_screen(library: str, repeat: int = size(5, 1)) -> tuple[list[float], list[float]]:
    """Seconds from launching a fresh process to the first screen, and to the arm being ready."""
    screens, readies = [], []
    for _ in range(repeat):
        start = time.perf_counter()
        out = subprocess.run([sys.executable, "-c", FIRST_SCREEN, library], capture_output=True, text=True, check=True)
        stamps = dict(line.split() for line in out.stdout.splitlines())
        screens.append(float(stamps["screen"]) - start)
        readies.append(float(stamps["ready"]) - start)
    return screens, readies


async def key_latency(library: str) -> tuple[list[float], list[float]]:
    from manip_apps.tui.app import build

    app = build(library=library, realtime=True)
    ui, through_worker = [], []
    async with app.run_test(size=(150, 42)) as pilot:
        while app.worker.snapshot.message != "ready":
            await pilot.pause(0.01)
        await pilot.press("e")
        table = app.query_one("#run-list")
        table.move_cursor(row=[str(k.value) for k in table.rows].index("demo_pick_place"))
        await pilot.press("enter")
        while app.worker.snapshot.progress[0] < 0.5:
            await pilot.pause(0.01)
        settings = app.query_one("#run-settings")
        for k in range(20):  # a key the screen answers itself (speed scaling)
            before = str(settings.content)
            start = time.perf_counter()
            app.simulate_key("greater_than_sign" if k % 2 == 0 else "less_than_sign")  # as a terminal delivers it
            while str(settings.content) == before and time.perf_counter() - start < 2:
                await asyncio.sleep(0.0005)
            ui.append(time.perf_counter() - start)
        status = app.query_one("#status")
        for k in range(10):  # a key that goes through the arm worker and back (pause / resume)
            want = "PAUSED" if k % 2 == 0 else None
            start = time.perf_counter()
            app.simulate_key("space")
            while ("PAUSED" in str(status.content)) != (want is not None) and time.perf_counter() - start < 2:
                await asyncio.sleep(0.0005)
            through_worker.append(time.perf_counter() - start)
            await pilot.pause(0.1)
        await pilot.press("escape")
        await pilot.press("ctrl+q")
    return ui, through_worker


def main() -> None:
    with tempfile.TemporaryDirectory() as library:
        os.environ["MANIP_LOGS"] = os.path.join(library, "logs")
        start, ready = first_screen(library)
        ui, worker = asyncio.run(key_latency(library))
    ms = lambda v: f"{statistics.median(v) * 1e3:.1f} ms (max {max(v) * 1e3:.1f})"  # noqa: E731
    print("\napp")
    print(
        f"  first screen, from launching a fresh process:  median {statistics.median(start):.2f} s, max {max(start):.2f} s  (target <= 2 s)"
    )
    print(
        f"  simulated arm connected and ready:             median {statistics.median(ready):.2f} s, max {max(ready):.2f} s"
    )
    print(f"  key -> screen while executing, answered by the screen:   median {ms(ui)}  (target <= 50 ms)")
    print(f"  key -> arm worker -> screen while executing (pause):      median {ms(worker)}")


if __name__ == "__main__":
    main()
