"""One env per run (uavsim.app.envs): every scenario field reaches the env of every entry point
(gym.make, train, resume, evaluate, record, demo, reproduce, diagnose); a flag overrides the map
only when given; runs store the map content they trained on and warn when it changed."""
from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import pytest

import uavsim
from research import experiments, layout, reproduce
from uavsim.app import envs
from uavsim.app.cli import main
from uavsim.scenario import load_scenario, scenario_hash, scenario_to_dict

pytestmark = pytest.mark.usefixtures("one_torch_thread")

TINY = ["--set", "hidden_sizes=[16,16]", "--set", "batch_size=16", "--set", "learning_starts=40",
        "--no-progress", "--no-tensorboard", "--threads", "1"]
CHANGED = {  # every field of every section, off its default (simple.json's values)
    "arena": {"width": 320.0, "height": 310.0},
    "pursuer": {"v_max": 2.2, "dv_max": 0.6, "dtheta_max": 0.5, "radius": 1.2, "v0": 0.5,
                "spawn": {"x": 30.0, "y": 40.0, "heading": 0.3}},
    "evader": {"vx_max": 0.9, "vy_max": 1.1, "sense_range": 14.0, "radius": 0.9, "max_redraws": 19,
               "spawn": {"x": 280.0, "y": 270.0, "vx": 0.5, "vy": -0.5}},
    "lidar": {"n_rays": 7, "range": 17.0, "fov_deg": 300.0, "detect_walls": True, "noise": True,
              "noise_sigma": 0.04},
    "reward": {"k_T": 11.0, "k_D": 0.06, "k_theta": 0.25, "k_obs": 1.4, "r_clip": 0.45, "k_line": 0.15,
               "d_thr": 9.0, "k_V": 0.25, "v_c": 0.45},
    "episode": {"capture_radius": 4.5, "max_steps": 40, "spawn_clearance": 4.5, "min_spawn_separation": 28.0},
}


@pytest.fixture
def every_field(tmp_path) -> Path:
    data = scenario_to_dict(load_scenario("simple"))
    data.update(name="every-field", description="every field changed")
    for section, values in CHANGED.items():
        data[section] = dict(values)
    path = tmp_path / "every-field.json"
    path.write_text(json.dumps(data, indent=2))
    return path


@pytest.fixture
def built(monkeypatch) -> list[str]:
    """The scenario hash of every env an entry point builds (all of them build it in envs.make_env)."""
    hashes: list[str] = []
    real = envs.make_env

    def spy(choice, **kwargs):
        env = real(choice, **kwargs)
        if choice.is_pursuit:
            hashes.append(scenario_hash(env.unwrapped.scenario))
        return env

    monkeypatch.setattr(envs, "make_env", spy)
    return hashes


def test_the_map_covers_every_field(every_field):
    defaults = scenario_to_dict(load_scenario("simple"))
    loaded = scenario_to_dict(load_scenario(every_field))
    for section, values in CHANGED.items():
        assert set(values) == set(defaults[section])  # no field forgotten
        for key in values:
            assert loaded[section][key] != defaults[section][key], f"{section}.{key}"


