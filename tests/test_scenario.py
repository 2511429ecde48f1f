"""Scenario loading and validation: bundled maps, the schema, overrides, every bad-scenario message."""
from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from jsonschema import Draft202012Validator

from uavsim import params as P
from uavsim.app.cli import main as cli_main
from uavsim.scenario import (
    SCENARIO_DIR,
    SECTIONS,
    ScenarioError,
    bundled_scenarios,
    draw_obstacles,
    episode_obstacles,
    load_scenario,
    obstacles_array,
    scenario_hash,
    scenario_schema,
    scenario_to_dict,
)

BUNDLED = ("simple", "complex", "generated-1000")


def write(tmp_path: Path, doc, name: str = "case.json") -> Path:
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


def error_of(source, **overrides) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        load_scenario(source, **overrides)
    return info.value


def assert_error(source, path: str, *fragments: str, **overrides) -> ScenarioError:
    err = error_of(source, **overrides)
    assert err.path == path, str(err)
    for fragment in fragments:
        assert fragment in str(err), f"{fragment!r} not in {str(err)!r}"
    return err


# --------------------------------------------------------------------------------------------
# bundled scenarios and the schema


def test_bundled_names_are_listed():
    assert set(BUNDLED) <= set(bundled_scenarios())


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_scenario_equals_its_json(name):
    doc = json.loads((SCENARIO_DIR / f"{name}.json").read_text())
    s = load_scenario(name)
    assert s.name == doc["name"] == name
    assert s.description == doc["description"]
    assert (s.arena.width, s.arena.height) == (doc["arena"]["width"], doc["arena"]["height"])
    if "obstacles" in doc:
        expected = [[o["x"], o["y"], o["radius"]] for o in doc["obstacles"]]
        assert obstacles_array(s).tolist() == expected
        assert s.generator is None
    else:
        gen = doc["obstacle_generator"]
        assert dataclasses.asdict(s.generator) == {"count_max": None, **gen}
        assert len(s.obstacles) == gen["count"]
    for section in ("pursuer", "evader", "lidar", "reward", "episode"):
        for key, value in doc.get(section, {}).items():
            assert getattr(getattr(s, section), key) == value
    assert Path(s.source) == SCENARIO_DIR / f"{name}.json"


def test_bundled_maps_match_the_paper_figures():
    simple, complex_ = load_scenario("simple"), load_scenario("complex")
    assert 5 <= len(simple.obstacles) <= 8
    assert 15 <= len(complex_.obstacles) <= 25
    for s in (simple, complex_):
        xyr = obstacles_array(s)
        gaps = np.hypot(*(xyr[:, None, :2] - xyr[None, :, :2]).transpose(2, 0, 1)) - xyr[:, None, 2] - xyr[None, :, 2]
        np.fill_diagonal(gaps, np.inf)
        assert gaps.min() >= 10, f"{s.name}: two obstacles closer than 10 units"


def test_generated_1000_layout_is_the_seeded_draw():
    s = load_scenario("generated-1000")
    again = draw_obstacles(s.generator, s.arena, np.random.default_rng(s.generator.seed))
    np.testing.assert_array_equal(obstacles_array(s), again)
    assert obstacles_array(s)[:, 2].min() >= 1.0 and obstacles_array(s)[:, 2].max() <= 2.0


def test_schema_is_valid_and_accepts_every_bundled_file():
    schema = scenario_schema()
    Draft202012Validator.check_schema(schema)
    validator = Draft202012Validator(schema)
    for name in BUNDLED:
        doc = json.loads((SCENARIO_DIR / f"{name}.json").read_text())
        assert doc["$schema"] == "../uavsim/schemas/scenario.schema.json"
        assert (SCENARIO_DIR / doc["$schema"]).resolve().is_file()
        assert list(validator.iter_errors(doc)) == []


def test_schema_has_every_field_with_its_default_and_description():
    props = scenario_schema()["properties"]
    for section, cls in SECTIONS.items():
        sec = props[section]
        assert sec["additionalProperties"] is False
        assert set(sec["properties"]) == {f.name for f in dataclasses.fields(cls)}
        for f in dataclasses.fields(cls):
            entry = sec["properties"][f.name]
            assert entry["description"], f"{section}.{f.name} has no description"
            assert entry["default"] == f.default, f"{section}.{f.name}: schema default differs from params.py"


