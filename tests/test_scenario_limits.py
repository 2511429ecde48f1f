"""Maps that used to load and then hang, crash or yield inf/NaN: each is
now refused at load time with a ``ScenarioError`` naming the JSON path, fast."""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import uavsim  # noqa: F401  (registers the env)
from uavsim import params as P
from uavsim.app.cli import main as cli_main
from uavsim.scenario import ScenarioError, draw_obstacles, load_scenario, scenario_schema

FAST = 15.0
"""Seconds: a guard against hangs (the bugs took minutes or forever), not a speed test; generous
because CI boxes are shared (3 s failed under load 16)."""


def refused(source, path: str, *fragments: str, **overrides) -> ScenarioError:
    start = time.perf_counter()
    with pytest.raises(ScenarioError) as info:
        load_scenario(source, **overrides)
    assert time.perf_counter() - start < FAST, "took too long to refuse"
    err = info.value
    assert err.path == path, str(err)
    for fragment in fragments:
        assert fragment in str(err), f"{fragment!r} not in {str(err)!r}"
    return err


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "case.json"
    path.write_text(text)
    return path


# --------------------------------------------------------------------------------------------
# item 3: maps `scenario check` called OK that then hang or fail


def test_huge_ray_count_is_refused():
    refused({"lidar": {"n_rays": 10_000_000}}, "lidar.n_rays", "must be <= 360, got 10000000")
    assert load_scenario({"lidar": {"n_rays": 360}}).lidar.n_rays == 360


def test_evader_redraw_bound_and_radius_that_cannot_move():
    refused({"evader": {"radius": 100, "max_redraws": 1_000_000_000}}, "evader.max_redraws", "must be <= 1000")
    refused({"evader": {"radius": 100}}, "evader.radius", "more than episode.spawn_clearance (5)")
    refused({"pursuer": {"radius": 6}}, "pursuer.radius", "more than episode.spawn_clearance (5)")
    load_scenario({"evader": {"radius": 5, "max_redraws": 1000}})


def test_spawn_separation_the_sampler_cannot_meet_is_refused():
    # 410 is just under the spawn area's diagonal (410.1): legal on paper, never sampled
    err = refused({"episode": {"min_spawn_separation": 410}}, "episode.min_spawn_separation",
                  "random spawns could not be sampled")
    assert "lower" in err.problem
    load_scenario({"episode": {"min_spawn_separation": 300}})


def jamming_generator(per_episode: bool = True) -> dict:
    """140 non-overlapping circles of radius 10 in 300 x 300: about 49 % of the arena, close to
    where random sequential placement jams, so some draws fail (5 of 40 resets in a measured run)."""
    return {"obstacle_generator": {"count": 140, "radius_min": 10, "radius_max": 10,
                                   "allow_overlap": False, "per_episode": per_episode}}


def test_check_estimates_the_failure_rate_of_a_per_episode_generator(tmp_path, capsys):
    path = write(tmp_path, json.dumps(jamming_generator()))
    start = time.perf_counter()
    assert cli_main(["scenario", "check", "--episodes", "20", str(path)]) == 1
    assert time.perf_counter() - start < 4 * FAST
    line = capsys.readouterr().out.strip()
    assert line.startswith(f"ERROR {path}: obstacle_generator: ")
    assert "of 20 sampled episodes failed" in line and "%" in line


def test_check_reports_the_rate_of_a_good_per_episode_generator(tmp_path, capsys):
    doc = {"obstacle_generator": {"count": 20, "radius_min": 4, "radius_max": 10, "per_episode": True}}
    path = write(tmp_path, json.dumps(doc))
    assert cli_main(["scenario", "check", "--episodes", "50", str(path)]) == 0
    line = capsys.readouterr().out.strip()
    assert line == f"OK  {path} (unnamed: 20 obstacles drawn per episode; 0 of 50 sampled episodes failed)"