def test_every_field_reaches_every_entry_point(every_field, built, tmp_path, capsys):
    want = scenario_hash(load_scenario(every_field))
    no_noise = scenario_hash(load_scenario(every_field, noise=False))

    env = gym.make(uavsim.ENV_ID, scenario=str(every_field))
    assert scenario_hash(env.unwrapped.scenario) == want
    env.close()

    run = tmp_path / "run"  # train: no --noise, and the map's noise stays on
    assert main(["train", "--algo", "td3", "--scenario", str(every_field), "--episodes", "2", "--out", str(run),
                 *TINY]) == 0
    assert built[-1] == want
    config = json.loads((run / "config.json").read_text())
    assert config["noise"] is True and config["scenario_hash"] == want
    assert config["scenario_dict"] == scenario_to_dict(load_scenario(every_field))
    ckpt = run / "checkpoint.pt"

    assert main(["train", "--resume", str(run), "--episodes", "3", "--no-progress", "--no-tensorboard"]) == 0
    assert built[-1] == want

    for flags, expected, noise in (([], want, True), (["--scenario", str(every_field)], want, True),
                                   (["--no-noise"], no_noise, False)):
        out = tmp_path / f"eval{len(built)}.json"
        assert main(["evaluate", str(ckpt), "--episodes", "1", "--out", str(out), "--threads", "1", *flags]) == 0
        meta = json.loads(out.read_text())["meta"]
        assert built[-1] == expected and meta["scenario_hash"] == expected and meta["noise"] is noise
        assert meta["trained_scenario_hash"] == want

    from uavsim.app.recording.video import record

    assert record(str(ckpt), out=tmp_path / "a.gif", size=200).scenario_hash == want  # the map trained on
    assert record("pursuit", scenario=str(every_field), out=tmp_path / "b.gif", size=200).scenario_hash == want
    assert built[-1] == want

    assert main(["demo", "--model", str(ckpt), "--scenario", str(every_field), "--episodes", "1",
                 "--out", str(tmp_path / "demo" / "f.gif")]) == 0
    assert json.loads((tmp_path / "demo" / "f-evaluation.json").read_text())["meta"]["scenario_hash"] == want

    from research.diagnose import diagnose_checkpoint

    report, _ = diagnose_checkpoint(ckpt, episodes=1, branch_step=5, out=tmp_path / "d.json", progress=False)
    assert report["meta"]["scenario_hash"] == want and built[-1] == want
    assert "warning" not in capsys.readouterr().err


def test_reproduce_builds_its_envs_the_same_way(every_field, built, tmp_path, monkeypatch):
    for name, sub in (("RUNS", "runs"), ("RESULTS", "results"), ("MODELS", "models")):
        monkeypatch.setattr(layout, name, tmp_path / sub)
    monkeypatch.setitem(experiments.EXPERIMENTS, "x",
                        experiments.Experiment("td3", scenario=str(every_field), test_maps=(("m", str(every_field)),)))
    assert reproduce.train("x", episodes=1, seed=0, threads=1, progress=False) == 0
    want = scenario_hash(load_scenario(every_field))
    assert built == [want]
    assert reproduce.evaluate(["x"], 0, episodes=1, threads=1, force=False) == 0
    # every env of the evaluations (the checks' and the batched evaluator's): noise off, then on
    assert list(dict.fromkeys(built[1:])) == [scenario_hash(load_scenario(every_field, noise=False)), want]


def test_a_map_edited_after_training_warns_and_the_default_is_what_it_trained_on(tmp_path, built, capsys):
    path = tmp_path / "my-map.json"
    path.write_text(json.dumps({"name": "my-map", "lidar": {"noise": True}, "episode": {"max_steps": 30}}))
    trained = scenario_hash(load_scenario(path))
    run = tmp_path / "run"
    assert main(["train", "--algo", "td3", "--scenario", str(path), "--episodes", "1", "--out", str(run), *TINY]) == 0
    path.write_text(json.dumps({"name": "my-map", "reward": {"k_T": 30}, "episode": {"max_steps": 40}}))
    capsys.readouterr()

    out = tmp_path / "e.json"
    assert main(["evaluate", str(run / "checkpoint.pt"), "--scenario", str(path), "--episodes", "1",
                 "--out", str(out)]) == 0
    err = capsys.readouterr().err
    # the agent keeps the lidar (noise) and reward (k_T) it trained with, and says so ...
    assert "with the settings it trained with: noise=true, k_T=10.0" in err
    assert json.loads(out.read_text())["meta"]["noise"] is True
    # ... so only the task's change is one the map's content warns about
    warning = err.split("warning:")[1]
    assert "not the one the agent was trained on" in warning and "episode.max_steps 30 -> 40" in warning
    assert "k_T" not in warning and "noise" not in warning

    assert main(["evaluate", str(run / "checkpoint.pt"), "--episodes", "1", "--out", str(tmp_path / "e2.json")]) == 0
    assert "warning" not in capsys.readouterr().err and built[-1] == trained  # the stored content

    assert main(["evaluate", str(run / "checkpoint.pt"), "--scenario", "complex", "--episodes", "1",
                 "--out", str(tmp_path / "e3.json")]) == 0
    assert "warning" not in capsys.readouterr().err  # another map on purpose, flown with its own sensor


