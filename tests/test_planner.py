"""The planning pursuer (uavsim/planner.py): its free space against analytic geometry, and its
flights through env.step against the outcomes a map-knowing pursuer must reach."""
from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import uavsim  # noqa: F401  (registers the env)
from uavsim.planner import PlannerPolicy, fly_episode, free_space, segment_gap, spawn_regions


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


def test_a_gap_the_coarse_grid_calls_shut_is_flown_on_the_fine_grid():
    """Gaps of 2.3: open for a disk of radius 1 (2.3 > 2), shut for the coarse grid's 0.3 to
    spare (2.3 < 2.6); the planner must go on on the fine grid and catch through one."""
    ys = [10.0 + k * 22.3 for k in range(5)]  # touching the bottom and the top wall: only the gaps are open
    doc = {"name": "narrow", "arena": {"width": 100, "height": ys[-1] + 10.0},
           "obstacles": [{"x": 50.0, "y": y, "radius": 10.0} for y in ys],
           "pursuer": {"spawn": {"x": 15.0, "y": ys[1], "heading": 0.0}},
           "evader": {"spawn": {"x": 85.0, "y": ys[1]}}}
    env = gym.make("uavsim/Pursuit-v0", scenario=doc)
    planner = PlannerPolicy(env.unwrapped.scenario)
    result = fly_episode(env, planner, seed=0)
    assert planner._fine and result["outcome"] == "captured"


def test_spawn_regions_finds_a_pocket_that_only_a_small_patch_reaches():
    """A box of four circles whose surface gaps (1.6) shut a disk of radius 1 in, around a patch
    spawnable at clearance 5: two regions, the pocket's cells a small share."""
    r, c = 10.0, 50.0
    off = r + 0.8  # neighbours' surfaces 1.6 apart: 2 * off - 2 r
    box = [[c - off, c - off, r], [c + off, c - off, r], [c - off, c + off, r], [c + off, c + off, r]]
    # the centre of the box is sqrt(2) off - r = 5.27 from each surface: a spawnable patch
    n, largest = spawn_regions(np.array(box), 100, 100, 1.0, 5.0)
    assert n == 2 and 0.95 < largest < 1.0
    open_box = [[c - off - 1.0, c - off, r], [c + off + 1.0, c - off, r], [c - off - 1.0, c + off, r],
                [c + off + 1.0, c + off, r]]  # side gaps of 3.6: open
    assert spawn_regions(np.array(open_box), 100, 100, 1.0, 5.0)[0] == 1


def test_the_suite_layout_with_a_shut_pocket_is_seen_as_two_regions():
    """The density suite's 66-circle draw of seed 10010: a pocket at the top-left corner whose
    narrowest exit, between two circles, leaves 0.83 on each side of a disk of radius 1, and whose
    circles come within 0.17 and 0.35 of the walls; a spawn near (26.5, 294.5) lies inside."""
    from uavsim.app.density.suite import SuiteSpec, draw

    obs = draw(SuiteSpec(), 66, 10010)
    n, largest = spawn_regions(obs, 300, 300, 1.0, 5.0)
    assert n == 2 and largest > 0.99
    space = free_space(obs, 300, 300, 1.0, resolution=0.5, wall_margin=0.0)
    inside, outside = space.node(26.5, 294.5), space.node(150.0, 150.0)
    assert space.labels[inside] != space.labels[outside]
