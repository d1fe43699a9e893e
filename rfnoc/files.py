"""Writing files safely, for every file rfnoc writes (logs, figures, CSV and YAML outputs, a sweep's
tables, caches): each writer writes a part file of its own beside the target (``NAME.XXXXXXXX.part``,
created exclusively), and the part takes the final name only once complete and on disk, so an
interrupted write (Ctrl-C, SIGTERM, a full disk) never leaves a truncated file under the final name.

Only a regular file is ever replaced (or, through a symlink that leads to one, its target); a device,
a directory, a FIFO, a socket, a dangling symlink or a symlink loop is refused, with or without
``force``. A directory is held by one process at a time with :class:`DirectoryLock` (a sweep's). A
leaf: nothing here imports the rest of rfnoc but its error types.
"""

from __future__ import annotations

import os
import secrets
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

from .errors import DiskFull, FileExists, SweepError, UnsafeTarget, disk_full


def raise_if_disk_full(e: OSError, what: str) -> None:
    if disk_full(e):
        raise DiskFull(f"no space left on the device holding {what}") from None


_KINDS = {stat.S_ISDIR: "a directory", stat.S_ISCHR: "a character device", stat.S_ISBLK: "a block device",
          stat.S_ISFIFO: "a FIFO (named pipe)", stat.S_ISSOCK: "a socket"}  # fmt: skip


def _kind(mode: int) -> str:
    return next((name for test, name in _KINDS.items() if test(mode)), "not a regular file")


def destination(path: Path, force: bool = False) -> Path:
    """The file to write for ``path``: ``path`` itself, or the regular file a symlink at ``path`` leads
    to. Raises :class:`FileExists` if it exists and not ``force``, :class:`UnsafeTarget` if it is
    anything but a regular file (checked before any work, and again before the final rename)."""
    path = Path(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return path
    target = path
    if stat.S_ISLNK(st.st_mode):
        try:
            target = path.resolve(strict=True)
        except FileNotFoundError:
            raise UnsafeTarget(f"{path} is a symlink to {os.readlink(path)!r}, which does not exist: "
                               "rfnoc does not write through a dangling symlink") from None  # fmt: skip
        except (RuntimeError, OSError):
            raise UnsafeTarget(f"{path} is a symlink loop: it leads to no file") from None
        st = os.stat(target)
    if not stat.S_ISREG(st.st_mode):
        via = f" (through the symlink {path})" if target != path else ""
        raise UnsafeTarget(f"{target}{via} is {_kind(st.st_mode)}, not a regular file: rfnoc only writes "
                           "regular files and never replaces anything else")  # fmt: skip
    if not force:
        raise FileExists(f"{path} exists")
    return target


def _create_part(path: Path, suffix: str = "") -> Path:
    """A new, unique ``NAME.XXXXXXXX.part[SUFFIX]`` beside ``path``, created with O_EXCL (never shared).
    A Ctrl-C or SIGTERM raised once it exists (Python runs the handler right after ``os.open`` returns)
    removes it: the caller's own removal only covers what follows."""
    while True:
        part = path.with_name(f"{path.name}.{secrets.token_hex(4)}.part{suffix}")
        try:
            os.close(os.open(part, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            return part
        except FileExistsError:
            continue  # another writer's: not this one's to remove
        except BaseException:
            part.unlink(missing_ok=True)
            raise


def _publish(part: Path, path: Path, force: bool) -> None:
    """Give ``part`` its final name. Without ``force`` a hard link, which fails if the name was taken
    meanwhile (by another process), so a file this writer did not expect is never replaced."""
    if force:
        destination(path, force=True)  # still a regular file (or absent): another process may have swapped it
        os.replace(part, path)
        return
    try:
        os.link(part, path)
    except FileExistsError:
        raise FileExists(f"{path} was written by another process while rfnoc wrote it; it was not replaced") from None
    except OSError:  # a file system without hard links: check, then rename
        destination(path, force=False)
        os.replace(part, path)
        return
    part.unlink()


@contextmanager
def atomic_path(path: Path, force: bool = False, keep_suffix: bool = False) -> Iterator[Path]:
    """A part file's path for a writer that takes a file name (``savefig``, ``np.savez``, Pillow;
    ``keep_suffix`` ends it in the target's suffix, for writers that infer the format from it); once
    the block ends the part is synced to disk and becomes ``path`` (see :func:`destination`). On any
    error, a Ctrl-C or a SIGTERM turned into an exception, the part is removed."""
    target = destination(Path(path), force)
    target.parent.mkdir(parents=True, exist_ok=True)
    part = _create_part(target, target.suffix if keep_suffix else "")
    try:
        yield part
        with open(part, "rb+") as f:
            os.fsync(f.fileno())
        _publish(part, target, force)
    except BaseException:
        part.unlink(missing_ok=True)
        raise


@contextmanager
def atomic_output(path: Path, force: bool = False) -> Iterator[BinaryIO]:
    """A binary file to write ``path`` through, as :func:`atomic_path`."""
    with atomic_path(path, force) as part, open(part, "wb") as f:
        yield f


def write_file(path: Path, data: str | bytes, force: bool = False) -> Path:
    """Write ``data`` (text as UTF-8) as ``path`` all at once; returns the path written (a symlink's
    target). On a full disk nothing is left behind and the old file stays as it was."""
    target = destination(Path(path), force)
    with atomic_path(target, force) as part:
        part.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
    return target


LOCK_NAME = ".lock"


class DirectoryLock:
    """An exclusive ``flock`` on ``DIR/.lock``: one sweep per directory at a time. The OS releases
    it when the process dies, so a killed sweep never blocks its own ``--resume``."""

    def __init__(self, directory: Path):
        import fcntl

        self._file = open(directory / LOCK_NAME, "a+")  # noqa: SIM115 - held for the sweep's life
        try:
            fcntl.flock(self._file.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._file.seek(0)
            holder = self._file.read().strip() or "another process"
            self._file.close()
            raise SweepError(f"{directory} is in use by another rfnoc sweep ({holder}); wait for it to end") from None
        self._file.truncate(0)
        self._file.write(f"pid {os.getpid()}\n")
        self._file.flush()

    def release(self) -> None:
        """Release the lock (again: a no-op)."""
        self._file.close()  # closing the file releases the lock