def test_round_trip_through_dict_and_json():
    for name in BUNDLED:
        s = load_scenario(name)
        d = scenario_to_dict(s)
        assert load_scenario(json.loads(json.dumps(d))) == dataclasses.replace(s, source=None)


def test_scenario_hash_is_content_only_and_stable_across_processes():
    s = load_scenario("simple")
    digest = scenario_hash(s)
    assert len(digest) == 64 and int(digest, 16) >= 0
    reordered = {k: v for k, v in reversed(list(scenario_to_dict(s).items()))}
    assert scenario_hash(load_scenario(reordered)) == digest  # key order and source are not content
    assert scenario_hash(dataclasses.replace(s, arena=P.ArenaParams(300, 300))) == digest  # 300 == 300.0
    assert scenario_hash(load_scenario("simple", k_T=11)) != digest
    assert scenario_hash(load_scenario("complex")) != digest
    gen = {"count": 3, "radius_min": 1, "radius_max": 2}
    big = [scenario_hash(load_scenario({"obstacle_generator": dict(gen, seed=2 ** 60 + i)})) for i in range(2)]
    assert big[0] != big[1]  # seeds past float precision stay distinct
    code = "from uavsim.scenario import load_scenario, scenario_hash; print(scenario_hash(load_scenario('simple')))"
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env={**os.environ, "PYTHONHASHSEED": "123"})
    assert other.stdout.strip() == digest, other.stderr


def test_scenario_source_is_revalidated_and_overridable():
    s = load_scenario("simple")
    assert load_scenario(s) == s
    assert load_scenario(s, k_T=3).reward.k_T == 3.0
    bad = dataclasses.replace(s, episode=dataclasses.replace(s.episode, capture_radius=-2.0))
    assert_error(bad, "episode.capture_radius", "must be > 0, got -2")


def test_scenario_is_frozen():
    s = load_scenario("simple")
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.name = "x"


def test_ints_become_floats_where_declared():
    s = load_scenario({"arena": {"width": 200}, "obstacles": [{"x": 50, "y": 50, "radius": 5}]})
    assert type(s.arena.width) is float and type(s.obstacles[0].radius) is float
    assert type(load_scenario({"lidar": {"n_rays": 7.0}}).lidar.n_rays) is int


def test_path_source_and_its_label(tmp_path):
    path = write(tmp_path, {"name": "mine", "reward": {"k_T": 3}})
    s = load_scenario(path)
    assert (s.name, s.reward.k_T, s.source) == ("mine", 3.0, str(path))
    assert load_scenario(str(path)) == s


# --------------------------------------------------------------------------------------------
# overrides


def test_overrides_set_each_flat_name():
    s = load_scenario("simple", capture_radius=3, noise=True, lidar_range=20, v_p_max=3, max_steps=100, width=400)
    assert s.episode.capture_radius == 3.0 and s.lidar.noise is True and s.lidar.range == 20.0
    assert s.pursuer.v_max == 3.0 and s.episode.max_steps == 100 and s.arena.width == 400.0


def test_every_flat_override_name_maps_to_a_field():
    for key, (section, field) in P.OVERRIDES.items():
        default = getattr(getattr(P.Scenario(), section), field)
        if isinstance(default, bool):
            value = not default
        elif isinstance(default, int):
            value = default + 1
        else:
            value = default / 2 if key == "fov_deg" else default * 1.5 + 0.25
        s = load_scenario({}, **{key: value})
        assert getattr(getattr(s, section), field) == value != default, key


def test_obstacle_overrides_accept_tuples_dicts_arrays():
    want = [(100.0, 100.0, 10.0), (200.0, 200.0, 5.0)]
    for given in (want, [list(t) for t in want], [dict(x=a, y=b, radius=c) for a, b, c in want], np.array(want)):
        assert obstacles_array(load_scenario("simple", obstacles=given)).tolist() == [list(t) for t in want]
    assert load_scenario("generated-1000", obstacles=[]).generator is None


