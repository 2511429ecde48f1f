"""Obstacle generation: a generator spec's circles, drawn once per scenario or at every reset."""
from __future__ import annotations

import numpy as np

from uavsim import params as P
from uavsim.geometry import obstacles_array

from .errors import ScenarioError, show

MAX_CANDIDATES_PER_OBSTACLE = 200
"""Bound on rejection sampling of non-overlapping obstacles: candidates per requested circle."""


def draw_obstacles(
    generator: P.ObstacleGenerator, arena: P.ArenaParams, rng: np.random.Generator
) -> np.ndarray:
    """Draw a generator's circles: an (N, 3) float array of x, y, radius.

    Radius ~ U[radius_min, radius_max], centre uniform so that the circle lies inside the
    arena. RNG use (allow_overlap true): one ``rng.uniform`` call each for the N radii, the N
    x's and the N y's, in that order. With allow_overlap false, candidates are drawn the same
    way in batches and accepted in order when they overlap no accepted circle (bounded:
    ``MAX_CANDIDATES_PER_OBSTACLE`` per circle, then ``ScenarioError``).
    """
    if generator.count == 0:
        return np.zeros((0, 3))
    if generator.allow_overlap:
        return _draw_circles(generator, arena, rng, generator.count)
    return _draw_non_overlapping(generator, arena, rng)


def episode_obstacles(scenario: P.Scenario, rng: np.random.Generator) -> np.ndarray:
    """The obstacles of one episode, (N, 3): the fixed layout, or a fresh draw for a
    per-episode generator (consuming ``rng`` as ``draw_obstacles`` documents)."""
    gen = scenario.generator
    if gen is not None and gen.per_episode:
        return draw_obstacles(gen, scenario.arena, rng)
    return obstacles_array(scenario)


def _draw_circles(gen: P.ObstacleGenerator, arena: P.ArenaParams, rng: np.random.Generator, n: int) -> np.ndarray:
    r = rng.uniform(gen.radius_min, gen.radius_max, n)
    x = rng.uniform(r, arena.width - r)
    y = rng.uniform(r, arena.height - r)
    return np.column_stack([x, y, r])


def _draw_non_overlapping(gen: P.ObstacleGenerator, arena: P.ArenaParams, rng: np.random.Generator) -> np.ndarray:
    """Sequential rejection sampling, candidates drawn in vectorised batches."""
    n = gen.count
    placed = np.empty((n, 3))
    k, tried, budget = 0, 0, MAX_CANDIDATES_PER_OBSTACLE * n
    while k < n and tried < budget:
        batch = _draw_circles(gen, arena, rng, max(64, 2 * (n - k)))
        tried += len(batch)
        # reject candidates overlapping circles placed before this batch, all at once
        dx = batch[:, None, 0] - placed[None, :k, 0]
        dy = batch[:, None, 1] - placed[None, :k, 1]
        clear = np.all(dx * dx + dy * dy >= (batch[:, None, 2] + placed[None, :k, 2]) ** 2, axis=1)
        k0 = k
        for cand in batch[clear]:
            new = placed[k0:k]
            if np.all(np.hypot(new[:, 0] - cand[0], new[:, 1] - cand[1]) >= new[:, 2] + cand[2]):
                placed[k] = cand
                k += 1
                if k == n:
                    break
    if k < n:
        raise ScenarioError(
            "draw_obstacles", "obstacle_generator",
            f"could not place {n} non-overlapping circles of radius {show(gen.radius_min)}-{show(gen.radius_max)} "
            f"in the {show(arena.width)} x {show(arena.height)} arena (placed {k} in {tried} tries); "
            "lower count or radius_max, or set allow_overlap to true",
        )
    return placed
