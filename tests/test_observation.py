"""ObservationLayout: the 11 + n entries' names, indices and bounds, and the env's use of them."""
from __future__ import annotations

import math

import numpy as np
import pytest

from uavsim.env import PursuitEnv
from uavsim.observation import ObservationLayout
from uavsim.scenario import load_scenario


def test_default_layout_has_twenty_named_entries_in_the_papers_order():
    layout = ObservationLayout.for_scenario(load_scenario("simple"))
    assert layout.size == 20 == len(layout.names) == len(set(layout.names))
    assert layout.names[:8] == ("pursuer_x", "pursuer_y", "pursuer_heading", "pursuer_speed",
                                "evader_x", "evader_y", "evader_heading", "evader_speed")
    assert layout.names[layout.rays] == tuple(f"ray_{i}" for i in range(1, 10))
    assert (layout.bearing, layout.distance, layout.alpha) == (17, 18, 19) == tuple(
        layout.index(n) for n in ("bearing", "distance", "alpha"))
    assert layout.names[layout.pursuer_xy] == ("pursuer_x", "pursuer_y")
    assert layout.high[layout.evader_speed] == np.float32(math.hypot(1, 1) / 2)
    with pytest.raises(KeyError, match="no observation entry 'nope'"):
        layout.index("nope")


def test_layout_follows_the_ray_count():
    layout = ObservationLayout.for_scenario(load_scenario("simple", n_rays=5))
    assert layout.size == 16 and layout.rays == slice(8, 13) and layout.alpha == 15


def test_env_space_and_observations_come_from_the_layout():
    env = PursuitEnv("complex", noise=True)
    layout = env.layout
    np.testing.assert_array_equal(env.observation_space.low, layout.low)
    np.testing.assert_array_equal(env.observation_space.high, layout.high)
    obs, info = env.reset(seed=3)
    named = layout.as_dict(obs)
    x, y, v, theta = info["pursuer"]
    assert named["pursuer_x"] == np.float32(x / 300) and named["pursuer_speed"] == np.float32(v / 2)
    assert named["pursuer_heading"] == np.float32(theta / math.pi - 1)
    ex, ey = info["evader"][:2]
    assert named["distance"] == np.float32(math.hypot(ex - x, ey - y) / math.hypot(300, 300))
    assert layout.noise_sigma == 0.05


def test_layout_is_immutable():
    layout = ObservationLayout.for_scenario(load_scenario("simple"))
    with pytest.raises(Exception):
        layout.n_rays = 3
    with pytest.raises(ValueError):
        layout.low[0] = 5.0
