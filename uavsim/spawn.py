"""Pursuer and evader start positions: uniform in free space by vectorised rejection sampling.

A valid random spawn lies in ``[c, w - c] x [c, h - c]`` (``c = episode.spawn_clearance``) and is
at least ``c`` from every obstacle surface; the evader is also at least
``episode.min_spawn_separation`` from the pursuer (and a random pursuer that far from a fixed
evader). Fixed spawns from the scenario are returned as given.

RNG consumption (deterministic given ``rng``): nothing when both spawns are fixed; otherwise
batches of ``BATCH`` candidates, one ``rng.uniform(lo, hi, size=(BATCH, 2))`` call per batch.
The candidate stream is read in order: the pursuer (if random) is the first valid candidate,
the evader (if random) the first valid later candidate far enough from the pursuer. If no
evader is found within ``EVADER_BATCHES`` batches of the pursuer being chosen, the pursuer is
redrawn from the stream (so one unlucky pursuer position cannot stall a reset). After
``MAX_BATCHES`` batches in all, ``ScenarioError``.
"""
from __future__ import annotations

import numpy as np

from uavsim.params import Scenario
from uavsim.scenario import ScenarioError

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
    c, sep2 = ep.spawn_clearance, ep.min_spawn_separation ** 2
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    ox, oy = obstacles[:, 0], obstacles[:, 1]
    reach2 = (obstacles[:, 2] + c) ** 2
    lo, hi = np.array([c, c]), np.array([arena.width - c, arena.height - c])

    pursuer, since_pursuer = p_fixed, 0
    for _ in range(MAX_BATCHES):
        cand = rng.uniform(lo, hi, size=(BATCH, 2))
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
    raise ScenarioError(
        scenario.name, "",
        f"could not sample valid spawns in {MAX_BATCHES * BATCH} random candidates: too little free space "
        f"at least episode.spawn_clearance = {c:g} from walls and obstacle surfaces, with the pursuer and "
        f"evader episode.min_spawn_separation = {ep.min_spawn_separation:g} apart; lower those or remove obstacles",
    )


def _fixed_xy(spawn) -> np.ndarray | None:
    return None if spawn is None else np.array([spawn.x, spawn.y], dtype=float)


def _dist2(points: np.ndarray, xy: np.ndarray) -> np.ndarray:
    return (points[:, 0] - xy[0]) ** 2 + (points[:, 1] - xy[1]) ** 2
