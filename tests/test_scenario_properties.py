"""Property-based tests of the scenario loader: whatever a user writes, loading either
gives a scenario on which episodes run with finite observations and rewards, or raises the one
``ScenarioError``; never another exception, a hang or a NaN.

Two kinds of input: arbitrary JSON (as a dict and as file text, with NaN, huge numbers, deep
lists) and maps that look valid (the real section and field names, values around and beyond
their bounds). Derandomised, so the suite is the same on every run; about 10 s in all.
"""
from __future__ import annotations

import dataclasses
import json
import math
from datetime import timedelta

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uavsim import params as P
from uavsim.env import PursuitEnv
from uavsim.scenario import ScenarioError, load_scenario

SETTINGS = settings(
    max_examples=120,
    deadline=timedelta(seconds=5),
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
STEPS = 25
"""Steps run per episode of a map that loaded."""

# --------------------------------------------------------------------------------------------
# strategies

numbers = st.one_of(
    st.integers(-(10 ** 30), 10 ** 30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, 1, -1, 0.5, 1e-300, 5e-324, 1e6, 1e6 + 1, 2 ** 63, 2 ** 64, 10 ** 400, 1.7e308]),
)
scalars = st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=8))
any_json = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)),
    max_leaves=20,
)


def plausible(default) -> st.SearchStrategy:
    """Values of a field's type between a tenth of its default and three times it."""
    if isinstance(default, bool):
        return st.booleans()
    if isinstance(default, int):
        return st.integers(0, 3 * max(default, 1))
    scale = abs(default) or 1.0
    return st.floats(scale / 10, 3 * scale, allow_nan=False)


def section(cls) -> st.SearchStrategy[dict]:
    fields = {f.name: plausible(f.default) for f in dataclasses.fields(cls) if f.name != "spawn"}
    return st.fixed_dictionaries({}, optional=fields)


coordinate = st.floats(0.0, 300.0, allow_nan=False)
obstacle = st.fixed_dictionaries({"x": coordinate, "y": coordinate, "radius": st.floats(0.1, 40.0)})
generator = st.fixed_dictionaries(
    {"count": st.integers(0, 40), "radius_min": st.floats(0.1, 5.0), "radius_max": st.floats(0.1, 20.0)},
    optional={"seed": st.integers(0, 2 ** 70), "per_episode": st.booleans(), "allow_overlap": st.booleans()},
)
spawn = st.fixed_dictionaries({"x": coordinate, "y": coordinate},
                              optional={"heading": st.one_of(st.none(), numbers), "vx": st.one_of(st.none(), numbers),
                                        "vy": st.one_of(st.none(), numbers)})


SECTIONS = (("arena", P.ArenaParams), ("pursuer", P.PursuerParams), ("evader", P.EvaderParams),
            ("lidar", P.LidarParams), ("reward", P.RewardParams), ("episode", P.EpisodeParams))


@st.composite
def valid_looking_maps(draw) -> dict:
    sections = {name: section(cls) for name, cls in SECTIONS}
    doc = draw(st.fixed_dictionaries({}, optional={**sections, "name": st.text(max_size=10)}))
    layout = draw(st.sampled_from(["none", "obstacles", "generator"]))
    if layout == "obstacles":
        doc["obstacles"] = draw(st.lists(obstacle, max_size=8))
    elif layout == "generator":
        doc["obstacle_generator"] = draw(generator)
    for who in ("pursuer", "evader"):
        if draw(st.integers(0, 4)) == 3:  # not 0: hypothesis favours the smallest value
            doc.setdefault(who, {})["spawn"] = draw(spawn)
    if draw(st.booleans()):  # half the maps get one bad value: junk, or a number beyond any bound
        name = draw(st.sampled_from(sorted(sections)))
        fields = [f.name for f in dataclasses.fields(dict(SECTIONS)[name]) if f.name != "spawn"]
        doc.setdefault(name, {})[draw(st.sampled_from(fields))] = draw(scalars)
    if draw(st.integers(0, 9)) == 7:  # now and then a stray key or a wrong type
        doc[draw(st.sampled_from(["arena", "lidar", "extra", "obstacles"]))] = draw(any_json)
    return doc


# --------------------------------------------------------------------------------------------
# the property


def loads_and_runs_or_refuses(source) -> bool:
    """True when ``source`` loaded and an episode ran; False when it was refused properly."""
    try:
        scenario = load_scenario(source)
    except ScenarioError as exc:
        assert str(exc) and exc.problem, "a ScenarioError without a message"
        return False
    env = PursuitEnv(scenario)
    rng = np.random.default_rng(0)
    try:
        obs, _ = env.reset(seed=0)
    except ScenarioError:  # a per-episode draw can fail at reset: a message, not a crash
        assert scenario.generator is not None and scenario.generator.per_episode
        return True
    assert obs.shape == env.observation_space.shape and np.all(np.isfinite(obs))
    for _ in range(STEPS):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        assert np.all(np.isfinite(obs)) and math.isfinite(reward), (obs, reward, info["reward_terms"])
        if terminated or truncated:
            break
    env.close()
    return True


@SETTINGS
@given(any_json)
def test_random_json_as_a_dict_loads_or_refuses(doc):
    loads_and_runs_or_refuses(doc)


@SETTINGS
@given(any_json)
def test_random_json_as_a_file_loads_or_refuses(tmp_path_factory, doc):
    path = tmp_path_factory.mktemp("case") / "case.json"
    path.write_text(json.dumps(doc))  # NaN / Infinity written as JSON5-style literals, as users do
    loads_and_runs_or_refuses(path)


@SETTINGS
@given(st.text(max_size=200))
def test_random_text_as_a_file_loads_or_refuses(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("case") / "case.json"
    path.write_text(text, encoding="utf-8")
    loads_and_runs_or_refuses(path)


@SETTINGS
@given(valid_looking_maps())
def test_valid_looking_maps_load_and_run_or_refuse(doc):
    loads_and_runs_or_refuses(doc)


@pytest.mark.parametrize("name", ["simple", "complex", "generated-1000"])
def test_bundled_maps_satisfy_the_property(name):
    assert loads_and_runs_or_refuses(name)
