"""Lidar: Pymunk rays against an independent analytic ray-circle intersection."""
from __future__ import annotations

import math

import numpy as np
import pytest

from uavsim.env import PursuitEnv
from uavsim.lidar import Lidar, forward_index, ray_offsets
from uavsim.params import LidarParams
from uavsim.chipmunk import RAW_AVAILABLE, Clearance
from uavsim.world import OBSTACLE_FILTER, World

R_CAP = 15.0


def analytic_rays(x, y, theta, offsets, obstacles, r_cap=R_CAP):
    """First intersection of each ray with any circle: solve |s + t u - c| = r for the smallest
    t in [0, r_cap]; a start inside a circle gives 0; no intersection gives r_cap."""
    obs = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    fx, fy, r = x - obs[:, 0], y - obs[:, 1], obs[:, 2]
    c = fx * fx + fy * fy - r * r
    if np.any(c <= 0.0):
        return [0.0] * len(offsets)
    out = []
    for off in offsets:
        ux, uy = math.cos(theta + off), math.sin(theta + off)
        b = fx * ux + fy * uy
        disc = b * b - c
        ok = disc >= 0.0
        t = -b[ok] - np.sqrt(disc[ok])
        t = t[(t >= 0.0) & (t <= r_cap)]
        out.append(float(t.min()) if len(t) else r_cap)
    return out


def make_world(obstacles, width=300.0, height=300.0):
    return World(np.asarray(obstacles, dtype=float).reshape(-1, 3), width, height, 1.0, 1.0)


def clearance_at(world, x, y, shape_filter=OBSTACLE_FILTER, fast=True):
    clear = Clearance(world.space, shape_filter, 40.0, fast=fast)
    clear.refresh(x, y)
    return clear


def random_layout(rng, n, r_lo=2.0, r_hi=20.0):
    r = rng.uniform(r_lo, r_hi, n)
    return np.column_stack([rng.uniform(r, 300 - r), rng.uniform(r, 300 - r), r])


@pytest.mark.parametrize("seed", range(40))
def test_rays_match_analytic_intersection_on_random_layouts(seed):
    rng = np.random.default_rng(seed)
    obstacles = random_layout(rng, int(rng.integers(1, 60)))
    world = make_world(obstacles)
    lidar = Lidar(world, LidarParams())
    public = Lidar(world, LidarParams(), fast=False)
    hits = 0
    for _ in range(50):
        # poses near obstacles so that most rays hit something
        cx, cy, r = obstacles[rng.integers(len(obstacles))]
        a = rng.uniform(0, 2 * math.pi)
        dist = r + rng.uniform(-0.5, 12.0)
        x, y, theta = cx + dist * math.cos(a), cy + dist * math.sin(a), rng.uniform(0, 2 * math.pi)
        expected = analytic_rays(x, y, theta, lidar.offsets, obstacles)
        got = lidar.cast(x, y, theta)
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)
        clear = clearance_at(world, x, y)
        assert lidar.scan(x, y, theta, clear) == got  # the clearance shortcut changes nothing
        assert public.cast(x, y, theta) == got  # Space.segment_query_first gives the same numbers
        d = world.space.point_query_nearest((x, y), 40.0, OBSTACLE_FILTER)
        assert clear.nearest_surface(x, y, 40.0) == (None if d is None else d.distance)
        assert clearance_at(world, x, y, fast=False).nearest_surface(x, y, 40.0) == (None if d is None else d.distance)
        hits += sum(d < R_CAP for d in got)
    assert hits >= 50  # the comparison covered many real hits


def test_raw_chipmunk_queries_are_available():
    assert RAW_AVAILABLE  # else the public API is used: correct, only slower (docs/BENCHMARK_ENV.md)


