"""`uavsim train --config FILE` with a run's own config.json: the same run again, flags win, clear errors."""
import csv
import json
from pathlib import Path

import pytest

from uavsim.app.cli import main

pytestmark = pytest.mark.usefixtures("one_torch_thread")

# learning_starts 60: the 2-episode runs below take gradient steps (the losses are in metrics.csv)
TINY = ["--set", "hidden_sizes=[32,32]", "--set", "batch_size=32", "--set", "learning_starts=60",
        "--set", "success_pool_size=5000", "--set", "failure_pool_size=5000"]
QUIET = ["--no-progress", "--no-tensorboard", "--threads", "1"]
REPO = Path(__file__).resolve().parents[1]


def _metrics(run):
    with open(run / "metrics.csv", newline="") as f:
        return [r[:-1] for r in csv.reader(f)]  # all but wall_time


def _config(run):
    return json.loads((run / "config.json").read_text())


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    """A 2-episode run with a seed, env settings and an agent config of its own."""
    run = tmp_path_factory.mktemp("cfg") / "a"
    assert main(["train", "--episodes", "2", "--seed", "3", "--out", str(run), "--env-kwargs", "capture_radius=4",
                 *TINY, *QUIET]) == 0
    return run


def test_a_runs_config_json_trains_the_same_run_again(source, tmp_path):
    rows = _metrics(source)
    assert len(rows) == 3 and rows[2][7] != ""  # two episodes, with updates
    again = tmp_path / "b"
    assert main(["train", "--config", str(source / "config.json"), "--out", str(again), "--episodes", "2", *QUIET]) == 0
    assert _metrics(again) == rows
    assert _config(again) == _config(source)  # seed, env settings, map content, agent config: all taken over
    assert _config(again)["env_settings"] == {"capture_radius": 4}


def test_flags_override_the_files_run_keys(source, tmp_path):
    other = tmp_path / "c"
    assert main(["train", "--config", str(source / "config.json"), "--out", str(other), "--seed", "4",
                 "--set", "batch_size=16", "--env-kwargs", "capture_radius=5", "--episodes", "1", *QUIET]) == 0
    config, first = _config(other), _config(source)
    assert config["seed"] == 4 and config["episodes"] == 1 and config["env_settings"] == {"capture_radius": 5}
    assert config["agent_config"] == {**first["agent_config"], "batch_size": 16}
    radius = [c["scenario_dict"]["episode"]["capture_radius"] for c in (config, first)]
    assert radius == [5, 4]
    assert _metrics(other)[1] != _metrics(source)[1]  # another seed, another first episode


def test_the_files_episodes_are_the_default(source, tmp_path):
    again = tmp_path / "d"
    assert main(["train", "--config", str(source / "config.json"), "--out", str(again), *QUIET]) == 0
    assert _config(again)["episodes"] == 2 and len(_metrics(again)) == 3


def _edited(source, tmp_path, edit):
    config = _config(source)
    edit(config)
    path = tmp_path / "config.json"
    path.write_text(json.dumps(config))
    return path


@pytest.mark.parametrize("edit, message", [
    (lambda c: c["agent_config"].update(batch_sise=3),
     'agent_config.batch_sise: unknown mptd3 config key; did you mean "batch_size"?'),
    (lambda c: c.update(sede=3), 'sede: unknown config key; did you mean "seed"?'),
    (lambda c: c["agent_config"].update(batch_size=0), "agent_config.batch_size: must be >= 1, got 0"),
    (lambda c: c.update(seed="three"), 'seed: must be an integer, got a string "three"'),
    (lambda c: c.update(episodes=0), "episodes: must be >= 1, got 0"),
    (lambda c: c.update(env_settings={"capture_radius": -1}), "env_settings.capture_radius: must be > 0"),
    (lambda c: c.update(algo="ppo"), "algo: unknown algorithm 'ppo'"),
])
def test_errors_name_the_file_and_the_key(source, tmp_path, capsys, edit, message):
    path = _edited(source, tmp_path, edit)
    assert main(["train", "--config", str(path), "--out", str(tmp_path / "x"), *QUIET]) == 2
    err = capsys.readouterr().err
    assert f"{path}: {message}" in err
    assert not (tmp_path / "x").exists()


def test_another_algo_than_the_files_says_which_keys_do_not_fit(source, tmp_path, capsys):
    assert main(["train", "--config", str(source / "config.json"), "--algo", "td3", "--out", str(tmp_path / "x"),
                 *QUIET]) == 2
    err = capsys.readouterr().err
    assert "agent_config.temporary_pool_size: unknown td3 config key" in err and "a mptd3 run's config" in err


def test_an_agent_config_file_still_works_and_gets_did_you_mean(tmp_path, capsys):
    good = tmp_path / "agent.json"
    good.write_text(json.dumps({"hidden_sizes": [16, 16], "batch_size": 8, "learning_starts": 10}))
    run = tmp_path / "p"
    assert main(["train", "--env", "Pendulum-v1", "--algo", "td3", "--config", str(good), "--episodes", "1",
                 "--set", "batch_size=16", "--out", str(run), *QUIET]) == 0
    config = _config(run)["agent_config"]
    assert config["hidden_sizes"] == [16, 16] and config["batch_size"] == 16 and config["learning_starts"] == 10
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"lerning_rate": 1e-3}))
    assert main(["train", "--env", "Pendulum-v1", "--config", str(bad), "--out", str(tmp_path / "q"), *QUIET]) == 2
    err = capsys.readouterr().err
    assert f'{bad}: lerning_rate: unknown mptd3 config key; did you mean "learning_rate"?' in err


def test_a_config_json_of_an_older_run_is_accepted(tmp_path):
    """runs/repro/td3-s0/config.json predates the stored map content: its map by name, its noise flag."""
    old = REPO / "runs" / "repro" / "td3-s0" / "config.json"
    assert "scenario_dict" not in json.loads(old.read_text())
    run = tmp_path / "old"
    assert main(["train", "--config", str(old), "--episodes", "1", "--max-steps", "50", "--set", "buffer_size=1000",
                 "--set", "hidden_sizes=[16,16]", "--out", str(run), *QUIET]) == 0
    config = _config(run)
    assert config["algo"] == "td3" and config["scenario"] == "simple" and config["noise"] is False
    assert config["agent_config"]["buffer_size"] == 1000
