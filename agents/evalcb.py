"""Evaluation during training, as Stable-Baselines3's ``EvalCallback``: every ``every`` training
episodes, ``episodes`` deterministic test episodes on an env of their own; the best actor kept.

The test episodes run on ``EvalSpec.make_env()`` (built once, at the first evaluation), episode
i reset with ``seed + i`` as ``uavsim evaluate`` does, so every evaluation flies the same test
set and none touches the training env, the agent's RNGs or torch's: a seeded run's metrics.csv
is the same with and without evaluation. The policy is the actor's deterministic action as
``agents.numpy_policy.NumpyPolicy`` (what ``uavsim evaluate`` flies a saved actor with), so
``uavsim evaluate RUN/best.pt`` on the same map, seed and episodes repeats the best row.

Files in the run folder:

    evaluations.csv   one row per evaluation (``EVAL_HEADER``), rewritten atomically each time:
                      ``success_rate`` is the capture rate (episodes that ended in success),
                      ``tracking_rate`` the share that did not fail (ended in success or at the
                      time limit: on the pursuit env 1 - collision rate - out-of-bounds rate)
    best.pt           an actor file (``agents.load_policy``) of the best evaluation so far:
                      highest success rate, then highest mean return; its ``eval`` entry says which
    .best-previous.pt a copy of the best.pt of the last checkpoint, kept only while a newer
                      best.pt is not yet covered by a checkpoint, so a resume can go back to it;
                      best.pt is replaced atomically and never missing once written

Files written before ``tracking_rate`` existed read with it as None (an empty cell when such a
file is rewritten at a resume); ``read_evaluations`` reads the columns by their header names.

Resume: rows after the checkpoint's episode are dropped (the resumed run evaluates there again),
and best.pt goes back to the best of the rows kept. A checkpoint taken right after the episode
of an evaluation that did not run (stopped by a signal) gets it at the start of the resume.
"""
from __future__ import annotations

import contextlib
import csv
import os
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from agents.callbacks import Callback
from agents.checkpoint import save_actor
from agents.fileio import atomic_write_bytes, atomic_write_text, fsync_directory
from agents.rollout import batch_policy, run_batched

EVALUATIONS_FILE = "evaluations.csv"
BEST_FILE = "best.pt"
PREVIOUS_BEST_FILE = ".best-previous.pt"
EVAL_HEADER = ("episode", "total_steps", "episodes", "success_rate", "tracking_rate", "mean_return", "std_return",
               "mean_steps", "best")
OPTIONAL_COLUMNS = ("tracking_rate",)
"""Columns an older evaluations.csv lacks; its rows read with None there."""
DEFAULT_SEED = 1_000_000
"""Seed of the first test episode: far from ``uavsim evaluate``'s 12345 + i, so choosing best.pt
does not look at the final test episodes."""


@dataclass(frozen=True)
class EvalSpec:
    """What ``agents.train(..., evaluation=...)`` evaluates: ``episodes`` test episodes every
    ``every`` training episodes on ``make_env()`` (the caller's factory), episode i seeded ``seed + i``."""

    every: int
    episodes: int
    make_env: Callable[[], Any]
    seed: int = DEFAULT_SEED

    def __post_init__(self) -> None:
        for name, low in (("every", 1), ("episodes", 1)):
            if int(getattr(self, name)) < low:
                raise ValueError(f"evaluation {name}: must be >= {low}, got {getattr(self, name)!r}")

    def record(self) -> dict[str, int]:
        """What config.json and the checkpoint's run record say about it."""
        return {"eval_every": int(self.every), "eval_episodes": int(self.episodes), "eval_seed": int(self.seed)}


@dataclass(frozen=True)
class EvalRow:
    episode: int
    total_steps: int
    episodes: int
    success_rate: float
    """The capture rate: share of test episodes that ended in success (``info["is_success"]``)."""
    tracking_rate: float | None
    """Share of test episodes that did not fail: ended in success or at the time limit (not
    terminated without success); on the pursuit env 1 - collision rate - out-of-bounds rate.
    None for a row of a file written before this column existed."""
    mean_return: float
    std_return: float
    mean_steps: float
    best: bool

    @property
    def score(self) -> tuple[float, float]:
        return self.success_rate, self.mean_return

    def line(self) -> str:
        values = asdict(self)
        return ",".join(_cell(values[name]) for name in EVAL_HEADER) + "\n"


