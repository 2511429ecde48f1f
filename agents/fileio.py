"""The one atomic writer of the project: a temp file beside the target, fsync'd, os.replace'd,
then the directory fsync'd, so a crash at any point leaves the old file or the new one, never a
mix. Torch-free; the app layer writes its JSON results through it too.

Temp files are hidden and named ``.<name>.<random>.tmp``; a kill during a write can leave one
behind, and ``remove_stale_temp_files`` (called when a run starts) removes them.
"""
from __future__ import annotations

import contextlib
import errno
import json
import os
import stat
import tempfile
from pathlib import Path
from typing import Any, BinaryIO, Callable

TEMP_SUFFIX = ".tmp"


class StorageError(ValueError):
    """Writing a run's files failed (full disk, read-only file system, ...): ``"<path>: <what>"``."""

    @classmethod
    def from_os_error(cls, exc: OSError, fallback_path: str | os.PathLike) -> "StorageError":
        path = exc.filename or fallback_path
        reason = exc.strerror or str(exc) or type(exc).__name__
        hint = {errno.ENOSPC: "the disk is full", errno.EDQUOT: "the disk quota is exceeded",
                errno.EFBIG: "the file size limit was reached", errno.EROFS: "the file system is read-only",
                errno.EACCES: "no permission to write there", errno.EPERM: "no permission to write there"}.get(exc.errno)
        return cls(f"{path}: cannot write ({reason}{'; ' + hint if hint else ''})")


_KINDS = ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"))


def file_problem(path: str | os.PathLike) -> str | None:
    """Why ``path`` cannot be read as a regular file, or None if it can. Checked before opening,
    so a FIFO never blocks the reader and a symlink loop is named as one."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return "a dangling symbolic link (its target does not exist)" if os.path.islink(path) else "no such file"
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return "a symbolic link loop (following its links never reaches a file)"
        return str(exc.strerror or exc)
    if stat.S_ISDIR(st.st_mode):
        return "is a directory, not a file"
    for test, kind in _KINDS:
        if test(st.st_mode):
            return f"not a regular file ({kind})"
    return None


def fsync_directory(directory: str | os.PathLike) -> None:
    """Make a rename in ``directory`` durable (a no-op where directories cannot be opened)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:  # e.g. Windows
        return
    try:
        os.fsync(fd)
    except OSError:  # some file systems refuse fsync on directories
        pass
    finally:
        os.close(fd)


def atomic_write(path: str | os.PathLike, write: Callable[[BinaryIO], Any]) -> None:
    """Call ``write(binary_file)`` on a temp file in ``path``'s directory, then move it into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=TEMP_SUFFIX)
    try:
        os.fchmod(fd, 0o644)  # mkstemp's 0600 would make run files private to their writer
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    fsync_directory(path.parent)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    atomic_write(path, lambda f: f.write(data))


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write(path, lambda f: f.write(text.encode()))


def atomic_write_json(path: str | os.PathLike, data: Any, indent: int = 2) -> None:
    """``data`` as indented JSON plus a final newline."""
    atomic_write_text(path, json.dumps(data, indent=indent) + "\n")


def read_json_object(path: str | os.PathLike, must_be: str) -> dict[str, Any]:
    """The JSON object in ``path``; ``ValueError`` naming the file when it cannot be read, is not
    JSON, or is not an object (``must_be`` says what it should be: "a JSON object of ...")."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: cannot read config JSON: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: {must_be}")
    return data


def remove_stale_temp_files(directory: str | os.PathLike) -> list[Path]:
    """Delete the hidden temp files a killed ``atomic_write`` left in ``directory``; the removed paths."""
    directory = Path(directory)
    removed = []
    if not directory.is_dir():
        return removed
    for p in directory.glob(f".*{TEMP_SUFFIX}"):
        if p.is_file():
            with contextlib.suppress(OSError):
                p.unlink()
                removed.append(p)
    return removed
