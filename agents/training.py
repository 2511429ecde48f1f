"""The generic training loop: any Gymnasium env with Box spaces, any ``agents.protocols.Agent``.

Per episode: reset, then per env step act (uniformly random for the first
``config.learning_starts`` steps), step, store, and ``config.gradient_steps`` updates once
more than ``learning_starts`` steps were taken and the agent can fill a batch (SB3's rule).
At the episode's end the outcome hook ``agent.end_episode(success, timeout)`` gets
``success = info.get("is_success", False)`` (the SB3 convention; the UAV env sets it on
capture) and ``timeout = truncated and not terminated``. Logging, progress, checkpoints and
signals are callbacks (``agents.callbacks``); the run folder is ``agents.rundir.RunDir``.

Resume (``resume_data``) restores networks, optimizers, replay, the agent's and the env's RNG
states and the counters, and drops metrics rows newer than the checkpoint; resuming from a
checkpoint taken at an episode boundary continues exactly as the uninterrupted run would.
Evaluation during training (``evaluation``, an ``agents.evalcb.EvalSpec``) runs on an env of its
own and leaves the training's RNGs alone: the training episodes are the same with it and without.
Ctrl-C stops at the next step boundary, saves and returns (``TrainResult.interrupted``); the
episode it cut short is not counted and MPTD3's temporary pool from it is dropped (its
outcome is unknown). A second Ctrl-C aborts at once.
"""
from __future__ import annotations

import signal
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym

from agents.callbacks import (CallbackList, Checkpointer, EpisodeSummary, MetricsCSV, ProgressBar, StopOnSignal,
                              TensorBoard)
from agents.checkpoint import CheckpointError, load_checkpoint
from agents.config import config_to_dict
from agents.evalcb import EvalCallback, EvalSpec
from agents.fileio import StorageError, file_problem
from agents.metrics import SUCCESS_WINDOW
from agents.protocols import Agent
from agents.rollout import Episode, Transition, env_rng_state, run_episode, set_env_rng_state
from agents.rundir import RunDir


@dataclass
class TrainResult:
    out_dir: Path
    episodes: int
    """Episodes completed (cumulative across resumes)."""
    total_steps: int
    interrupted: bool
    success_rate: float
    """Over the last SUCCESS_WINDOW episodes."""
    last_return: float | None
    signal: int | None = None
    """The signal (SIGINT, SIGTERM) that stopped the run, or None (a command exits 128 + it)."""


@dataclass
class TrainState:
    """The counters a checkpoint's ``progress`` records, and the session's clock."""

    episode: int = 0
    total_steps: int = 0
    wall_before: float = 0.0
    recent: deque = field(default_factory=lambda: deque(maxlen=SUCCESS_WINDOW))
    last_return: float | None = None
    steps_this_session: int = 0
    open_steps: int = 0
    """Steps taken in the episode in progress (counted in total_steps, taken out again if it is abandoned)."""
    t_start: float = field(default_factory=time.perf_counter)

    @classmethod
    def from_progress(cls, progress: dict[str, Any]) -> "TrainState":
        return cls(episode=int(progress.get("episode", 0)), total_steps=int(progress.get("total_steps", 0)),
                   wall_before=float(progress.get("wall_time", 0.0)), last_return=progress.get("last_return"),
                   recent=deque((int(s) for s in progress.get("recent_success", [])), maxlen=SUCCESS_WINDOW))

    @property
    def success_rate(self) -> float:
        return sum(self.recent) / len(self.recent) if self.recent else 0.0

    def wall_time(self) -> float:
        return self.wall_before + time.perf_counter() - self.t_start

    def progress(self, agent: Agent) -> dict[str, Any]:
        return {"episode": self.episode, "total_steps": self.total_steps, "wall_time": self.wall_time(),
                "recent_success": list(self.recent), "last_return": self.last_return, "updates": agent.updates}

    def finish_episode(self, ep: Episode, losses: tuple[float | None, float | None]) -> EpisodeSummary:
        self.episode += 1
        self.open_steps = 0
        self.recent.append(int(ep.success))
        self.last_return = ep.episode_return
        sps = self.steps_this_session / max(time.perf_counter() - self.t_start, 1e-9)
        return EpisodeSummary(self.episode, ep.steps, self.total_steps, ep.episode_return, ep.outcome, ep.success,
                              self.success_rate, losses[0], losses[1], self.wall_time(), sps)


def train(env: gym.Env, agent: Agent, out_dir: str | Path, *, episodes: int, seed: int = 0,
          run: dict[str, Any] | None = None, checkpoint_every: int = 50, resume_data: dict[str, Any] | None = None,
          show_progress: bool = True, tensorboard: bool = True, save_replay: bool = True,
          max_total_steps: int | None = None, evaluation: EvalSpec | None = None) -> TrainResult:
    """Train ``agent`` on ``env`` until ``episodes`` episodes (cumulative) are done.

    ``run``: what config.json records (e.g. algo, scenario, env id). ``resume_data``: the dict
    ``load_checkpoint`` returned with ``agent`` (then ``out_dir`` is that run's directory).
    ``max_total_steps``: also stop (and save) once this many env steps were taken in total.
    ``evaluation``: test the deterministic policy every ``evaluation.every`` episodes
    (evaluations.csv, best.pt; ``agents.evalcb``).
    An episode cut short (signal, budget) is dropped: ``total_steps`` counts finished ones only.
    Raises ``agents.rundir.RunLockedError`` if another process trains in ``out_dir``, ``StorageError`` when a
    file cannot be written (full disk, read-only); the last checkpoint then stays intact.
    """
    folder = RunDir(out_dir)
    run = dict(run or {})
    run.setdefault("algo", agent.algo)
    run.update(seed=seed, episodes=episodes, checkpoint_every=checkpoint_every)
    if evaluation is not None:
        run.update(evaluation.record())
    try:
        with folder.locked():
            state, saver = _open_run(folder, env, agent, run, resume_data, checkpoint_every, save_replay)
            interrupted, signum = _loop(env, agent, state, folder, saver, episodes=episodes, seed=seed,
                                        max_total_steps=max_total_steps, show_progress=show_progress,
                                        tensorboard=tensorboard, evaluation=evaluation, run=run,
                                        resumed=resume_data is not None)
            saver.finish(state.episode, interrupted)
    except OSError as exc:
        raise StorageError.from_os_error(exc, folder.path) from None
    return TrainResult(out_dir=folder.path, episodes=state.episode, total_steps=state.total_steps,
                       interrupted=interrupted, success_rate=state.success_rate, last_return=state.last_return,
                       signal=signum)


