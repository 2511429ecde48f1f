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
import re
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


def atomic_save_figure(figure: Any, path: str | os.PathLike, *, format: str | None = None, **savefig: Any) -> Path:
    """A matplotlib figure saved as ``path`` atomically (``figure.savefig`` into the temp file);
    the returned path. The format is ``format``, else the suffix's, as ``savefig(path)`` picks
    it: a path without one gets matplotlib's default format (png) and its suffix."""
    path = Path(path)
    if format is None:
        format = path.suffix[1:].lower()
        if not format:
            format = figure.canvas.get_default_filetype()
            path = path.with_name(path.name.rstrip(".") + "." + format)
    atomic_write(path, lambda f: figure.savefig(f, format=format, **savefig))
    return path


_NUMBER_LIST = re.compile(r"\[\n\s*(-?[0-9][0-9.eE+-]*(?:,\n\s*-?[0-9][0-9.eE+-]*)*)\n\s*\]")
"""An indented JSON list of numbers only, one per line (a JSON string never holds a raw newline,
so nothing inside a string matches)."""


def dumps_json(data: Any, indent: int = 2) -> str:
    """``data`` as indented JSON, with each list of numbers on one line: an eval file's 1000
    per-episode steps take one line, not 1000, and diffs stay readable."""
    text = json.dumps(data, indent=indent)
    return _NUMBER_LIST.sub(lambda m: "[" + re.sub(r",\n\s*", ", ", m.group(1)) + "]", text)


def atomic_write_json(path: str | os.PathLike, data: Any, indent: int = 2) -> None:
    """``data`` as indented JSON (lists of numbers on one line, ``dumps_json``) plus a final newline."""
    atomic_write_text(path, dumps_json(data, indent=indent) + "\n")


MAX_JSON_BYTES = 64 << 20
"""The largest JSON file a user may hand us (64 MiB: configs and sweeps are a few kB)."""


class UserFileError(ValueError):
    """A file a user handed us that is not read: ``"<path>: <what is wrong>"``."""

    def __init__(self, path: str | os.PathLike, problem: str) -> None:
        super().__init__(f"{path}: {problem}")
        self.path, self.problem = str(path), problem


def read_user_text(path: str | os.PathLike, *, max_bytes: int = MAX_JSON_BYTES) -> str:
    """The UTF-8 text of a file a user handed us, or ``UserFileError``: not a regular file (a FIFO
    would block the read), larger than ``max_bytes`` (never more than that is read), not UTF-8."""
    problem = file_problem(path)
    if problem is not None:
        raise UserFileError(path, f"cannot read: {problem}")
    try:
        size = os.stat(path).st_size
        with open(path, "rb") as f:
            raw = f.read(max_bytes + 1) if size <= max_bytes else b""
    except OSError as exc:
        raise UserFileError(path, f"cannot read: {exc.strerror or exc}") from None
    if size > max_bytes or len(raw) > max_bytes:
        raise UserFileError(path, f"larger than {max_bytes:,} bytes: not a file of this kind")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise UserFileError(path, f"not UTF-8 text (byte {exc.start}): a binary file?") from None


def parse_user_json(text: str, path: str | os.PathLike) -> Any:
    """``json.loads`` with its failures as ``UserFileError``, nesting too deep to parse included
    (the parser recurses: a file nested 100,000 deep raises RecursionError, not a JSON error)."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise UserFileError(path, f"not valid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})") from None
    except RecursionError:
        raise UserFileError(path, "JSON nested too deep to read (thousands of levels)") from None


def read_json_object(path: str | os.PathLike, must_be: str) -> dict[str, Any]:
    """The JSON object in ``path``; ``ValueError`` naming the file when it cannot be read, is not
    JSON, or is not an object (``must_be`` says what it should be: "a JSON object of ...")."""
    try:
        data = parse_user_json(read_user_text(path), path)
    except UserFileError as exc:
        raise ValueError(f"{path}: cannot read config JSON: {exc.problem}") from None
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
