"""Files: reading what manip did not write (regular files of bounded size, or a clear
refusal), and writing atomically (whole or absent).

Every file a user or a folder hands to manip (parameter files, movements, play scripts,
run logs, identified models) is opened through :func:`read_text` or :func:`open_text`.
They refuse, without reading a byte: folders, FIFOs (opening one would wait for a writer),
devices such as ``/dev/zero`` (endless), sockets, and files larger than the kind's limit;
and after reading: text that is not UTF-8 or holds a NUL byte. A refusal names the file
and the reason, never the file's contents.
"""

from __future__ import annotations

import io
import os
import stat
import tempfile
import time
from pathlib import Path

from manip.errors import UnreadableFile as UnreadableFile

KiB, MiB = 1 << 10, 1 << 20

#: Largest file manip reads, by kind [bytes]. The shipped parameter file is 10 kB; a taught
#: movement a few kB, a recording (thinned to 0.01 rad) tens of kB; a 10-minute run log at
#: 1 kHz ~100 MB. A movement is YAML, read and checked at ~0.3 MB/s: 1 MiB (about 20 000
#: waypoints) is read in about 3 s, where 15 MiB took 44 s and 1.5 GB (issue 27 §4.2).
LIMITS = {
    "parameter file": 1 * MiB,
    "plant file": 1 * MiB,
    "movement": 1 * MiB,
    "play script": 1 * MiB,
    "motor test file": 1 * MiB,
    "identified model": 1 * MiB,
    "arm profile": 1 * MiB,
    "world file": 1 * MiB,
    "run log": 512 * MiB,
    "reference torque file": 64 * MiB,
    "generated code": 4 * MiB,  # a generated model is a few kB, a derivation ~50 kB
}


def _open_checked(path: Path, kind: str, follow_links: bool = True) -> int:
    """An open descriptor of a regular file within the limit."""
    limit = LIMITS[kind]
    # O_NONBLOCK: opening a FIFO must not wait for a writer (it is refused just after)
    flags = os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC | (0 if follow_links else os.O_NOFOLLOW)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise UnreadableFile(path, f"cannot read the {kind}: {exc.strerror or exc}") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise UnreadableFile(path, f"is a folder, not a {kind}")
        if not stat.S_ISREG(info.st_mode):
            raise UnreadableFile(path, f"is not a regular file (a device, FIFO or socket), so not a {kind}")
        if info.st_size > limit:
            raise UnreadableFile(path, f"is {_size(info.st_size)}, more than a {kind} may be ({_size(limit)})")
        os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    return fd


def read_text(path: str | Path, kind: str, follow_links: bool = True) -> str:
    """The whole text of a ``kind`` of file (a key of :data:`LIMITS`), checked as above;
    ``follow_links=False`` refuses a symbolic link (a cache folder's own files)."""
    path = Path(path)
    fd = _open_checked(path, kind, follow_links)
    with os.fdopen(fd, "rb") as handle:
        data = handle.read(LIMITS[kind] + 1)  # a file that grew while read is still bounded
    if len(data) > LIMITS[kind]:
        raise UnreadableFile(path, f"grew beyond what a {kind} may be ({_size(LIMITS[kind])}) while read")
    return _decode(path, data, kind)


def open_text(path: str | Path, kind: str) -> io.TextIOWrapper:
    """A text handle on a ``kind`` of file, checked as above (for files read line by line).

    Decoding errors surface while reading, as :class:`UnicodeDecodeError`; NUL bytes are
    the caller's to refuse (the csv module does).
    """
    fd = _open_checked(Path(path), kind)
    return io.TextIOWrapper(os.fdopen(fd, "rb"), encoding="utf-8", newline="")


def _decode(path: Path, data: bytes, kind: str) -> str:
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise UnreadableFile(
            path, f"is not UTF-8 text (byte {data[exc.start]:#04x} at offset {exc.start}), so not a {kind}"
        ) from None
    nul = text.find("\0")
    if nul >= 0:
        raise UnreadableFile(path, f"holds a NUL byte at offset {nul}, so it is not a {kind}")
    return text


def _size(n: int) -> str:
    return f"{n / MiB:.1f} MiB" if n >= MiB else f"{n / KiB:.0f} KiB" if n >= KiB else f"{n} bytes"


# --------------------------------------------------------------------------- writing


#: A temporary file of a save older than this [s] was left by a killed process.
STALE_TEMPORARY = 600.0


def write_atomically(path: Path, text: str, exclusive: bool = False) -> None:
    """Temporary file in the same folder, fsync, rename: the file is whole or absent.

    ``exclusive``: fail with :class:`FileExistsError` if ``path`` exists, even if another
    process creates it meanwhile (a hard link, never a replace). An error names ``path``
    (not the temporary file, which is removed).
    """
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        reason = f"{_first_file(path.parent)} is not a folder" if isinstance(exc, FileExistsError) else exc.strerror
        raise OSError(exc.errno, f"cannot write here: {reason}", str(path)) from None
    try:
        os.fchmod(fd, _mode_for(path))  # mkstemp makes it 0600; the user's umask decides
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        if exclusive:
            os.link(tmp, path)
            os.unlink(tmp)
        else:
            os.replace(tmp, path)
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, FileExistsError):
            raise OSError(exc.errno, f"cannot write it: {exc.strerror}", str(path)) from None
        raise


def _mode_for(path: Path) -> int:
    """The permissions a new file gets from the user's umask, or those of the file it replaces."""
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        return 0o666 & ~current_umask()


def current_umask() -> int:
    """The process's umask (read from /proc on Linux: setting it to read it races other threads)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _first_file(folder: Path) -> Path:
    """The first ancestor of ``folder`` that exists and is not a folder."""
    for parent in reversed((folder, *folder.parents)):
        if parent.exists() and not parent.is_dir():
            return parent
    return folder


def remove_stale_temporaries(folder: Path, now: float | None = None) -> int:
    """Delete the temporary files killed saves left in ``folder``; returns how many."""
    now = time.time() if now is None else now
    removed = 0
    for tmp in folder.glob(".*.tmp"):
        try:
            if tmp.is_file() and not tmp.is_symlink() and now - tmp.stat().st_mtime > STALE_TEMPORARY:
                tmp.unlink()
                removed += 1
        except OSError:
            pass  # gone already, or not ours to delete
    return removed
