"""The memory guide in the env (uavsim.guide): off by default and invisible then; on, the target
entries and (shaping = "path") the distance and angle terms follow the planned waypoint,
recomputed here by hand from what ``info`` reports."""
import dataclasses
import json
import math

import gymnasium as gym
import numpy as np
import pytest

import uavsim  # noqa: F401  (registers the env)
from uavsim import params as P
from uavsim.app.envs import choose_flight_env
from uavsim.observation import ObservationLayout
from uavsim.scenario import ScenarioError, load_scenario, scenario_hash, scenario_to_dict
from uavsim.scenario.messages import scenario_schema

DENSE = {"name": "dense", "obstacle_generator": {"count": 40, "radius_min": 10, "radius_max": 25, "seed": 3,
                                                 "allow_overlap": False}}


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def _fly(env, steps, seed, policy):
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, info)]
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(policy(obs))
        out.append((obs, r, info))
        if term or trunc:
            break
    return out


def _toward_target(layout):
    """Turn towards the target entries' bearing (the waypoint when guided), full speed."""
    return lambda obs: np.array([np.clip(obs[layout.alpha] * math.pi / (math.pi / 6), -1, 1), 1.0], np.float32)


def test_the_schema_describes_every_guide_field_with_its_default():
    props = scenario_schema()["properties"]["guide"]
    assert props["additionalProperties"] is False
    assert set(props["properties"]) == {f.name for f in dataclasses.fields(P.GuideParams)}
    for f in dataclasses.fields(P.GuideParams):
        assert props["properties"][f.name]["default"] == f.default
        assert props["properties"][f.name]["description"]
    assert set(props["properties"]["shaping"]["enum"]) == set(P.GUIDE_SHAPINGS)


def test_without_a_guide_a_scenario_and_its_hash_are_as_before():
    sc = load_scenario("simple")
    assert sc.guide is None and "guide" not in scenario_to_dict(sc)
    assert scenario_hash(load_scenario("simple", guide=None)) == scenario_hash(sc)
    guided = load_scenario("simple", guide={"shaping": "path", "inflate": 3})
    assert guided.guide == P.GuideParams(inflate=3.0, shaping="path")
    assert scenario_hash(guided) != scenario_hash(sc)
    back = load_scenario(json.loads(json.dumps(scenario_to_dict(guided))))
    assert back == dataclasses.replace(guided, source=None)


@pytest.mark.parametrize("guide, path", [({"shaping": "sideways"}, "guide.shaping"),
                                         ({"cells": 2}, "guide"),
                                         ({"replan_every": 0}, "guide.replan_every")])
def test_a_bad_guide_is_refused_naming_the_field(guide, path):
    with pytest.raises(ScenarioError) as err:
        load_scenario({"name": "m", "guide": guide})
    assert path in str(err.value)


def test_a_grid_too_fine_for_the_arena_is_refused_with_the_cell_that_fits():
    with pytest.raises(ScenarioError, match=r"guide\.cell: 1 .*2000 x 2000.*4,000,000 cells.*at least 2"):
        load_scenario({"name": "big", "arena": {"width": 2000, "height": 2000}, "guide": {"cell": 1}})


def test_on_an_empty_arena_the_guided_env_is_the_papers_env():
    """Nothing for the lidar to hit: the waypoint is the evader, the path its straight distance,
    so observations and rewards (path shaping included) are the paper's, step for step."""
    doc = {"name": "empty", "obstacles": []}
    rng = np.random.default_rng(4)
    actions = rng.uniform(-1, 1, (120, 2)).astype(np.float32)
    runs = []
    for guide in (None, {"shaping": "path"}):
        it = iter(actions)
        runs.append(_fly(gym.make("uavsim/Pursuit-v0", scenario=doc, guide=guide), 120, 7, lambda _o: next(it)))
    plain, guided = runs
    assert len(plain) == len(guided) > 50
    for (a, ra, _), (b, rb, info) in zip(plain, guided):
        np.testing.assert_allclose(b, a, atol=1e-6)
        assert rb == pytest.approx(ra, abs=1e-9)
        assert info["guide"]["waypoint"] == pytest.approx(info["evader"][:2])


