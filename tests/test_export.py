"""Interop: an actor exported to ONNX (run by onnxruntime) and to a Stable-Baselines3 TD3
zip (``TD3.load``) gives the torch actor's actions; ``uavsim export`` writes and checks both."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import agents
import uavsim
from agents.export import export_onnx, export_sb3
from uavsim.app.zoo import catalog  # noqa: F401  (registers the shipped models: names like mptd3-simple)
from uavsim.app.cli import main

ort = pytest.importorskip("onnxruntime")
sb3 = pytest.importorskip("stable_baselines3")


@pytest.fixture
def checkpoint(tmp_path, one_torch_thread):
    """A training checkpoint with a non-trivial action Box, so that the unscaling is tested."""
    obs_space = gym.spaces.Box(-np.inf, np.inf, (7,), np.float32)
    act_space = gym.spaces.Box(np.array([-2.0, 0.0, -0.5], np.float32), np.array([2.0, 1.0, 3.0], np.float32))
    agent = agents.TD3(obs_space, act_space, agents.TD3Config(hidden_sizes=(24, 12)), seed=3)
    with torch.no_grad():  # make the targets differ from the online nets, as after training
        for p in [*agent.actor_target.parameters(), *agent.critic_target.parameters()]:
            p.add_(0.01)
    path = tmp_path / "checkpoint.pt"
    agents.save_checkpoint(path, agent, run={"env_id": "Custom-v0"}, save_replay=False)
    return path, agent


def observations(n: int, dim: int) -> np.ndarray:
    return np.random.default_rng(0).normal(0, 2, (n, dim)).astype(np.float32)


def by_hand(agent, obs: np.ndarray) -> np.ndarray:
    """The expected action: tanh actor, then [-1, 1] mapped linearly onto the Box."""
    with torch.no_grad():
        a = agent.actor(torch.as_tensor(obs)).numpy()
    return agent.action_low + (a + 1) / 2 * (agent.action_high - agent.action_low)


@pytest.mark.parametrize("exporter", ["dynamo", "torchscript"])
def test_onnx_gives_the_actors_actions_for_any_batch_size(checkpoint, tmp_path, exporter):
    path, agent = checkpoint
    out = export_onnx(path, tmp_path / "a.onnx", exporter=exporter)
    assert out.stat().st_mode & 0o777 == 0o644
    session = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    assert [i.name for i in session.get_inputs()] == ["obs"] and [o.name for o in session.get_outputs()] == ["action"]
    for n in (1, 5, 64):
        obs = observations(n, 7)
        np.testing.assert_allclose(session.run(None, {"obs": obs})[0], by_hand(agent, obs), atol=1e-5)
    meta = session.get_modelmeta().custom_metadata_map
    assert meta["obs_dim"] == "7" and meta["act_dim"] == "3" and meta["action_low"] == "-2,0,-0.5"
    assert meta["algo"] == "td3" and meta["hidden_sizes"] == "24,12"


def test_sb3_zip_predicts_the_actors_actions_and_carries_the_critics(checkpoint, tmp_path):
    path, agent = checkpoint
    out = export_sb3(path, tmp_path / "td3.zip")
    model = sb3.TD3.load(out, device="cpu")
    obs = observations(200, 7)
    np.testing.assert_allclose(model.predict(obs, deterministic=True)[0], by_hand(agent, obs), atol=1e-6)
    with torch.no_grad():
        o = torch.as_tensor(obs[:20])
        a = torch.as_tensor(np.random.default_rng(1).uniform(-1, 1, (20, 3)).astype(np.float32))
        for sb3_critic, ours in ((model.critic, agent.critic), (model.critic_target, agent.critic_target)):
            q = torch.stack([net(torch.cat([o, a], 1))[:, 0] for net in sb3_critic.q_networks])
            torch.testing.assert_close(q, ours(o, a), atol=1e-5, rtol=1e-5)
        target = model.actor_target(o).numpy()
        torch.testing.assert_close(torch.as_tensor(target), agent.actor_target(o), atol=1e-6, rtol=1e-6)
    assert model.gamma == agent.config.gamma and model.policy_delay == agent.config.policy_delay
    assert model.target_policy_noise == agent.config.target_noise and model.batch_size == agent.config.batch_size


def test_sb3_zip_of_a_shipped_model_loads_with_the_env(tmp_path):
    env = gym.make(uavsim.ENV_ID)
    out = export_sb3("mptd3-simple", tmp_path / "m.zip", observation_space=env.observation_space)
    model = sb3.TD3.load(out, env=env, device="cpu")  # SB3 compares the spaces with the env's
    policy = agents.load_policy("mptd3-simple")
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        action = model.predict(obs, deterministic=True)[0]
        np.testing.assert_allclose(action, policy(obs), atol=1e-6)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    env.close()


def test_uavsim_export_writes_both_and_checks_them(tmp_path, capsys):
    onnx_out, zip_out = tmp_path / "out" / "actor.onnx", tmp_path / "out" / "td3.zip"
    assert main(["export", "mptd3-kT30-walls-simple", "--onnx", str(onnx_out), "--sb3", str(zip_out)]) == 0
    printed = capsys.readouterr().out
    assert f"ONNX -> {onnx_out} (max |action difference| to the torch actor" in printed
    assert f"Stable-Baselines3 TD3 -> {zip_out} (max |action difference|" in printed
    policy = agents.load_policy("mptd3-kT30-walls-simple")
    env = gym.make(uavsim.ENV_ID, scenario="simple-walls", detect_walls=True)
    assert sb3.TD3.load(zip_out, device="cpu").observation_space == env.observation_space
    obs = np.stack([env.observation_space.sample() for _ in range(32)])
    session = ort.InferenceSession(str(onnx_out), providers=["CPUExecutionProvider"])
    np.testing.assert_allclose(session.run(None, {"obs": obs})[0], policy(obs), atol=1e-5)
    env.close()


@pytest.mark.parametrize("argv, message", [
    (["export", "mptd3-simple"], "give --onnx OUT.onnx and/or --sb3 OUT.zip"),
    (["export", "mptd3-simple", "--onnx", "a.zip"], "--onnx must end in .onnx"),
    (["export", "mptd3-simpel", "--onnx", "a.onnx"], "did you mean 'mptd3-simple'?"),
])
def test_export_errors(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert message in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_onnx_without_onnx_says_what_to_install(checkpoint, tmp_path, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "onnx" else real(name, *a))
    with pytest.raises(RuntimeError, match="ONNX export needs the onnx package: pip install onnx onnxscript"):
        export_onnx(checkpoint[0], tmp_path / "a.onnx")
    assert not (tmp_path / "a.onnx").exists()
