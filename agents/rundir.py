"""A training run's folder: which files it holds, starting a new run in it, reopening it to resume.

    config.json     the run config (run dict + agent config), written when the run starts
    metrics.csv     one row per episode, columns ``agents.metrics.METRICS_HEADER``
    checkpoint.pt   see ``agents.checkpoint``; its replay npz beside it
    tb/             TensorBoard scalars
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from agents.fileio import atomic_write_json, atomic_write_text
from agents.metrics import METRICS_FILE, header_line, kept_rows


class RunDir:
    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.metrics = self.path / METRICS_FILE
        self.checkpoint = self.path / "checkpoint.pt"
        self.config = self.path / "config.json"
        self.tensorboard = self.path / "tb"

    def create(self, record: dict[str, Any]) -> None:
        """A new run: refuse a folder that holds one; write config.json and the metrics header."""
        self.path.mkdir(parents=True, exist_ok=True)
        if self.metrics.exists() or self.checkpoint.exists():
            raise ValueError(f"{self.path}: already holds a run (metrics.csv/checkpoint.pt); resume it or pick another dir")
        atomic_write_json(self.config, record)
        self.metrics.write_text(header_line())

    def reopen(self, record: dict[str, Any], last_episode: int) -> None:
        """Resume at ``last_episode``: drop metrics rows written after it, update config.json."""
        self.path.mkdir(parents=True, exist_ok=True)
        self.truncate_metrics(last_episode)
        if not self.metrics.exists():
            self.metrics.write_text(header_line())
        saved = json.loads(self.config.read_text()) if self.config.exists() else {}
        atomic_write_json(self.config, {**saved, **record})

    def truncate_metrics(self, last_episode: int) -> None:
        """Keep the header and the rows up to ``last_episode``."""
        if self.metrics.exists():
            rows = kept_rows(self.metrics, last_episode)
            atomic_write_text(self.metrics, header_line() + "".join(",".join(r) + "\n" for r in rows))
