"""The Textual app, driven by Textual's own Pilot, and snapshots of each view."""

from __future__ import annotations

import asyncio
import fcntl
import os
import pty
import signal
import struct
import sys
import termios
import time
from pathlib import Path
from select import select as wait_readable

import numpy as np
import pytest

from manip.arm.protocol import Flag
from manip.run.log import read_log
from manip_apps.tui.app import build
from manip_apps.tui.commands import Capture, Execute
from manip_apps.tui.widgets import ConfirmScreen, NameScreen

pytestmark = pytest.mark.slow


async def settle(pilot, predicate, timeout=30.0):
    """Wait (pumping the app) until ``predicate()`` holds."""
    loop = asyncio.get_running_loop()
    end = loop.time() + timeout
    while not predicate():
        if loop.time() > end:
            raise AssertionError(f"timed out; last message: {pilot.app.worker.snapshot.message!r}")
        await pilot.pause(0.05)


def row_names(table) -> list[str]:
    return [str(k.value) for k in table.rows]


def select(table, name: str) -> None:
    """Put a DataTable's cursor on the row keyed ``name``."""
    table.move_cursor(row=row_names(table).index(name))


async def start_demo(pilot, name: str) -> None:
    """From a fresh start: the Execute view, ``name`` selected, enter, and the run under way."""
    worker = pilot.app.worker
    await settle(pilot, lambda: worker.snapshot.message == "ready")
    await pilot.press("e")
    select(pilot.app.query_one("#run-list"), name)
    await pilot.press("enter")
    await settle(pilot, lambda: worker.snapshot.busy.startswith("executing"))


def test_teach_save_execute_erase(tmp_path, monkeypatch):
    monkeypatch.setenv("MANIP_LOGS", str(tmp_path / "logs"))
    app = build(library=str(tmp_path / "lib"), realtime=False)

    async def scenario():
        async with app.run_test(size=(150, 42)) as pilot:
            worker = app.worker
            await settle(pilot, lambda: worker.snapshot.message == "ready")
            await pilot.press("enter")  # capture the start pose
            await settle(pilot, lambda: len(worker.snapshot.waypoints) == 1)
            await pilot.press("2", "plus", "plus", "plus")  # shoulder up three steps
            await pilot.press("3", "minus", "minus")  # elbow
            await settle(pilot, lambda: worker.commands.empty() and not worker.snapshot.busy)
            await pilot.press("enter")
            await settle(pilot, lambda: len(worker.snapshot.waypoints) == 2)
            assert app.query_one("#waypoints").row_count == 2
            await pilot.press("n")
            assert isinstance(app.screen, NameScreen)
            await pilot.press(*"lift", "enter")
            await settle(pilot, lambda: (tmp_path / "lib" / "lift.yaml").is_file())
            await settle(pilot, lambda: "saved 'lift'" in worker.snapshot.message)
            # execute it
            await pilot.press("e")
            await pilot.pause(0.7)  # the library list refreshes after saving
            select(app.query_one("#run-list"), "lift")
            await pilot.press("enter")
            await settle(pilot, lambda: "lift: done" in worker.snapshot.result, timeout=60)
            assert "RMS error [mrad]" in worker.snapshot.result and "Log:" in worker.snapshot.result
            # the view shows the worker's snapshot at its next refresh (10 Hz; later under load)
            await settle(pilot, lambda: "lift: done" in str(app.query_one("#message").render()))
            shown = str(app.query_one("#message").render())
            assert "RMS error [mrad]" in shown and "Log:" in shown  # the unit is not eaten as markup
            assert list((tmp_path / "logs").glob("lift-*.csv"))
            # erase it, with the confirmation dialog
            await pilot.press("l")
            lib_table = app.query_one("#library-table")
            select(lib_table, "lift")
            await pilot.press("delete")
            assert isinstance(app.screen, ConfirmScreen)
            await pilot.press("y")
            await settle(pilot, lambda: not (tmp_path / "lib" / "lift.yaml").exists())
            assert "lift" not in row_names(lib_table)
            await pilot.press("ctrl+q")

    asyncio.run(scenario())


