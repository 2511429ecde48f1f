"""Spawn sampling: constraints against independent distance computations, determinism, bounds."""
from __future__ import annotations

import time

import numpy as np
import pytest

from uavsim.geometry import obstacles_array
from uavsim.scenario import ScenarioError, episode_obstacles, load_scenario
from uavsim.chipmunk import build_grid, spawn_grid
from uavsim.scenario.spawn import BATCH, sample_spawns


def surface_distances(xy: np.ndarray, obstacles: np.ndarray) -> np.ndarray:
    """Distance from a point to every obstacle surface, computed independently of spawn.py."""
    return np.linalg.norm(obstacles[:, :2] - xy, axis=1) - obstacles[:, 2]


def assert_valid(scenario, obstacles, pursuer, evader):
    c, sep = scenario.episode.spawn_clearance, scenario.episode.min_spawn_separation
    w, h = scenario.arena.width, scenario.arena.height
    for xy in (pursuer, evader):
        assert xy.shape == (2,) and xy.dtype == float
        assert c <= xy[0] <= w - c and c <= xy[1] <= h - c, xy
        if len(obstacles):
            assert surface_distances(xy, obstacles).min() >= c, xy
    assert np.linalg.norm(pursuer - evader) >= sep


@pytest.mark.parametrize("name", ["simple", "complex", "generated-1000"])
def test_random_spawns_satisfy_clearance_and_separation(name):
    s = load_scenario(name)
    obstacles = obstacles_array(s)
    for seed in range(300):
        assert_valid(s, obstacles, *sample_spawns(s, obstacles, np.random.default_rng(seed)))


def test_per_episode_layouts():
    s = load_scenario("simple", generator={"count": 40, "radius_min": 4, "radius_max": 15, "per_episode": True})
    rng = np.random.default_rng(7)
    for _ in range(100):
        obstacles = episode_obstacles(s, rng)
        assert_valid(s, obstacles, *sample_spawns(s, obstacles, rng))


def test_same_rng_seed_same_spawns_and_different_seeds_differ():
    s = load_scenario("complex")
    obstacles = obstacles_array(s)
    a = sample_spawns(s, obstacles, np.random.default_rng(42))
    b = sample_spawns(s, obstacles, np.random.default_rng(42))
    c = sample_spawns(s, obstacles, np.random.default_rng(43))
    np.testing.assert_array_equal(np.concatenate(a), np.concatenate(b))
    assert not np.array_equal(np.concatenate(a), np.concatenate(c))


def test_rng_consumption_is_the_documented_batch_stream():
    """Pursuer = first valid candidate of the first batch, evader = first later valid one."""
    s = load_scenario({})  # no obstacles: every candidate is free
    rng = np.random.default_rng(5)
    pursuer, evader = sample_spawns(s, np.zeros((0, 3)), rng)
    c, w = s.episode.spawn_clearance, s.arena.width
    batch = np.random.default_rng(5).uniform([c, c], [w - c, w - c], size=(BATCH, 2))
    np.testing.assert_array_equal(pursuer, batch[0])
    far = np.flatnonzero(np.linalg.norm(batch[1:] - batch[0], axis=1) >= s.episode.min_spawn_separation)
    np.testing.assert_array_equal(evader, batch[1 + far[0]])


def test_fixed_spawns_returned_as_given_without_using_the_rng():
    s = load_scenario("simple", pursuer_spawn={"x": 20, "y": 20, "heading": 0.5}, evader_spawn={"x": 280, "y": 280})
    rng = np.random.default_rng(0)
    before = rng.bit_generator.state
    pursuer, evader = sample_spawns(s, obstacles_array(s), rng)
    assert pursuer.tolist() == [20.0, 20.0] and evader.tolist() == [280.0, 280.0]
    assert rng.bit_generator.state == before


@pytest.mark.parametrize("fixed", ["pursuer", "evader"])
def test_one_fixed_spawn_keeps_the_separation(fixed):
    s = load_scenario("simple", **{f"{fixed}_spawn": {"x": 150, "y": 200}})
    obstacles = obstacles_array(s)
    for seed in range(200):
        pursuer, evader = sample_spawns(s, obstacles, np.random.default_rng(seed))
        assert_valid(s, obstacles, pursuer, evader)
        assert (pursuer if fixed == "pursuer" else evader).tolist() == [150.0, 200.0]


