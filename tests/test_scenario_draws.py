"""Per-episode obstacle draws near the packing limit, and ScenarioError crossing process bounds."""
from __future__ import annotations

import copy
import dataclasses
import pickle

import numpy as np
import pytest

from uavsim import params as P
from uavsim.scenario import ScenarioError, draw_obstacles, load_scenario
from uavsim.scenario.generator import EPISODE_DRAW_ATTEMPTS, episode_obstacles


def _family(count: int, count_max: int | None = None, width: float = 100.0):
    return load_scenario({"name": "dense", "arena": {"width": width, "height": width},
                          "obstacle_generator": {"count": count, "count_max": count_max, "radius_min": 10,
                                                 "radius_max": 12, "per_episode": True, "allow_overlap": False}}
                         if count_max is not None else
                         {"name": "dense", "arena": {"width": width, "height": width},
                          "obstacle_generator": {"count": count, "radius_min": 10, "radius_max": 12,
                                                 "per_episode": True, "allow_overlap": False}})


def _first_draw_fails(gen, arena, seed) -> bool:
    try:
        draw_obstacles(gen, arena, np.random.default_rng(seed))
    except ScenarioError:
        return True
    return False


def test_an_episode_whose_first_draw_fails_gets_the_same_count_from_a_later_draw():
    sc = _family(12)  # 12 circles of radius 10-12 in 100 x 100: several draws in 40 fail
    failing = [s for s in range(40) if _first_draw_fails(sc.generator, sc.arena, s)]
    assert failing, "the setting must make some first draws fail"
    for s in failing[:3]:
        obs = episode_obstacles(sc, np.random.default_rng(s))
        assert obs.shape == (12, 3)
        gaps = np.hypot(*(obs[:, None, :2] - obs[None, :, :2]).transpose(2, 0, 1)) - obs[:, None, 2] - obs[None, :, 2]
        assert (gaps[~np.eye(12, dtype=bool)] >= 0).all()  # still non-overlapping
        assert np.array_equal(obs, episode_obstacles(sc, np.random.default_rng(s)))  # same seed, same map


def test_an_episode_whose_first_draw_succeeds_is_the_plain_draw():
    """Where no draw fails, the episode's map is draw_obstacles' map: runs recorded before the
    retry existed replay unchanged."""
    for sc in (_family(12), _family(3, 12)):
        for s in range(12):
            if not _first_draw_fails(sc.generator, sc.arena, s):
                expected = draw_obstacles(sc.generator, sc.arena, np.random.default_rng(s))
                assert np.array_equal(episode_obstacles(sc, np.random.default_rng(s)), expected)


def test_a_count_that_never_fits_names_the_map_and_the_draws():
    sc = _family(12)
    sc = dataclasses.replace(sc, generator=dataclasses.replace(sc.generator, count=40))
    with pytest.raises(ScenarioError, match=rf"dense.*{EPISODE_DRAW_ATTEMPTS} draws of 40 circles failed"):
        episode_obstacles(sc, np.random.default_rng(0))


@pytest.mark.parametrize("clone", [copy.copy, lambda e: pickle.loads(pickle.dumps(e))])
def test_scenario_error_survives_copy_and_pickle(clone):
    """Ray Tune copies a trial's exception to report it; the copy must keep its three parts."""
    err = ScenarioError("maps/a.json", "obstacles[3]", "radius must be > 0")
    back = clone(err)
    assert (back.source, back.path, back.problem, str(back)) == (err.source, err.path, err.problem, str(err))