def test_emergency_stop_key_always_works(tmp_path, monkeypatch):
    monkeypatch.setenv("MANIP_LOGS", str(tmp_path / "logs"))
    app = build(library=str(tmp_path / "lib"), realtime=True, paced=True)

    async def scenario():
        async with app.run_test(size=(150, 42)) as pilot:
            worker = app.worker
            await start_demo(pilot, "demo_wave")
            await settle(pilot, lambda: worker.snapshot.progress[0] > 1.0)
            await pilot.press("space")  # pause ...
            await settle(pilot, lambda: worker.snapshot.paused)
            await pilot.press("space")  # ... and resume
            await settle(pilot, lambda: not worker.snapshot.paused)
            await pilot.press("escape")  # E-STOP, while the movement runs
            await settle(
                pilot,
                lambda: "EMERGENCY STOP" in worker.snapshot.message or "emergency stop" in worker.snapshot.message,
            )
            await settle(pilot, lambda: not worker.snapshot.busy)
            assert worker.snapshot.state.flags.latched and not worker.snapshot.state.enabled
            assert "error" in app.query_one("#message").classes
            await pilot.press("ctrl+r")
            await settle(pilot, lambda: worker.snapshot.message.startswith("reset"))
            assert worker.snapshot.state.enabled
            await pilot.press("ctrl+q")

    asyncio.run(scenario())


def test_bad_movement_file_is_shown_not_hidden(tmp_path, monkeypatch):
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "broken.yaml").write_text("schema_version: 1\nname: broken\n")
    app = build(library=str(lib), realtime=False)

    async def scenario():
        async with app.run_test(size=(150, 42)) as pilot:
            await pilot.press("l")
            problems = str(app.query_one("#library-problems").render())
            assert "broken.yaml" in problems and "missing key" in problems
            assert "demo_square" in row_names(app.query_one("#library-table"))
            await pilot.press("ctrl+q")

    asyncio.run(scenario())


def test_the_arm_thread_ends_with_the_app_however_it_ends(tmp_path):
    """An app ended without its quit key (here a test's pilot leaving; an embedding program's
    exit alike) left its worker running: each went on ticking its arm, sharing the GIL, and a
    suite of app tests slowed to a crawl (13 such threads, one test 180 s instead of 13 s)."""
    app = build(library=str(tmp_path / "lib"), realtime=False)

    async def scenario():
        async with app.run_test(size=(150, 42)) as pilot:
            await settle(pilot, lambda: app.worker.snapshot.message == "ready")
            assert app.worker.is_alive()

    asyncio.run(scenario())
    assert not app.worker.is_alive()


def test_library_cursor_follows_a_rename_and_an_import_asks_before_a_name_is_reused(tmp_path):
    from manip.movements.library import DEMO_DIR
    from manip_apps.tui.widgets import ChoiceScreen

    lib = tmp_path / "lib"
    app = build(library=str(lib), realtime=False)
    said: list[str] = []  # every notification (the screen's own list drops them as they expire)
    notify = app.notify
    app.notify = lambda message, **options: (said.append(message), notify(message, **options))[1]

    async def scenario():
        async with app.run_test(size=(150, 42)) as pilot:
            await pilot.press("l")
            table = app.query_one("#library-table")
            select(table, "demo_wave")
            await pilot.press("u")  # duplicate it: the cursor goes to the copy
            assert isinstance(app.screen, NameScreen)
            await pilot.press("enter")  # "demo_wave_copy"
            await settle(pilot, lambda: "demo_wave_copy" in row_names(table))
            assert row_names(table)[table.cursor_row] == "demo_wave_copy"
            await pilot.press("m")  # rename it to a name sorted elsewhere: the cursor follows
            await pilot.press(*["backspace"] * 20, *"aaa_first", "enter")
            await settle(pilot, lambda: "aaa_first" in row_names(table))
            assert row_names(table)[table.cursor_row] == "aaa_first"
            await pilot.press("u", *["backspace"] * 20, *"zzz", "enter")  # `u` acts on the renamed one
            await settle(pilot, lambda: "zzz" in row_names(table))
            assert (lib / "zzz.yaml").is_file() and row_names(table)[table.cursor_row] == "zzz"
            # each says what it did (issue 27, 3.8)
            assert "duplicated demo_wave as demo_wave_copy" in said and "renamed demo_wave_copy as aaa_first" in said
            select(table, "demo_square")
            await pilot.press("delete")  # a demo: said at once, no question first
            assert not isinstance(app.screen, ConfirmScreen)
            assert "cannot be erased" in said[-1]
            # importing a file under a demo's name: keep both or cancel, never replace
            await pilot.press("i", *str(DEMO_DIR / "demo_pick_place.yaml"), "enter")
            assert isinstance(app.screen, ChoiceScreen)
            assert "shipped demo" in str(app.screen.query_one("Label").render())
            await pilot.press("r")  # no replace offered: nothing happens
            assert isinstance(app.screen, ChoiceScreen)
            await pilot.press("c")
            await pilot.pause(0.2)
            assert not list(lib.glob("demo_pick_place*.yaml"))
            await pilot.press("i", *str(DEMO_DIR / "demo_pick_place.yaml"), "enter", "k")
            await settle(pilot, lambda: "demo_pick_place_2" in row_names(table))
            assert row_names(table)[table.cursor_row] == "demo_pick_place_2"
            # a user's movement of that name: replace is offered, and does
            await pilot.press("i", *str(lib / "zzz.yaml"), "enter")
            assert isinstance(app.screen, ChoiceScreen)
            await pilot.press("r")
            await pilot.pause(0.3)
            assert sorted(p.name for p in lib.glob("zzz*.yaml")) == ["zzz.yaml"]
            await pilot.press("ctrl+q")

    asyncio.run(scenario())


