"""The generic training loop: any Gymnasium env with Box spaces, any agent of this package.

Per episode: reset, then per env step act (uniformly random for the first
``config.learning_starts`` steps), step, store, and ``config.gradient_steps`` updates once
more than ``learning_starts`` steps were taken and the agent can fill a batch (SB3's rule).
At the episode's end the outcome hook ``agent.end_episode(success, timeout)`` gets
``success = info.get("is_success", False)`` (the SB3 convention; the UAV env sets it on
capture) and ``timeout = truncated and not terminated``.

Run directory (``out_dir``)::

    config.json     the run config (run dict + agent config), written when the run starts
    metrics.csv     one row per episode, columns METRICS_HEADER
    checkpoint.pt   every ``checkpoint_every`` episodes, at the end and on Ctrl-C
    checkpoint-replay-<id>.npz  the replay / pools of that checkpoint (see agents.checkpoint)
    tb/             TensorBoard scalars, when torch.utils.tensorboard imports

Resume (``resume=True``) restores networks, optimizers, replay, the agent's and the env's RNG
states and the counters, and drops metrics rows newer than the checkpoint; resuming from a
checkpoint taken at an episode boundary continues exactly as the uninterrupted run would.
Ctrl-C stops at the next step boundary, saves and returns (``TrainResult.interrupted``); the
episode it cut short is not counted and MPTD3's temporary pool from it is dropped (its
outcome is unknown). A second Ctrl-C aborts at once.
"""
from __future__ import annotations

import json
import signal
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym

from agents.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from agents.config import config_to_dict
from agents.fileio import atomic_write_text
from agents.metrics import METRICS_HEADER, format_row, header_line, kept_rows  # noqa: F401  (METRICS_HEADER: old import path)
from agents.rollout import Transition, env_rng_state, run_episode, set_env_rng_state  # noqa: F401
from agents.td3 import TD3

SUCCESS_WINDOW = 100
"""Episodes in the moving success rate (metrics.csv ``success_rate``, progress bar)."""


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


def _truncate_metrics(path: Path, last_episode: int) -> None:
    """Keep the header and the rows up to ``last_episode`` (rows written after the checkpoint go)."""
    if not path.exists():
        return
    kept = kept_rows(path, last_episode)
    atomic_write_text(path, header_line() + "".join(",".join(r) + "\n" for r in kept))


class _StopFlag:
    """SIGINT sets a flag that the loop checks between steps; a second SIGINT aborts at once."""

    def __init__(self) -> None:
        self.set = False
        self._previous = None

    def __enter__(self) -> "_StopFlag":
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum, frame) -> None:
        if self.set:
            raise KeyboardInterrupt
        self.set = True

    def __exit__(self, *exc: Any) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