def test_behind_obstacles_the_entries_and_the_terms_follow_the_waypoint():
    """On a 40-circle map, flown towards the guide: wherever the waypoint is not the evader the
    target entries are the waypoint's (position, bearing, signed angle from the heading) and the
    distance entry the path's length, no shorter than the straight line (to within the grid's
    cell); the distance term is
    k_D times the path's decrease clipped to +-(v_p_max + v_e_max), the angle term Eq. 12 on the
    waypoint's angle."""
    env = gym.make("uavsim/Pursuit-v0", scenario=DENSE, guide={"shaping": "path"}, k_T=30)
    sc = env.unwrapped.scenario
    L = ObservationLayout.for_scenario(sc)
    rp = sc.reward
    bound = sc.pursuer.v_max + math.hypot(sc.evader.vx_max, sc.evader.vy_max)
    detours = steps = clipped = 0
    for seed in range(6):
        flight = _fly(env, 300, seed, _toward_target(L))
        for (_o0, _r0, before), (obs, _r, info) in zip(flight, flight[1:]):
            px, py, _v, theta = info["pursuer"]
            ex, ey = info["evader"][:2]
            (wx, wy), path = info["guide"]["waypoint"], info["guide"]["path"]
            straight = math.hypot(ex - px, ey - py)
            # the plan runs between cell centres: each end is off by at most half a cell's diagonal
            assert path >= straight - sc.guide.cell * math.sqrt(2) - 1e-9
            beta = math.atan2(wy - py, wx - px)
            alpha = _wrap(beta - theta)
            assert obs[L.evader_xy] == pytest.approx((min(max(wx / 300, 0), 1), min(max(wy / 300, 0), 1)), abs=1e-6)
            assert obs[L.bearing] == pytest.approx(beta / math.pi, abs=1e-6)
            assert obs[L.alpha] == pytest.approx(alpha / math.pi, abs=1e-6)
            assert obs[L.distance] == pytest.approx(min(path / math.hypot(300, 300), 1.0), abs=1e-6)
            change = before["guide"]["path"] - path
            clipped += abs(change) > bound
            terms = info["reward_terms"]
            assert terms["distance"] == pytest.approx(rp.k_D * min(max(change, -bound), bound), abs=1e-9)
            assert terms["angle"] == pytest.approx(rp.k_theta / math.pi * (math.pi / 2 - abs(alpha)), abs=1e-9)
            detours += (wx, wy) != (ex, ey)
            steps += 1
    assert detours > 0.1 * steps  # the guide was at work, not just the evader
    assert clipped > 0  # replans that lengthened the path by more than a step can: clipped


def test_shaping_evader_keeps_the_papers_reward_with_the_guided_observation():
    """The same flight with shaping "evader": the same observations as with "path", and the
    distance and angle terms on the evader itself (Eq. 11, 12 by hand)."""
    runs = {}
    for shaping in ("evader", "path"):
        env = gym.make("uavsim/Pursuit-v0", scenario=DENSE, guide={"shaping": shaping})
        runs[shaping] = _fly(env, 200, 2, _toward_target(ObservationLayout.for_scenario(env.unwrapped.scenario)))
    assert len(runs["evader"]) == len(runs["path"]) > 20
    rp = P.RewardParams()
    for (o, _r, before), (o2, _r2, info) in zip(runs["evader"], runs["evader"][1:]):
        px, py, _v, theta = info["pursuer"]
        ex, ey = info["evader"][:2]
        bx, by = before["pursuer"][:2]
        bex, bey = before["evader"][:2]
        d_last, d_now = math.hypot(bex - bx, bey - by), math.hypot(ex - px, ey - py)
        alpha = _wrap(math.atan2(ey - py, ex - px) - theta)
        assert info["reward_terms"]["distance"] == pytest.approx(rp.k_D * (d_last - d_now), abs=1e-9)
        assert info["reward_terms"]["angle"] == pytest.approx(rp.k_theta / math.pi * (math.pi / 2 - abs(alpha)), abs=1e-9)
    for (a, _ra, _), (b, _rb, _) in zip(runs["evader"], runs["path"]):
        np.testing.assert_array_equal(a, b)


