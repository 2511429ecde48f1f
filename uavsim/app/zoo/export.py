"""A trained agent for use outside uavsim (``uavsim export``), each written file checked.

The writing is ``agents.export`` (``export_onnx``, ``export_sb3``); this module resolves the model
(a checkpoint, an actor file or a shipped model's name), gives the SB3 zip the observation space
of the map the agent trained on (so ``TD3.load(zip, env=gym.make("uavsim/Pursuit-v0", ...))``
accepts the env), and checks each file against the torch actor on observations drawn from that
space: ONNX with onnxruntime (when installed), the zip with ``TD3.load(...).predict``. Importing
it imports torch.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

import agents
from agents.export import export_onnx, export_sb3

TOLERANCE = 1e-4
"""Largest |action difference| accepted between a written file and the torch actor (float32
rounding of another matmul library is ~1e-6)."""
CHECK_OBSERVATIONS = 256
"""Observations each written file is checked on."""


class Exportable(NamedTuple):
    """A policy ready to export: its file, the policy, its env's observation space, and the
    observations the written files are checked on."""

    path: Path
    policy: Any
    space: Any
    obs: np.ndarray


class Exported(NamedTuple):
    """A written file: where, what format, and its max |action difference| to the torch actor
    (None: not checked, onnxruntime is not installed)."""

    out: Path
    what: str
    diff: float | None


def load_exportable(model: str, scenario: str | None = None) -> Exportable:
    """The policy ``model`` names and what its files are checked on; ``ValueError`` when it cannot
    be exported (not found, already a Stable-Baselines3 zip, not fitting ``scenario``'s env)."""
    from uavsim.app.zoo import catalog
    from uavsim.app.zoo import sb3

    path = catalog.resolve(model)
    if sb3.is_sb3_zip(path):
        raise ValueError(f"{path}: is already a Stable-Baselines3 model; export takes this project's "
                         "checkpoints and actor files")
    policy = agents.load_policy(path)
    space = env_observation_space(path, policy, scenario)
    space.seed(0)
    obs = np.stack([space.sample() for _ in range(CHECK_OBSERVATIONS)]).astype(np.float32)
    return Exportable(path, policy, space, obs)


def export_files(source: Exportable, *, onnx: Path | None = None, sb3: Path | None = None) -> list[Exported]:
    """Write ``onnx`` (an ONNX model) and/or ``sb3`` (a Stable-Baselines3 TD3 zip), each checked."""
    written = []
    if onnx is not None:
        export_onnx(source.policy, onnx)
        written.append(Exported(onnx, "ONNX", check_onnx(onnx, source.policy, source.obs)))
    if sb3 is not None:
        export_sb3(source.path, sb3, observation_space=source.space)
        written.append(Exported(sb3, "Stable-Baselines3 TD3", check_sb3(sb3, source.policy, source.obs)))
    return written


def env_observation_space(path, policy, scenario):
    """The observation space of the env the policy flies (its training map unless ``scenario``)."""
    from uavsim.app import envs

    choice = envs.choose_env(scenario=scenario, trained=policy.run or {})
    env = envs.make_env(choice)
    try:
        envs.check_policy_fits(path, policy, choice, env, env_given=False)
        return env.observation_space
    finally:
        env.close()


def check_onnx(out: Path, policy, obs: np.ndarray) -> float | None:
    """Max |action difference| of the ONNX file to the torch policy on ``obs``; None without onnxruntime."""
    try:
        import onnxruntime as ort
    except ImportError:
        return None
    session = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    return float(np.abs(session.run(None, {"obs": obs})[0] - policy(obs)).max())


def check_sb3(out: Path, policy, obs: np.ndarray) -> float:
    """Max |action difference| of ``TD3.load(out).predict(obs, deterministic=True)`` to the policy."""
    from stable_baselines3 import TD3

    model = TD3.load(out, device="cpu")
    return float(np.abs(model.predict(obs, deterministic=True)[0] - policy(obs)).max())
