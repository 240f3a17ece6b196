"""Run logs: the CSV file of a run, one row per control cycle, and its reader.

Columns: ``t`` [s] (device time of the reading), then per joint ``q_ref`` [rad], ``q`` [rad],
``dq`` [rad/s], ``u`` [V] (applied), ``u_pid`` [V] and ``u_ff`` [V] (its parts), then the
device's ``flags``. The experiments and the identification read it back with :func:`read_log`.
"""

from __future__ import annotations

import csv
import errno
import io
import math
import os
from pathlib import Path

import numpy as np

from manip.errors import RunLogError
from manip.files import UnreadableFile, open_text

#: rows a run log buffers before it flushes (a crash loses at most this many), and the bytes
#: (a file's buffer: a log grows as the run goes, which a watcher of the file can see)
LOG_FLUSH_ROWS = 200
LOG_FLUSH_BYTES = 8192

_write = os.write  #: the system call that writes a block (a test's disk fills up here)
#: below this a logged value is written as 0 (the smallest normal double is 2.2e-308)
TINY = 1e-300


class RunLog:
    """The CSV log of a run: header of columns, one row per cycle, flushed as it goes.

    A row holds the state read at device time ``t`` (its encoder reading) and the voltages
    sent in that cycle; the device applies them from its next tick on.

    The file is always whole up to its last complete row: rows are written in blocks, and a
    block the disk cannot take (full, gone) is cut back off before the error is raised. A
    log that cannot even start leaves no file.
    """

    def __init__(self, path: Path | None, joint_names):
        self.path = path
        self._fd: int | None = None
        self._pending = io.StringIO()
        self._writer = csv.writer(self._pending)
        self._whole = 0  #: [bytes] of the file that end with a complete row
        self.rows = 0
        if path is None:
            return
        cols = ["t"]
        for prefix in ("q_ref", "q", "dq", "u", "u_pid", "u_ff"):
            cols += [f"{prefix}_{name}" for name in joint_names]
        if path.exists() and not (path.is_file() or path.is_dir()):  # a FIFO: the open blocks till a reader comes
            raise OSError(errno.EINVAL, "cannot write the run log: not a regular file", str(path))
        try:  # written now: a log that cannot be written is said before the arm moves
            path.parent.mkdir(parents=True, exist_ok=True)
            self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        except OSError as exc:
            raise self._error(exc) from None
        self._writer.writerow(cols + ["flags"])
        try:
            self._flush()
        except OSError:
            self._abandon()
            path.unlink(missing_ok=True)  # no empty CSV left behind
            raise

    def write(self, t, q_ref, q, dq, u, u_pid, u_ff, flags) -> None:
        if self._fd is None:
            return
        values = (*q_ref, *q, *dq, *u, *u_pid, *u_ff)  # a subnormal is a zero (4.9e-324 V was printed)
        self._writer.writerow([f"{t:.6f}", *(f"{v if abs(v) >= TINY else 0.0:.9g}" for v in values), int(flags)])
        self.rows += 1
        if self.rows % LOG_FLUSH_ROWS == 0 or self._pending.tell() >= LOG_FLUSH_BYTES:
            self._flush()

    def _flush(self) -> None:
        """Write the pending rows; on failure, cut the file back to its last complete row."""
        assert self._fd is not None
        data = self._pending.getvalue().encode("utf-8")
        self._pending.seek(0)
        self._pending.truncate()
        view = memoryview(data)
        try:
            while view:
                view = view[_write(self._fd, view) :]
        except OSError as exc:
            try:
                os.ftruncate(self._fd, self._whole)
                os.lseek(self._fd, self._whole, os.SEEK_SET)
            except OSError:
                pass
            full = " (the disk is full)" if exc.errno == errno.ENOSPC else ""
            raise self._error(exc, full, "; it is whole to its last row") from None
        self._whole += len(data)

    def _error(self, exc: OSError, why: str = "", after: str = "") -> OSError:
        """``exc`` said as the run log's: the file, what failed, and ``why`` / ``after`` it."""
        return OSError(exc.errno, f"cannot write the run log{why}: {exc.strerror}{after}", str(self.path))

    def _abandon(self) -> None:
        if self._fd is not None:
            try:
                os.close(self._fd)
            except OSError:
                pass
            self._fd = None

    def close(self) -> None:
        if self._fd is None:
            return
        try:
            self._flush()
            try:
                os.fsync(self._fd)
            except OSError as exc:
                raise self._error(exc) from None
        finally:
            self._abandon()


def read_log(path: Path) -> dict:
    """A run log as arrays: ``t`` (K,), and ``q_ref``, ``q``, ``dq``, ``u``, ``u_pid``, ``u_ff`` (K, n).

    A file that is not a run log, or has a broken row, is refused naming the file and line.
    """
    try:
        handle = open_text(path, "run log")
    except UnreadableFile as exc:
        raise RunLogError(str(exc)) from None
    with handle:
        try:
            rows, n = _log_rows(path, csv.reader(handle))
        except (UnicodeDecodeError, csv.Error) as exc:
            raise RunLogError(f"{path}: not a run log: {exc}") from None
    if not rows:
        raise RunLogError(f"{path}: the log has no rows")
    table = np.array(rows)
    out = {"t": table[:, 0], "flags": table[:, -1].astype(int)}
    for k, name in enumerate(("q_ref", "q", "dq", "u", "u_pid", "u_ff")):
        out[name] = table[:, 1 + k * n : 1 + (k + 1) * n]
    return out


def _log_rows(path: Path, reader) -> tuple[list[list[float]], int]:
    header: list[str] = next(reader, [])
    n = (len(header) - 2) // 6
    if (
        n < 1
        or len(header) != 6 * n + 2
        or header[0] != "t"
        or header[-1] != "flags"
        or not header[1].startswith("q_ref_")
    ):
        raise RunLogError(
            f"{path}: not a run log: its header must be t, then q_ref, q, dq, u, u_pid, u_ff per joint, then flags"
        )
    rows = []
    for row in reader:
        if not row:
            continue
        if len(row) != len(header):
            raise RunLogError(
                f"{path}:{reader.line_num}: broken row of the run log: {len(row)} fields, the header has {len(header)}"
            )
        try:
            values = [float(v) for v in row]
        except ValueError:
            column, text = next((name, v) for name, v in zip(header, row) if not _is_float(v))
            shown = f" {text!r}" if len(text) <= 20 else ""
            raise RunLogError(
                f"{path}:{reader.line_num}: broken row of the run log: {column}{shown} is not a number"
            ) from None
        if not all(math.isfinite(v) for v in values):
            column = next(name for name, v in zip(header, values) if not math.isfinite(v))
            raise RunLogError(f"{path}:{reader.line_num}: broken row of the run log: {column} is not finite")
        rows.append(values)
    return rows, n


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