def test_the_memory_is_the_episodes_own():
    """A reset forgets what the last episode saw: the same seed flies the same episode again."""
    env = gym.make("uavsim/Pursuit-v0", scenario=DENSE, guide={})
    policy = _toward_target(ObservationLayout.for_scenario(env.unwrapped.scenario))
    first = _fly(env, 150, 5, policy)
    _fly(env, 150, 9, policy)
    again = _fly(env, 150, 5, policy)
    assert len(first) == len(again)
    for (a, ra, _), (b, rb, _) in zip(first, again):
        np.testing.assert_array_equal(a, b)
        assert ra == rb


def test_an_agent_trained_with_a_guide_is_flown_with_it_and_a_map_keeps_its_own():
    trained_sc = load_scenario(DENSE, guide={"shaping": "path"}, detect_walls=True)
    trained = {"scenario": "dense", "scenario_dict": scenario_to_dict(trained_sc)}
    choice = choose_flight_env(scenario="simple", trained=trained, name="m", announce=False)
    assert choice.settings["guide"] == dataclasses.asdict(trained_sc.guide)
    assert gym.make("uavsim/Pursuit-v0", scenario=choice.scenario, **choice.settings).unwrapped.scenario.guide \
        == trained_sc.guide
    # a map with a guide of its own keeps it (an unguided agent flown with a guide, on purpose)
    own = {"name": "own", "obstacles": [], "guide": {"inflate": 4}}
    plain = {"scenario": "simple", "scenario_dict": scenario_to_dict(load_scenario("simple"))}
    for agent in (trained, plain):
        choice = choose_flight_env(scenario=own, trained=agent, name="m", announce=False)
        assert "guide" not in choice.settings


