"""What the training loop reports to, outside the loop: metrics.csv, TensorBoard, the progress
bar, checkpoints, and the signal handler that asks the loop to stop.

Each callback gets an ``EpisodeSummary`` when an episode ends and ``close()`` when training
ends (normally, by Ctrl-C or by an exception); ``CallbackList`` fans out and closes them all.
"""
from __future__ import annotations

import contextlib
import signal
import threading
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Iterable

from agents.checkpoint import save_checkpoint
from agents.metrics import format_row
from agents.protocols import Agent


@dataclass(frozen=True)
class EpisodeSummary:
    """One finished episode: the metrics.csv row, plus the session's speed."""

    episode: int
    steps: int
    total_steps: int
    episode_return: float
    outcome: str
    success: bool
    success_rate: float
    critic_loss: float | None
    actor_loss: float | None
    wall_time: float
    steps_per_second: float


class Callback:
    def on_episode_end(self, summary: EpisodeSummary) -> None:
        pass

    def close(self) -> None:
        pass


class CallbackList(Callback):
    def __init__(self, callbacks: Iterable[Callback]) -> None:
        self.callbacks = list(callbacks)

    def on_episode_end(self, summary: EpisodeSummary) -> None:
        for cb in self.callbacks:
            cb.on_episode_end(summary)

    def close(self) -> None:
        with contextlib.ExitStack() as stack:  # close every one even if one raises
            for cb in self.callbacks:
                stack.callback(cb.close)

    def __enter__(self) -> "CallbackList":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class MetricsCSV(Callback):
    """Appends one row per episode to metrics.csv, flushed at once (a kill loses no finished row)."""

    def __init__(self, path: Path) -> None:
        self.file = Path(path).open("a", newline="")

    def on_episode_end(self, summary: EpisodeSummary) -> None:
        row = asdict(summary)
        del row["steps_per_second"]
        self.file.write(format_row(**row))
        self.file.flush()

    def close(self) -> None:
        self.file.close()


class TensorBoard(Callback):
    """Scalars under ``log_dir`` when torch.utils.tensorboard imports; silently nothing otherwise."""

    def __init__(self, log_dir: Path, first_episode: int) -> None:
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:
            self.writer = None
            return
        self.writer = SummaryWriter(str(log_dir), purge_step=first_episode + 1 if first_episode else None)

    def on_episode_end(self, s: EpisodeSummary) -> None:
        if self.writer is None:
            return
        for tag, value in (("episode/return", s.episode_return), ("episode/steps", s.steps),
                           ("episode/success_rate", s.success_rate), ("speed/steps_per_s", s.steps_per_second),
                           ("loss/critic", s.critic_loss), ("loss/actor", s.actor_loss)):
            if value is not None:
                self.writer.add_scalar(tag, value, s.episode)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


class ProgressBar(Callback):
    def __init__(self, total: int, initial: int, enabled: bool) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=total, initial=initial, unit="ep", disable=not enabled, dynamic_ncols=True)

    def on_episode_end(self, s: EpisodeSummary) -> None:
        self.bar.update(1)
        self.bar.set_postfix(succ=f"{s.success_rate:.2f}", ret=f"{s.episode_return:.1f}",
                             sps=f"{s.steps_per_second:.0f}", refresh=False)

    def close(self) -> None:
        self.bar.close()


class Checkpointer(Callback):
    """Saves every ``every`` episodes (0: only at the end); ``finish`` saves unless the last
    episode was just saved. ``progress()`` and ``env_rng()`` give what the file records."""

    def __init__(self, path: Path, agent: Agent, *, every: int, run: dict[str, Any], save_replay: bool,
                 progress: Callable[[], dict[str, Any]], env_rng: Callable[[], dict[str, Any] | None]) -> None:
        self.path, self.agent, self.every, self.run, self.save_replay = Path(path), agent, every, run, save_replay
        self.progress, self.env_rng = progress, env_rng
        self.saved_at: int | None = None

    def save(self) -> None:
        progress = self.progress()
        save_checkpoint(self.path, self.agent, progress=progress, run=self.run, env_rng=self.env_rng(),
                        save_replay=self.save_replay)
        self.saved_at = int(progress["episode"])

    def on_episode_end(self, s: EpisodeSummary) -> None:
        if self.every > 0 and s.episode % self.every == 0:
            self.save()

    def finish(self, episode: int, interrupted: bool) -> None:
        if interrupted or self.saved_at != episode or not self.path.exists():
            self.save()


class StopOnSignal:
    """SIGINT sets ``stop`` (the loop checks it between steps); a second SIGINT aborts at once."""

    def __init__(self, signals: tuple[int, ...] = (signal.SIGINT,)) -> None:
        self.signals = signals
        self.stop = False
        self.received: int | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> "StopOnSignal":
        if threading.current_thread() is threading.main_thread():
            for sig in self.signals:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, frame: Any) -> None:
        if self.stop:
            raise KeyboardInterrupt
        self.stop, self.received = True, signum

    def __exit__(self, *exc: Any) -> None:
        for sig, previous in self._previous.items():
            signal.signal(sig, previous)
        self._previous.clear()