def _cell(v: Any) -> str:
    if v is None:
        return ""
    return str(int(v)) if isinstance(v, bool) else repr(v) if isinstance(v, float) else str(v)


def read_evaluations(path: str | os.PathLike) -> list[EvalRow]:
    """The well-formed rows of an evaluations.csv ([] when there is none), columns found by the
    header's names: a file without ``tracking_rate`` (written before it existed) reads with None
    there. A header lacking another column of ``EVAL_HEADER`` gives [] and a warning."""
    path = Path(path)
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        return []
    where = {name: i for i, name in enumerate(rows[0])}
    missing = [name for name in EVAL_HEADER if name not in where and name not in OPTIONAL_COLUMNS]
    if missing:
        warnings.warn(f"{path}: header lacks {', '.join(missing)} (expected {','.join(EVAL_HEADER)}); "
                      "its rows are not read", stacklevel=2)
        return []
    out = []
    for r in rows[1:]:
        if len(r) != len(rows[0]):
            continue
        cell = {name: r[i] for name, i in where.items()}
        with contextlib.suppress(ValueError):
            tracking = cell.get("tracking_rate", "")
            out.append(EvalRow(int(cell["episode"]), int(cell["total_steps"]), int(cell["episodes"]),
                               float(cell["success_rate"]), float(tracking) if tracking != "" else None,
                               float(cell["mean_return"]), float(cell["std_return"]), float(cell["mean_steps"]),
                               cell["best"] == "1"))
    return out


def deterministic_policy(agent: Any) -> Callable[[np.ndarray], np.ndarray]:
    """obs -> the actor's action without exploration noise, from a copy of its weights (the
    live actor and every RNG are left alone)."""
    from agents.networks import Actor
    from agents.numpy_policy import NumpyPolicy

    actor = getattr(agent, "actor", None)
    if type(actor) is Actor:  # a plain MLP: the numpy forward that uavsim evaluate uses
        return NumpyPolicy.from_actor(actor, agent.action_low, agent.action_high)
    return lambda obs: agent.act(obs, explore=False)


def evaluate_agent(agent: Any, env: Any, episodes: int, seed: int,
                   stop: Callable[[], bool] | None = None) -> list[Any] | None:
    """``episodes`` deterministic episodes (``agents.rollout.Episode``) on ``env``, episode i
    reset with ``seed + i`` (``run_batched`` with one env, the policy called on one observation
    at a time); None when ``stop()`` cut one short."""
    eps = run_batched([env], batch_policy(deterministic_policy(agent)), range(seed, seed + episodes), stop=stop)
    if len(eps) < episodes or not all(ep.done for ep in eps):
        return None
    return eps


def tracking_rate(episodes: list[Any]) -> float:
    """Share of ``episodes`` (``agents.rollout.Episode``) that did not fail: a failure is an
    episode terminated without success (on the pursuit env: a collision or a border crossing),
    so captures and time-limit endings count. The pursuit env's 1 - collision rate -
    out-of-bounds rate, in terms any Gymnasium env gives."""
    failed = sum(ep.terminated and not ep.success for ep in episodes)
    return float(1.0 - failed / len(episodes))  # as uavsim evaluate computes it from its outcome counts


def _saved_episode(path: Path) -> int | None:
    """The training episode an actor file of this module holds (None: no file, or unreadable)."""
    from agents.checkpoint import CheckpointError, read_file

    if not path.exists():
        return None
    try:
        return int(read_file(path)["eval"]["episode"])
    except (CheckpointError, KeyError, TypeError, ValueError) as exc:
        warnings.warn(f"{path}: not a best model of this run ({exc}); the next evaluation replaces it", stacklevel=2)
        return None


