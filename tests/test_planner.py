"""The planning pursuer (uavsim/planner.py): its free space against analytic geometry, and its
flights through env.step against the outcomes a map-knowing pursuer must reach."""
from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import uavsim  # noqa: F401  (registers the env)
from uavsim.planner import PlannerPolicy, fly_episode, free_space, segment_gap


def _wall(gap: float, r: float = 10.0, x: float = 50.0, height: float = 100.0) -> np.ndarray:
    """Circles of radius r stacked along x = const from y = -r to past the top, each pair of
    neighbours ``gap`` apart surface to surface, and the first and last beyond the walls: a
    wall across the arena whose only openings are the gaps."""
    ys = np.arange(-r, height + 2 * r + gap, 2 * r + gap)
    return np.array([[x, y, r] for y in ys])


def test_free_cells_are_exactly_those_clear_of_the_inflated_disk():
    obs = np.array([[50.0, 50.0, 10.0]])
    fs = free_space(obs, 100, 100, 1.0, resolution=1.0, wall_margin=0.0)
    gx, gy = np.meshgrid(fs.xs, fs.ys)
    expected = np.hypot(gx - 50.0, gy - 50.0) >= 11.0
    assert np.array_equal(fs.free, expected)


def test_every_edge_keeps_the_clearance_along_its_whole_segment():
    obs = np.array([[30.0, 30.0, 8.0], [60.0, 45.0, 12.0], [42.0, 70.0, 5.0]])
    fs = free_space(obs, 100, 100, 1.5, resolution=1.0, wall_margin=0.0)
    coo = fs.graph.tocoo()
    nx = len(fs.xs)
    for a, b in zip(coo.row[::7], coo.col[::7]):  # a sample of the edges
        (x0, y0), (x1, y1) = fs.point(a), fs.point(b)
        assert abs(x1 - x0) <= 1.0 + 1e-9 and abs(y1 - y0) <= 1.0 + 1e-9  # neighbours only
        # the closest point of the segment to each centre, by dense sampling (independent of the code's projection)
        t = np.linspace(0.0, 1.0, 201)[:, None]
        pts = np.array([x0, y0]) + t * np.array([x1 - x0, y1 - y0])
        d = np.hypot(pts[:, None, 0] - obs[None, :, 0], pts[:, None, 1] - obs[None, :, 1]) - obs[None, :, 2]
        assert d.min() >= 1.5 - 1e-6, (a, b, nx)


@pytest.mark.parametrize("gap, components", [(1.6, 2), (3.0, 1)])
def test_a_gap_narrower_than_the_disk_splits_the_free_space(gap, components):
    """A wall of circles across the arena: gaps of 1.6 (< 2 radii) shut it, gaps of 3.0 do not."""
    fs = free_space(_wall(gap), 100, 100, 1.0, resolution=0.25, wall_margin=0.0)
    labels = fs.labels[fs.free.ravel()]
    assert len(np.unique(labels)) == components
    left, right = fs.node(10.0, 50.0), fs.node(90.0, 50.0)
    assert (fs.labels[left] == fs.labels[right]) == (components == 1)


def test_segment_gap_is_the_distance_to_the_nearest_surface():
    obs = np.array([[0.0, 5.0, 2.0], [10.0, -4.0, 1.0]])
    assert segment_gap(-10.0, 0.0, 10.0, 0.0, obs) == pytest.approx(3.0)  # 5 - 2 from the first circle
    assert segment_gap(-10.0, 0.0, -5.0, 0.0, obs) == pytest.approx(math.hypot(5.0, 5.0) - 2.0)
    assert segment_gap(0.0, 0.0, 1.0, 0.0, np.zeros((0, 3))) == math.inf


def _fly(scenario, seeds):
    env = gym.make("uavsim/Pursuit-v0", scenario=scenario)
    planner = PlannerPolicy(env.unwrapped.scenario)
    return [fly_episode(env, planner, seed=s) for s in seeds]


@pytest.mark.parametrize("scenario", ["simple", "complex"])
def test_the_planner_catches_the_evader_on_the_papers_maps(scenario):
    results = _fly(scenario, range(12345, 12355))
    assert [r["outcome"] for r in results] == ["captured"] * 10
    assert max(r["steps"] for r in results) < 500


def test_the_planner_catches_through_a_dense_map_where_the_straight_line_is_blocked():
    """The wall of circles with 4-unit gaps between the pursuer's and the evader's sides: the
    straight line is blocked for most starts, so a catch needs a planned way through a gap."""
    doc = {"name": "wall", "arena": {"width": 100, "height": 100},
           "obstacles": [{"x": x, "y": y, "radius": r} for x, y, r in _wall(4.0) if 0 <= y <= 100],
           "pursuer": {"spawn": {"x": 15.0, "y": 38.0, "heading": 0.0}},
           "evader": {"spawn": {"x": 85.0, "y": 38.0}}}
    results = _fly(doc, range(3))
    assert [r["outcome"] for r in results] == ["captured"] * 3


def test_act_needs_reset_first():
    env = gym.make("uavsim/Pursuit-v0", scenario="simple")
    _, info = env.reset(seed=0)
    planner = PlannerPolicy(env.unwrapped.scenario)
    with pytest.raises(RuntimeError, match="reset"):
        planner.act(info)