def test_generator_and_spawn_overrides():
    s = load_scenario("simple", generator={"count": 10, "radius_min": 3, "radius_max": 6, "seed": 4})
    assert len(s.obstacles) == 10 and s.generator.seed == 4
    s = load_scenario("simple", pursuer_spawn={"x": 20, "y": 20, "heading": 1.0}, evader_spawn={"x": 280, "y": 280})
    assert s.pursuer.spawn == P.PursuerSpawn(20.0, 20.0, 1.0) and s.evader.spawn == P.EvaderSpawn(280.0, 280.0)
    assert load_scenario(s, pursuer_spawn=None).pursuer.spawn is None


def test_bad_override_value_names_the_keyword():
    err = assert_error("simple", "capture_radius", "must be > 0, got -1", capture_radius=-1)
    assert str(err) == "make(..., capture_radius=-1): capture_radius: must be > 0, got -1"
    assert_error("simple", "noise", "must be true or false, got 1", noise=1)
    assert_error("simple", "max_steps", "must be an integer", max_steps=2.5)
    assert_error("simple", "k_T", "must be a number, got true (a boolean)", k_T=True)
    assert_error("simple", "capture_radius", "must be a finite number, got NaN", capture_radius=math.nan)
    assert_error("simple", "obstacles[1].radius", "must be > 0, got -3", obstacles=[(1, 1, 1), (150, 150, -3)])
    assert_error("simple", "obstacles[0]", "must be (x, y, radius)", obstacles=[(1, 2)])
    assert_error("simple", "generator", 'missing required key "radius_max"', generator={"count": 1, "radius_min": 1})
    assert_error("simple", "pursuer_spawn", 'missing required key "y"', pursuer_spawn={"x": 10})
    assert_error("simple", "evader_spawn.vx", "must be a number or null", evader_spawn={"x": 10, "y": 10, "vx": "fast"})


def test_unknown_override_lists_valid_names():
    err = assert_error("simple", "capture_radus", "unknown keyword", 'did you mean "capture_radius"', capture_radus=3)
    for name in list(P.OVERRIDES) + ["obstacles", "generator", "pursuer_spawn", "evader_spawn"]:
        assert name in err.problem


def test_override_breaking_the_layout_names_source_and_override():
    err = assert_error("simple", "obstacles[1]", "extends past the right wall", width=100)
    assert err.source == "simple.json with make(..., width=100)"


def test_obstacles_and_generator_overrides_together():
    assert_error("simple", "generator", "not both", obstacles=[(1, 1, 1)], generator={"count": 1, "radius_min": 1, "radius_max": 1})


# --------------------------------------------------------------------------------------------
# bad scenario files: every case names the JSON path and the problem


