"""The fast path (uavsim.chipmunk) changes speed only: fast and plain give identical episodes."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

import uavsim.chipmunk as chipmunk
from uavsim.env import PursuitEnv
from uavsim.world import OBSTACLE_FILTER, World

PER_EPISODE = {"generator": {"count": 150, "radius_min": 2, "radius_max": 8, "seed": 3, "per_episode": True}}
CASES = {"simple": ("simple", {}), "complex": ("complex", {}), "generated-1000": ("generated-1000", {}),
         "noise": ("complex", {"noise": True}), "walls": ("complex-walls", {}),
         "per-episode": ("simple", PER_EPISODE)}


def episodes(scenario, overrides, steps=600, seed=21):
    """Everything an env returns over several episodes, under random actions."""
    actions = np.random.default_rng(4).uniform(-1, 1, (steps, 2)).astype(np.float32)
    env = PursuitEnv(scenario, **overrides)
    obs, info = env.reset(seed=seed)
    out = [(obs.tobytes(), None, info["pursuer"], info["evader"], info["lidar"].tobytes(), None)]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs.tobytes(), repr(r), info["pursuer"], info["evader"], info["lidar"].tobytes(),
                    (info["outcome"], sorted(info["reward_terms"].items()))))
        if term or trunc:
            obs, info = env.reset()
            out.append((obs.tobytes(), None, info["pursuer"], info["evader"], info["lidar"].tobytes(), None))
    return out


@pytest.mark.parametrize("case", list(CASES))
def test_fast_and_plain_paths_give_bit_identical_episodes(case, monkeypatch):
    scenario, overrides = CASES[case]
    monkeypatch.setattr(chipmunk, "FAST", True)
    fast = episodes(scenario, overrides)
    monkeypatch.setattr(chipmunk, "FAST", False)
    plain = episodes(scenario, overrides)
    assert len(fast) == len(plain) and fast == plain


def test_plain_path_uses_no_private_call_and_no_cache(monkeypatch):
    monkeypatch.setattr(chipmunk, "FAST", False)
    env = PursuitEnv("generated-1000")
    env.reset(seed=0)
    env.reset(seed=1)
    u = env.unwrapped
    assert u._pursuer.body._cp is None and u._evader.body._cp is None and u._lidar._fan._raw is None
    assert u._world._swept._raw is None
    assert u._pursuer.clearance.may_be_nearer(-1e300) and u._pursuer.clearance.may_be_within(-1e300)
    assert not u._evader.motion.nearby._cells
    assert chipmunk.spawn_grid(u.obstacles, 5.0, (5.0, 5.0, 295.0, 295.0)) is None


def test_fast_path_is_on_by_default_and_uses_the_direct_calls():
    assert chipmunk.FAST and chipmunk.RAW_AVAILABLE
    env = PursuitEnv("generated-1000")
    env.reset(seed=0)
    u = env.unwrapped
    assert u._pursuer.body._cp is not None and u._lidar._fan._raw is not None and u._world._swept._raw is not None
    env.step(np.zeros(2, np.float32))
    assert u._evader.motion.nearby._cells  # the evader's cells were cached


@pytest.mark.parametrize("value, expected", [("0", False), ("off", False), ("False", False), ("1", True), ("", True)])
def test_the_switch_reads_uavsim_fast(value, expected):
    env = dict(os.environ, UAVSIM_FAST=value)
    out = subprocess.run([sys.executable, "-c", "import uavsim.chipmunk as c; print(c.FAST)"], env=env,
                         capture_output=True, text=True, check=True).stdout.strip()
    assert out == str(expected)


def test_clearance_bounds_hold_along_a_walk():
    rng = np.random.default_rng(0)
    obstacles = np.column_stack([rng.uniform(0, 300, 200), rng.uniform(0, 300, 200), rng.uniform(1, 4, 200)])
    world = World(obstacles, 300.0, 300.0, 1.0, 1.0)
    clear = chipmunk.Clearance(world.space, OBSTACLE_FILTER, 30.0)
    x, y = 150.0, 150.0
    clear.refresh(x, y)
    for _ in range(2000):
        step = rng.uniform(0, 2)
        a = rng.uniform(0, 2 * np.pi)
        x, y = float(np.clip(x + step * np.cos(a), 0, 300)), float(np.clip(y + step * np.sin(a), 0, 300))
        clear.moved(x, y, step, 15.0, 15.0)
        true = (np.hypot(obstacles[:, 0] - x, obstacles[:, 1] - y) - obstacles[:, 2]).min()
        assert clear.bound <= true + 1e-9 and (clear.upper >= true - 1e-9)


def test_nearby_obstacles_fast_and_plain_are_supersets_of_the_true_sets():
    rng = np.random.default_rng(1)
    obstacles = np.column_stack([rng.uniform(0, 300, 500), rng.uniform(0, 300, 500), rng.uniform(1, 3, 500)])
    world = World(obstacles, 300.0, 300.0, 1.0, 1.0)
    fast = chipmunk.NearbyObstacles(obstacles, world.obstacles_near, 15.0, 2.5, fast=True)
    plain = chipmunk.NearbyObstacles(obstacles, world.obstacles_near, 15.0, 2.5, fast=False)
    for x, y in rng.uniform(0, 300, (300, 2)).tolist():
        surface = np.hypot(obstacles[:, 0] - x, obstacles[:, 1] - y) - obstacles[:, 2]
        for near in (fast, plain):
            sensed, touch = near.around(x, y)
            assert {(cx, cy) for cx, cy, _ in sensed} >= {tuple(o[:2]) for o in obstacles[surface <= 15.0].tolist()}
            assert {(cx, cy) for cx, cy, _ in touch} >= {tuple(o[:2]) for o in obstacles[surface <= 2.5].tolist()}