def _open_run(folder: RunDir, env: gym.Env, agent: Agent, run: dict[str, Any], resume_data: dict[str, Any] | None,
              checkpoint_every: int, save_replay: bool) -> tuple[TrainState, Checkpointer]:
    """The counters and the checkpointer of a new run (saved before its first episode, so a kill
    at any later point leaves it resumable) or of a resumed one."""
    record = {**run, "agent_config": config_to_dict(agent.config)}
    state = TrainState() if resume_data is None else TrainState.from_progress(resume_data["progress"])
    saver = Checkpointer(folder.checkpoint, agent, every=checkpoint_every, run=run, save_replay=save_replay,
                         progress=lambda: state.progress(agent), env_rng=lambda: env_rng_state(env))
    if resume_data is None:
        folder.check_new()
        saver.save()
        folder.create(record)
    else:
        set_env_rng_state(env, resume_data.get("env_rng"))
        folder.reopen(record, state.episode)
    return state, saver


def _loop(env: gym.Env, agent: Agent, state: TrainState, folder: RunDir, saver: Checkpointer, *, episodes: int,
          seed: int, max_total_steps: int | None, show_progress: bool, tensorboard: bool,
          evaluation: EvalSpec | None = None, run: dict[str, Any] | None = None,
          resumed: bool = False) -> tuple[bool, int | None]:
    """The RL loop (Algorithm 1); returns (interrupted, the signal that stopped it or None)."""
    cfg = agent.config

    random_warmup = getattr(cfg, "warmup_actions", "random") == "random"

    def act(obs):  # uniformly random actions during the warm-up (unless it flies the policy)
        if random_warmup and state.total_steps < cfg.learning_starts:
            return agent.random_action()
        return agent.act(obs)

    def learn(t: Transition) -> None:  # store, then update once the warm-up is over
        agent.store(t.obs, t.action, t.reward, t.next_obs, t.terminated, t.truncated)
        state.total_steps += 1
        state.open_steps += 1
        state.steps_this_session += 1
        if state.total_steps > cfg.learning_starts and agent.can_update():
            for _ in range(cfg.gradient_steps):
                agent.update()

    def out_of_budget() -> bool:
        return max_total_steps is not None and state.total_steps >= max_total_steps

    with StopOnSignal((signal.SIGINT, signal.SIGTERM)) as signals, CallbackList([]) as callbacks:
        made = callbacks.callbacks  # each one closed at the end, even if a later one fails to start
        made.append(metrics := MetricsCSV(folder.metrics))
        board = None
        if tensorboard:
            made.append(board := TensorBoard(folder.tensorboard, state.episode))
        made.append(bar := ProgressBar(episodes, state.episode, show_progress, learning_starts=cfg.learning_starts,
                                       max_total_steps=max_total_steps))
        evaluator = None
        if evaluation is not None:
            made.append(evaluator := EvalCallback(evaluation, agent, folder.path, run=run or {},
                                                  first_episode=state.episode, resumed=resumed,
                                                  stop=lambda: signals.stop,
                                                  log=None if board is None else board.scalars))
            evaluator.listeners.append(lambda row: bar.note("eval", f"{row.success_rate:.2f}{'*' * row.best}"))
            saver.after_save.append(evaluator.committed_at)
        # the evaluation before the checkpointer, so a checkpoint at episode e has e's evaluation behind it
        made[:] = [metrics, *([evaluator] if evaluator else []), bar, saver, *([board] if board else [])]
        try:
            if evaluator is not None:
                evaluator.catch_up(state.episode, state.total_steps)
            while state.episode < episodes and not signals.stop and not out_of_budget():
                ep = run_episode(env, act, seed=seed if state.episode == 0 and state.total_steps == 0 else None,
                                 stop=lambda: signals.stop or out_of_budget(), on_step=learn)
                if not ep.done:  # cut short by a signal or the step budget: its outcome is unknown
                    break
                agent.end_episode(success=ep.success, timeout=ep.timeout)
                callbacks.on_episode_end(state.finish_episode(ep, agent.pop_losses()))
        except KeyboardInterrupt:  # a second signal, or one outside the main thread's handler
            signals.stop = True
        if state.open_steps:  # drop the unfinished episode: not counted, nothing awaits its outcome
            agent.discard_episode()
            state.total_steps -= state.open_steps
            state.open_steps = 0
    return signals.stop, signals.received


def resume_run(out_dir: str | Path) -> tuple[Agent, dict[str, Any]]:
    """The agent and checkpoint dict of the run in ``out_dir`` (raises CheckpointError)."""
    path = RunDir(out_dir).checkpoint
    problem = file_problem(path)
    if problem == "no such file":
        raise CheckpointError(path, "no checkpoint to resume from (a run killed before its first save "
                                    "holds none: start it again with the same output folder)")
    return load_checkpoint(path)