BAD_DOCUMENTS = [
    ("obstacles[3].radius", ["must be > 0, got -1"],
     {"obstacles": [{"x": 50, "y": 50, "radius": 5}] * 3 + [{"x": 150, "y": 150, "radius": -1}]}),
    ("arena.width", ["must be a number, got true (a boolean)"], {"arena": {"width": True}}),
    ("arena.width", ['must be a number, got "300" (a string)'], {"arena": {"width": "300"}}),
    ("lidar.n_rays", ["must be an integer, got 2.5"], {"lidar": {"n_rays": 2.5}}),
    ("lidar.noise", ["must be true or false, got 0"], {"lidar": {"noise": 0}}),
    ("lidar.fov_deg", ["must be <= 360, got 400"], {"lidar": {"fov_deg": 400}}),
    ("episode.capture_radius", ["must be > 0, got 0"], {"episode": {"capture_radius": 0}}),
    ("arena.height", ["must be > 0, got -300"], {"arena": {"height": -300}}),
    ("evader.max_redraws", ["must be >= 0, got -1"], {"evader": {"max_redraws": -1}}),
    ("reward.k_t", ["unknown key", 'did you mean "k_T"', "k_theta"], {"reward": {"k_t": 1}}),
    ("obstacle", ["unknown key", 'did you mean "obstacles"'], {"obstacle": []}),
    ("episode.foo", ["unknown key.", "capture_radius"], {"episode": {"foo": 1}}),
    ("obstacles[0].r", ["unknown key", 'did you mean "radius"'], {"obstacles": [{"x": 1, "y": 1, "r": 1, "radius": 1}]}),
    ("obstacles[0]", ['missing required key "radius"'], {"obstacles": [{"x": 1, "y": 1}]}),
    ("obstacles", ["must be a list"], {"obstacles": {"x": 1}}),
    ("pursuer", ["must be an object"], {"pursuer": [1, 2]}),
    ("obstacle_generator", ["either obstacles or obstacle_generator, not both"],
     {"obstacles": [], "obstacle_generator": {"count": 1, "radius_min": 1, "radius_max": 2}}),
    ("obstacles[0]", ["extends past the right wall", "x + radius = 305 > width 300"],
     {"obstacles": [{"x": 295, "y": 100, "radius": 10}]}),
    ("obstacles[1]", ["extends past the bottom wall", "y - radius = -2 < 0"],
     {"obstacles": [{"x": 100, "y": 100, "radius": 10}, {"x": 100, "y": 3, "radius": 5}]}),
    ("obstacle_generator.radius_min", ["must be <= radius_max (2), got 3"],
     {"obstacle_generator": {"count": 1, "radius_min": 3, "radius_max": 2}}),
    ("obstacle_generator.radius_max", ["cannot fit in the 300 x 300 arena"],
     {"obstacle_generator": {"count": 1, "radius_min": 3, "radius_max": 200}}),
    ("obstacle_generator.count", ["must be >= 0, got -5"],
     {"obstacle_generator": {"count": -5, "radius_min": 1, "radius_max": 2}}),
    ("obstacle_generator", ["could not place 100 non-overlapping circles", "allow_overlap"],
     {"obstacle_generator": {"count": 100, "radius_min": 20, "radius_max": 30, "allow_overlap": False}}),
    ("pursuer.spawn", ["(150, 160) is inside obstacles[0]"],
     {"obstacles": [{"x": 150, "y": 150, "radius": 20}], "pursuer": {"spawn": {"x": 150, "y": 160}}}),
    ("evader.spawn", ["is 2 from the surface of obstacles[0]", "spawn_clearance = 5"],
     {"obstacles": [{"x": 150, "y": 150, "radius": 20}], "evader": {"spawn": {"x": 150, "y": 172}}}),
    ("evader.spawn", ["(350, 10) is outside the 300 x 300 arena"], {"evader": {"spawn": {"x": 350, "y": 10}}}),
    ("pursuer.spawn", ["is 2 from the left wall"], {"pursuer": {"spawn": {"x": 2, "y": 100}}}),
    ("pursuer.spawn.heading", ["must be a number or null"], {"pursuer": {"spawn": {"x": 20, "y": 20, "heading": "north"}}}),
    ("evader.spawn", ["is 10 from the pursuer's fixed spawn", "min_spawn_separation = 30"],
     {"pursuer": {"spawn": {"x": 100, "y": 100}}, "evader": {"spawn": {"x": 110, "y": 100}}}),
    ("pursuer.v0", ["must be <= pursuer.v_max (2), got 3"], {"pursuer": {"v0": 3}}),
    ("episode.min_spawn_separation", ["500 is more than any two spawns can be apart"],
     {"episode": {"min_spawn_separation": 500}}),
    ("episode.spawn_clearance", ["150 leaves no room for a spawn"], {"episode": {"spawn_clearance": 150}}),
    ("pursuer.spawn", ["an obstacle of the per-episode test draw np.random.default_rng("],
     {"obstacle_generator": {"count": 300, "radius_min": 5, "radius_max": 10, "per_episode": True},
      "pursuer": {"spawn": {"x": 100, "y": 100}}}),
]


@pytest.mark.parametrize("path,fragments,doc", BAD_DOCUMENTS, ids=[f"{i}-{c[0]}" for i, c in enumerate(BAD_DOCUMENTS)])
def test_bad_scenario_file_message(tmp_path, path, fragments, doc):
    file = write(tmp_path, doc, "bad.json")
    err = assert_error(file, path, *fragments)
    assert str(err).startswith(f"{file}: {path}: ")


