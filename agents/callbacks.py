"""What the training loop reports to, outside the loop: metrics.csv, TensorBoard, the progress
bar, checkpoints, and the signal handler that asks the loop to stop (evaluation during
training: ``agents.evalcb``).

Each callback gets an ``EpisodeSummary`` when an episode ends and ``close()`` when training
ends (normally, by Ctrl-C or by an exception); ``CallbackList`` fans out and closes them all.

The progress bar's time left is ``training_eta``: the env steps still to take (episodes left
times the mean length of the recent episodes) at the rate measured since the warm-up ended,
so the fast warm-up episodes (no gradient steps) do not make it optimistic.
"""
from __future__ import annotations

import contextlib
import math
import signal
import threading
from collections import deque
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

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
        self.scalars({"episode/return": s.episode_return, "episode/steps": s.steps,
                      "episode/success_rate": s.success_rate, "speed/steps_per_s": s.steps_per_second,
                      "loss/critic": s.critic_loss, "loss/actor": s.actor_loss}, s.episode)

    def scalars(self, values: dict[str, float | None], episode: int) -> None:
        """``tag -> value`` at step ``episode`` (None values skipped); other callbacks log here too."""
        if self.writer is None:
            return
        for tag, value in values.items():
            if value is not None:
                self.writer.add_scalar(tag, value, episode)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


ETA_WINDOW = 20
"""Recent episodes whose mean length estimates the steps an episode still to come takes."""


def training_eta(*, elapsed: float, steps: int, episodes_left: int, recent_lengths: Sequence[int],
                 steps_cap: int | None = None, min_steps: int = 1) -> float | None:
    """Seconds until training ends, or None while there is no training rate yet.

    ``steps`` env steps took ``elapsed`` seconds since the warm-up ended (the rate with gradient
    steps, evaluations included); the steps left are ``episodes_left`` times the mean of
    ``recent_lengths``, at most ``steps_cap`` (a step budget). None when fewer than
    ``min_steps`` steps were measured, or no episode length is known."""
    if episodes_left <= 0 or (steps_cap is not None and steps_cap <= 0):
        return 0.0
    if steps < max(min_steps, 1) or elapsed <= 0 or not recent_lengths:
        return None
    left = episodes_left * (sum(recent_lengths) / len(recent_lengths))
    if steps_cap is not None:
        left = min(left, steps_cap)
    return left * elapsed / steps


class ProgressBar(Callback):
    """Episodes done / total; the postfix says the time left (``training_eta``), the moving
    success rate, the last return, env steps per second and the last evaluation (``note``)."""

    def __init__(self, total: int, initial: int, enabled: bool, *, learning_starts: int = 0,
                 max_total_steps: int | None = None) -> None:
        from tqdm import tqdm

        self.total, self.learning_starts, self.max_total_steps = total, learning_starts, max_total_steps
        self.recent: deque[int] = deque(maxlen=ETA_WINDOW)
        self.mark: tuple[float, int] | None = None
        """(wall_time, total_steps) at the first episode end after the warm-up, in this session."""
        self.notes: dict[str, str] = {}
        self.bar = tqdm(total=total, initial=initial, unit="ep", disable=not enabled, dynamic_ncols=True,
                        bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}{postfix}]")

    def eta(self, s: EpisodeSummary) -> float | None:
        self.recent.append(s.steps)
        if self.mark is None:
            if s.total_steps >= self.learning_starts:
                self.mark = (s.wall_time, s.total_steps)
            return None
        cap = None if self.max_total_steps is None else self.max_total_steps - s.total_steps
        return training_eta(elapsed=s.wall_time - self.mark[0], steps=s.total_steps - self.mark[1],
                            episodes_left=self.total - s.episode, recent_lengths=self.recent, steps_cap=cap)

    def note(self, key: str, text: str) -> None:
        """An extra postfix item, shown from the next episode on (e.g. ``eval=0.85``)."""
        self.notes[key] = text

    def on_episode_end(self, s: EpisodeSummary) -> None:
        eta = self.eta(s)
        if eta is not None and math.isfinite(eta):
            left = self.bar.format_interval(eta)
        else:  # no rate yet: warming up, or the first episode after it
            left = "warm-up" if s.total_steps < self.learning_starts else "?"
        self.bar.update(1)
        self.bar.set_postfix({"eta": left, "succ": f"{s.success_rate:.2f}", "ret": f"{s.episode_return:.1f}",
                              "sps": f"{s.steps_per_second:.0f}", **self.notes}, refresh=False)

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
        self.after_save: list[Callable[[int], None]] = []
        """Called with the episode of each checkpoint once it is in place (``agents.evalcb``)."""

    def save(self) -> None:
        progress = self.progress()
        save_checkpoint(self.path, self.agent, progress=progress, run=self.run, env_rng=self.env_rng(),
                        save_replay=self.save_replay)
        self.saved_at = int(progress["episode"])
        for hook in self.after_save:
            hook(self.saved_at)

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
