"""Issue 13, interop: a Stable-Baselines3 model zip (TD3, SAC, PPO) trained on uavsim/Pursuit-v0
flies in ``uavsim evaluate`` / ``record`` (and ``watch``, through the same ``record_cmd.flight``),
with exactly the actions of a hand-written ``model.predict(obs, deterministic=True)`` loop."""
from __future__ import annotations

import json
import re
import sys
import zipfile

import gymnasium as gym
import numpy as np
import pytest

import uavsim
from uavsim.app import models, sb3_interop
from uavsim.app.cli import main
from test_watch import uavsim as watch_cli

sb3 = pytest.importorskip("stable_baselines3")



def tiny(**more):
    """Small nets, CPU; a fresh dict each time (SB3 adds keys to policy_kwargs)."""
    return {"policy_kwargs": {"net_arch": [16, 16]}, "seed": 0, "device": "cpu", "verbose": 0, **more}


@pytest.fixture(scope="module")
def zips(tmp_path_factory):
    """One tiny model of each algorithm, trained a few hundred steps on the default map (about 2 s)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # tiny nets: more threads only contend (20x slower on a busy 2-core box)
    d = tmp_path_factory.mktemp("sb3")
    env = gym.make(uavsim.ENV_ID)
    made = {}
    off_policy = {"learning_starts": 100, "batch_size": 32, "buffer_size": 1000}
    for name, kwargs, steps in (("TD3", off_policy, 150), ("SAC", off_policy, 150),
                                ("PPO", {"n_steps": 64, "batch_size": 32, "n_epochs": 1}, 64)):
        model = getattr(sb3, name)("MlpPolicy", env, **tiny(**kwargs)).learn(steps)
        made[name] = d / f"{name.lower()}-pursuit.zip"
        model.save(made[name])
    env.close()
    torch.set_num_threads(threads)
    return made


def by_hand(path, cls, episodes: int, seed: int, **make):
    """The reference: SB3's own predict, one observation at a time, episode i reset with seed + i."""
    model = getattr(sb3, cls).load(path, device="cpu")
    env = gym.make(uavsim.ENV_ID, **make)
    out = []
    for i in range(episodes):
        obs, info = env.reset(seed=seed + i)
        total, steps, done = 0.0, 0, False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            steps += 1
            done = terminated or truncated
        out.append((info["outcome"], steps, total))
    env.close()
    return out


@pytest.mark.parametrize("cls", ["TD3", "SAC", "PPO"])
def test_evaluate_an_sb3_zip_equals_its_own_predict(zips, cls, tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["evaluate", str(zips[cls]), "--episodes", "3", "--seed", "7", "--env-kwargs", "max_steps=60",
                 "--out", str(out), "--workers", "2"]) == 0
    result = json.loads(out.read_text())
    expected = by_hand(zips[cls], cls, 3, 7, max_steps=60)
    assert result["meta"]["algo"] == f"sb3-{cls.lower()}"
    assert result["meta"]["checkpoint"] == str(zips[cls])
    assert result["mean_steps"] == pytest.approx(sum(s for _, s, _ in expected) / 3)
    assert result["mean_return"] == pytest.approx(sum(r for _, _, r in expected) / 3, rel=1e-12, abs=1e-12)
    for outcome in {o for o, _, _ in expected}:
        assert result["outcomes"][outcome] == sum(o == outcome for o, _, _ in expected)
    assert f"sb3-{cls.lower()} on simple, 3 episodes" in capsys.readouterr().out


