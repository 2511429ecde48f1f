"""tools/failed_flights.py: re-flies a benchmark's failed episodes with the benchmark's settings and
draws them; checked against the same episodes flown directly through gym.make."""
import importlib.util
import json
from pathlib import Path

import gymnasium as gym
import pytest

import uavsim  # noqa: F401  (registers the env)
from uavsim.policies import pursuit_policy

ROOT = Path(__file__).resolve().parents[1]
OBSTACLES = [[150.0, 150.0, 20.0], [80.0, 80.0, 15.0], [220.0, 220.0, 15.0], [150.0, 60.0, 12.0]]


def _tool():
    spec = importlib.util.spec_from_file_location("failed_flights", ROOT / "tools" / "failed_flights.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _result(tmp_path, seeds):
    spec = {"levels": 9, "layouts": 5, "attempts": 10, "radius_min": 10.0, "radius_max": 25.0,
            "width": 300.0, "height": 300.0, "layout_seed": 10000, "max_count": None}
    data = {"kind": "uavsim maps benchmark",
            "suite": {"spec": spec, "levels": [{"count": 4, "layouts": [
                {"slot": 0, "seed": 7, "name": "density-n004-s7", "density": 0.05, "obstacles": OBSTACLES}]}]},
            "results": [{"model": "pursuit", "map": "density-n004-s7",
                         "failures": [{"seed": s, "outcome": "timeout", "steps": 500} for s in seeds]}]}
    path = tmp_path / "benchmark.json"
    path.write_text(json.dumps(data))
    return path


def _direct(seed):
    """The episode flown without the tool: the layout as explicit obstacles, the scripted pursuit."""
    doc = {"name": "m", "arena": {"width": 300.0, "height": 300.0},
           "obstacles": [{"x": x, "y": y, "radius": r} for x, y, r in OBSTACLES]}
    env = gym.make("uavsim/Pursuit-v0", scenario=doc)
    act = pursuit_policy(env.unwrapped.scenario)
    obs, info = env.reset(seed=seed)
    steps = 0
    while True:
        obs, _r, term, trunc, info = env.step(act(obs))
        steps += 1
        if term or trunc:
            return info["outcome"], steps


def test_it_reflies_the_recorded_seeds_as_the_env_flies_them_and_draws_them(tmp_path, capsys):
    tool = _tool()
    seeds = [3, 4]
    out = tmp_path / "f.png"
    assert tool.main(["pursuit", "--suite", str(_result(tmp_path, seeds)), "--map", "density-n004-s7",
                      "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    for seed, line in zip(seeds, lines):
        outcome, steps = _direct(seed)
        assert line.startswith(f"seed {seed}: {outcome} after {steps} steps")
        assert ("the result says timeout" in line) == (outcome != "timeout")
    assert out.stat().st_size > 10_000 and lines[-1] == f"written {out}"


def test_a_map_or_model_not_in_the_result_is_named(tmp_path):
    tool = _tool()
    suite = str(_result(tmp_path, [3]))
    with pytest.raises(SystemExit, match="--map: no layout 'density-n099-s1'"):
        tool.main(["pursuit", "--suite", suite, "--map", "density-n099-s1", "--out", str(tmp_path / "f.png")])
    with pytest.raises(SystemExit, match="mptd3-simple: not in the result \\(its models: pursuit\\)"):
        tool.main(["mptd3-simple", "--suite", suite, "--map", "density-n004-s7", "--out", str(tmp_path / "f.png")])


def test_outcome_keeps_only_the_failures_that_ended_so(tmp_path, capsys):
    tool = _tool()
    path = _result(tmp_path, [3, 4, 5])
    data = json.loads(path.read_text())
    data["results"][0]["failures"][1]["outcome"] = "collision"
    path.write_text(json.dumps(data))
    out = tmp_path / "f.png"
    assert tool.main(["pursuit", "--suite", str(path), "--map", "density-n004-s7", "--outcome", "collision",
                      "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2 and lines[0].startswith("seed 4: ") and out.is_file()