@pytest.mark.parametrize("literal,shown", [("NaN", "NaN"), ("Infinity", "Infinity"), ("-Infinity", "-Infinity"), ("1e999", "Infinity")])
def test_non_finite_numbers_rejected(tmp_path, literal, shown):
    file = write(tmp_path, '{"reward": {"k_T": %s}}' % literal)
    assert_error(file, "reward.k_T", f"must be a finite number, got {shown}")
    file = write(tmp_path, '{"obstacles": [{"x": 1, "y": 2, "radius": 3}, {"x": %s, "y": 2, "radius": 3}]}' % literal)
    assert_error(file, "obstacles[1].x", "must be a finite number")


def test_malformed_json_gives_line_and_column(tmp_path):
    file = write(tmp_path, '{\n  "arena": {"width": 300,,}\n}')
    err = assert_error(file, "line 2, column 26", "invalid JSON")
    assert str(err).startswith(f"{file}: line 2, column 26: invalid JSON: ")


def test_duplicate_key_is_rejected(tmp_path):
    file = write(tmp_path, '{"obstacles": [{"x": 1, "y": 2, "radius": 3, "x": 5}]}')
    assert_error(file, "obstacles[0].x", "key given twice")


def test_top_level_must_be_an_object(tmp_path):
    assert_error(write(tmp_path, "[1, 2]"), "", "must be a JSON object", "got a list")


def test_unknown_bundled_name_lists_the_bundled():
    err = assert_error("simpel", "", "no bundled scenario", "simple", "complex", "generated-1000")
    assert err.source == "simpel"


def test_missing_file():
    assert_error("/nonexistent/dir/x.json", "", "no such file")


def blocked_arena(hole: bool) -> dict:
    """A 100 x 100 arena tiled by radius-10 circles every 10 units; ``hole`` frees a 3x3 block
    in the middle, leaving a free patch far narrower than the 30-unit spawn separation."""
    centres = [(x, y) for x in range(10, 91, 10) for y in range(10, 91, 10)]
    if hole:
        centres = [(x, y) for x, y in centres if not (40 <= x <= 60 and 40 <= y <= 60)]
    return {"arena": {"width": 100, "height": 100}, "obstacles": [{"x": x, "y": y, "radius": 10} for x, y in centres]}


def test_map_without_any_free_point_is_rejected():
    assert_error(blocked_arena(hole=False), "obstacles", "no valid spawn exists", "no free point")


def test_map_without_a_separated_pair_is_rejected():
    err = assert_error(blocked_arena(hole=True), "obstacles", "no valid spawn pair exists", "min_spawn_separation = 30")
    # the same map is fine once the separation fits in the free patch
    load_scenario(blocked_arena(hole=True), min_spawn_separation=5)
    assert "widest" in err.problem


def test_map_without_an_evader_spawn_far_from_a_fixed_pursuer():
    doc = blocked_arena(hole=True)
    doc["pursuer"] = {"spawn": {"x": 50, "y": 50}}
    assert_error(doc, "obstacles", "no valid evader spawn exists", "fixed spawn at (50, 50)")


def test_generator_layout_without_spawns_is_rejected():
    doc = {"arena": {"width": 60, "height": 60}, "obstacle_generator": {"count": 400, "radius_min": 3, "radius_max": 4, "seed": 1}}
    assert_error(doc, "obstacle_generator", "no valid spawn")


# --------------------------------------------------------------------------------------------
# obstacle generation


def test_draw_obstacles_inside_arena_and_in_radius_range():
    gen = P.ObstacleGenerator(count=500, radius_min=2.0, radius_max=9.0)
    arena = P.ArenaParams(200.0, 100.0)
    xyr = draw_obstacles(gen, arena, np.random.default_rng(3))
    x, y, r = xyr.T
    assert xyr.shape == (500, 3)
    assert r.min() >= 2 and r.max() <= 9
    assert (x - r).min() >= 0 and (x + r).max() <= 200 and (y - r).min() >= 0 and (y + r).max() <= 100
    np.testing.assert_array_equal(xyr, draw_obstacles(gen, arena, np.random.default_rng(3)))