def test_the_benchs_memory_guide_over_an_unguided_env_is_the_envs_own():
    """tools/guided_bench.py flies an agent trained without a guide with one, as a wrapper; the
    env's own guide gives the same observations bit for bit."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("guided_bench", Path(__file__).resolve().parents[1] / "tools" / "guided_bench.py")
    gb = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gb)
    own = gym.make("uavsim/Pursuit-v0", scenario=DENSE, guide={}, detect_walls=True)
    wrapped = gb.GuidedObservation(gym.make("uavsim/Pursuit-v0", scenario=DENSE, detect_walls=True), "memory")
    policy = _toward_target(ObservationLayout.for_scenario(own.unwrapped.scenario))
    for seed in range(3):
        a, b = _fly(own, 200, seed, policy), _fly(wrapped, 200, seed, policy)
        assert len(a) == len(b) > 20
        for (oa, _ra, _), (ob, _rb, _) in zip(a, b):
            np.testing.assert_array_equal(oa, ob)


def test_a_model_flown_with_the_guide_gets_it_everywhere_and_names_it_as_shipped(capsys):
    """The recommended agent's record says flown_with: {"guide": {}}: applied on its own training
    map and on a map given (one stderr line naming it as shipped, not trained), never over a map's
    own guide, and refused for a key it may not hold."""
    from agents import load_policy
    from uavsim.app.envs import flown_with, trained_settings

    run = load_policy("mptd3-kT30-walls-guided").run
    assert flown_with(run) == {"guide": {}}
    plain = load_policy("mptd3-kT30-walls-simple").run
    assert "flown_with" not in plain
    own = choose_flight_env(trained=run, name="g")
    assert own.settings["guide"] == {} and own.applied == {"guide": {}}
    assert "with the settings it is shipped with: guide={}" in capsys.readouterr().err
    other = choose_flight_env(scenario="complex-walls", trained=run, name="g")
    assert other.settings["guide"] == dataclasses.asdict(P.GuideParams()) and other.settings["k_T"] == 30.0
    err = capsys.readouterr().err
    assert "trained with: k_T=30.0 and the settings it is shipped with: guide=" in err
    assert "guide" not in trained_settings(run, load_scenario({"name": "m", "guide": {"inflate": 4}}))
    from uavsim.app.envs import env_settings

    off = choose_flight_env(scenario="complex-walls", trained=run, name="g", settings=env_settings(guide=None))
    assert off.settings["guide"] is None  # --env-kwargs guide=null: the plain walls agent
    assert gym.make("uavsim/Pursuit-v0", scenario=off.scenario, **off.settings).unwrapped.scenario.guide is None
    with pytest.raises(ValueError, match="flown_with may hold guide only"):
        flown_with({**run, "flown_with": {"k_T": 3}})


def test_a_frame_shows_the_waypoint_while_the_guide_detours():
    """The renderer draws the waypoint (purple) only when it is not the evader (counted where it
    lies clear of the pursuer's marker, which is drawn over it)."""
    pytest.importorskip("pygame")
    from uavsim.render import WAYPOINT

    env = gym.make("uavsim/Pursuit-v0", scenario=DENSE, guide={}, render_mode="rgb_array", render_size=300)
    policy = _toward_target(ObservationLayout.for_scenario(env.unwrapped.scenario))
    seen = {True: 0, False: 0}
    for seed in range(4):
        obs, info = env.reset(seed=seed)
        for _ in range(120):
            obs, _r, term, trunc, info = env.step(policy(obs))
            if term or trunc:
                break
            detour = tuple(info["guide"]["waypoint"]) != tuple(info["evader"][:2])
            if seen[detour] >= 3 or (detour and math.dist(info["guide"]["waypoint"], info["pursuer"][:2]) < 15):
                continue
            frame = env.unwrapped.render()
            purple = np.all(frame == np.array(WAYPOINT, np.uint8), axis=-1)
            assert bool(purple[:, :300].any()) == detour  # the arena; the legend's swatch is in the panel
            seen[detour] += 1
    assert seen[True] and seen[False]


def test_a_plan_is_dijkstra_on_the_free_cells_graph_built_from_scratch():
    """The plan masks a graph of the whole grid built once; it must give exactly (ties included)
    what SciPy's Dijkstra gives on the 8-connected graph of the free cells built afresh."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    from uavsim.guide import MemoryMap

    rng = np.random.default_rng(7)
    for width, height, cell in ((60.0, 40.0, 2.0), (31.0, 47.0, 1.5)):
        mem = MemoryMap(width, height, cell, inflate=2.5, wall_margin=1.5)
        for _ in range(25):
            mem.add_hit(*rng.uniform(0, (width, height)))
        free = ~mem.blocked
        goal, start = mem.node(*rng.uniform(0, (width, height))), mem.node(*rng.uniform(0, (width, height)))
        free.ravel()[[goal, start]] = True
        rows, cols, weights = [], [], []
        for j in range(mem.ny):
            for i in range(mem.nx):
                for dj, di in ((0, 1), (1, 0), (1, 1), (1, -1)):
                    jj, ii = j + dj, i + di
                    if 0 <= jj < mem.ny and 0 <= ii < mem.nx and free[j, i] and free[jj, ii]:
                        rows.append(j * mem.nx + i)
                        cols.append(jj * mem.nx + ii)
                        weights.append(math.hypot(di, dj) * cell)
        n = mem.nx * mem.ny
        graph = csr_matrix((weights, (rows, cols)), shape=(n, n))
        want_dist, want_pred = dijkstra(graph, directed=False, indices=goal, return_predecessors=True)
        dist, pred = mem.plan(goal, start)
        assert np.array_equal(dist, want_dist) and np.array_equal(pred, want_pred)
        assert np.isfinite(dist).sum() > n // 3  # a real plan over much of the grid, not an empty one