def test_the_arm_views_follow_the_jog_and_show_the_selected_path(tmp_path):
    from manip_apps.tui.arm_view import STYLES, ArmView

    app = build(library=str(tmp_path / "lib"), realtime=False)

    def cells(view: ArmView, style: str) -> set[tuple[int, int]]:
        text = view.render()
        out = set()
        for r, line in enumerate(text.split()[1:-1]):  # between the titles and the legend
            for span in line.spans:
                if str(span.style) == style:
                    out |= {(r, c) for c in range(span.start, span.end) if line.plain[c] != " "}
        return out

    async def scenario():
        async with app.run_test(size=(160, 48)) as pilot:
            worker = app.worker
            await settle(pilot, lambda: worker.snapshot.message == "ready")
            view = app.query_one("#teach-arm", ArmView)
            await pilot.pause(0.3)
            tool_before = cells(view, STYLES["tool"])
            assert tool_before and cells(view, STYLES["tablet"]) and cells(view, STYLES["reach"])
            await pilot.press("2", *["plus"] * 6)  # the shoulder up: the tool swings outward
            await settle(pilot, lambda: worker.commands.empty() and not worker.snapshot.busy)
            await settle(pilot, lambda: worker.snapshot.state.q[1] > 0.25)
            await pilot.pause(0.3)
            tool_after = cells(view, STYLES["tool"])
            side_width = view.size.width // 2
            column = lambda cs: np.mean([c for _, c in cs if c < side_width])  # noqa: E731
            assert column(tool_after) > column(tool_before) + 2  # outward in the side view
            await pilot.press("enter")  # two waypoints: a planned path through them
            await pilot.press("3", *["plus"] * 10, "enter")  # the elbow: the tool's arc in the side view
            await settle(pilot, lambda: len(worker.snapshot.waypoints) == 2)
            await pilot.pause(0.3)
            assert cells(view, STYLES["waypoint"]) and cells(view, STYLES["path"])
            await pilot.press("e")
            execute = app.query_one("#execute-arm", ArmView)
            select(app.query_one("#run-list"), "demo_square")
            await pilot.pause(0.3)
            square = cells(execute, STYLES["path"])
            select(app.query_one("#run-list"), "demo_wave")
            await pilot.pause(0.3)
            wave = cells(execute, STYLES["path"])
            assert square and wave and square != wave
            await pilot.press("ctrl+q")

    asyncio.run(scenario())


SNAPSHOT_LIBRARY = str(Path("tests") / "snapshot-library-that-does-not-exist")


async def _ready(pilot):
    await settle(pilot, lambda: pilot.app.worker.snapshot.message == "ready")
    await pilot.pause(0.2)


@pytest.mark.parametrize("view", ["t", "e", "l", "question_mark"])
@pytest.mark.parametrize("size", [(160, 48), (100, 30)], ids=lambda s: f"{s[0]}x{s[1]}")
def test_snapshot_of_each_view(snap_compare, view, size):
    """Each view at a large and a small terminal: every word whole (issue 16, layout)."""
    app = build(library=SNAPSHOT_LIBRARY, realtime=False)

    async def run_before(pilot):
        await _ready(pilot)
        await pilot.press(view)
        await pilot.pause(0.3)

    assert snap_compare(app, terminal_size=size, run_before=run_before)