def test_draw_obstacles_non_overlapping():
    gen = P.ObstacleGenerator(count=60, radius_min=5.0, radius_max=12.0, allow_overlap=False)
    xyr = draw_obstacles(gen, P.ArenaParams(), np.random.default_rng(0))
    d = np.hypot(xyr[:, None, 0] - xyr[None, :, 0], xyr[:, None, 1] - xyr[None, :, 1])
    gap = d - xyr[:, None, 2] - xyr[None, :, 2]
    np.fill_diagonal(gap, np.inf)
    assert xyr.shape == (60, 3) and gap.min() >= 0


def test_draw_1000_obstacles_inside_the_arena():
    gen = P.ObstacleGenerator(count=1000, radius_min=1.0, radius_max=2.0)
    rng = np.random.default_rng(0)
    for g in (gen, dataclasses.replace(gen, allow_overlap=False)):
        xyr = draw_obstacles(g, P.ArenaParams(), rng)
        assert xyr.shape == (1000, 3)
        assert np.all((xyr[:, 2] >= 1.0) & (xyr[:, 2] <= 2.0))
        assert np.all(xyr[:, :2] - xyr[:, 2:] >= 0) and np.all(xyr[:, :2] + xyr[:, 2:] <= 300)


def test_episode_obstacles_fixed_or_per_episode():
    fixed = load_scenario("simple")
    np.testing.assert_array_equal(episode_obstacles(fixed, np.random.default_rng(0)), obstacles_array(fixed))
    per = load_scenario("simple", generator={"count": 8, "radius_min": 5, "radius_max": 10, "per_episode": True})
    assert per.obstacles == ()
    a = episode_obstacles(per, np.random.default_rng(1))
    b = episode_obstacles(per, np.random.default_rng(2))
    assert a.shape == b.shape == (8, 3) and not np.array_equal(a, b)


# --------------------------------------------------------------------------------------------
# the command line


