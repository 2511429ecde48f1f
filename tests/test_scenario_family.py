"""Map families: ``obstacle_layouts`` (several fixed maps, one drawn per episode) and the family
built from map files (``load_scenario([...])``, ``uavsim train --scenario a.json b.json``)."""
from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import uavsim  # noqa: F401  (registers the env)
from uavsim.geometry import obstacles_array
from uavsim.scenario import (
    ScenarioError,
    episode_obstacles,
    load_scenario,
    scenario_hash,
    scenario_to_dict,
    varies_per_episode,
)
from uavsim.scenario.loading import family_document

A = [{"x": 50, "y": 50, "radius": 10}]
B = [{"x": 200, "y": 100, "radius": 20}, {"x": 100, "y": 220, "radius": 15}]


def error(source) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        load_scenario(source)
    return info.value


def test_layouts_are_drawn_uniformly_with_one_integers_call():
    s = load_scenario({"obstacle_layouts": [{"name": "a", "obstacles": A}, {"name": "b", "obstacles": B}]})
    assert varies_per_episode(s) and s.obstacles == () and [m.name for m in s.layouts] == ["a", "b"]
    for seed in range(30):
        pick = int(np.random.default_rng(seed).integers(2))
        expected = [[o["x"], o["y"], o["radius"]] for o in (A, B)[pick]]
        assert episode_obstacles(s, np.random.default_rng(seed)).tolist() == expected
    drawn = [len(episode_obstacles(s, np.random.default_rng(seed))) for seed in range(400)]
    assert 150 < drawn.count(1) < 250  # binomial(400, 1/2): 200 +- 5 sd


def test_the_env_flies_each_layout_and_a_seed_fixes_the_episode():
    env = gym.make("uavsim/Pursuit-v0", scenario={"obstacle_layouts": [{"obstacles": A}, {"obstacles": B}]})
    seen = set()
    for seed in range(12):
        obs, info = env.reset(seed=seed)
        pick = int(np.random.default_rng(seed).integers(2))  # reset's first draw from np_random
        assert len(env.unwrapped.obstacles) == (1, 2)[pick]
        seen.add(len(env.unwrapped.obstacles))
        again, _ = env.reset(seed=seed)
        np.testing.assert_array_equal(obs, again)
    assert seen == {1, 2}


def test_layout_errors_name_the_layout():
    err = error({"obstacle_layouts": [{"obstacles": A}, {"obstacles": [{"x": 295, "y": 50, "radius": 10}]}]})
    assert err.path == "obstacle_layouts[1].obstacles[0]" and "right wall" in err.problem
    err = error({"obstacles": A, "obstacle_layouts": [{"obstacles": B}]})
    assert err.path == "obstacle_layouts" and "give either obstacles or obstacle_layouts, not both" in err.problem
    err = error({"obstacle_layouts": []})
    assert err.path == "obstacle_layouts"
    # a layout that leaves no free start is refused, by its index (radius-25 circles every 25 units tile the arena)
    tiles = [{"x": x, "y": y, "radius": 25} for x in range(25, 276, 25) for y in range(25, 276, 25)]
    err = error({"obstacle_layouts": [{"obstacles": A}, {"name": "full", "obstacles": tiles}]})
    assert err.path == "obstacle_layouts[1].obstacles" and "no valid spawn exists in layout 1 (full)" in err.problem


def test_family_of_files_shares_everything_but_the_obstacles(tmp_path):
    s = load_scenario(["simple", "complex"])
    assert s.name == "simple+complex" and [m.name for m in s.layouts] == ["simple", "complex"]
    assert obstacles_array(s.layouts[1].obstacles).tolist() == obstacles_array(load_scenario("complex")).tolist()
    assert s.reward == load_scenario("simple").reward and s.lidar == load_scenario("simple").lidar
    back = load_scenario(scenario_to_dict(s))  # what a run stores, loaded back
    assert back.layouts == s.layouts and scenario_hash(back) == scenario_hash(s)
    assert load_scenario(["simple"]) == load_scenario("simple")  # one map is just that map
    mine = tmp_path / "mine.json"
    mine.write_text(json.dumps({"obstacles": A}))
    assert family_document(["simple", str(mine)])["obstacle_layouts"][1] == {"name": "mine", "obstacles": A}


def test_family_of_files_refuses_maps_that_differ_beyond_obstacles(tmp_path):
    err = error(["simple", "simple-kT30"])
    assert err.path == "reward.k_T" and "is 30.0 here but 10.0 in" in err.problem and "simple.json" in err.problem
    per = tmp_path / "per.json"
    per.write_text(json.dumps({"obstacle_generator": {"count": 3, "radius_min": 5, "radius_max": 9, "per_episode": True}}))
    err = error(["simple", str(per)])
    assert err.path == "obstacle_generator.per_episode" and str(per) in str(err)
    with pytest.raises(ScenarioError, match="at least one map"):
        family_document([])