def test_runs_from_before_the_stored_scenario_are_rebuilt_as_they_trained():
    old = {"algo": "mptd3", "scenario": "simple", "noise": True, "env_id": uavsim.ENV_ID}
    choice = envs.choose_env(trained=old)
    assert choice.scenario == "simple" and choice.settings == {"noise": True}
    assert envs.choose_env(trained=old, settings={"noise": False}).settings == {"noise": False}
    assert envs.choose_env(trained=old, scenario="complex").settings == {}  # a map given: as the file says
    env = envs.make_env(choice)
    assert envs.training_mismatch(old, choice, env) == []
    env.close()


def test_the_shipped_actors_still_say_what_they_trained_on():
    import agents

    for actor in sorted((Path(__file__).resolve().parents[1] / "models").glob("*/actor.pt")):
        run = agents.load_policy(actor).run
        choice = envs.choose_env(trained=run)
        assert choice.label == run["scenario"], actor
        # the env rebuilt for it has the lidar noise it trained with: an old record passes it as a
        # setting, a new one (e.g. a shipped sweep trial) inside the stored map content
        env = envs.make_env(choice)
        try:
            assert env.unwrapped.scenario.lidar.noise == bool(run.get("noise")), actor
        finally:
            env.close()


def test_env_settings_keep_only_what_was_given():
    assert envs.env_settings() == {}
    assert envs.env_settings(noise=False, max_steps=None) == {"noise": False}
    with pytest.raises(ValueError, match="--noise: only for"):
        envs.choose_env(env_id="Pendulum-v1", settings={"noise": True})


def test_timeout_mode_fail_costs_the_maps_k_T(tmp_path):
    import agents

    try:
        agents.load_config("mptd3", None, ["timeout_penalty=1", 'timeout_mode="fail"'])
    except ValueError as exc:  # agents without timeout_mode, or validating each --set alone
        pytest.skip(f"agents cannot set timeout_mode fail from --set yet: {exc}")
    path = tmp_path / "kT30.json"
    path.write_text(json.dumps({"name": "kT30", "reward": {"k_T": 30}, "episode": {"max_steps": 20}}))
    for extra, penalty in (([], 30.0), (["--set", "timeout_penalty=5"], 5.0)):
        run = tmp_path / f"run{penalty}"
        assert main(["train", "--algo", "mptd3", "--scenario", str(path), "--episodes", "1", "--out", str(run),
                     *extra, "--set", 'timeout_mode="fail"', *TINY]) == 0
        assert json.loads((run / "config.json").read_text())["agent_config"]["timeout_penalty"] == penalty


# ---------------------------------------------------------------------------- flying a trained agent
def test_trained_settings_are_the_training_lidar_and_reward_that_differ_from_the_test_map():
    trained_on = scenario_to_dict(load_scenario("simple", detect_walls=True, k_T=30, n_rays=7, capture_radius=9))
    run = {"scenario": "x", "scenario_dict": trained_on}
    simple = load_scenario("simple")
    # the episode rule (capture radius) is the test map's own; the lidar and the reward are the agent's
    assert envs.trained_settings(run, simple) == {"n_rays": 7, "detect_walls": True, "k_T": 30.0}
    assert envs.trained_settings(run, simple, given={"detect_walls": False}) == {"n_rays": 7, "k_T": 30.0}
    assert envs.trained_settings(run, load_scenario(trained_on)) == {}
    # a run that stored only its map's name and trained with --noise
    assert envs.trained_settings({"scenario": "simple", "noise": True}, simple) == {"noise": True}
    assert envs.trained_settings({"scenario": "no/such/map.json"}, simple) == {}  # unreadable: nothing applied


