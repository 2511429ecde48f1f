"""agents.registry and agents.protocols: one algorithm table, agents typed by protocol."""
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

from agents import registry
from agents.protocols import Agent, Buffer


def test_names_and_classes():
    from agents import MPTD3, TD3, MPTD3Config, TD3Config

    assert registry.algorithm_names() == ("mptd3", "td3")
    assert registry.agent_class("td3") is TD3 and registry.agent_class("mptd3") is MPTD3
    assert registry.config_class("td3") is TD3Config and registry.config_class("mptd3") is MPTD3Config


def test_unknown_algo_names_the_choices():
    from agents.config import make_config

    for call in (lambda: registry.agent_class("sac"), lambda: make_config("sac", {})):
        with pytest.raises(ValueError, match=r"algo: must be one of \['mptd3', 'td3'\], got 'sac'"):
            call()


def test_choices_need_no_torch():
    code = "import sys, agents.registry as r; r.algorithm_names(); r.config_class('mptd3'); print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def _spaces():
    return (gym.spaces.Box(-1, 1, (3,), np.float32), gym.spaces.Box(-2, 2, (2,), np.float32))


@pytest.mark.parametrize("algo", ["td3", "mptd3"])
def test_agents_and_buffers_follow_the_protocols(algo):
    cls = registry.agent_class(algo)
    agent = cls(*_spaces(), registry.config_class(algo)(hidden_sizes=(4,)), seed=0)
    assert isinstance(agent, Agent) and isinstance(agent.replay, Buffer)


def test_a_registered_algorithm_saves_loads_and_exports_through_the_registry(tmp_path, monkeypatch):
    from agents import TD3, TD3Config, load_checkpoint, load_policy, save_checkpoint

    class Copy(TD3):
        algo = "td3-copy"

    monkeypatch.setitem(registry.ALGORITHMS, "td3-copy",
                        registry.AlgorithmSpec("td3-copy", f"{__name__}:Copy", "agents.config:TD3Config", "test"))
    monkeypatch.setattr(sys.modules[__name__], "Copy", Copy, raising=False)
    agent = Copy(*_spaces(), TD3Config(hidden_sizes=(4,)), seed=1)
    save_checkpoint(tmp_path / "c.pt", agent, save_replay=False)
    loaded, data = load_checkpoint(tmp_path / "c.pt")
    assert type(loaded) is Copy and data["algo"] == "td3-copy"
    obs = np.zeros(3, np.float32)
    assert np.array_equal(load_policy(tmp_path / "c.pt")(obs), agent.act(obs, explore=False))


def test_register_refuses_a_taken_name():
    with pytest.raises(ValueError, match="already registered"):
        registry.register(registry.ALGORITHMS["td3"])


def test_polyak_update_is_the_soft_target_rule():
    import torch

    from agents.networks import polyak_update

    target, online = [torch.zeros(3)], [torch.full((3,), 2.0)]
    polyak_update(target, online, 0.25)
    assert torch.equal(target[0], torch.full((3,), 0.5))