def test_trial_episodes_stop_after_enough_failures():
    import dataclasses

    from uavsim.scenario.sampling import STOP_AFTER_FAILURES, trial_episodes

    s = load_scenario({})
    never = dataclasses.replace(s, episode=dataclasses.replace(s.episode, min_spawn_separation=405.0))  # unchecked
    report = trial_episodes(never, 1000)
    assert report.failures == report.episodes == STOP_AFTER_FAILURES and report.rate == 1.0
    assert report.path == "episode.min_spawn_separation" and "could not sample valid spawns" in report.problem
    assert trial_episodes(s, 30).failures == 0


def test_trial_episodes_name_the_family_map_whose_spawns_fail():
    import dataclasses

    from uavsim import params as P
    from uavsim.scenario.sampling import trial_episodes

    s = load_scenario({})
    # arena 300 x 300: a circle of radius 220 at the centre leaves no point 'spawn_clearance' from
    # it inside the walls (the corners are 212 from the centre); map 0 is empty
    full = P.ObstacleLayout("full", (P.Obstacle(150.0, 150.0, 220.0),))
    family = dataclasses.replace(s, layouts=(P.ObstacleLayout("empty"), full))  # unchecked
    report = trial_episodes(family, 200)
    assert 0 < report.failures < report.episodes  # only the draws of map 1 fail: about half
    assert report.path == "obstacle_layouts[1].obstacles" and "could not sample valid spawns" in report.problem
    # when spawns fail without any obstacle, the map is not to blame
    never = dataclasses.replace(family, episode=dataclasses.replace(s.episode, min_spawn_separation=405.0))
    assert trial_episodes(never, 50).path == "episode.min_spawn_separation"


def test_a_failing_per_episode_draw_at_reset_is_a_scenario_error():
    env = gym.make("uavsim/Pursuit-v0", scenario=jamming_generator())
    failures = 0
    for seed in range(20):
        try:
            env.reset(seed=seed)
        except ScenarioError as exc:
            failures += 1
            assert "could not place 140 non-overlapping circles" in str(exc)
    env.close()
    assert failures > 0


# --------------------------------------------------------------------------------------------
# item 4: tracebacks where a message belongs


@pytest.mark.parametrize("depth", [600, 5000, 100_000])
def test_deep_nesting_in_a_file_names_the_path(tmp_path, depth):
    path = write(tmp_path, '{"description": ' + "[" * depth + "]" * depth + "}")
    err = refused(path, "description" + "[0]" * 31, "nested more than 32 levels deep")
    assert str(err).startswith(f"{path}: description[0]")
    path = write(tmp_path, '{"arena": ' + '{"a": ' * depth + "1" + "}" * depth + "}")
    refused(path, "arena" + ".a" * 31, "nested more than 32 levels deep")


def test_deep_nesting_in_a_dict_names_the_path():
    doc: dict = {}
    inner = doc
    for _ in range(700):
        inner["x"] = {}
        inner = inner["x"]
    refused({"arena": doc}, "arena" + ".x" * 31, "nested more than 32 levels deep")


@pytest.mark.parametrize("digits", [401, 5001])
def test_integer_literal_written_out_too_large(tmp_path, digits):
    big = "1" + "0" * (digits - 1)
    refused(write(tmp_path, '{"arena": {"width": %s}}' % big), "arena.width",
            f"got an integer of {digits} digits")
    refused(write(tmp_path, '{"obstacles": [{"x": 5, "y": -%s, "radius": 1}]}' % big), "obstacles[0].y",
            f"got an integer of {digits} digits")
    refused({"arena": {"width": 10 ** (digits - 1)}}, "arena.width", f"got an integer of {digits} digits")


def test_generator_count_1e12_is_refused_not_a_memory_error():
    refused({"obstacle_generator": {"count": 10 ** 12, "radius_min": 1, "radius_max": 2}},
            "obstacle_generator.count", "must be <= 10000")
    refused("simple", "generator.count", "must be <= 10000", generator={"count": 10 ** 12, "radius_min": 1, "radius_max": 2})