def test_sequential_and_batched_evaluation_of_a_zip_agree(zips, tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    common = ["--episodes", "4", "--env-kwargs", "max_steps=40"]
    assert main(["evaluate", str(zips["SAC"]), *common, "--out", str(a)]) == 0
    assert main(["evaluate", str(zips["SAC"]), *common, "--out", str(b), "--sequential"]) == 0
    ra, rb = json.loads(a.read_text()), json.loads(b.read_text())
    for key in ("outcomes", "mean_steps", "mean_return", "mean_path_length"):
        assert ra[key] == rb[key], key


def test_record_an_sb3_zip(zips, tmp_path, capsys):
    gif = tmp_path / "f.gif"
    assert main(["record", str(zips["TD3"]), "--out", str(gif), "--max-steps", "30", "--size", "120",
                 "--seed", "3"]) == 0
    printed = capsys.readouterr().out
    [(outcome, steps, total)] = by_hand(zips["TD3"], "TD3", 1, 3, max_steps=30)
    assert f"episode 1: {outcome} after {steps} steps, return {total:.2f}" in printed
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames == steps + 1  # the reset frame and one per step (the last one held)


def test_a_batch_is_predicted_row_by_row(zips):
    policy = models.load_policy(zips["PPO"])
    model = sb3.PPO.load(zips["PPO"], device="cpu")
    obs = np.random.default_rng(0).uniform(-1, 1, (5, 20)).astype(np.float32)
    batch = policy(obs)
    assert batch.shape == (5, 2)
    for row, action in zip(obs, batch):
        np.testing.assert_array_equal(action, model.predict(row, deterministic=True)[0])
    assert not policy.fork_safe


def test_the_algorithm_is_read_from_the_zip(zips):
    for cls, path in zips.items():
        assert sb3_interop.is_sb3_zip(path)
        assert sb3_interop.guess_algorithm(sb3_interop.read_data(path)) == cls
        assert models.load_policy(path).algo == f"sb3-{cls.lower()}"
    assert not sb3_interop.is_sb3_zip(models.CHECKOUT_MODELS / "mptd3-simple" / "actor.pt")


def test_a_model_of_another_lidar_is_refused_naming_the_file(tmp_path, capsys):
    five = tmp_path / "r5.json"
    sc = json.loads((models.CHECKOUT_MODELS.parent / "scenarios" / "simple.json").read_text())
    sc.pop("$schema", None)
    sc["lidar"] = {**sc.get("lidar", {}), "n_rays": 5}
    five.write_text(json.dumps(sc))
    env = gym.make(uavsim.ENV_ID, scenario=str(five))
    path = tmp_path / "td3-five.zip"
    sb3.TD3("MlpPolicy", env, **tiny(buffer_size=10)).save(path)
    env.close()
    assert main(["evaluate", str(path), "--episodes", "1", "--out", str(tmp_path / "r.json")]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "observations" in err and "16" in err and "20" in err


def test_action_bounds_must_match(zips):
    policy = models.load_policy(zips["TD3"])
    env = gym.make(uavsim.ENV_ID)
    models.check_spaces(zips["TD3"], policy, env)  # fits
    policy.action_space = gym.spaces.Box(-2.0, 2.0, (2,), np.float32)
    with pytest.raises(ValueError, match=r"td3-pursuit.zip: the Stable-Baselines3 model's actions are scaled to"):
        models.check_spaces(zips["TD3"], policy, env)
    env.close()


def test_without_sb3_the_error_says_what_to_install(zips, monkeypatch):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    with pytest.raises(ValueError, match=r"td3-pursuit.zip: is a Stable-Baselines3 model zip; reading it needs "
                                         r"stable-baselines3: pip install -e '.\[dev\]'"):
        models.load_policy(zips["TD3"])


def test_a_broken_zip_names_the_file(tmp_path, capsys):
    bad = tmp_path / "broken.zip"
    with zipfile.ZipFile(bad, "w") as z:
        z.writestr("data", json.dumps({"policy_class": {":type:": "<class 'abc.ABCMeta'>"}}))
        z.writestr("policy.pth", b"\0" * 64)
    assert main(["record", str(bad), "--out", str(tmp_path / "x.gif")]) == 2
    err = capsys.readouterr().err
    assert f"{bad}: is a Stable-Baselines3 model zip that stable-baselines3" in err and "TD3:" in err
    assert "Traceback" not in err


def test_watch_an_sb3_zip_in_a_window(zips, xvfb):
    """The live window (Xvfb, as tests/test_watch.py) flies the zip's own predict actions."""
    res = watch_cli("watch", str(zips["SAC"]), "--env-kwargs", "max_steps=15", "--hold", "0",
                    "--max-frames", "40", "--fps", "500", env=xvfb)
    assert res.returncode == 0, res.stderr
    assert f"watched {zips['SAC']} in simple" in res.stdout
    first = by_hand(zips["SAC"], "SAC", 1, 0, max_steps=15)
    found = re.findall(r"episode (\d): (\w+) after (\d+) steps", res.stdout)
    assert found[0] == ("1", first[0][0], str(first[0][1]))