class EvalCallback(Callback):
    """Evaluates ``agent`` per ``spec`` at the end of every ``spec.every``-th episode (see the module)."""

    def __init__(self, spec: EvalSpec, agent: Any, folder: str | os.PathLike, *, run: dict[str, Any],
                 first_episode: int, resumed: bool, stop: Callable[[], bool] | None = None,
                 log: Callable[[dict[str, float | None], int], None] | None = None) -> None:
        self.spec, self.agent, self.run, self.stop, self.log = spec, agent, run, stop, log
        self.folder = Path(folder)
        self.path = self.folder / EVALUATIONS_FILE
        self.best_path, self.previous_path = self.folder / BEST_FILE, self.folder / PREVIOUS_BEST_FILE
        self.committed = first_episode
        """The episode of the last checkpoint: a best.pt up to it is safe from a resume."""
        self.listeners: list[Callable[[EvalRow], None]] = []
        self.env: Any = None
        self.rows, self.best_episode = self._open(first_episode, resumed)

    # -- the run folder ----------------------------------------------------------------
    def _open(self, episode: int, resumed: bool) -> tuple[list[EvalRow], int | None]:
        if not resumed:  # a new run: whatever is here belongs to no checkpoint
            for stale in (self.best_path, self.previous_path):
                with contextlib.suppress(FileNotFoundError):
                    stale.unlink()
            self._write([])
            return [], None
        rows = [r for r in read_evaluations(self.path) if r.episode <= episode]
        best, previous = _saved_episode(self.best_path), _saved_episode(self.previous_path)
        if (best is None or best > episode) and previous is not None and previous <= episode:
            os.replace(self.previous_path, self.best_path)  # best.pt came from a dropped evaluation
            fsync_directory(self.folder)
            best = previous
        elif best is not None and best > episode:  # no best before the checkpoint
            self.best_path.unlink()
            best = None
        with contextlib.suppress(FileNotFoundError):
            self.previous_path.unlink()
        self._write(rows)
        return rows, best

    def _write(self, rows: list[EvalRow]) -> None:
        atomic_write_text(self.path, ",".join(EVAL_HEADER) + "\n" + "".join(r.line() for r in rows))

    @property
    def best_row(self) -> EvalRow | None:
        return next((r for r in reversed(self.rows) if r.episode == self.best_episode and r.best), None)

    def committed_at(self, episode: int) -> None:
        """A checkpoint at ``episode`` is in place (``Checkpointer.after_save``)."""
        self.committed = episode
        if self.best_episode is not None and self.best_episode <= episode:
            with contextlib.suppress(FileNotFoundError):
                self.previous_path.unlink()

    def _save_best(self, row: EvalRow) -> None:
        if (self.best_episode is not None and self.best_episode <= self.committed and self.best_path.exists()
                and not self.previous_path.exists()):
            # keep the checkpointed best until the next checkpoint: a copy, written atomically, so
            # best.pt itself never goes missing (a kill between here and the write below leaves
            # both files holding the checkpointed best, which a resume reads as such)
            atomic_write_bytes(self.previous_path, self.best_path.read_bytes())
        save_actor(self.best_path, self.agent, run=self.run, extra={"eval": {**asdict(row), "seed": self.spec.seed}})
        self.best_episode = row.episode

    # -- evaluating --------------------------------------------------------------------
    def catch_up(self, episode: int, total_steps: int) -> None:
        """At a resume: the evaluation due at ``episode`` if it did not run (the run stopped in it)."""
        if episode > 0 and episode % self.spec.every == 0 and not any(r.episode == episode for r in self.rows):
            self.evaluate(episode, total_steps)

    def on_episode_end(self, s: Any) -> None:
        if s.episode % self.spec.every == 0:
            self.evaluate(s.episode, s.total_steps)

    def evaluate(self, episode: int, total_steps: int) -> EvalRow | None:
        """Run the test episodes and record them; None when ``stop()`` cut them short (no row)."""
        if self.env is None:
            self.env = self.spec.make_env()
        eps = evaluate_agent(self.agent, self.env, self.spec.episodes, self.spec.seed, self.stop)
        if eps is None:
            return None
        returns = np.array([ep.episode_return for ep in eps], dtype=float)
        success = sum(ep.success for ep in eps) / len(eps)
        tracking = tracking_rate(eps)
        row = EvalRow(episode, total_steps, len(eps), float(success), tracking, float(returns.mean()),
                      float(returns.std()), float(np.mean([ep.steps for ep in eps])), False)
        best = self.best_row
        if best is None or row.score > best.score:
            row = EvalRow(**{**asdict(row), "best": True})
            self._save_best(row)
        self.rows.append(row)
        self._write(self.rows)
        if self.log is not None:
            self.log({"eval/success_rate": row.success_rate, "eval/tracking_rate": row.tracking_rate,
                      "eval/mean_return": row.mean_return, "eval/mean_steps": row.mean_steps}, episode)
        for listener in self.listeners:
            listener(row)
        return row

    def close(self) -> None:
        if self.env is not None:
            self.env.close()
            self.env = None
