"""Learning algorithms (TD3, MPTD3) for any Gymnasium env with Box observation and action spaces.

Nothing in this package knows about UAVs; the application layer ties agents to envs.

    from agents import TD3, MPTD3, MPTD3Config, train, load_policy
    agent = MPTD3(env.observation_space, env.action_space, MPTD3Config(), seed=0)
    train(env, agent, "runs/x", episodes=2000)
    policy = load_policy("runs/x/checkpoint.pt"); action = policy(obs)
    policy = load_policy("mptd3-simple")  # a model by name: agents.modelpath

The outcome hook: ``agent.end_episode(success: bool, timeout: bool)`` once per episode (the
trainer passes ``info.get("is_success", False)`` and ``truncated and not terminated``).

Names are imported lazily (PEP 562), so ``agents.rollout``, ``agents.fileio`` and
``agents.metrics`` can be used without importing torch.
"""
from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "Batch": "agents.buffers", "ExperiencePools": "agents.buffers", "ReplayBuffer": "agents.buffers",
    "eq22_counts": "agents.buffers",
    "CheckpointError": "agents.checkpoint", "Policy": "agents.checkpoint", "export_actor": "agents.checkpoint",
    "load_checkpoint": "agents.checkpoint", "load_policy": "agents.checkpoint", "save_checkpoint": "agents.checkpoint",
    "add_model_dir": "agents.modelpath", "model_names": "agents.modelpath", "UnknownModelError": "agents.modelpath",
    "export_onnx": "agents.export", "export_sb3": "agents.export",
    "MPTD3Config": "agents.config", "TD3Config": "agents.config", "load_config": "agents.config",
    "make_config": "agents.config",
    "MPTD3": "agents.mptd3",
    "agent_class": "agents.registry", "algorithm_names": "agents.registry", "config_class": "agents.registry",
    "Agent": "agents.protocols", "Buffer": "agents.protocols", "polyak_update": "agents.networks",
    "TD3": "agents.td3",
    "TrainResult": "agents.training", "resume_run": "agents.training", "train": "agents.training",
    "METRICS_HEADER": "agents.metrics",
    "Episode": "agents.rollout", "Transition": "agents.rollout", "run_episode": "agents.rollout",
    "run_episodes": "agents.rollout",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'agents' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
