"""Pursuer Eq. 7, evader Eq. 8 / 9 and the evader invariant (never in an obstacle, never out)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from uavsim.dynamics import Evader, EvaderMotion, Pursuer, pursuer_command
from uavsim.env import PursuitEnv
from uavsim.params import ArenaParams, EvaderParams, PursuerParams
from uavsim.scenario import draw_obstacles, load_scenario
from uavsim.world import World

ZERO = np.zeros(2, np.float32)


class EvaderState:
    """What ``EvaderMotion.step`` reads and writes: x, y, vx, vy."""

    def __init__(self, x, y, vx, vy):
        self.x, self.y, self.vx, self.vy = x, y, vx, vy


def test_pursuer_eq7_by_hand():
    p = PursuerParams()
    v, theta = pursuer_command(1.0, 0.3, 0.5, -0.4, p)
    assert (v, theta) == (pytest.approx(1.0 - 0.4 * 0.5, abs=1e-15), pytest.approx(0.3 + 0.5 * math.pi / 6, abs=1e-15))


def test_pursuer_speed_is_clipped_and_heading_wraps():
    p = PursuerParams()
    v, theta = pursuer_command(1.9, 2 * math.pi - 0.1, 1.0, 1.0, p)
    assert v == 2.0
    assert theta == pytest.approx(math.pi / 6 - 0.1)
    v, theta = pursuer_command(0.2, 0.05, -1.0, -1.0, p)
    assert v == 0.0
    assert 0.0 <= theta < 2 * math.pi and theta == pytest.approx(2 * math.pi + 0.05 - math.pi / 6)


def test_pursuer_entity_moves_its_body_by_eq7_and_reads_the_position_back():
    world = World(np.zeros((0, 3)), 300.0, 300.0, 1.0, 1.0)
    p = Pursuer(PursuerParams(), world, 15.0)
    p.place(10.0, 20.0, 1.0, 0.3 + 2 * math.pi)
    assert p.state() == (10.0, 20.0, 1.0, 0.3 + 2 * math.pi - 2 * math.pi) and tuple(world.pursuer_body.velocity) == (0, 0)
    p.steer(0.5, -0.4)
    assert (p.v, p.theta) == pursuer_command(1.0, (0.3 + 2 * math.pi) % (2 * math.pi), 0.5, -0.4, PursuerParams())
    world.step()
    assert (p.x, p.y) == (10.0, 20.0)  # not yet read back
    p.moved()
    assert (p.x, p.y) == (10.0 + p.v * math.cos(p.theta), 20.0 + p.v * math.sin(p.theta))
    assert (p.x, p.y) == tuple(world.pursuer_body.position)


def test_env_pursuer_follows_eq7_and_pymunk_agrees():
    env = PursuitEnv("simple", obstacles=[])
    env.reset(seed=0)
    u = env.unwrapped
    u.set_state(pursuer=(150.0, 150.0, 1.0, 1.0), evader=(30.0, 30.0, 0.5, 0.5))
    rng = np.random.default_rng(1)
    x, y, v, th = 150.0, 150.0, 1.0, 1.0
    for _ in range(40):
        a = rng.uniform(-1, 1, 2)
        _, _, term, _, info = env.step(a.astype(np.float32))
        lt, lv = (float(c) for c in a.astype(np.float32))
        v = min(max(v + lv * 0.5, 0.0), 2.0)
        th = (th + lt * (math.pi / 6)) % (2 * math.pi)
        x, y = x + v * math.cos(th), y + v * math.sin(th)
        assert info["pursuer"] == (x, y, v, th)
        assert tuple(u._world.pursuer_body.position) == (x, y)
        assert tuple(u._world.evader_body.position) == info["evader"][:2]
        if term:
            break


def _motion(obstacles, **evader):
    world = World(np.asarray(obstacles, float).reshape(-1, 3), 300.0, 300.0, 1.0, 1.0)
    return world, EvaderMotion(world, EvaderParams(**evader), ArenaParams())


def _evader(obstacles, **evader):
    world = World(np.asarray(obstacles, float).reshape(-1, 3), 300.0, 300.0, 1.0, 1.0)
    return world, Evader(EvaderParams(**evader), ArenaParams(), world)


def _move(world, evader, rng):
    move = evader.steer(rng)
    world.step()
    evader.moved()
    return move


def test_evader_eq8_flips_the_component_at_an_edge():
    world, e = _evader([])
    rng = np.random.default_rng(0)
    e.place(298.5, 150.0, 0.8, 0.3)
    assert _move(world, e, rng) == (-0.8, 0.3)
    e.place(150.0, 1.5, 0.2, -0.9)
    assert _move(world, e, rng) == (0.2, 0.9)
    e.place(150.0, 150.0, 0.7, -0.6)  # far from edges and obstacles: straight line
    assert _move(world, e, rng) == (0.7, -0.6)
    assert (e.x, e.y) == (150.7, 149.4) == tuple(world.evader_body.position)


def test_evader_eq9_redraws_when_approaching_a_sensed_obstacle():
    # obstacle surface 10 units to the right (within 15), evader heading towards it
    world, motion = _motion([(170.0, 150.0, 10.0)])
    rng = np.random.default_rng(0)
    for vx, vy in [(0.5, 0.5), (0.5, -0.2), (0.9, 0.0)]:
        s = EvaderState(150.0, 150.0, vx, vy)
        svx, svy = motion.step(s, rng)
        assert -1.0 <= svx < 0.0  # Eq. 9: vx > 0 -> U(-v_ex_max, 0)
        assert (-1.0 <= svy < 0.0) if vy > 0 else (0.0 <= svy <= 1.0)
        assert (s.vx, s.vy) == (svx, svy)


def test_evader_keeps_its_velocity_when_moving_away_or_out_of_range():
    world, motion = _motion([(170.0, 150.0, 10.0)])
    rng = np.random.default_rng(0)
    s = EvaderState(150.0, 150.0, -0.5, 0.3)  # moving away: v . (c - p) < 0
    assert motion.step(s, rng) == (-0.5, 0.3)
    s = EvaderState(130.0, 150.0, 0.5, 0.3)  # surface 30 away: not sensed
    assert motion.step(s, rng) == (0.5, 0.3)
    s = EvaderState(134.5, 150.0, 0.5, 0.0)  # surface 15.5 away: just outside the sense range
    assert motion.step(s, rng) == (0.5, 0.0)


def test_evader_stays_in_place_when_every_redraw_is_blocked():
    # boxed in: a closed ring of obstacles touching the evader's disk
    ring = [(100 + 2.5 * math.cos(a), 100 + 2.5 * math.sin(a), 1.5) for a in np.linspace(0, 2 * math.pi, 12, endpoint=False)]
    world, motion = _motion(ring, max_redraws=5)
    s = EvaderState(100.0, 100.0, 0.6, 0.6)
    assert motion.step(s, np.random.default_rng(0)) == (0.0, 0.0)
    assert (s.x, s.y) == (100.0, 100.0)


def _check_invariant(xs, ys, obstacles, r_e=1.0, w=300.0, h=300.0):
    xs, ys = np.asarray(xs), np.asarray(ys)
    assert xs.min() >= r_e and xs.max() <= w - r_e and ys.min() >= r_e and ys.max() <= h - r_e
    if len(obstacles):
        d = np.hypot(xs[:, None] - obstacles[:, 0], ys[:, None] - obstacles[:, 1]) - obstacles[:, 2]
        assert d.min() > r_e, f"evader disk touched an obstacle: min surface distance {d.min()}"


DENSE = {"count": 300, "radius_min": 2.0, "radius_max": 9.0, "seed": 7}


@pytest.mark.parametrize("name", ["simple", "complex", "dense"])
def test_evader_never_enters_an_obstacle_nor_leaves_the_arena(name):
    sc = load_scenario("simple", generator=DENSE) if name == "dense" else load_scenario(name)
    obstacles = np.array([(o.x, o.y, o.radius) for o in sc.obstacles])
    world, e = _evader(obstacles)
    rng = np.random.default_rng(42)
    free = [(x, y) for x, y in rng.uniform(10, 290, (4000, 2))
            if len(obstacles) == 0 or (np.hypot(obstacles[:, 0] - x, obstacles[:, 1] - y) - obstacles[:, 2]).min() > 5]
    xs, ys = [], []
    for start in free[:10]:
        e.place(float(start[0]), float(start[1]), *rng.uniform(-1, 1, 2).tolist())
        for _ in range(2000):
            _move(world, e, rng)
            assert abs(e.vx) <= 1.0 and abs(e.vy) <= 1.0
            xs.append(e.x)
            ys.append(e.y)
        assert tuple(world.evader_body.position) == (e.x, e.y)
    _check_invariant(xs, ys, obstacles)


def test_evader_invariant_in_env_runs_with_per_episode_layouts():
    env = PursuitEnv("simple", generator=dict(DENSE, per_episode=True, count=200))
    rng = np.random.default_rng(5)
    env.reset(seed=5)
    for _ in range(4):
        u = env.unwrapped
        xs, ys = [], []
        for _ in range(500):
            _, _, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            xs.append(info["evader"][0])
            ys.append(info["evader"][1])
            if term or trunc:
                break
        _check_invariant(xs, ys, u.obstacles)
        env.reset()


def test_draw_obstacles_layouts_are_what_the_world_holds():
    sc = load_scenario("simple", generator=dict(DENSE, per_episode=True))
    obs = draw_obstacles(sc.generator, sc.arena, np.random.default_rng(0))
    world = World(obs, 300.0, 300.0, 1.0, 1.0)
    assert len(world.space.shapes) == len(obs) + 4 + 2  # circles, 4 walls, 2 UAVs
