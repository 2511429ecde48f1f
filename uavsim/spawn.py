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
layout is seen, every candidate of a batch against every obstacle, vectorised (a 32 x N
distance matrix). From its second use on (a fixed layout: every reset after the first) a
cached uniform bucket grid over the spawn area holds, per cell, the obstacles whose disk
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

from uavsim.params import Scenario
from uavsim.scenario import ScenarioError

BATCH = 32
"""Candidates per rng draw; enough that a simple map almost always needs one draw."""
MAX_BATCHES = 4096
"""Bound on the rejection sampling: 4096 * 32 = 131072 candidates, then ScenarioError."""
EVADER_BATCHES = 64
"""Batches spent looking for an evader for one pursuer position before redrawing the pursuer."""
GRID_CELLS = 64
"""The bucket grid has at most about GRID_CELLS x GRID_CELLS cells over the spawn area."""
GRID_CACHE_SIZE = 4
"""Layouts remembered (least recently used dropped); a grid is built for one seen twice."""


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
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    area = (float(c), float(c), float(arena.width - c), float(arena.height - c))  # lo x, lo y, hi x, hi y
    if arena.width == arena.height:  # scalar bounds, same candidates (module docstring)
        low, high = area[0], area[2]
    else:
        low, high = np.array(area[:2]), np.array(area[2:])
    grid = _grid_for(obstacles, c, area) if len(obstacles) else ([[]], 0.0, 1)
    if grid is None:
        out = _sample_vectorised(obstacles, c, ep.min_spawn_separation ** 2, p_fixed, e_fixed, rng, low, high)
    else:
        out = _sample_in_order(grid, ep.min_spawn_separation ** 2, p_fixed, e_fixed, rng, low, high)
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


def _sample_in_order(grid, sep2, p_fixed, e_fixed, rng, low, high):
    """The same stream and decisions as ``_sample_vectorised``, candidates tested one by one
    (Python floats: the same IEEE operations) against their grid cell's obstacles only."""
    cells, inv_h, ny = grid
    ex, ey = (None, None) if e_fixed is None else (float(e_fixed[0]), float(e_fixed[1]))
    pursuer = None if p_fixed is None else (float(p_fixed[0]), float(p_fixed[1]))
    px, py = pursuer or (0.0, 0.0)
    since_pursuer = 0
    for _ in range(MAX_BATCHES):
        for x, y in rng.uniform(low, high, size=(BATCH, 2)).tolist():
            if pursuer is not None:  # an evader candidate: far enough from the pursuer?
                if not (x - px) * (x - px) + (y - py) * (y - py) >= sep2:
                    continue
            elif ex is not None and not (x - ex) * (x - ex) + (y - ey) * (y - ey) >= sep2:
                continue
            for ox, oy, reach2 in cells[int(x * inv_h) * ny + int(y * inv_h)]:
                dx, dy = x - ox, y - oy
                if not dx * dx + dy * dy >= reach2:
                    break
            else:  # free
                if pursuer is not None:
                    return (np.array(pursuer) if p_fixed is None else p_fixed), np.array((x, y))
                pursuer, (px, py), since_pursuer = (x, y), (x, y), 0
                if e_fixed is not None:
                    return np.array(pursuer), e_fixed
        if pursuer is not None:
            since_pursuer += 1
            if p_fixed is None and since_pursuer >= EVADER_BATCHES:
                pursuer = None
    return None


class _Entry:
    __slots__ = ("key", "layout", "grid")

    def __init__(self, key: tuple, layout: bytes) -> None:
        self.key, self.layout, self.grid = key, layout, None


_cache: list[_Entry] = []  # most recently used first


def _grid_for(obstacles: np.ndarray, c: float, area: tuple[float, float, float, float]):
    """The cached grid (see ``_build_grid``) for this exact layout (its bytes compared),
    clearance and spawn area (lo x, lo y, hi x, hi y), built on the layout's second use; None
    on its first use or where the inputs are unusual."""
    key = (obstacles.shape, c, area)
    layout = obstacles.tobytes()
    for k, entry in enumerate(_cache):
        if entry.key == key and entry.layout == layout:
            if k:
                _cache.insert(0, _cache.pop(k))
            if entry.grid is None:
                entry.grid = _build_grid(obstacles, c, np.array(area[:2]), np.array(area[2:])) or False
            return entry.grid or None
    _cache.insert(0, _Entry(key, layout))
    del _cache[GRID_CACHE_SIZE:]
    return None


