"""Obstacle generation: a generator spec's circles, drawn once per scenario or at every reset."""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from uavsim import params as P
from uavsim.geometry import obstacles_array

from .errors import ScenarioError, show

MAX_CANDIDATES_PER_OBSTACLE = 200
"""Bound on rejection sampling of non-overlapping obstacles: candidates per requested circle."""
MAX_PAIR_TESTS = 20_000_000
"""Bound on its work: candidate-circle overlap tests in all (about two seconds), then ScenarioError."""
JAMMING_COVERAGE = 0.547
"""Fraction of a plane that random sequential placement of equal non-overlapping disks covers
when no further disk fits (the RSA jamming limit); generators asking for more fail at once."""
_CHUNK = 1 << 20
"""Candidate-circle pairs tested per vectorised block (bounds the memory of a test)."""


def draw_obstacles(
    generator: P.ObstacleGenerator, arena: P.ArenaParams, rng: np.random.Generator
) -> np.ndarray:
    """Draw a generator's circles: an (N, 3) float array of x, y, radius.

    Radius ~ U[radius_min, radius_max], centre uniform so that the circle lies inside the
    arena. RNG use (allow_overlap true): one ``rng.uniform`` call each for the N radii, the N
    x's and the N y's, in that order. With allow_overlap false, candidates are drawn the same
    way in batches and accepted in order when they overlap no accepted circle (bounded:
    ``MAX_CANDIDATES_PER_OBSTACLE`` per circle, then ``ScenarioError``). With ``count_max`` set,
    one ``rng.integers(count, count_max + 1)`` call picks the count before all of that.
    """
    if generator.count_max is not None:  # a family: the count first, then circles as for a fixed count
        count = int(rng.integers(generator.count, generator.count_max + 1))
        generator = dataclasses.replace(generator, count=count, count_max=None)
    if generator.count == 0:
        return np.zeros((0, 3))
    if generator.allow_overlap:
        return _draw_circles(generator, arena, rng, generator.count)
    return _draw_non_overlapping(generator, arena, rng)


def varies_per_episode(scenario: P.Scenario) -> bool:
    """Whether each reset draws the obstacles anew: a family of layouts or a per-episode generator."""
    return bool(scenario.layouts) or (scenario.generator is not None and scenario.generator.per_episode)


def draw_layout(scenario: P.Scenario, rng: np.random.Generator) -> int:
    """Which of a family's maps (``obstacle_layouts``) an episode gets: one ``rng.integers`` call."""
    return int(rng.integers(len(scenario.layouts)))


def episode_obstacles(scenario: P.Scenario, rng: np.random.Generator) -> np.ndarray:
    """The obstacles of one episode, (N, 3): the fixed layout, one of a family's layouts (one
    ``rng.integers(len(layouts))`` call), or a fresh draw for a per-episode generator (consuming ``rng`` as ``draw_obstacles`` documents; a failed draw's
    ``ScenarioError`` names the scenario's file or name)."""
    if scenario.layouts:  # a family of fixed maps: one drawn uniformly
        return obstacles_array(scenario.layouts[draw_layout(scenario, rng)].obstacles)
    gen = scenario.generator
    if gen is None or not gen.per_episode:
        return obstacles_array(scenario)
    try:
        return draw_obstacles(gen, scenario.arena, rng)
    except ScenarioError as exc:  # name the scenario, not this function
        raise ScenarioError(scenario.source or scenario.name, exc.path, exc.problem) from None


def _draw_circles(gen: P.ObstacleGenerator, arena: P.ArenaParams, rng: np.random.Generator, n: int) -> np.ndarray:
    r = rng.uniform(gen.radius_min, gen.radius_max, n)
    x = rng.uniform(r, arena.width - r)
    y = rng.uniform(r, arena.height - r)
    return np.column_stack([x, y, r])


def _draw_non_overlapping(gen: P.ObstacleGenerator, arena: P.ArenaParams, rng: np.random.Generator) -> np.ndarray:
    """Sequential rejection sampling, candidates drawn in vectorised batches; bounded by
    ``MAX_CANDIDATES_PER_OBSTACLE`` per circle and ``MAX_PAIR_TESTS`` tests in all."""
    n = gen.count
    _check_area(gen, arena)
    placed = np.empty((n, 3))
    k, tried, tests, budget = 0, 0, 0, MAX_CANDIDATES_PER_OBSTACLE * n
    while k < n and tried < budget and tests < MAX_PAIR_TESTS:
        batch = _draw_circles(gen, arena, rng, max(64, 2 * (n - k)))
        tried += len(batch)
        tests += len(batch) * k
        # reject candidates overlapping circles placed before this batch, all at once
        clear = batch[_clear_of(batch, placed[:k])]
        k, work = _accept_in_order(clear, placed, k, n, MAX_PAIR_TESTS - tests)
        tests += work
    if k < n:
        raise ScenarioError(
            "draw_obstacles", "obstacle_generator",
            f"{_cannot_place(gen, arena)} (placed {k} in {tried} tries); "
            "lower count or radius_max, or set allow_overlap to true",
        )
    return placed


def _accept_in_order(cands: np.ndarray, placed: np.ndarray, k: int, n: int, budget: int) -> tuple[int, int]:
    """Append to ``placed[k:]``, in order, each candidate overlapping no circle accepted from the
    same batch (``placed[k0:k]``), until ``n`` are placed or ``budget`` overlap tests are spent;
    -> (new k, tests made)."""
    k0, tests = k, 0
    for cand in cands:
        new = placed[k0:k]
        tests += len(new)
        if np.all(np.hypot(new[:, 0] - cand[0], new[:, 1] - cand[1]) >= new[:, 2] + cand[2]):
            placed[k] = cand
            k += 1
            if k == n:
                break
        if tests > budget:
            break
    return k, tests


def _clear_of(batch: np.ndarray, placed: np.ndarray) -> np.ndarray:
    """Which candidates of ``batch`` overlap none of ``placed``: blocks of at most ``_CHUNK`` pairs."""
    clear = np.empty(len(batch), dtype=bool)
    rows = max(1, _CHUNK // max(1, len(placed)))
    for i in range(0, len(batch), rows):
        b = batch[i : i + rows]
        dx = b[:, None, 0] - placed[None, :, 0]
        dy = b[:, None, 1] - placed[None, :, 1]
        clear[i : i + rows] = np.all(dx * dx + dy * dy >= (b[:, None, 2] + placed[None, :, 2]) ** 2, axis=1)
    return clear


def _check_area(gen: P.ObstacleGenerator, arena: P.ArenaParams) -> None:
    """Fail at once when even circles of radius_min would cover more than the jamming limit."""
    coverage = gen.count * math.pi * gen.radius_min ** 2 / (arena.width * arena.height)
    if coverage > JAMMING_COVERAGE:
        raise ScenarioError(
            "draw_obstacles", "obstacle_generator",
            f"{_cannot_place(gen, arena)}: their total area is at least {100 * coverage:.3g}% of the arena's area, "
            f"and random placement without overlap jams near {100 * JAMMING_COVERAGE:.3g}%; "
            "lower count or radius_max, or set allow_overlap to true",
        )


def _cannot_place(gen: P.ObstacleGenerator, arena: P.ArenaParams) -> str:
    return (
        f"could not place {gen.count} non-overlapping circles of radius {show(gen.radius_min)}-{show(gen.radius_max)} "
        f"in the {show(arena.width)} x {show(arena.height)} arena"
    )
