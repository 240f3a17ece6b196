"""Ending safely when the terminal goes away or the process is asked to end.

The arm has no brakes and may be serial-linked: a command-line run that dies with its
terminal must not leave the arm moving, nor drop it. :func:`stop_on_signals` turns SIGHUP
(the terminal closed) and SIGTERM into a protective stop of the run in progress — the
device decelerates and holds, the run's log is closed, the command returns.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager, suppress

from manip.run.runner import RunControl

#: the signals that mean "end now, safely"
ENDING_SIGNALS = (signal.SIGHUP, signal.SIGTERM)


def describe(signum: int) -> str:
    """Why a process ends, in plain words, for a signal number."""
    if signum == signal.SIGHUP:
        return "the terminal closed (SIGHUP)"
    return f"the process was asked to end ({signal.Signals(signum).name})"


class Ended(BaseException):
    """An ending signal outside a run (:func:`stop_on_signals`): the command ends now. Not an
    Exception, so that no ``except Exception`` on the way swallows it."""

    def __init__(self, signum: int):
        super().__init__(describe(signum))
        self.signum = signum


#: [s] after an ending signal, the longest a command may take to end through :class:`Ended`
#: before it is ended at once: a library that swallows every exception (trimesh's optional
#: imports catch BaseException) kept a preview running, and its meshcat server, indefinitely
FORCE_END_AFTER_S = 5.0
_forcing: threading.Timer | None = None


def _end(signum, _frame):
    global _forcing
    if _forcing is None:
        _forcing = threading.Timer(FORCE_END_AFTER_S, _force_end, (signum,))
        _forcing.daemon = True
        _forcing.start()
    raise Ended(signum)


def _force_end(signum: int) -> None:
    print(f"manip: ended: {describe(signum)} (by force: the signal's exception was lost)", file=sys.stderr)
    end_children()
    os._exit(128 + signum)


def _children() -> list[int]:
    """The process ids of this process's living children (Linux's /proc; none elsewhere)."""
    mine, found = os.getpid(), []
    for entry in os.scandir("/proc") if os.path.isdir("/proc") else ():
        if not entry.name.isdigit():
            continue
        try:
            with open(f"/proc/{entry.name}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:  # it ended meanwhile
            continue
        if int(fields[1]) == mine and fields[0] != "Z":
            found.append(int(entry.name))
    return found


def end_children(grace: float = 2.0) -> None:
    """A command ended by a signal takes its children with it: SIGTERM to each (a meshcat
    server a preview was starting when SIGTERM came was left running, orphaned), SIGKILL to
    any still there after ``grace`` [s]."""
    children = _children()
    for pid in children:
        with suppress(OSError):
            os.kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + grace
    while children and time.monotonic() < deadline:
        for pid in list(children):
            with suppress(ChildProcessError, OSError):
                if os.waitpid(pid, os.WNOHANG)[0] == pid:
                    children.remove(pid)
        time.sleep(0.02)
    for pid in children:
        with suppress(OSError):
            os.kill(pid, signal.SIGKILL)


def end_on_signals() -> None:
    """From now on SIGHUP and SIGTERM end the process through :class:`Ended` (its ``finally``
    blocks run, a file being written is not left half-written), not at once: a command-line
    program's default, which a run replaces by :func:`stop_on_signals` for its length."""
    if threading.current_thread() is threading.main_thread():
        for sig in ENDING_SIGNALS:
            signal.signal(sig, _end)


@contextmanager
def stop_on_signals(control: RunControl) -> Iterator[RunControl]:
    """Within the block, SIGHUP and SIGTERM make ``control`` ask for a protective stop of the
    run under way, and outside a run (reading, planning, between two) raise :class:`Ended`.

    Python takes signal handlers only in the main thread: elsewhere (a UI's worker) this
    does nothing, and the UI catches the signals itself. The previous handlers come back
    at the end.
    """
    if threading.current_thread() is not threading.main_thread():
        yield control
        return
    previous = {}

    def handler(signum, _frame):
        control.protective_stop(describe(signum))
        if not control.running:  # reading, planning, between runs: nothing moves, end now
            raise Ended(signum)

    for sig in ENDING_SIGNALS:
        previous[sig] = signal.signal(sig, handler)
    try:
        yield control
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
