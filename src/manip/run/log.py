"""Run logs: the CSV file of a run, one row per control cycle, and its reader.

Columns: ``t`` [s] (device time of the reading), then per joint ``q_ref`` [rad], ``q`` [rad],
``dq`` [rad/s], ``u`` [V] (applied), ``u_pid`` [V] and ``u_ff`` [V] (its parts), then the
device's ``flags``. The experiments and the identification read it back with :func:`read_log`.
"""

from __future__ import annotations

import csv
import errno
import math
import os
from pathlib import Path

import numpy as np

from manip.errors import RunLogError

#: rows a run log buffers before it flushes (a crash loses at most this many)
LOG_FLUSH_ROWS = 200
#: below this a logged value is written as 0 (the smallest normal double is 2.2e-308)
TINY = 1e-300


class RunLog:
    """The CSV log of a run: header of columns, one row per cycle, flushed as it goes.

    A row holds the state read at device time ``t`` (its encoder reading) and the voltages
    sent in that cycle; the device applies them from its next tick on.
    """

    def __init__(self, path: Path | None, joint_names):
        self.path = path
        self._file = None
        if path is not None:
            cols = ["t"]
            for prefix in ("q_ref", "q", "dq", "u", "u_pid", "u_ff"):
                cols += [f"{prefix}_{name}" for name in joint_names]
            if path.exists() and not (path.is_file() or path.is_dir()):  # a FIFO: the open blocks till a reader comes
                raise OSError(errno.EINVAL, "cannot write the run log: not a regular file", str(path))
            try:  # written and flushed now: a log that cannot be written is said before the arm moves
                path.parent.mkdir(parents=True, exist_ok=True)
                self._file = open(path, "w", newline="", encoding="utf-8")
                self._writer = csv.writer(self._file)
                self._writer.writerow(cols + ["flags"])
                self._file.flush()
            except OSError as exc:
                if self._file is not None:
                    try:
                        self._file.close()
                    except OSError:
                        pass  # the same error again, from the close's flush
                    self._file = None
                raise OSError(exc.errno, f"cannot write the run log: {exc.strerror}", str(path)) from None
        self.rows = 0

    def write(self, t, q_ref, q, dq, u, u_pid, u_ff, flags) -> None:
        if self._file is None:
            return
        try:
            values = (*q_ref, *q, *dq, *u, *u_pid, *u_ff)  # a subnormal is a zero (4.9e-324 V was printed)
            self._writer.writerow([f"{t:.6f}", *(f"{v if abs(v) >= TINY else 0.0:.9g}" for v in values), int(flags)])
            self.rows += 1
            if self.rows % LOG_FLUSH_ROWS == 0:
                self._file.flush()
        except OSError as exc:
            raise OSError(exc.errno, f"cannot write the run log: {exc.strerror}", str(self.path)) from None

    def close(self) -> None:
        if self._file is not None and not self._file.closed:
            try:
                self._file.flush()
                os.fsync(self._file.fileno())
            except OSError as exc:
                raise OSError(exc.errno, f"cannot write the run log: {exc.strerror}", str(self.path)) from None
            finally:
                try:
                    self._file.close()
                except OSError:
                    pass


def read_log(path: Path) -> dict:
    """A run log as arrays: ``t`` (K,), and ``q_ref``, ``q``, ``dq``, ``u``, ``u_pid``, ``u_ff`` (K, n).

    A file that is not a run log, or has a broken row, is refused naming the file and line.
    """
    from manip.files import UnreadableFile, open_text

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
