"""The pieces ``research.diagnose`` rests on: returns, geometry, and bit-exact episode replay.

An episode's randomness is all in the env's ``np_random`` state at reset, so saving that state
before a reset and restoring it later replays the episode exactly for the same actions
(``reset_from``, ``replay_to``, each checked against the recording).
"""
from __future__ import annotations

import math
import statistics
import sys
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from agents import rollout
from agents.rollout import env_rng_state, seeded_rng_state, set_env_rng_state  # noqa: F401

CHASE_DESCRIPTION = ("pure pursuit: lambda_theta = clip(alpha / dtheta_max, -1, 1) with alpha the signed angle "
                     "from the heading to the evader's current position, lambda_v = +1 (full throttle); "
                     "no lead, no obstacle avoidance, no lidar")

Policy = Callable[[np.ndarray], np.ndarray]
MinQ = Callable[[np.ndarray, np.ndarray], float]
"""minQ(obs, action in env units) -> min over the twin critics."""


# ----------------------------------------------------------------------------- small pure pieces
def discounted_return(rewards: Sequence[float], gamma: float, bootstrap: float | None = None) -> float:
    """``sum_k gamma^k r_k`` (+ ``gamma^K bootstrap`` when given, K = len(rewards))."""
    r = np.asarray(rewards, dtype=np.float64)
    g = float(np.sum(r * gamma ** np.arange(len(r)))) if len(r) else 0.0
    if bootstrap is not None:
        g += gamma ** len(r) * float(bootstrap)
    return g


def rescale_terminal(rewards: Sequence[float], terminal: Sequence[float], factor: float) -> np.ndarray:
    """Rewards with their terminal term scaled by ``factor`` (= k_T_new / k_T): r + (factor - 1) t."""
    return np.asarray(rewards, np.float64) + (factor - 1.0) * np.asarray(terminal, np.float64)


def nearest_obstacle(x: float, y: float, obstacles: np.ndarray) -> tuple[float, int | None]:
    """Distance from (x, y) to the nearest obstacle surface (negative inside one; inf if there
    are none) and that obstacle's row."""
    obstacles = np.asarray(obstacles, np.float64).reshape(-1, 3)
    if len(obstacles) == 0:
        return math.inf, None
    d = np.hypot(obstacles[:, 0] - x, obstacles[:, 1] - y) - obstacles[:, 2]
    i = int(np.argmin(d))
    return float(d[i]), i


def nearest_obstacle_surface(x: float, y: float, obstacles: np.ndarray) -> float:
    """Distance from (x, y) to the nearest obstacle surface (negative inside one; inf if none)."""
    return nearest_obstacle(x, y, obstacles)[0]


def wall_gap(obstacle: Sequence[float], width: float, height: float) -> float:
    """Free width between an obstacle ``(x, y, r)`` and the nearest arena edge."""
    x, y, r = obstacle
    return min(x, width - x, y, height - y) - r


def crossing_angle_deg(x: float, y: float, theta: float, width: float, height: float) -> float | None:
    """Angle in degrees between the heading and the arena edge the point (x, y) lies beyond
    (0 = sliding along it, 90 = straight out); None if (x, y) is inside the arena. Beyond a
    corner, the edge crossed by the larger margin."""
    margins = {(-1.0, 0.0): -x, (1.0, 0.0): x - width, (0.0, -1.0): -y, (0.0, 1.0): y - height}
    (nx, ny), margin = max(margins.items(), key=lambda kv: kv[1])
    if margin <= 0.0:
        return None
    return math.degrees(math.asin(max(-1.0, min(1.0, math.cos(theta) * nx + math.sin(theta) * ny))))


def stats(values: Sequence[float]) -> dict[str, Any]:
    """n, median, min, max, mean, quartiles (None for an empty list)."""
    v = [float(x) for x in values]
    if not v:
        return {"n": 0, "median": None, "min": None, "max": None, "mean": None, "q25": None, "q75": None}
    q = np.quantile(v, [0.25, 0.75]) if len(v) > 1 else (v[0], v[0])
    return {"n": len(v), "median": statistics.median(v), "min": min(v), "max": max(v),
            "mean": statistics.fmean(v), "q25": float(q[0]), "q75": float(q[1])}


def fraction(flags: Sequence[bool]) -> float | None:
    return sum(map(bool, flags)) / len(flags) if len(flags) else None


# ----------------------------------------------------------------------------- env, rng, episodes
def rng_state(env) -> dict:
    """A deep copy of the env's ``np_random`` state (everything random in an episode)."""
    return env_rng_state(env)


def reset_from(env, state: dict):
    """``env.reset()`` from a saved ``np_random`` state: the same episode as when it was saved."""
    set_env_rng_state(env, state)
    return env.reset()


