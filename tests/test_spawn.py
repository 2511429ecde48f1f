"""Spawn sampling: constraints against independent distance computations, determinism, bounds."""
from __future__ import annotations

import time

import numpy as np
import pytest

from uavsim.scenario import ScenarioError, episode_obstacles, load_scenario, obstacles_array
from uavsim.spawn import BATCH, sample_spawns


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


def test_sampling_is_fast():
    s = load_scenario("simple")
    obstacles, rng = obstacles_array(s), np.random.default_rng(0)
    n = 2000
    start = time.perf_counter()
    for _ in range(n):
        sample_spawns(s, obstacles, rng)
    per_call = (time.perf_counter() - start) / n
    assert per_call < 300e-6, f"{per_call * 1e6:.0f} us per call"