def _build_grid(obstacles: np.ndarray, c: float, lo: np.ndarray, hi: np.ndarray):
    """-> ``(cells, inv_h, ny)``, or None for unusual inputs (non-finite values, negative
    clearance, an empty or inverted spawn area, an empty layout).

    Cell ``(i, j)`` is the square ``[i h, (i + 1) h] x [j h, (j + 1) h]``; a candidate lands in
    cell ``int(xy * inv_h)`` (coordinates are >= c >= 0, and the grid has a spare row and column
    past ``hi``, so no clipping is needed). ``cells[i * ny + j]`` holds ``(x, y, (r + c) ** 2)``
    of every obstacle whose centre is within ``r + c + margin`` of the cell. ``margin`` (1e-6 of
    the coordinates' scale) dwarfs the rounding in the cell index and in the distance test
    (~1e-15 relative), so each obstacle left out passes ``d2 >= (r + c) ** 2`` for every
    candidate in the cell, as in the all-obstacles test.
    """
    if not (len(obstacles) and c >= 0 and np.all(np.isfinite(obstacles)) and np.all(np.isfinite(hi))
            and np.all(hi >= lo)):
        return None
    x, y = obstacles[:, 0], obstacles[:, 1]
    reach = obstacles[:, 2] + c
    h = float(max((hi - lo).max() / GRID_CELLS, np.median(reach) / 2, 1e-9 * max(1.0, hi.max())))
    inv_h = 1.0 / h
    shape = (hi * inv_h).astype(np.intp) + 2
    if shape[0] * shape[1] > 4 * GRID_CELLS ** 2:
        return None
    top = shape - 1
    scale = max(float(np.abs(obstacles).max()), float(hi.max()), 1.0)
    rm = reach + 1e-6 * scale
    # the cells of each obstacle's bounding box, all obstacles at once
    i0 = np.clip(np.floor((x - rm) / h), 0, top[0]).astype(np.intp)
    i1 = np.clip(np.floor((x + rm) / h), 0, top[0]).astype(np.intp)
    j0 = np.clip(np.floor((y - rm) / h), 0, top[1]).astype(np.intp)
    j1 = np.clip(np.floor((y + rm) / h), 0, top[1]).astype(np.intp)
    wy = j1 - j0 + 1
    count = (i1 - i0 + 1) * wy
    ob = np.repeat(np.arange(len(obstacles)), count)
    k = np.arange(len(ob)) - np.repeat(np.cumsum(count) - count, count)
    ci, cj = i0[ob] + k // wy[ob], j0[ob] + k % wy[ob]
    # keep the pairs whose inflated disk (plus margin) reaches the cell's square
    ox, oy = x[ob], y[ob]
    dx = np.maximum(0.0, np.maximum(ci * h - ox, ox - (ci + 1) * h))
    dy = np.maximum(0.0, np.maximum(cj * h - oy, oy - (cj + 1) * h))
    keep = dx * dx + dy * dy <= rm[ob] ** 2
    ny = int(shape[1])
    cell = (ci * ny + cj)[keep]
    order = np.argsort(cell, kind="stable")
    # rows created cell by cell, so that one cell's entries lie together in memory
    rows = np.column_stack([x[ob], y[ob], (reach ** 2)[ob]])[keep][order].tolist()
    ends = np.cumsum(np.bincount(cell, minlength=int(shape[0]) * ny)).tolist()
    cells = [tuple(map(tuple, rows[a:b])) for a, b in zip([0] + ends[:-1], ends)]
    return cells, inv_h, ny


def _fixed_xy(spawn) -> np.ndarray | None:
    return None if spawn is None else np.array([spawn.x, spawn.y], dtype=float)


def _dist2(points: np.ndarray, xy: np.ndarray) -> np.ndarray:
    return (points[:, 0] - xy[0]) ** 2 + (points[:, 1] - xy[1]) ** 2