def test_evader_speed_1_7e308_is_refused_not_an_overflow_at_reset():
    refused({"evader": {"vx_max": 1.7e308}}, "evader.vx_max", "must be <=")
    refused({"evader": {"vy_max": 200}}, "evader.vy_max", "more than half the arena's height")
    refused({"pursuer": {"v_max": 151}}, "pursuer.v_max", "more than half the arena's shorter side")
    refused({"evader": {"spawn": {"x": 50, "y": 50, "vx": -200}}}, "evader.spawn.vx", "more than half the arena's width")
    refused({"evader": {"spawn": {"x": 50, "y": 50, "vx": 100}}, "reward": {"k_D": 1e4}}, "reward.k_D",
            "distance term can reach")


# --------------------------------------------------------------------------------------------
# item 5: a non-overlapping generator with an impossible count fails fast, by area


@pytest.mark.parametrize("count,radius", [(2_000, 5.0), (1_500, 4.0), (200, 20.0)])
def test_impossible_non_overlapping_count_fails_fast_by_area(count, radius):
    doc = {"obstacle_generator": {"count": count, "radius_min": radius, "radius_max": radius, "allow_overlap": False}}
    err = refused(doc, "obstacle_generator", f"could not place {count} non-overlapping circles",
                  "of the arena's area", "allow_overlap")
    assert "jams" in err.problem


def test_obstacle_list_length_is_bounded():
    err = refused({"obstacles": [{"x": 1, "y": 1, "radius": 1}] * 10_001}, "obstacles", "must have at most 10000 items, got 10001")
    assert len(str(err)) < 200


def test_non_overlapping_count_is_bounded():
    refused({"obstacle_generator": {"count": 2001, "radius_min": 0.1, "radius_max": 0.2, "allow_overlap": False}},
            "obstacle_generator.count", "at most 2000 circles are placed without overlap")
    load_scenario({"obstacle_generator": {"count": 5000, "radius_min": 0.1, "radius_max": 0.2}, "episode": {"spawn_clearance": 1}})


def test_non_overlapping_draw_has_a_bounded_cost():
    # just under the area bound: rejection sampling runs, and gives up within its budget
    gen = P.ObstacleGenerator(count=10_000, radius_min=0.5, radius_max=1.8, allow_overlap=False)
    start = time.perf_counter()
    try:
        xyr = draw_obstacles(gen, P.ArenaParams(), np.random.default_rng(0))
        assert xyr.shape == (10_000, 3)
    except ScenarioError as exc:
        assert "could not place 10000 non-overlapping circles" in str(exc)
    assert time.perf_counter() - start < 4 * FAST


# --------------------------------------------------------------------------------------------
# item 6: reward constants bounded, so no accepted map gives inf/NaN rewards


def test_reward_constants_that_overflow_are_refused():
    refused({"reward": {"k_V": 1e308, "v_c": 1e308}}, "reward.v_c", "must be <= 1000000")
    refused({"reward": {"k_V": 1e308}}, "reward.k_V", "must be <= 1000000")
    refused({"reward": {"k_D": 1e308}}, "reward.k_D", "must be <= 1000000")
    refused({"reward": {"k_V": 1e6, "v_c": 1e6}}, "reward.k_V", "speed term can reach", "must stay <= 1000000")
    refused({"reward": {"d_thr": 1e-300}}, "reward.d_thr", "line term can reach")


def test_rewards_stay_finite_at_the_largest_accepted_constants():
    top = {"k_T": 1e6, "k_D": 1e5, "k_theta": 1e6, "k_obs": 1e6, "r_clip": 1e6, "k_line": 1e5,
           "d_thr": 1.5, "k_V": 1e6, "v_c": 1.0}
    env = gym.make("uavsim/Pursuit-v0", scenario="complex", **top)
    rng = np.random.default_rng(0)
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            assert math.isfinite(reward) and np.all(np.isfinite(obs))
            assert all(math.isfinite(v) for v in info["reward_terms"].values())
            done = terminated or truncated
    env.close()


# --------------------------------------------------------------------------------------------
# every numeric field has a bound