def test_arrow_keys_never_change_the_view_and_enter_then_starts_nothing(tmp_path, monkeypatch):
    """Issue 12: Right in Teach jogged *and* switched to Execute, and the next Enter (meant as
    "capture a waypoint") started a demo. Replayed exactly: start, Right, Enter."""
    monkeypatch.setenv("MANIP_LOGS", str(tmp_path / "logs"))
    app = build(library=str(tmp_path / "lib"), realtime=False)
    posted = []

    async def scenario():
        async with app.run_test(size=(150, 42)) as pilot:
            worker = app.worker
            original = worker.post
            worker.post = lambda command: (posted.append(command), original(command))
            await settle(pilot, lambda: worker.snapshot.message == "ready")
            for key in ("right", "left", "down", "up"):
                await pilot.press(key)
                assert app.view == "teach", f"{key} changed the view"
            await pilot.press("enter")
            await settle(pilot, lambda: worker.commands.empty() and not worker.snapshot.busy)
            assert not any(isinstance(c, Execute) for c in posted) and isinstance(posted[-1], Capture)
            assert not list(tmp_path.glob("logs/*.csv"))  # no run was started
            await pilot.press("e", "t")  # the view changes only when asked
            assert app.view == "teach"

    asyncio.run(scenario())


def test_a_stop_message_names_what_was_stopped(tmp_path, monkeypatch):
    monkeypatch.setenv("MANIP_LOGS", str(tmp_path / "logs"))
    app = build(library=str(tmp_path / "lib"), realtime=True, paced=True)  # in real time: still running when s comes

    async def scenario():
        async with app.run_test(size=(150, 42)) as pilot:
            worker = app.worker
            await start_demo(pilot, "demo_square")
            await pilot.press("s")
            await settle(pilot, lambda: not worker.snapshot.busy and worker.snapshot.result)
            assert worker.snapshot.message.startswith("demo_square: stopped by the user"), worker.snapshot.message
            assert "jog" not in worker.snapshot.message

    asyncio.run(scenario())


def test_terminal_lost_makes_a_protective_stop_and_ends_the_app(tmp_path, monkeypatch):
    monkeypatch.setenv("MANIP_LOGS", str(tmp_path / "logs"))
    # in real time (paced): the run is under way when the terminal goes
    app = build(library=str(tmp_path / "lib"), realtime=True, paced=True)

    async def scenario():
        async with app.run_test(size=(150, 42)) as pilot:
            worker = app.worker
            await start_demo(pilot, "demo_wave")
            await settle(pilot, lambda: worker.snapshot.progress[0] > 0.0)  # the run is under way
            app.terminal_lost("the terminal closed (SIGHUP)")
            await pilot.pause(0.1)
        assert not worker.is_alive()
        device = worker.arm.device  # the simulated device runs on where a real one would
        for _ in range(2000):
            device.tick()
        assert device.flags & Flag.STOPPED and device.enabled  # held, not dropped
        assert "terminal closed" in device.cause or "protective stop requested" in device.cause
        logs = list(tmp_path.glob("logs/*.csv"))
        assert len(logs) == 1 and read_log(logs[0])["t"].size > 0  # the run's log was closed whole

    asyncio.run(scenario())


#: the session leader of the app's terminal, as `make run` is: it outlives the hang-up (so the
#: kernel's SIGHUP never reaches the app) and waits for the app in its own process group
_LIKE_MAKE = """
import signal, subprocess, sys
signal.signal(signal.SIGHUP, signal.SIG_IGN)
app = subprocess.Popen(sys.argv[1:], preexec_fn=lambda: signal.signal(signal.SIGHUP, signal.SIG_DFL))
sys.exit(app.wait())
"""


def _app_in_a_terminal(*args: str, env: dict) -> tuple[int, int]:
    """``manip app`` under a make-like parent in a real pseudo-terminal: (parent pid, master fd)."""
    pid, master = pty.fork()
    if pid == 0:  # the child: a new session whose controlling terminal is the pty
        command = [sys.executable, "-c", _LIKE_MAKE, sys.executable, "-m", "manip_apps.cli", "app", *args]
        os.execvpe(sys.executable, command, {**os.environ, **env, "TERM": "xterm-256color"})
    fcntl.ioctl(master, termios.TIOCSWINSZ, struct.pack("HHHH", 42, 150, 0, 0))
    return pid, master