@dataclass
class Episode:
    """One recorded test episode. Lists are per step; ``obs[k]``/``pursuer[k]``/``evader[k]``
    is the state after k steps (``obs[0]`` from reset), ``actions[k]`` taken in ``obs[k]``."""

    index: int
    rng: dict
    outcome: str
    obs: list = field(default_factory=list)
    pursuer: list = field(default_factory=list)
    evader: list = field(default_factory=list)
    lidar: list = field(default_factory=list)
    actions: list = field(default_factory=list)
    rewards: list = field(default_factory=list)
    terms: list = field(default_factory=list)
    obstacles: np.ndarray | None = None

    @property
    def steps(self) -> int:
        return len(self.actions)


def _recording(index: int, rng: dict | None, obs: np.ndarray, info: dict) -> Episode:
    """An ``Episode`` holding its state at (obs, info), to be extended step by step (``_record``)."""
    return Episode(index=index, rng=rng or {}, outcome="running", obs=[obs], pursuer=[info["pursuer"]],
                   evader=[info["evader"]], lidar=[np.asarray(info["lidar"])])


def _record(ep: Episode, t: rollout.Transition) -> None:
    """One step of the runner into ``ep``."""
    ep.actions.append(t.action)
    ep.rewards.append(float(t.reward))
    ep.terms.append(dict(t.info["reward_terms"]))
    ep.obs.append(t.next_obs)
    ep.pursuer.append(t.info["pursuer"])
    ep.evader.append(t.info["evader"])
    ep.lidar.append(np.asarray(t.info["lidar"]))


def run_episode(env, controller: Callable[[np.ndarray, dict], np.ndarray], obs: np.ndarray, info: dict,
                index: int = -1, rng: dict | None = None, max_steps: int | None = None) -> Episode:
    """Step ``controller(obs, info) -> action`` from (obs, info) until the episode ends (or
    ``max_steps`` steps), recording everything ``Episode`` holds (``agents.rollout`` steps it)."""
    ep = _recording(index, rng, obs, info)
    ran = rollout.run_episode(env, lambda o, i: np.asarray(controller(o, i)), start=(obs, info), max_steps=max_steps,
                              on_step=lambda t: _record(ep, t), with_info=True)
    ep.outcome = ran.outcome
    return ep


def evaluate(env, policy: Policy, episodes: int, seed: int, keep: Callable[[Episode], bool],
             progress: bool = False) -> tuple[dict[str, int], list[Episode]]:
    """The evaluation pass, ``uavsim evaluate``'s episodes (``agents.rollout.run_batched`` on
    ``env``, episode i reset with ``seed + i``): outcome counts and the recorded episodes for
    which ``keep(episode)`` is true."""
    from tqdm import tqdm

    from uavsim.params import OUTCOMES

    counts: Counter[str] = Counter({o: 0 for o in OUTCOMES})
    kept: list[Episode] = []
    recording: dict[int, Episode] = {}
    bar = tqdm(total=episodes, unit="ep", desc="evaluate", dynamic_ncols=True, file=sys.stderr, disable=not progress)

    def on_reset(run: rollout.Episode) -> None:
        recording[run.index] = _recording(run.index, seeded_rng_state(run.seed), run.reset_obs, run.reset_info)

    def on_end(run: rollout.Episode) -> None:
        ep = recording.pop(run.index)
        ep.outcome = run.outcome
        counts[ep.outcome] += 1
        if keep(ep):
            ep.obstacles = np.array(env.unwrapped.obstacles, copy=True)
            kept.append(ep)
        bar.update(1)

    with bar:
        rollout.run_batched([env], rollout.batch_policy(policy), range(seed, seed + episodes), on_reset=on_reset,
                            on_step=lambda run, t: _record(recording[run.index], t), on_end=on_end)
    return dict(counts), kept


class ReplayMismatch(RuntimeError):
    """A replayed episode left the recorded one: the branching premise does not hold."""


def replay_actions(env, rng: dict, actions: Sequence[np.ndarray], label: str = "replay"):
    """Reset from the ``np_random`` state ``rng`` and take ``actions``; (obs, info) after them."""
    obs, info = reset_from(env, rng)
    ran = rollout.run_episode(env, rollout.ActionReplay(actions), start=(obs, info), max_steps=len(actions))
    if ran.steps < len(actions):
        raise ReplayMismatch(f"{label}: ended at step {ran.steps} of {len(actions)} ({ran.info['outcome']})")
    return ran.obs, ran.info


def replay_to(env, ep: Episode, step: int):
    """Reset into episode ``ep`` and replay its first ``step`` actions; return (obs, info) at
    that step after checking obs, pursuer and evader against the recording (bit for bit)."""
    if step >= ep.steps:
        raise ReplayMismatch(f"episode {ep.index}: step {step} is not before its end ({ep.steps} steps)")
    obs, info = replay_actions(env, ep.rng, ep.actions[:step], label=f"episode {ep.index}")
    if not (np.array_equal(obs, ep.obs[step]) and tuple(info["pursuer"]) == tuple(ep.pursuer[step])
            and tuple(info["evader"]) == tuple(ep.evader[step])):
        raise ReplayMismatch(f"episode {ep.index}: state at step {step} differs from the recorded one")
    return obs, info
