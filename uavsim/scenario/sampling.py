"""Trial episodes: can the env's own samplers draw this scenario's layouts and spawns?

The grid of ``feasibility`` decides whether a valid spawn exists; these trials decide whether
the rejection sampler the env uses at every reset finds one within its bounded budget (a pair
that must lie in opposite corners exists, yet is almost never drawn), and, run over many
episodes, estimate how often a reset of a per-episode generator fails.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavsim import params as P
from uavsim.geometry import obstacles_array

from .errors import ScenarioError
from .generator import draw_layout, episode_obstacles
from .spawn import sample_spawns

STOP_AFTER_FAILURES = 20
"""``trial_episodes`` stops once this many resets failed: enough for a rate, without drawing on."""
SPAWN_TEST_DRAWS = 3
"""Spawn draws (``np.random.default_rng(k)``, k < this) tried at load time on a fixed layout."""


def _blame(s: P.Scenario, obstacles_path: str, seed: int) -> str:
    """The path to name for a failed spawn draw on some obstacles: ``obstacles_path``, unless the
    draw of ``default_rng(seed)`` fails without any obstacle too (then the spawn settings)."""
    try:
        sample_spawns(s, np.zeros((0, 3)), np.random.default_rng(seed))
    except ScenarioError:
        return "episode.min_spawn_separation"
    return obstacles_path


def check_spawn_sampling(s: P.Scenario, layout: np.ndarray, draw_words: str, obstacles_path: str, label: str,
                         seeds: range) -> None:
    """Raise when the env's spawn sampler fails on ``layout`` for a draw of ``default_rng(seed)``;
    the path is ``episode.min_spawn_separation`` when it fails even without obstacles."""
    for seed in seeds:
        try:
            sample_spawns(s, layout, np.random.default_rng(seed))
        except ScenarioError as exc:
            path = _blame(s, obstacles_path, seed)
            where = f" on {draw_words}" if draw_words else ""
            raise ScenarioError(label, path, f"random spawns could not be sampled{where}: {exc.problem}") from None


@dataclass(frozen=True)
class TrialReport:
    """What ``trial_episodes`` found: how many sampled resets failed, and the first failure."""

    episodes: int
    failures: int
    path: str = ""
    """JSON path of the first failure."""
    problem: str = ""
    """Its message."""

    @property
    def rate(self) -> float:
        return self.failures / self.episodes if self.episodes else 0.0


def trial_episodes(s: P.Scenario, episodes: int, seed: int = 0) -> TrialReport:
    """Draw up to ``episodes`` resets' obstacles and spawns as the env does, from one seeded
    stream, stopping after ``STOP_AFTER_FAILURES`` failures (``episodes`` then says how many were drawn)."""
    rng = np.random.default_rng(seed)
    per_episode = s.generator is not None and s.generator.per_episode
    failures, path, problem, drawn = 0, "", "", 0
    while drawn < episodes and failures < STOP_AFTER_FAILURES:
        drawn += 1
        where = "obstacle_generator" if per_episode else "episode.min_spawn_separation"
        if s.layouts:  # the family's map drawn as episode_obstacles draws it, so the failure can name it
            k = draw_layout(s, rng)
            layout, where = obstacles_array(s.layouts[k].obstacles), f"obstacle_layouts[{k}].obstacles"
        try:
            sample_spawns(s, layout if s.layouts else episode_obstacles(s, rng), rng)
        except ScenarioError as exc:
            if not failures:
                path, problem = exc.path or where, exc.problem
                if s.layouts and len(layout):  # a map's fault only if spawns can be drawn without it
                    path = _blame(s, path, seed)
            failures += 1
    return TrialReport(drawn, failures, path, problem)