def test_cli_check_ok_and_error(tmp_path, capsys):
    good = write(tmp_path, {"name": "tiny", "obstacles": [{"x": 50, "y": 50, "radius": 5}]}, "good.json")
    bad = write(tmp_path, {"reward": {"k_T": -1}}, "bad.json")
    assert cli_main(["scenario", "check", str(good), "simple"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out == [f"OK  {good} (tiny: 1 obstacle)", "OK  simple (simple: 7 obstacles)"]
    assert cli_main(["scenario", "check", str(good), str(bad)]) == 1
    out = capsys.readouterr().out.splitlines()
    assert out[1] == f"ERROR {bad}: reward.k_T: must be >= 0, got -1"


def test_cli_check_warns_about_overlapping_circles_and_lists_every_bad_one(tmp_path, capsys):
    """Overlaps are allowed (the simulator takes the circles' union) but named, as the editor
    names them; every circle past a wall is an error, not just the first the loader meets."""
    circle = lambda x, y, r: {"x": x, "y": y, "radius": r}  # noqa: E731
    overlap = write(tmp_path, {"name": "two", "obstacles": [circle(100, 100, 20), circle(130, 100, 20)]}, "two.json")
    assert cli_main(["scenario", "check", str(overlap)]) == 0
    assert capsys.readouterr().out.splitlines() == [
        f"OK  {overlap} (two: 2 obstacles)",
        "  warning: obstacles[1]: circle (x=130, y=100, radius=20) overlaps obstacles[0] (x=100, y=100, radius=20) by 10",
    ]
    family = write(tmp_path, {"obstacle_layouts": [{"obstacles": [circle(50, 50, 5)]},
                                                   {"obstacles": [circle(50, 50, 5), circle(52, 50, 5)]}]}, "fam.json")
    assert cli_main(["scenario", "check", "--episodes", "0", str(family)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[1:] == ["  warning: obstacle_layouts[1].obstacles[1]: circle (x=52, y=50, radius=5) overlaps "
                       "obstacle_layouts[1].obstacles[0] (x=50, y=50, radius=5) by 8"]
    bad = write(tmp_path, {"obstacles": [circle(-1, 50, 5), circle(100, 100, 20), circle(298, 50, 5),
                                         circle(110, 100, 5)]}, "bad.json")
    assert cli_main(["scenario", "check", str(bad)]) == 1
    out = capsys.readouterr().out.splitlines()
    assert out[0] == (f"ERROR {bad}: obstacles[0]: circle (x=-1, y=50, radius=5) extends past the left wall "
                      "(x - radius = -6 < 0); obstacles must lie fully inside the 300 x 300 arena")
    assert out[1] == ("  also: obstacles[2]: circle (x=298, y=50, radius=5) extends past the right wall "
                      "(x + radius = 303 > width 300); obstacles must lie fully inside the 300 x 300 arena")
    assert out[2:] == ["  warning: obstacles[3]: circle (x=110, y=100, radius=5) overlaps obstacles[1] "
                       "(x=100, y=100, radius=20) by 15"]


def test_cli_check_real_command(tmp_path):
    bad = write(tmp_path, "{", "broken.json")
    files = [str(SCENARIO_DIR / f"{n}.json") for n in BUNDLED]
    run = subprocess.run([sys.executable, "-m", "uavsim", "scenario", "check", *files, str(bad)],
                         capture_output=True, text=True, timeout=60)
    lines = run.stdout.splitlines()
    assert run.returncode == 1, run.stderr
    assert [line.split()[0] for line in lines] == ["OK"] * 3 + ["ERROR"]
    assert "generated-1000: 1000 obstacles" in lines[2]
    assert lines[3].startswith(f"ERROR {bad}: line 1, column 2: invalid JSON")


# --------------------------------------------------------------------------------------------
# map families: count_max draws the number of circles per layout


FAMILY = {"count": 2, "count_max": 6, "radius_min": 5, "radius_max": 10, "per_episode": True, "allow_overlap": False}


def test_count_max_draws_the_count_first_then_the_circles():
    """One rng.integers(count, count_max + 1) call, then exactly the draws of a fixed count."""
    s = load_scenario("simple", generator=FAMILY)
    for seed in range(20):
        n = int(np.random.default_rng(seed).integers(2, 7))
        rng = np.random.default_rng(seed)
        rng.integers(2, 7)
        fixed = dataclasses.replace(s.generator, count=n, count_max=None)
        expected = draw_obstacles(fixed, s.arena, rng)
        got = episode_obstacles(s, np.random.default_rng(seed))
        np.testing.assert_array_equal(got, expected)
    counts = {len(episode_obstacles(s, np.random.default_rng(seed))) for seed in range(200)}
    assert counts == {2, 3, 4, 5, 6}  # every count of the range, nothing outside it


def test_count_max_is_checked_and_the_densest_maps_are_checked_too():
    assert_error({"obstacle_generator": {**FAMILY, "count_max": 1}}, "obstacle_generator.count_max",
                 "must be >= count (2), got 1")
    # 160 circles of radius 10 would cover 56 % of the arena, past the jamming limit: a family whose
    # smallest maps are fine fails at load time because its densest draws are checked too
    dense = {**FAMILY, "count_max": 160, "radius_min": 10, "radius_max": 10}
    assert_error({"obstacle_generator": dense}, "obstacle_generator", "could not place 160")
    load_scenario({"obstacle_generator": {**dense, "count_max": 40}})


def test_count_max_absent_keeps_the_scenario_dict_and_hash_of_files_without_it():
    from uavsim.scenario import scenario_hash, scenario_to_dict

    plain = load_scenario("generated-1000")
    assert "count_max" not in scenario_to_dict(plain)["obstacle_generator"]
    family = load_scenario("simple", generator=FAMILY)
    back = load_scenario(scenario_to_dict(family))
    assert back.generator == family.generator and scenario_hash(back) == scenario_hash(family)
    assert scenario_hash(family) != scenario_hash(load_scenario("simple", generator={**FAMILY, "count_max": 7}))


def test_cli_check_names_a_family_range(tmp_path, capsys):
    path = write(tmp_path, {"name": "fam", "obstacle_generator": FAMILY}, "fam.json")
    assert cli_main(["scenario", "check", "--episodes", "20", str(path)]) == 0
    assert capsys.readouterr().out.strip() == f"OK  {path} (fam: 2-6 obstacles drawn per episode; 0 of 20 sampled episodes failed)"