def test_spawns_cover_the_free_space_uniformly():
    s = load_scenario({}, min_spawn_separation=0)
    pts = np.array([sample_spawns(s, np.zeros((0, 3)), np.random.default_rng(k))[0] for k in range(4000)])
    counts, _, _ = np.histogram2d(pts[:, 0], pts[:, 1], bins=4, range=[[5, 295], [5, 295]])
    assert counts.min() > 0.8 * 250 and counts.max() < 1.2 * 250
    assert pts.min() >= 5 and pts.max() <= 295


def test_unlucky_pursuer_is_redrawn():
    """With the separation close to the spawn area's diagonal only corner pairs are valid: most
    pursuer draws have no valid evader, and sampling must still succeed by redrawing."""
    s = load_scenario({"arena": {"width": 100, "height": 100}}, min_spawn_separation=115)
    for seed in range(5):
        assert_valid(s, np.zeros((0, 3)), *sample_spawns(s, np.zeros((0, 3)), np.random.default_rng(seed)))


def test_infeasible_layout_raises_quickly_naming_the_scenario():
    s = load_scenario("simple")
    blocked = np.array([[150.0, 150.0, 220.0]])  # covers the whole arena
    start = time.perf_counter()
    with pytest.raises(ScenarioError) as info:
        sample_spawns(s, blocked, np.random.default_rng(0))
    assert time.perf_counter() - start < 5
    assert str(info.value).startswith("simple: could not sample valid spawns")
    assert "spawn_clearance" in str(info.value)



# --------------------------------------------------------------------------------------------
# the bucket-grid sampler against the plain all-obstacles sampler it replaced


def reference_sample_spawns(scenario, obstacles, rng):
    """The straightforward sampler (spawn.py before the bucket grid): every candidate against
    every obstacle, ``rng.uniform(lo, hi)`` with array bounds. Same stream, same decisions."""
    from uavsim.scenario.spawn import EVADER_BATCHES, MAX_BATCHES

    def fixed(spawn):
        return None if spawn is None else np.array([spawn.x, spawn.y], dtype=float)

    def dist2(points, xy):
        return (points[:, 0] - xy[0]) ** 2 + (points[:, 1] - xy[1]) ** 2

    p_fixed, e_fixed = fixed(scenario.pursuer.spawn), fixed(scenario.evader.spawn)
    if p_fixed is not None and e_fixed is not None:
        return p_fixed, e_fixed
    ep, arena = scenario.episode, scenario.arena
    c, sep2 = ep.spawn_clearance, ep.min_spawn_separation ** 2
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    ox, oy, reach2 = obstacles[:, 0], obstacles[:, 1], (obstacles[:, 2] + c) ** 2
    lo, hi = np.array([c, c]), np.array([arena.width - c, arena.height - c])
    pursuer, since = p_fixed, 0
    for _ in range(MAX_BATCHES):
        cand = rng.uniform(lo, hi, size=(BATCH, 2))
        free = np.all((cand[:, 0, None] - ox) ** 2 + (cand[:, 1, None] - oy) ** 2 >= reach2, axis=1)
        start = 0
        if pursuer is None:
            ok = free if e_fixed is None else free & (dist2(cand, e_fixed) >= sep2)
            hits = np.flatnonzero(ok)
            if len(hits) == 0:
                continue
            pursuer, since, start = cand[hits[0]].copy(), 0, hits[0] + 1
            if e_fixed is not None:
                return pursuer, e_fixed
        rest = cand[start:]
        hits = np.flatnonzero(free[start:] & (dist2(rest, pursuer) >= sep2))
        if len(hits):
            return pursuer, rest[hits[0]].copy()
        since += 1
        if p_fixed is None and since >= EVADER_BATCHES:
            pursuer = None
    raise ScenarioError(scenario.name, "", "could not sample valid spawns")