def test_no_hit_reads_exactly_the_range():
    world = make_world([(250.0, 250.0, 10.0)])
    lidar = Lidar(world, LidarParams())
    for theta in np.linspace(0, 2 * math.pi, 17):
        assert lidar.cast(50.0, 50.0, float(theta)) == [R_CAP] * 9
        assert lidar.scan(50.0, 50.0, float(theta), clearance_at(world, 50.0, 50.0)) == [R_CAP] * 9
    # an obstacle just beyond the range in front of ray 5
    world = make_world([(100.0 + R_CAP + 3.0 + 1e-6, 100.0, 3.0)])
    assert Lidar(world, LidarParams()).cast(100.0, 100.0, 0.0) == [R_CAP] * 9


def test_rays_never_see_either_uav():
    env = PursuitEnv("simple", obstacles=[(280.0, 280.0, 5.0)])
    env.reset(seed=0)
    # the evader right in front of the pursuer, 3 units ahead, and the pursuer's own disk
    env.unwrapped.set_state(pursuer=(100.0, 100.0, 1.0, 0.0), evader=(103.0, 100.0, 0.0, 0.0))
    world = env.unwrapped._world
    assert env.unwrapped._lidar.cast(100.0, 100.0, 0.0) == [R_CAP] * 9
    _, _, _, _, info = env.step(np.zeros(2, np.float32))
    assert info["lidar"].tolist() == [R_CAP] * 9
    # the UAV shapes really are in the space at those positions
    assert world.pursuer_shape.bb.contains_vect(world.pursuer_body.position)
    assert world.evader_shape.point_query(world.evader_body.position).distance < 0


def test_ray_starting_inside_an_obstacle_reads_zero():
    world = make_world([(100.0, 100.0, 10.0)])
    lidar = Lidar(world, LidarParams())
    assert lidar.cast(103.0, 98.0, 1.0) == [0.0] * 9
    assert lidar.scan(103.0, 98.0, 1.0, clearance_at(world, 103.0, 98.0)) == [0.0] * 9


def test_default_layout_is_evenly_around_with_ray_5_along_the_heading():
    offsets = ray_offsets(LidarParams())
    assert len(offsets) == 9 and forward_index(LidarParams()) == 4
    for i, off in enumerate(offsets, start=1):
        assert off == pytest.approx((i - 5) * 2 * math.pi / 9)
    assert offsets[4] == 0.0
    narrow = ray_offsets(LidarParams(fov_deg=180.0))
    assert narrow[0] == pytest.approx(-math.pi / 2) and narrow[-1] == pytest.approx(math.pi / 2)
    assert narrow[4] == pytest.approx(0.0)


def test_ray_5_measures_along_the_heading():
    world = make_world([(110.0, 100.0, 2.0)])
    lidar = Lidar(world, LidarParams())
    d = lidar.cast(100.0, 100.0, 0.0)
    assert d[4] == pytest.approx(8.0, abs=1e-12)
    assert [v for i, v in enumerate(d) if i != 4] == [R_CAP] * 8


def test_walls_are_seen_only_with_detect_walls():
    world = make_world([])
    assert Lidar(world, LidarParams()).cast(5.0, 150.0, math.pi) == [R_CAP] * 9
    seeing = Lidar(world, LidarParams(detect_walls=True))
    d = seeing.scan(5.0, 150.0, math.pi, clearance_at(world, 5.0, 150.0))
    assert d[4] == pytest.approx(5.0, abs=1e-12)


@pytest.mark.parametrize("scenario", ["simple", "generated-1000"])
def test_env_lidar_equals_full_casting_along_random_runs(scenario):
    env = PursuitEnv(scenario)
    env.reset(seed=3)
    u = env.unwrapped
    rng = np.random.default_rng(0)
    for _ in range(600):
        _, _, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        x, y, _, theta = info["pursuer"]
        assert info["lidar"].tolist() == u._lidar.cast(x, y, theta)
        expected = analytic_rays(x, y, theta, u._lidar.offsets, u.obstacles)
        np.testing.assert_allclose(info["lidar"], expected, rtol=0, atol=1e-9)
        if term or trunc:
            env.reset()
