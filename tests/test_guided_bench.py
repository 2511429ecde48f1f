"""tools/guided_bench.py: the waypoint guide rewrites exactly the target entries, by hand-computed
geometry, and its lidar memory blocks what the rays hit and plans around it."""
import importlib.util
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import uavsim  # noqa: F401  (registers the env)
from uavsim.observation import ObservationLayout

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("guided_bench", ROOT / "tools" / "guided_bench.py")
gb = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(gb)


def _steps(env, n, seed=0):
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    out = [(obs, info)]
    for _ in range(n):
        obs, _r, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        out.append((obs, info))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("guide", gb.GUIDES)
def test_on_an_empty_arena_the_guided_observation_is_the_plain_one(guide):
    """Nothing in the way: the waypoint is the evader and the path its straight distance, so
    every entry is the env's own (same seeds, same random actions)."""
    doc = {"name": "empty", "obstacles": []}
    plain = _steps(gym.make("uavsim/Pursuit-v0", scenario=doc), 60)
    guided = _steps(gb.GuidedObservation(gym.make("uavsim/Pursuit-v0", scenario=doc), guide), 60)
    assert len(plain) == len(guided) > 10
    for (a, _), (b, _) in zip(plain, guided):
        np.testing.assert_allclose(b, a, atol=1e-6)


def test_behind_a_circle_the_target_entries_describe_the_waypoint():
    """A circle of radius 20 on the line between pursuer and evader: the map guide's waypoint
    lies off the line; the entries are its normalised position, bearing and signed angle from
    the heading, and a distance no shorter than the straight one; the rest is unchanged."""
    doc = {"name": "one", "obstacles": [{"x": 150.0, "y": 150.0, "radius": 20.0}]}
    plain_env = gym.make("uavsim/Pursuit-v0", scenario=doc)
    env = gb.GuidedObservation(gym.make("uavsim/Pursuit-v0", scenario=doc), "map")
    L = ObservationLayout.for_scenario(env.unwrapped.scenario)
    for e in (plain_env, env):
        e.reset(seed=1)
        e.unwrapped.set_state(pursuer=(100.0, 150.0, 0.0, 0.3), evader=(200.0, 150.0, 0.0, 0.0))
    hold = np.array([0.0, -1.0], dtype=np.float32)  # no turn, brake: stays near (100, 150)
    plain, *_ = plain_env.step(hold)
    obs, _r, _t, _tr, info = env.step(hold)
    wx, wy = env.waypoint
    px, py, _v, theta = info["pursuer"]
    assert abs(wy - 150.0) > 5.0  # around the circle, not through it
    beta = math.atan2(wy - py, wx - px)
    assert obs[L.evader_xy][0] == pytest.approx(wx / L.width, abs=1e-6)
    assert obs[L.evader_xy][1] == pytest.approx(wy / L.height, abs=1e-6)
    assert obs[L.bearing] == pytest.approx(beta / math.pi, abs=1e-6)
    alpha = math.atan2(math.sin(beta - theta), math.cos(beta - theta))
    assert obs[L.alpha] == pytest.approx(alpha / math.pi, abs=1e-6)
    straight = math.hypot(200.0 - px, 150.0 - py)
    # around a radius-20 circle (plus the pursuer's clearance) the way is longer than the line
    assert obs[L.distance] * L.diagonal > straight + 2.0
    rest = [i for i in range(L.size) if i not in (4, 5, L.bearing, L.distance, L.alpha)]
    np.testing.assert_allclose(obs[rest], plain[rest], atol=1e-6)


def test_memory_blocks_the_cells_within_the_inflation_of_a_hit():
    mem = gb.MemoryMap(20.0, 20.0, cell=1.0, inflate=2.5, wall_margin=0.0)
    mem.add_hit(10.2, 10.7)
    jj, ii = np.nonzero(mem.blocked)
    d = np.hypot(mem.cx[ii] - 10.2, mem.cy[jj] - 10.7)
    assert d.max() <= 2.5
    # every cell centre within 2.5 is blocked: count them by hand over the whole grid
    X, Y = np.meshgrid(mem.cx, mem.cy)
    assert mem.blocked.sum() == int((np.hypot(X - 10.2, Y - 10.7) <= 2.5).sum())
    assert not mem.line_clear(2.0, 10.5, 18.0, 10.5)
    assert mem.line_clear(2.0, 2.0, 18.0, 2.0)


def test_memory_plans_around_a_wall_of_hits_through_its_gap():
    """Hits along x = 10 except a gap near the top: the plan's path goes through the gap, and
    its length is the detour's (more than the straight 16, at least the way through y ~ 17)."""
    mem = gb.MemoryMap(20.0, 20.0, cell=1.0, inflate=1.5, wall_margin=0.0)
    for y in np.arange(0.0, 14.5, 0.5):
        mem.add_hit(10.0, float(y))
    start, goal = mem.node(2.5, 2.5), mem.node(17.5, 2.5)
    dist, pred = mem.plan(goal, start)
    node, ys = start, []
    while node != goal:
        node = int(pred[node])
        ys.append(mem.point(node)[1])
    assert max(ys) > 15.0  # over the top of the wall
    lower = 2 * math.hypot(7.5, 13.0)  # straight to the gap's lowest free point and down again
    assert lower - 2.0 < dist[start] < lower + 6.0


def test_the_bench_flies_a_suites_layouts_plain_and_guided(tmp_path):
    """A one-layout suite result, two episodes: each flight's outcomes add up to the episodes,
    and the plain flight's are those of the same seeds flown again (the same env, the same actor)."""
    from uavsim.app import envs
    from uavsim.app.density.flying import resolve_flyer
    from uavsim.app.density.suite import SuiteSpec, layout_doc

    circles = [[150.0, 150.0, 20.0], [80.0, 220.0, 15.0]]
    spec = {"levels": 2, "layouts": 1, "attempts": 1, "radius_min": 10.0, "radius_max": 25.0,
            "width": 300.0, "height": 300.0, "layout_seed": 7, "max_count": None}
    bench = {"episodes": 2, "arguments": {"episode_seed": 900},
             "suite": {"spec": spec, "levels": [{"count": 2, "layouts": [
                 {"slot": 0, "seed": 7, "density": 0.02, "obstacles": circles}]}]}}
    src = tmp_path / "benchmark.json"
    src.write_text(__import__("json").dumps(bench))
    out = tmp_path / "guided.json"
    assert gb.main(["--suite", str(src), "--guide", "memory", "--out", str(out)]) == 0
    result = __import__("json").loads(out.read_text())
    (row,) = result["layouts"]
    assert sum(row["plain"].values()) == sum(row["guided"].values()) == 2
    flyer = resolve_flyer("mptd3-kT30-walls-simple")
    actor = flyer.make_policy(None)
    doc = layout_doc(circles, SuiteSpec(**spec), 2, 7)
    choice = envs.EnvChoice(envs.DEFAULT_ENV, doc, doc["name"], dict(flyer.settings))
    assert gb.fly(actor, lambda: envs.make_env(choice), [900, 901]) == row["plain"]
