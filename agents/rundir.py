"""A training run's folder: its files, an exclusive lock while a process trains in it, starting
a new run in it and reopening it to resume.

    config.json     the run config (run dict + agent config), written when the run starts
    metrics.csv     one row per episode, columns ``agents.metrics.METRICS_HEADER``
    checkpoint.pt   see ``agents.checkpoint``; its replay npz beside it. A new run saves one
                    before its first episode, so a run folder is always resumable
    tb/             TensorBoard scalars
    evaluations.csv with --eval-every: one row per evaluation during training (``agents.evalcb``)
    best.pt         with --eval-every: the actor of the best evaluation (``.best-previous.pt``
                    keeps the one of the last checkpoint until the next, for a resume)
    .train.lock     held (flock) by the process training in the folder; says who that is
"""
from __future__ import annotations

import contextlib
import datetime
import json
import os
import socket
from pathlib import Path
from typing import Any, Iterator

from agents.fileio import (UserFileError, atomic_write_json, atomic_write_text, parse_user_json, read_user_text,
                           remove_stale_temp_files)
from agents.metrics import METRICS_FILE, header_line, kept_rows

try:
    import fcntl
except ImportError:  # Windows: no advisory locks; training proceeds unlocked
    fcntl = None  # type: ignore[assignment]

LOCK_FILE = ".train.lock"


class RunLockedError(ValueError):
    """Another process is training in the run folder."""


class RunDir:
    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.metrics = self.path / METRICS_FILE
        self.checkpoint = self.path / "checkpoint.pt"
        self.config = self.path / "config.json"
        self.tensorboard = self.path / "tb"
        self.lock_file = self.path / LOCK_FILE

    @contextlib.contextmanager
    def locked(self) -> Iterator[None]:
        """Hold the folder's exclusive lock (non-blocking: raise RunLockedError naming the holder),
        then remove the temp files a killed save left behind."""
        self.path.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.lock_file, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            if fcntl is not None:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    raise RunLockedError(f"{self.path}: another process is training in this run folder "
                                         f"({self._holder(fd)}); wait for it to finish or stop it first") from None
            holder = {"pid": os.getpid(), "host": socket.gethostname(),
                      "since": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
            os.ftruncate(fd, 0)
            os.pwrite(fd, (json.dumps(holder) + "\n").encode(), 0)
            remove_stale_temp_files(self.path)
            yield
            os.ftruncate(fd, 0)
        finally:
            os.close(fd)  # releases the flock

    @staticmethod
    def _holder(fd: int) -> str:
        try:
            h = json.loads(os.pread(fd, 4096, 0).decode() or "{}")
            return f"pid {h['pid']} on {h['host']}, since {h['since']}"
        except (OSError, ValueError, KeyError, TypeError):
            return "holder unknown"

    def check_new(self) -> None:
        """A new run may start here unless a checkpoint exists (metrics without a checkpoint are
        a run killed before its first save: nothing is lost by starting it again)."""
        if self.checkpoint.exists() or self.checkpoint.is_symlink():
            raise ValueError(f"{self.path}: already holds a run (checkpoint.pt); resume it or pick another dir")

    def create(self, record: dict[str, Any]) -> None:
        """Write config.json and the metrics header of a new run (after its first checkpoint)."""
        atomic_write_json(self.config, record)
        atomic_write_text(self.metrics, header_line())

    def reopen(self, record: dict[str, Any], last_episode: int) -> None:
        """Resume at ``last_episode``: drop metrics rows written after it, update config.json."""
        # read first: a config.json that cannot be read (a FIFO, nested 100k deep) stops the resume
        # before anything in the folder is changed
        saved = parse_user_json(read_user_text(self.config), self.config) if self.config.exists() else {}
        if not isinstance(saved, dict):
            raise UserFileError(self.config, "a run's config.json must be a JSON object")
        self.truncate_metrics(last_episode)
        if not self.metrics.exists():
            atomic_write_text(self.metrics, header_line())
        atomic_write_json(self.config, {**saved, **record})

    def truncate_metrics(self, last_episode: int) -> None:
        """Keep the header and the rows up to ``last_episode``."""
        if self.metrics.exists():
            rows = kept_rows(self.metrics, last_episode)
            atomic_write_text(self.metrics, header_line() + "".join(",".join(r) + "\n" for r in rows))