def train(env: gym.Env, agent: TD3, out_dir: str | Path, *, episodes: int, seed: int = 0,
          run: dict[str, Any] | None = None, checkpoint_every: int = 50, resume_data: dict[str, Any] | None = None,
          show_progress: bool = True, tensorboard: bool = True, save_replay: bool = True,
          max_total_steps: int | None = None) -> TrainResult:
    """Train ``agent`` on ``env`` until ``episodes`` episodes (cumulative) are done.

    ``run``: what config.json records (e.g. algo, scenario, env id). ``resume_data``: the dict
    ``load_checkpoint`` returned with ``agent`` (then ``out_dir`` is that run's directory).
    ``max_total_steps``: also stop (and save) once this many env steps were taken in total.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    metrics_path, ckpt_path = out_dir / "metrics.csv", out_dir / "checkpoint.pt"
    cfg = agent.config
    run = dict(run or {})
    run.setdefault("algo", agent.algo)
    run["seed"], run["episodes"], run["checkpoint_every"] = seed, episodes, checkpoint_every

    if resume_data is None:
        if metrics_path.exists() or ckpt_path.exists():
            raise ValueError(f"{out_dir}: already holds a run (metrics.csv/checkpoint.pt); resume it or pick another dir")
        progress: dict[str, Any] = {"episode": 0, "total_steps": 0, "wall_time": 0.0, "recent_success": [],
                                    "last_return": None}
        atomic_write_text(out_dir / "config.json", json.dumps({**run, "agent_config": config_to_dict(cfg)}, indent=2) + "\n")
        metrics_path.write_text(header_line())
    else:
        progress = dict(resume_data["progress"])
        set_env_rng_state(env, resume_data.get("env_rng"))
        _truncate_metrics(metrics_path, int(progress["episode"]))
        if not metrics_path.exists():
            metrics_path.write_text(header_line())
        config_file = out_dir / "config.json"
        saved = json.loads(config_file.read_text()) if config_file.exists() else {}
        atomic_write_text(config_file, json.dumps({**saved, **run, "agent_config": config_to_dict(cfg)}, indent=2) + "\n")

    episode, total_steps = int(progress["episode"]), int(progress["total_steps"])
    recent = deque((int(s) for s in progress.get("recent_success", [])), maxlen=SUCCESS_WINDOW)
    last_return = progress.get("last_return")
    wall_before, t_start = float(progress.get("wall_time", 0.0)), time.perf_counter()
    steps_this_session = 0

    def snapshot() -> dict[str, Any]:
        return {"episode": episode, "total_steps": total_steps, "wall_time": wall_before + time.perf_counter() - t_start,
                "recent_success": list(recent), "last_return": last_return, "updates": agent.updates}

    def save() -> None:
        save_checkpoint(ckpt_path, agent, progress=snapshot(), run=run, env_rng=env_rng_state(env), save_replay=save_replay)

    writer = None
    if tensorboard:
        try:
            from torch.utils.tensorboard import SummaryWriter

            writer = SummaryWriter(str(out_dir / "tb"), purge_step=episode + 1 if episode else None)
        except ImportError:
            writer = None

    from tqdm import tqdm

    def act(obs):
        return agent.random_action() if total_steps < cfg.learning_starts else agent.act(obs)

    def learn(t: Transition) -> None:
        nonlocal total_steps, steps_this_session
        agent.store(t.obs, t.action, t.reward, t.next_obs, t.terminated)
        total_steps += 1
        steps_this_session += 1
        if total_steps > cfg.learning_starts and agent.can_update():
            for _ in range(cfg.gradient_steps):
                agent.update()

    def budget_spent() -> bool:
        return max_total_steps is not None and total_steps >= max_total_steps

    bar = tqdm(total=episodes, initial=episode, unit="ep", disable=not show_progress, dynamic_ncols=True)
    interrupted = False
    saved_at = -1
    try:
        with _StopFlag() as stop, metrics_path.open("a", newline="") as metrics:
            while episode < episodes and not stop.set and (max_total_steps is None or total_steps < max_total_steps):
                ep = run_episode(env, act, seed=seed if episode == 0 and total_steps == 0 else None,
                                 stop=lambda: stop.set or budget_spent(), on_step=learn)
                if not ep.done:  # cut short by Ctrl-C or the step budget
                    agent.discard_episode()
                    break
                info, terminated, truncated, ep_return, ep_steps = ep.info, ep.terminated, ep.truncated, ep.episode_return, ep.steps
                success = bool(info.get("is_success", False))
                agent.end_episode(success=success, timeout=truncated and not terminated)
                episode += 1
                recent.append(int(success))
                last_return = ep_return
                success_rate = sum(recent) / len(recent)
                critic_loss, actor_loss = agent.pop_losses()
                wall = wall_before + time.perf_counter() - t_start
                metrics.write(format_row(episode=episode, steps=ep_steps, total_steps=total_steps, episode_return=ep_return,
                                         outcome=ep.outcome, success=success, success_rate=success_rate,
                                         critic_loss=critic_loss, actor_loss=actor_loss, wall_time=wall))
                metrics.flush()
                sps = steps_this_session / max(time.perf_counter() - t_start, 1e-9)
                if writer is not None:
                    writer.add_scalar("episode/return", ep_return, episode)
                    writer.add_scalar("episode/steps", ep_steps, episode)
                    writer.add_scalar("episode/success_rate", success_rate, episode)
                    writer.add_scalar("speed/steps_per_s", sps, episode)
                    if critic_loss is not None:
                        writer.add_scalar("loss/critic", critic_loss, episode)
                    if actor_loss is not None:
                        writer.add_scalar("loss/actor", actor_loss, episode)
                bar.update(1)
                bar.set_postfix(succ=f"{success_rate:.2f}", ret=f"{ep_return:.1f}", sps=f"{sps:.0f}", refresh=False)
                if checkpoint_every > 0 and episode % checkpoint_every == 0:
                    save()
                    saved_at = episode
            interrupted = stop.set
    except KeyboardInterrupt:  # a second Ctrl-C, or one outside the main thread's handler
        interrupted = True
        agent.discard_episode()
    finally:
        bar.close()
        if writer is not None:
            writer.close()
    if interrupted or saved_at != episode or not ckpt_path.exists():
        save()
    return TrainResult(out_dir=out_dir, episodes=episode, total_steps=total_steps, interrupted=interrupted,
                       success_rate=sum(recent) / len(recent) if recent else 0.0, last_return=last_return)


def resume_run(out_dir: str | Path) -> tuple[TD3, dict[str, Any]]:
    """The agent and checkpoint dict of the run in ``out_dir`` (raises CheckpointError)."""
    path = Path(out_dir) / "checkpoint.pt"
    if not path.exists():
        raise CheckpointError(path, "no checkpoint to resume from")
    return load_checkpoint(path)