def numeric_entries(node, path=""):
    if isinstance(node, dict):
        kind = node.get("type")
        kinds = [kind] if isinstance(kind, str) else list(kind or [])
        if "number" in kinds or "integer" in kinds:
            yield path, node
        for key, value in node.items():
            if key in ("properties", "$defs"):
                for name, sub in value.items():
                    yield from numeric_entries(sub, f"{path}.{name}" if path else name)


def test_every_numeric_field_has_an_upper_and_a_lower_bound():
    entries = list(numeric_entries(scenario_schema()))
    assert len(entries) > 40
    for path, entry in entries:
        assert "maximum" in entry or "exclusiveMaximum" in entry, f"{path} has no upper bound"
        assert "minimum" in entry or "exclusiveMinimum" in entry, f"{path} has no lower bound"


# --------------------------------------------------------------------------------------------
# paths that are not scenario files: a message, never a hang


def test_special_paths_are_named_for_what_they_are(tmp_path):
    import os

    loop = tmp_path / "loop.json"
    loop.symlink_to(loop)
    refused(str(loop), "", "a symbolic link loop")
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    refused(str(fifo), "", "not a file (a FIFO (named pipe))")
    folder = tmp_path / "dir.json"
    folder.mkdir()
    refused(str(folder), "", "not a file (a directory)")
    refused(str(tmp_path / "none.json"), "", "no such file")


# --------------------------------------------------------------------------------------------
# the catalogue: every case above as a file, through gym.make and the real command line

CATALOGUE = [  # (case, file text, JSON path of the error)
    ("n_rays", '{"lidar": {"n_rays": 10000000}}', "lidar.n_rays"),
    ("max_redraws", '{"evader": {"radius": 100, "max_redraws": 1000000000}}', "evader.max_redraws"),
    ("evader-radius", '{"evader": {"radius": 100}}', "evader.radius"),
    ("separation", '{"episode": {"min_spawn_separation": 410}}', "episode.min_spawn_separation"),
    ("nesting", '{"description": ' + "[" * 600 + "]" * 600 + "}", "description" + "[0]" * 31),
    ("int-literal", '{"arena": {"width": 1' + "0" * 400 + "}}", "arena.width"),
    ("count", '{"obstacle_generator": {"count": 1000000000000, "radius_min": 1, "radius_max": 2}}',
     "obstacle_generator.count"),
    ("vx_max", '{"evader": {"vx_max": 1.7e308}}', "evader.vx_max"),
    ("non-overlap-count", '{"obstacle_generator": {"count": 1000000, "radius_min": 1, "radius_max": 2, '
     '"allow_overlap": false}}', "obstacle_generator.count"),
    ("non-overlap-area", '{"obstacle_generator": {"count": 2000, "radius_min": 5, "radius_max": 5, '
     '"allow_overlap": false}}', "obstacle_generator"),
    ("k_V-v_c", '{"reward": {"k_V": 1e308, "v_c": 1e308}}', "reward.v_c"),
    ("k_D", '{"reward": {"k_D": 1e308}}', "reward.k_D"),
]


@pytest.mark.parametrize("case,text,path", CATALOGUE, ids=[c[0] for c in CATALOGUE])
def test_catalogue_through_gym_make(tmp_path, case, text, path):
    file = tmp_path / f"{case}.json"
    file.write_text(text)
    start = time.perf_counter()
    with pytest.raises(ScenarioError) as info:
        gym.make("uavsim/Pursuit-v0", scenario=str(file))
    assert time.perf_counter() - start < FAST
    assert info.value.path == path and str(info.value).startswith(f"{file}: {path}: ")


def test_catalogue_through_the_real_command_line(tmp_path):
    import subprocess
    import sys

    files = []
    for case, text, _ in CATALOGUE:
        files.append(tmp_path / f"{case}.json")
        files[-1].write_text(text)
    run = subprocess.run([sys.executable, "-m", "uavsim", "scenario", "check", "--episodes", "0", *map(str, files)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 1 and run.stderr == "", run.stderr
    lines = run.stdout.splitlines()
    assert len(lines) == len(CATALOGUE)
    for line, file, (_, _, path) in zip(lines, files, CATALOGUE):
        assert line.startswith(f"ERROR {file}: {path}: "), line
