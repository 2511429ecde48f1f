"""Learning algorithms (TD3, MPTD3) for any Gymnasium env with Box observation and action spaces.

Nothing in this package knows about UAVs; the command line (``uavsim.cli``) ties agents to envs.

    from agents import TD3, MPTD3, MPTD3Config, train, load_policy
    agent = MPTD3(env.observation_space, env.action_space, MPTD3Config(), seed=0)
    train(env, agent, "runs/x", episodes=2000)
    policy = load_policy("runs/x/checkpoint.pt"); action = policy(obs)

The outcome hook: ``agent.end_episode(success: bool, timeout: bool)`` once per episode (the
trainer passes ``info.get("is_success", False)`` and ``truncated and not terminated``).
"""
from agents.buffers import Batch, ExperiencePools, ReplayBuffer, eq22_counts
from agents.checkpoint import (CheckpointError, Policy, export_actor, load_checkpoint, load_policy,
                               save_checkpoint)
from agents.config import MPTD3Config, TD3Config, load_config, make_config
from agents.mptd3 import MPTD3, agent_class
from agents.td3 import TD3
from agents.training import METRICS_HEADER, TrainResult, resume_run, train

__all__ = [
    "Batch", "CheckpointError", "ExperiencePools", "METRICS_HEADER", "MPTD3", "MPTD3Config", "Policy",
    "ReplayBuffer", "TD3", "TD3Config", "TrainResult", "agent_class", "eq22_counts", "export_actor",
    "load_checkpoint", "load_config", "load_policy", "make_config", "resume_run", "save_checkpoint", "train",
]
