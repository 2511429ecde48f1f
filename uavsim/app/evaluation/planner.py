"""Flying the planning pursuer (``uavsim.planner``) in the commands: ``--policy planner`` of
``uavsim record``, ``watch`` and ``evaluate``, and the ``planner`` MODEL of ``uavsim maps benchmark``.

The planner knows the map: it reads the episode's obstacles at each reset and the pursuer's and
the evader's exact states each step, so it is no ``obs -> action`` policy and cannot share a
batched step with the learned ones. ``run_planner`` flies it one episode after another with the
same per-episode seeding as every other evaluation (episode i reset with the seed given for it)
and returns the records the batched evaluator returns (``uavsim.app.evaluation.batched.EpisodeRecord``),
so a result file, a table or a plot treats it like any model. ``EnvPlanner`` is the same
controller as an ``obs -> action`` callable bound to one env (it reads the state from
``env.unwrapped.snapshot()``), for the commands that step an env themselves (record, watch).
"""
from __future__ import annotations

from typing import Any, Callable, Iterable

import numpy as np

PLANNER = "planner"
"""Its name wherever a policy is named (``--policy planner``, MODEL ``planner``)."""
DESCRIPTION = "planning pursuer (knows the map)"
"""What the commands say flew."""
LEGEND = "planner (knows the map: upper bound)"
"""How the density plot labels its line."""


class EnvPlanner:
    """``PlannerPolicy`` as ``obs -> action`` on ``env``: each call reads the pursuer's and the
    evader's states from the env, and a call at step 0 (right after a reset) builds the free space
    of that episode's obstacles first, so a recorded or watched episode of seed s flies as
    ``uavsim.planner.fly_episode(env, planner, s)`` does."""

    def __init__(self, env: Any) -> None:
        from uavsim.planner import PlannerPolicy

        self.env = env
        self.planner = PlannerPolicy(env.unwrapped.scenario)

    def __call__(self, obs: Any) -> np.ndarray:
        snap = self.env.unwrapped.snapshot()
        if snap.step == 0:
            self.planner.reset(self.env.unwrapped.obstacles)
        return self.planner.act({"pursuer": snap.pursuer, "evader": snap.evader})


def run_planner(env: Any, seeds: Iterable[int], *, on_done: Callable[[Any], None] | None = None) -> list:
    """One ``PlannerPolicy`` episode per seed on ``env``, one after another (episode k reset with
    the k-th seed) -> ``EpisodeRecord`` per episode, in order: the evaluator's own records
    (``batched.episode_records`` with one env), the planner reading each new map at its reset."""
    from uavsim.app.evaluation.batched import episode_records
    from uavsim.planner import PlannerPolicy

    planner = PlannerPolicy(env.unwrapped.scenario)
    return episode_records(lambda _obs, infos: np.stack([planner.act(info) for info in infos]), [env], seeds,
                           with_info=True, on_reset=lambda _ep: planner.reset(env.unwrapped.obstacles),
                           on_done=on_done)


def evaluate_planner(env: Any, episodes: int, seed: int, *, progress: bool = False,
                     meta: dict[str, Any] | None = None):
    """``episodes`` planner episodes (episode i reset with ``seed + i``) -> ``EvaluationResult``."""
    from tqdm import tqdm

    from uavsim.app.evaluation.batched import summarize

    if episodes < 1:
        raise ValueError(f"--episodes: must be >= 1, got {episodes}")
    with tqdm(total=episodes, unit="ep", desc="evaluate planner", disable=not progress, dynamic_ncols=True) as bar:
        records = run_planner(env, range(seed, seed + episodes), on_done=lambda _r: bar.update(1))
    return summarize(records, seed, meta)