def assert_same_as_reference(s, obstacles, seed, calls=3):
    """Several resets from one rng stream: same points bit for bit, same rng state after each."""
    new, ref = np.random.default_rng(seed), np.random.default_rng(seed)
    for _ in range(calls):
        a, b = sample_spawns(s, obstacles, new), reference_sample_spawns(s, obstacles, ref)
        assert np.concatenate(a).tobytes() == np.concatenate(b).tobytes(), (seed, a, b)
        assert new.bit_generator.state == ref.bit_generator.state, seed


EQUIVALENCE_CASES = {
    "simple": {},
    "complex": {},
    "generated-1000": {},
    "generated-1000 fixed pursuer": {"pursuer_spawn": {"x": 60.0, "y": 150.0}},
    "generated-1000 fixed evader": {"evader_spawn": {"x": 90.0, "y": 270.0}},
    "dense 3000, big clearance": {"generator": {"count": 3000, "radius_min": 0.5, "radius_max": 3, "seed": 3},
                                  "spawn_clearance": 3.0},
    "non-square arena": {"width": 400, "height": 200,
                         "generator": {"count": 600, "radius_min": 1, "radius_max": 4, "seed": 9}},
}


@pytest.mark.parametrize("case", list(EQUIVALENCE_CASES))
def test_bucket_grid_sampler_is_bit_identical_to_the_reference(case):
    name = case.split()[0] if case.split()[0] in ("simple", "complex", "generated-1000") else "simple"
    s = load_scenario(name, **EQUIVALENCE_CASES[case])
    obstacles = episode_obstacles(s, np.random.default_rng(0))
    for seed in range(300):
        assert_same_as_reference(s, obstacles, seed)
    if len(obstacles) >= 1000:  # the dense maps did go through a bucket grid
        lo, hi = spawn_area(s)
        assert spawn_grid(obstacles, s.episode.spawn_clearance, (*lo, *hi)) is not None


def spawn_area(s):
    c = s.episode.spawn_clearance
    return np.array([c, c]), np.array([s.arena.width - c, s.arena.height - c])


def test_bucket_grid_sampler_matches_the_reference_when_pursuers_are_redrawn():
    """Separation near the spawn area's diagonal: most pursuers find no evader within
    EVADER_BATCHES batches and are redrawn (the batch counting must match too)."""
    s = load_scenario("simple", min_spawn_separation=340.0)
    for seed in range(20):
        assert_same_as_reference(s, obstacles_array(s), seed)


def test_bucket_grid_sampler_matches_the_reference_on_per_episode_layouts():
    """Fresh layouts each episode (no grid), and each layout reused (grid built on its 2nd use)."""
    s = load_scenario("simple", generator={"count": 800, "radius_min": 1, "radius_max": 6, "per_episode": True})
    rng = np.random.default_rng(11)
    for seed in range(40):
        obstacles = episode_obstacles(s, rng)
        assert_same_as_reference(s, obstacles, seed, calls=4)


def test_a_changed_layout_never_uses_a_stale_grid():
    s = load_scenario("generated-1000")
    obstacles = np.array(episode_obstacles(s, np.random.default_rng(0)))  # writable copy
    for seed in range(3):
        assert_same_as_reference(s, obstacles, seed)
    obstacles[:, 2] *= 3  # same object, same shape, new contents
    for seed in range(50):
        assert_same_as_reference(s, obstacles, seed)
    assert_same_as_reference(load_scenario("generated-1000", spawn_clearance=2.0), obstacles, 5)


def cell_of(grid, x, y):
    """The obstacles a candidate at (x, y) is tested against (as spawn.py finds its cell)."""
    cells, inv_h, ny = grid
    return cells[int(x * inv_h) * ny + int(y * inv_h)]


def grid_verdicts(grid, pts):
    return np.array([all((x - ox) * (x - ox) + (y - oy) * (y - oy) >= reach2 for ox, oy, reach2 in cell_of(grid, x, y))
                     for x, y in pts.tolist()])


