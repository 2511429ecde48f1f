"""Pursuer and evader start positions: uniform in free space by rejection sampling.

A valid random spawn lies in ``[c, w - c] x [c, h - c]`` (``c = episode.spawn_clearance``) and is
at least ``c`` from every obstacle surface; the evader is also at least
``episode.min_spawn_separation`` from the pursuer (and a random pursuer that far from a fixed
evader). Fixed spawns from the scenario are returned as given.

RNG consumption (deterministic given ``rng``): nothing when both spawns are fixed; otherwise
batches of ``BATCH`` candidates, one ``rng.uniform(lo, hi, size=(BATCH, 2))`` call per batch
(made with scalar bounds when the spawn area is square: the same C routine on the same
doubles, so the same candidates, without the array-bounds path's overhead).
The candidate stream is read in order: the pursuer (if random) is the first valid candidate,
the evader (if random) the first valid later candidate far enough from the pursuer. If no
evader is found within ``EVADER_BATCHES`` batches of the pursuer being chosen, the pursuer is
redrawn from the stream (so one unlucky pursuer position cannot stall a reset). After
``MAX_BATCHES`` batches in all, ``ScenarioError``.

How candidates are tested (the results are the same either way, bit for bit): the first time a
layout is seen (and always with ``uavsim.chipmunk.FAST`` off), every candidate of a batch
against every obstacle, vectorised (a 32 x N distance matrix), here. From its second use on (a
fixed layout: every reset after the first) ``uavsim.chipmunk``'s cached uniform bucket grid
over the spawn area holds, per cell, the obstacles whose disk
inflated by the clearance (plus a safety margin far above rounding error) can reach the cell;
candidates are then tested one at a time, in stream order, only until the spawns are found,
each only against its cell's obstacles, with the same floating-point expression
``dx * dx + dy * dy >= (r + c) ** 2``. Obstacles left out of a cell provably pass that test,
so every accept/reject decision, the returned points and the RNG use are those of the
all-obstacles test. The cache is keyed on the layout's exact bytes, the clearance and the
spawn area, so a changed or per-episode layout never uses a stale grid.
"""
from __future__ import annotations

import numpy as np

from uavsim import chipmunk
from uavsim.params import Scenario

from .errors import ScenarioError

BATCH = 32
"""Candidates per rng draw; enough that a simple map almost always needs one draw."""
MAX_BATCHES = 4096
"""Bound on the rejection sampling: 4096 * 32 = 131072 candidates, then ScenarioError."""
EVADER_BATCHES = 64
"""Batches spent looking for an evader for one pursuer position before redrawing the pursuer."""


def sample_spawns(scenario: Scenario, obstacles: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """-> (pursuer_xy, evader_xy), each a (2,) float array; see the module docstring.

    ``obstacles`` is the episode's (N, 3) array of x, y, radius. Heading and evader velocity
    are not drawn here (the env draws them, or takes them from the fixed spawns).
    """
    p_fixed = _fixed_xy(scenario.pursuer.spawn)
    e_fixed = _fixed_xy(scenario.evader.spawn)
    if p_fixed is not None and e_fixed is not None:
        return p_fixed, e_fixed
    ep, arena = scenario.episode, scenario.arena
    c = ep.spawn_clearance
    obstacles = np.asarray(obstacles, dtype=float)
    if obstacles.ndim != 2 or obstacles.shape[1:] != (3,):
        obstacles = obstacles.reshape(-1, 3)
    area = (float(c), float(c), float(arena.width - c), float(arena.height - c))  # lo x, lo y, hi x, hi y
    if arena.width == arena.height:  # scalar bounds, same candidates (module docstring)
        low, high = area[0], area[2]
    else:
        low, high = np.array(area[:2]), np.array(area[2:])
    sep2 = ep.min_spawn_separation ** 2
    grid = chipmunk.spawn_grid(obstacles, c, area)
    if grid is None:
        out = _sample_vectorised(obstacles, c, sep2, p_fixed, e_fixed, rng, low, high)
    else:
        out = chipmunk.sample_in_order(grid, sep2, p_fixed, e_fixed, rng, low, high,
                                       BATCH, MAX_BATCHES, EVADER_BATCHES)
    if out is not None:
        return out
    raise ScenarioError(
        scenario.name, "",
        f"could not sample valid spawns in {MAX_BATCHES * BATCH} random candidates: too little free space "
        f"at least episode.spawn_clearance = {c:g} from walls and obstacle surfaces, with the pursuer and "
        f"evader episode.min_spawn_separation = {ep.min_spawn_separation:g} apart; lower those or remove obstacles",
    )


def _sample_vectorised(obstacles, c, sep2, p_fixed, e_fixed, rng, low, high):
    """Each batch: every candidate against every obstacle at once. None when out of batches."""
    ox, oy = obstacles[:, 0], obstacles[:, 1]
    reach2 = (obstacles[:, 2] + c) ** 2
    pursuer, since_pursuer = p_fixed, 0
    for _ in range(MAX_BATCHES):
        cand = rng.uniform(low, high, size=(BATCH, 2))
        d2 = (cand[:, 0, None] - ox) ** 2 + (cand[:, 1, None] - oy) ** 2
        free = np.all(d2 >= reach2, axis=1)
        start = 0
        if pursuer is None:
            ok = free if e_fixed is None else free & (_dist2(cand, e_fixed) >= sep2)
            hits = np.flatnonzero(ok)
            if len(hits) == 0:
                continue
            pursuer, since_pursuer, start = cand[hits[0]].copy(), 0, hits[0] + 1
            if e_fixed is not None:
                return pursuer, e_fixed
        rest = cand[start:]
        hits = np.flatnonzero(free[start:] & (_dist2(rest, pursuer) >= sep2))
        if len(hits):
            return pursuer, rest[hits[0]].copy()
        since_pursuer += 1
        if p_fixed is None and since_pursuer >= EVADER_BATCHES:
            pursuer = None
    return None


def _fixed_xy(spawn) -> np.ndarray | None:
    return None if spawn is None else np.array([spawn.x, spawn.y], dtype=float)


def _dist2(points: np.ndarray, xy: np.ndarray) -> np.ndarray:
    return (points[:, 0] - xy[0]) ** 2 + (points[:, 1] - xy[1]) ** 2