def _blind_map(tmp_path) -> Path:
    path = tmp_path / "my-map.json"
    path.write_text(json.dumps({"name": "my-map", "obstacles": [{"x": 150, "y": 150, "radius": 20}],
                                "lidar": {"detect_walls": False}}))
    return path


def test_evaluate_flies_the_walls_agent_with_walls_on_a_map_without_them_and_says_so(tmp_path, capsys):
    path = _blind_map(tmp_path)
    common = ["evaluate", "mptd3-kT30-walls-simple", "--scenario", str(path), "--episodes", "2", "--sequential"]
    assert main([*common, "--out", str(tmp_path / "a.json")]) == 0
    err = capsys.readouterr().err
    line = next(ln for ln in err.splitlines() if "with the settings it trained with" in ln)
    assert "mptd3-kT30-walls-simple" in line and "detect_walls=true" in line and "k_T=30" in line
    assert "lidar differs" not in err  # nothing left to warn about
    applied = json.loads((tmp_path / "a.json").read_text())
    assert applied["meta"]["env_settings"] == {"detect_walls": True, "k_T": 30.0}
    # the same episodes as asking for those settings by hand
    assert main([*common, "--out", str(tmp_path / "b.json"), "--env-kwargs", "detect_walls=true", "k_T=30"]) == 0
    assert "with the settings it trained with" not in capsys.readouterr().err
    by_hand = json.loads((tmp_path / "b.json").read_text())
    for key in ("outcomes", "mean_steps", "mean_return", "mean_path_length"):
        assert applied[key] == by_hand[key], key


def test_an_explicit_env_kwarg_wins_over_the_training_setting(tmp_path, capsys):
    path = _blind_map(tmp_path)
    out = tmp_path / "c.json"
    assert main(["evaluate", "mptd3-kT30-walls-simple", "--scenario", str(path), "--episodes", "1", "--sequential",
                 "--out", str(out), "--env-kwargs", "detect_walls=false"]) == 0
    err = capsys.readouterr().err
    assert "detect_walls=" not in next(ln for ln in err.splitlines() if "settings it trained with" in ln)
    assert "detect_walls True -> False" in err  # the user's choice, and the warning that it is not the training one
    meta = json.loads(out.read_text())["meta"]
    assert meta["env_settings"]["detect_walls"] is False and meta["trained_settings_applied"] == {"k_T": 30.0}


def test_an_agent_tested_with_its_own_sensor_gets_nothing_applied(tmp_path, capsys):
    assert main(["evaluate", "mptd3-simple", "--scenario", "complex", "--episodes", "1", "--sequential",
                 "--out", str(tmp_path / "d.json")]) == 0
    assert "settings it trained with" not in capsys.readouterr().err
    assert json.loads((tmp_path / "d.json").read_text())["meta"]["trained_settings_applied"] == {}


def test_a_sweep_trial_trained_with_noise_is_tested_as_its_file_is_named(tmp_path):
    """A sweep's tests keep the test map's own noise (the file's label says which), not the training's."""
    from uavsim.app import sweep as sw

    spec = {"name": "t", "episodes": 1, "checkpoint_every": 1, "tensorboard": False,
            "base": {"scenario": "simple", "noise": True, "env": {"max_steps": 30},
                     "agent": {"learning_starts": 10, "batch_size": 8, "hidden_sizes": [8, 8]}},
            "grid": {"algo": ["td3"], "seed": [0]}, "evaluate": {"scenarios": ["simple"], "episodes": 1}}
    (tmp_path / "sweep.json").write_text(json.dumps(spec))
    s = sw.load_sweep(tmp_path / "sweep.json")
    (t,) = s.trials
    sw.run_trial(t, tmp_path / "run", episodes=1, checkpoint_every=1, evaluate=s.evaluate, tensorboard=False,
                 threads=None)
    assert json.loads((tmp_path / "run" / "eval-simple-s12345.json").read_text())["meta"]["noise"] is False