def _read_until(master: int, needle: bytes, timeout: float = 120.0) -> bytes:
    seen = b""
    end = time.monotonic() + timeout
    while needle not in seen:
        assert time.monotonic() < end, f"{needle!r} never appeared"
        ready, _, _ = wait_readable([master], [], [], 0.2)
        if ready:
            seen += os.read(master, 65536)
    return seen


def test_closing_the_terminal_mid_run_holds_the_arm_and_ends_the_app(tmp_path, emulator):
    """Issue 12: under `make run`, the app outlived its terminal for 22 minutes, commanding the
    arm (make takes the hang-up, the app only sees EOF). Now the terminal closes (the pty's
    other end, as when tmux or an ssh session goes) during an execution on a serial-linked
    arm: the app makes a protective stop and ends, and the arm is found holding its pose."""
    port, _ = emulator
    pid, master = _app_in_a_terminal(
        "--port", port, env={"MANIP_LOGS": str(tmp_path / "logs"), "MANIP_LIBRARY": str(tmp_path / "lib")}
    )
    try:  # never leave an app behind, whatever failed (its group outlives the parent): one left
        # running by a failed step here went on loading the machine for the rest of the suite
        try:
            _read_until(master, b"ready")
            os.write(master, b"e")
            _read_until(master, b"enter executes")  # the Execute view is up (a fixed 0.5 s was not,
            time.sleep(0.2)  # under load: enter then captured a waypoint in the Teach view)
            os.write(master, b"\r")
            _read_until(master, b"executing")
            deadline = time.monotonic() + 60.0  # mid-run: once the run has logged a cycle (later under load)
            while not any(len(p.read_text().splitlines()) > 1 for p in (tmp_path / "logs").glob("*.csv")):
                assert time.monotonic() < deadline, "the run never logged a cycle"
                time.sleep(0.05)
        finally:
            os.close(master)  # the terminal goes away: SIGHUP, then EIO on every read and write
        deadline = time.monotonic() + 60.0  # generous: the figure (well under 1 s) is in bench/
        while os.waitpid(pid, os.WNOHANG) == (0, 0):
            assert time.monotonic() < deadline, "the app lived on without its terminal"
            time.sleep(0.02)
    finally:
        try:
            os.killpg(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    logs = list((tmp_path / "logs").glob("*.csv"))
    assert len(logs) == 1 and read_log(logs[0])["t"].size > 0  # the run's log is whole
    from manip.arm.serial_arm import SerialArm
    from manip.model.params import load_params

    with SerialArm(port, load_params("manip3")) as arm:
        for _ in range(300):  # the device finishes its deceleration
            state = arm.read_state()
            if state.flags & Flag.STOPPED:
                break
            time.sleep(0.01)
        assert state.flags & Flag.STOPPED and state.enabled, state.flags  # held, drives on
        assert np.abs(state.dq).max() < 0.05


def test_the_continuous_jog_goes_both_ways_with_the_status_live(tmp_path, monkeypatch):
    """Issue 16: `g` moved only in + and froze the status line for seconds. `g` and `G` jog the
    chosen joint either way; the screen's state follows the arm while it moves."""
    monkeypatch.setenv("MANIP_LOGS", str(tmp_path / "logs"))
    app = build(library=str(tmp_path / "lib"), realtime=True, paced=True)

    async def scenario():
        async with app.run_test(size=(150, 42)) as pilot:
            worker = app.worker
            await settle(pilot, lambda: worker.snapshot.message == "ready" and worker.snapshot.state is not None)
            for key, sign in (("g", 1.0), ("G", -1.0)):
                start = worker.snapshot.state.q[0]
                await pilot.press("1", key)  # the column
                await settle(pilot, lambda: worker.snapshot.busy.startswith("moving"))
                seen: set[float] = set()

                def moving(seen=seen) -> bool:
                    seen.add(round(float(worker.snapshot.state.q[0]), 4))
                    return len(seen) > 5

                await settle(
                    pilot, moving, timeout=20
                )  # the status changes while the jog runs: not frozen until it ends
                assert worker.snapshot.busy.startswith("moving")
                await pilot.press("s")
                await settle(pilot, lambda: not worker.snapshot.busy)
                assert sign * (worker.snapshot.state.q[0] - start) > 0.01, (key, start, worker.snapshot.state.q[0])
                assert worker.snapshot.progress == (0.0, 0.0)  # no stale progress beside a jog
            await pilot.press("ctrl+q")

    asyncio.run(scenario())


def test_the_status_bar_names_the_arm_profile_and_its_runs_use_it(tmp_path, monkeypatch):
    """Issue 24, 2: the app takes the robot's profile by default, names it in its status bar,
    and builds its runs' feedforward on the profile's model and its simulated device on the
    profile's gains."""
    from manip import Robot
    from manip.arm.profile import ArmProfile
    from manip.model.dynamics.identified import IdentifiedModel

    monkeypatch.setenv("MANIP_CONFIG", str(tmp_path / "config"))
    robot = Robot.load("manip3")
    n = robot.nq
    theta = np.concatenate([robot.model.inertias[i].toDynamicParameters() for i in range(1, n + 1)])  # the file's
    model = IdentifiedModel(robot, theta, np.zeros(n), np.full(n, 0.03), np.full(n, 0.4))
    gains = [[30.0, 2.0, 0.05], [12.0, 1.0, 0.03], [20.0, 0.5, 0.01]]
    ArmProfile.new(robot, "a test", identified=model, gains=gains).save()
    app = build(library=str(tmp_path / "lib"), realtime=False)

    async def scenario():
        async with app.run_test(size=(150, 42)) as pilot:
            await _ready(pilot)
            status = str(app.query_one("#status").render())
            assert "profile manip3.yaml" in status, status
            np.testing.assert_array_equal(app.worker.identified.viscous, model.viscous)  # read from the file
            assert app.worker.teacher.options.identified is app.worker.identified
            assert app.worker.connected_arm.params.joints[0].pid.kp == 30.0

    asyncio.run(scenario())
    none = build(library=str(tmp_path / "lib"), realtime=False, profile="none")
    assert none.worker.identified is None and none.connection.endswith("no profile")


def test_no_error_ends_the_app_and_the_waypoints_survive(tmp_path, monkeypatch):
    """Issue 27, 3.1: Library -> i with a path that does not exist, and Teach -> n with a name
    the library refuses ('my move'), each ended the app with a traceback, the captured
    waypoints lost. Each is now a message; the app goes on and the waypoints are saved later."""
    monkeypatch.setenv("MANIP_LOGS", str(tmp_path / "logs"))
    lib = tmp_path / "lib"
    app = build(library=str(lib), realtime=False)

    async def scenario():
        async with app.run_test(size=(150, 42)) as pilot:
            worker = app.worker
            await settle(pilot, lambda: worker.snapshot.message == "ready")
            await pilot.press("enter")  # two waypoints
            await settle(pilot, lambda: len(worker.snapshot.waypoints) == 1)
            await pilot.press("2", "plus")
            await settle(pilot, lambda: worker.commands.empty() and not worker.snapshot.busy)
            await pilot.press("enter")
            await settle(pilot, lambda: len(worker.snapshot.waypoints) == 2)
            await pilot.press("n", *"my move", "enter")  # a space: not a movement name
            await pilot.pause(0.3)
            assert app.is_running and len(worker.snapshot.waypoints) == 2
            notes = [n.message for n in app._notifications]
            assert any("the waypoints are kept" in m for m in notes), notes
            await pilot.press("l", "i", *str(tmp_path / "no" / "such.yaml"), "enter")
            await pilot.pause(0.3)
            assert app.is_running
            assert any("no such" in m or "cannot read" in m for m in (n.message for n in app._notifications))
            await pilot.press("t", "n", *"my_move", "enter")
            await settle(pilot, lambda: (lib / "my_move.yaml").is_file())
            await pilot.press("ctrl+q")

    asyncio.run(scenario())


def test_the_help_explains_the_status_line():
    """Issue 27, 3.6: `loop 1160 Hz` and a plan time longer than the listed duration were
    explained nowhere; the help says what each part of the status line is."""
    from rich.text import Text

    from manip_apps.tui.keys import help_text

    text = Text.from_markup(help_text()).plain  # as shown
    assert "host loop N Hz" in text and "ease-in" in text and "joint angles [rad]" in text


def test_an_arm_found_latched_at_start_says_why(tmp_path):
    """Issue 27, 3.9: an arm already latched when the app connected showed `ready` beside
    `ENABLED STREAMING STOPPED`, and nothing said why or what to do."""
    from manip.arm.simulated import SimArm
    from manip.model.params import load_params

    def latched_arm():
        arm = SimArm(load_params("manip3"))
        arm.connect()
        arm.protective_stop()
        arm.clock.sleep_until(arm.clock.now() + 2.0)  # the stop decelerates, then latches its hold
        assert arm.read_state().stopped
        return arm

    app = build(library=str(tmp_path / "lib"), realtime=False)
    app.worker._arm_source = latched_arm

    async def scenario():
        async with app.run_test(size=(150, 42)) as pilot:
            await settle(pilot, lambda: app.worker.snapshot.message.startswith("ready"))
            message = app.worker.snapshot.message
            assert "protective stop requested by the host" in message and "ctrl+r" in message, message
            assert app.worker.snapshot.error
            await pilot.press("ctrl+r")
            await settle(pilot, lambda: app.worker.snapshot.message.startswith("reset"))
            assert not app.worker.connected_arm.read_state().stopped

    asyncio.run(scenario())


@pytest.mark.slow
@pytest.mark.realtime
def test_a_pause_and_a_resume_keep_the_progress_shown_and_the_run_to_its_end(tmp_path, monkeypatch):
    """Issue 40, 6: beside a busy process, space during demo_wave and space again: the progress
    line vanished while paused, and after the resume the run ended "the setpoint buffer ran
    dry ... while the arm was moving". A pause holds the arm on its path with the progress
    standing still on the screen; the resume runs the movement to its end."""
    monkeypatch.setenv("MANIP_LOGS", str(tmp_path / "logs"))
    app = build(library=str(tmp_path / "lib"), realtime=True, paced=True)

    async def scenario():
        async with app.run_test(size=(150, 42)) as pilot:
            worker = app.worker
            await start_demo(pilot, "demo_wave")
            await settle(pilot, lambda: worker.snapshot.progress[0] > 2.0)
            await pilot.press("space")
            await settle(pilot, lambda: worker.snapshot.paused)
            await pilot.pause(1.5)  # paused: the timeline has come to a halt
            status = str(app.query_one("#status").render())
            assert "PAUSED" in status and "plan " in status, status
            paused_at = worker.snapshot.progress[0]
            await pilot.pause(1.0)
            assert worker.snapshot.progress[0] == pytest.approx(paused_at, abs=1e-3)
            await pilot.press("space")
            await settle(pilot, lambda: not worker.snapshot.paused)
            await settle(pilot, lambda: not worker.snapshot.busy, timeout=90.0)
            assert worker.snapshot.result.startswith("demo_wave: done"), worker.snapshot.result
            await pilot.press("ctrl+q")

    asyncio.run(scenario())


@pytest.mark.slow
@pytest.mark.realtime
def test_a_host_loop_too_slow_for_a_motion_starts_none_and_says_why(tmp_path, monkeypatch):
    """Issue 40, 6: under heavy load every jog and every run ended in an UNDERRUN stop before the
    arm moved ("host loop 3 Hz", "No cycle ran"). The app times a few host cycles before a
    motion and does not start one it cannot keep fed, saying why; on a host that keeps up (the
    other tests, beside two busy loops) it starts as before. The arm here is the real-time
    simulated one on a host that gets the processor a few times a second: each read of the
    arm waits 0.15 s, as a starved thread does."""
    from manip.arm.simulated import SimArm
    from manip.model.robot import Robot
    from manip.movements.library import Library
    from manip_apps.tui.app import ManipApp

    monkeypatch.setenv("MANIP_LOGS", str(tmp_path / "logs"))
    robot = Robot.load("manip3")

    class StarvedHost(SimArm):
        def read_state(self):
            time.sleep(0.15)
            return super().read_state()

    app = ManipApp(
        lambda: StarvedHost(robot.params, realtime=True), robot, Library(robot.params, tmp_path / "lib"), "starved"
    )

    async def scenario():
        async with app.run_test(size=(150, 42)) as pilot:
            worker = app.worker
            await settle(pilot, lambda: worker.snapshot.message == "ready")
            before = worker.snapshot.state.q.copy()
            await pilot.press("plus")  # jog the column one step
            await settle(pilot, lambda: worker.snapshot.message.startswith("not started"))
            message = worker.snapshot.message
            assert "the host loop runs at" in message and "needs 10 Hz at least" in message, message
            await settle(pilot, lambda: "error" in app.query_one("#message").classes)  # shown as an error
            await pilot.pause(0.5)
            assert np.abs(worker.connected_arm.read_state().q - before).max() < 1e-3  # nothing moved
            await pilot.press("ctrl+q")

    asyncio.run(scenario())
