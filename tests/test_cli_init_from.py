"""`uavsim train --init-from`: a new run on another map starts from a trained agent's networks."""
from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from agents.checkpoint import read_file
from agents.warmstart import NETWORKS, export_networks
from uavsim.app.cli import main

ROOT = Path(__file__).resolve().parents[1]

QUIET = ["--no-progress", "--no-tensorboard", "--threads", "1"]
TINY = ["--set", "hidden_sizes=[32,32]", "--set", "batch_size=32", "--set", "learning_starts=100", *QUIET]


@pytest.fixture(autouse=True)
def _restore_threads():
    before = torch.get_num_threads()
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    """A tiny run on simple with walls visible and k_T = 30 (settings a fine-tune must keep)."""
    run = tmp_path_factory.mktemp("src") / "src"
    assert main(["train", "--scenario", "simple", "--episodes", "50", "--max-steps", "300", "--out", str(run),
                 "--env-kwargs", "detect_walls=true", "k_T=30", *TINY]) == 0
    return run


def test_a_fine_tune_starts_from_the_source_networks_with_its_settings(source, tmp_path, capsys):
    out = tmp_path / "tuned"
    # learning_starts beyond the budget: no update happens, so the final networks are the source's
    assert main(["train", "--init-from", str(source), "--scenario", "complex", "--episodes", "2",
                 "--max-steps", "50", "--out", str(out), "--set", "learning_starts=100000", *QUIET]) == 0
    err = capsys.readouterr().err
    assert "detect_walls=true" in err and "k_T=30" in err  # said what it applied
    src, new = read_file(source / "checkpoint.pt"), read_file(out / "checkpoint.pt")
    for name in NETWORKS:
        assert all(torch.equal(src["agent"][name][k], new["agent"][name][k]) for k in src["agent"][name]), name
    assert new["config"]["hidden_sizes"] == [32, 32]  # the source's config, --set on top
    assert new["config"]["learning_starts"] == 100000
    # the fine-tuning defaults that --set left alone, and said so
    assert new["config"]["warmup_actions"] == "policy" and new["config"]["bc_alpha"] == 2.5
    assert 'fine-tuning settings: warmup_actions="policy" bc_alpha=2.5' in err and "learning_starts=10000" not in err
    config = json.loads((out / "config.json").read_text())
    assert config["init_from"]["init_from"] == str(source) and config["init_from"]["algo"] == "mptd3"
    assert config["scenario"] == "complex" and config["env_settings"] == {"detect_walls": True, "k_T": 30.0}


def test_a_flag_overrides_the_source_settings(source, tmp_path, capsys):
    out = tmp_path / "blind"
    assert main(["train", "--init-from", str(source), "--scenario", "complex", "--episodes", "1", "--max-steps", "20",
                 "--env-kwargs", "detect_walls=false", "--out", str(out), *QUIET]) == 0
    assert "k_T=30" in capsys.readouterr().err
    assert json.loads((out / "config.json").read_text())["env_settings"] == {"detect_walls": False, "k_T": 30.0}


def test_a_reward_the_maps_file_states_is_kept_and_the_sensor_is_the_sources(source, tmp_path, capsys):
    """The map's reward section is its author's objective: k_T and k_obs stated there stay; the
    lidar (the observation the networks read) is still the source's."""
    doc = json.loads((ROOT / "scenarios" / "complex.json").read_text())
    doc["reward"] = {"k_T": 20, "k_obs": 0.5}
    path = tmp_path / "mine.json"
    path.write_text(json.dumps(doc))
    out = tmp_path / "mine"
    assert main(["train", "--init-from", str(source), "--scenario", str(path), "--episodes", "1", "--max-steps", "20",
                 "--out", str(out), *QUIET]) == 0
    err = capsys.readouterr().err
    assert ("with the map's own reward: k_T=20, k_obs=0.5 (its reward section sets them; the agent trained with "
            "k_T=30.0, k_obs=1.5") in err
    config = json.loads((out / "config.json").read_text())
    assert config["env_settings"] == {"detect_walls": True}  # k_T not applied over the map's own
    assert config["scenario_dict"]["reward"]["k_T"] == 20 and config["scenario_dict"]["reward"]["k_obs"] == 0.5
    assert config["scenario_dict"]["lidar"]["detect_walls"] is True


def test_a_networks_file_is_a_source_and_an_actor_file_is_refused(source, tmp_path, capsys):
    nets = tmp_path / "networks.pt"
    export_networks(source / "checkpoint.pt", nets)
    assert read_file(nets)["kind"] == "networks"
    out = tmp_path / "from-nets"
    assert main(["train", "--init-from", str(nets), "--scenario", "simple", "--episodes", "1", "--max-steps", "20",
                 "--out", str(out), *QUIET]) == 0
    from agents.checkpoint import export_actor

    actor = tmp_path / "actor.pt"
    export_actor(source / "checkpoint.pt", actor)
    assert main(["train", "--init-from", str(actor), "--scenario", "simple", "--episodes", "1",
                 "--out", str(tmp_path / "x"), *QUIET]) != 0
    assert "critics" in capsys.readouterr().err


def test_init_from_errors_name_what_is_wrong(source, tmp_path, capsys):
    assert main(["train", "--init-from", str(tmp_path / "nowhere"), "--out", str(tmp_path / "a"), *QUIET]) != 0
    assert "no such file or folder" in capsys.readouterr().err
    assert main(["train", "--init-from", "td3-simple", "--out", str(tmp_path / "b"), *QUIET]) != 0
    assert "ships its actor only" in capsys.readouterr().err
    assert main(["train", "--init-from", str(source), "--algo", "td3", "--out", str(tmp_path / "c"), *QUIET]) != 0
    assert "--algo mptd3" in capsys.readouterr().err
    assert main(["train", "--resume", str(source), "--init-from", str(source), *QUIET]) != 0
    assert "--init-from" in capsys.readouterr().err