def test_bucket_grid_prefilter_is_exact_on_boundaries():
    """Points on the inflated circles and on cell edges: the cell's obstacles give exactly the
    all-obstacles verdict (the obstacles left out of a cell can never fail the test)."""
    s = load_scenario("generated-1000")
    obstacles, c = obstacles_array(s), s.episode.spawn_clearance
    lo, hi = spawn_area(s)
    grid = build_grid(obstacles, c, lo, hi)
    inv_h = grid[1]
    rng = np.random.default_rng(1)
    m = 5000
    k = rng.integers(len(obstacles), size=m)
    ang = rng.uniform(0, 2 * np.pi, size=len(k))
    reach = obstacles[k, 2] + c
    pts = [obstacles[k, :2] + (reach * (1 + rng.choice([-1e-15, 0.0, 1e-15], len(k))))[:, None]
           * np.column_stack([np.cos(ang), np.sin(ang)])]
    edges = np.arange(int(hi[0] * inv_h) + 1) / inv_h  # points on, and one ulp beside, cell edges
    e = rng.choice(edges, size=(m, 2))
    pts += [e, np.nextafter(e, np.inf), np.nextafter(e, -np.inf), np.column_stack([e[:, 0], rng.uniform(lo[1], hi[1], m)])]
    pts = np.concatenate(pts)
    pts = pts[np.all((pts >= lo) & (pts <= hi), axis=1)]
    full = np.concatenate([np.all((p[:, 0, None] - obstacles[:, 0]) ** 2 + (p[:, 1, None] - obstacles[:, 1]) ** 2
                                  >= (obstacles[:, 2] + c) ** 2, axis=1) for p in np.array_split(pts, 20)])
    assert 0.05 < full.mean() < 0.95
    np.testing.assert_array_equal(grid_verdicts(grid, pts), full)



def test_bucket_grid_keeps_obstacles_that_reach_a_cell_by_a_hair():
    """Circles whose inflated disk pokes 1e-13..1e-11 into a neighbouring cell (across an edge or
    a corner): a point one ulp inside the cell and inside the disk must still see the circle."""
    s = load_scenario("generated-1000")
    c, r = s.episode.spawn_clearance, 1.5
    lo, hi = spawn_area(s)
    reach = r + c
    rng = np.random.default_rng(3)
    probe = np.column_stack([rng.uniform(lo, hi, size=(300, 2)), np.full(300, r)])
    inv_h = build_grid(probe, c, lo, hi)[1]  # same radii, so the same cell size below
    h = 1.0 / inv_h
    rows, pts = [], []
    for k in range(300):
        i, j = rng.integers(4, int(hi[0] * inv_h) - 4, size=2)
        ex, ey = i * h, j * h
        poke = rng.choice([1e-13, 1e-12, 1e-11])
        if k % 2:  # across the edge x = ex, from the left
            cx, cy = ex - reach + poke, ey + rng.uniform(0.2, 0.8) * h
            pts += [(np.nextafter(ex, v), cy) for v in (np.inf, -np.inf)] + [(ex, cy)]
        else:  # across the corner (ex, ey), from below left
            cx, cy = ex - reach / np.sqrt(2) + poke, ey - reach / np.sqrt(2) + poke
            pts += [(np.nextafter(ex, u), np.nextafter(ey, v)) for u in (np.inf, -np.inf) for v in (np.inf, -np.inf)]
        rows.append((cx, cy, r))
    obstacles, pts = np.array(rows), np.array(pts)
    grid = build_grid(obstacles, c, lo, hi)
    assert grid[1] == inv_h
    d2 = (pts[:, 0, None] - obstacles[:, 0]) ** 2 + (pts[:, 1, None] - obstacles[:, 1]) ** 2
    blocked_by = d2 < (obstacles[:, 2] + c) ** 2
    assert blocked_by.any(axis=1).mean() > 0.3
    for p, o in zip(*np.nonzero(blocked_by)):
        entry = (obstacles[o, 0], obstacles[o, 1], (obstacles[o, 2] + c) ** 2)
        assert entry in cell_of(grid, *pts[p].tolist()), (p, o)
    np.testing.assert_array_equal(grid_verdicts(grid, pts), ~blocked_by.any(axis=1))
