"""Stable-Baselines3 model zips as policies: ``uavsim evaluate / record / watch MODEL.zip``.

A model trained with SB3 on ``uavsim/Pursuit-v0`` and saved with ``model.save("m.zip")`` flies
wherever a CHECKPOINT is asked for::

    from stable_baselines3 import SAC
    model = SAC("MlpPolicy", gym.make("uavsim/Pursuit-v0")).learn(100_000)
    model.save("sac-simple.zip")         # then: uavsim evaluate sac-simple.zip --scenario complex

``is_sb3_zip`` recognises the file (a zip with SB3's ``data`` JSON and a ``policy.pth``) without
SB3; ``load`` picks the algorithm class from the saved policy class (TD3 / DDPG, SAC, PPO / A2C;
else it tries each) and wraps the model as ``SB3Policy``: ``policy(obs)`` is
``model.predict(obs, deterministic=True)[0]`` for one observation, and row by row for a batch,
so the batched evaluator flies exactly the actions a hand-written predict loop gets.
``check_spaces`` refuses a model whose spaces do not fit the env, naming the file.

Not covered: a model trained under ``VecNormalize`` needs its saved statistics, which a zip does
not hold (give a model trained on the raw env); Dict or image observations (the env has neither).
"""
from __future__ import annotations

import contextlib
import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

ALGORITHMS = ("TD3", "SAC", "PPO", "A2C", "DDPG")
"""The SB3 classes tried, in this order when the saved policy class does not say."""
INSTALL_HINT = "pip install -e '.[dev]' (or pip install stable-baselines3)"


def is_sb3_zip(path: str | os.PathLike) -> bool:
    """A file that is a zip holding SB3's ``data`` entry and a ``policy.pth``."""
    path = Path(path)
    with contextlib.suppress(OSError):
        if not path.is_file():
            return False
        with path.open("rb") as f:
            if f.read(2) != b"PK":
                return False
    with contextlib.suppress(Exception):
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
            return "data" in names and any(n.endswith("policy.pth") for n in names)
    return False


def read_data(path: str | os.PathLike) -> dict[str, Any]:
    """The zip's ``data`` JSON (SB3's description of the model); {} when unreadable."""
    with contextlib.suppress(Exception):
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data").decode("utf-8"))
            return data if isinstance(data, dict) else {}
    return {}


def guess_algorithm(data: dict[str, Any]) -> str | None:
    """The SB3 class that saved ``data``, from its policy class's module; None when unknown."""
    policy = data.get("policy_class")
    module = policy.get("__module__", "") if isinstance(policy, dict) else ""
    if module.startswith("stable_baselines3.td3"):
        return "TD3"
    if module.startswith("stable_baselines3.sac"):
        return "SAC"
    if module.startswith("stable_baselines3.common.policies"):  # the on-policy actor-critics
        return "PPO" if "clip_range" in data or "n_epochs" in data else "A2C"
    return None


def _sb3():
    try:
        import stable_baselines3
    except ImportError:
        return None
    return stable_baselines3


class SB3Policy:
    """A Stable-Baselines3 model as this project's deterministic policy: ``policy(obs) -> action``.

    ``obs``: (obs_dim,) -> (act_dim,), or (N, obs_dim) -> (N, act_dim), each row predicted alone
    (a row's action never depends on the other rows of the batch). Actions are SB3's
    ``predict(deterministic=True)``: unscaled to the model's action Box (TD3, SAC) or clipped to it
    (PPO, A2C). ``fork_safe`` False: the batched evaluator runs it in its own process only (a torch
    forward in a forked worker can hang).
    """

    fork_safe = False

    def __init__(self, model: Any, path: str | os.PathLike, algorithm: str) -> None:
        self.model = model
        self.path = str(path)
        self.algo = f"sb3-{algorithm.lower()}"
        self.observation_space = model.observation_space
        self.action_space = model.action_space
        self.obs_dim = int(np.prod(self.observation_space.shape)) if self.observation_space.shape else None
        self.act_dim = int(np.prod(self.action_space.shape)) if self.action_space.shape else None
        self.config: dict[str, Any] = {}
        self.run: dict[str, Any] = {}
        """No training record: the map defaults to ``simple`` unless ``--scenario`` says otherwise."""

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, np.float32)
        if x.ndim == 1:
            return np.asarray(self.model.predict(x, deterministic=True)[0])
        return np.stack([np.asarray(self.model.predict(row, deterministic=True)[0]) for row in x])


def load(path: str | os.PathLike) -> SB3Policy:
    """The SB3 model in ``path`` as an ``SB3Policy``; ``ValueError`` naming ``path`` when SB3 is not
    installed or no SB3 class can load it."""
    sb3 = _sb3()
    if sb3 is None:
        raise ValueError(f"{path}: is a Stable-Baselines3 model zip; reading it needs stable-baselines3: "
                         f"{INSTALL_HINT}")
    guess = guess_algorithm(read_data(path))
    order = [guess] + [a for a in ALGORITHMS if a != guess] if guess else list(ALGORITHMS)
    problems = []
    for name in order:
        try:
            model = getattr(sb3, name).load(path, device="cpu")
        except Exception as exc:  # the wrong class, or a corrupt zip: try the next one, report all
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            problems.append(f"{name}: {first[:160]}")
            if name == guess:
                break  # the saved policy class named it: the other classes cannot do better
            continue
        return SB3Policy(model, path, name)
    raise ValueError(f"{path}: is a Stable-Baselines3 model zip that stable-baselines3 "
                     f"{sb3.__version__} cannot load ({'; '.join(problems)})")


def _box(space: Any) -> bool:
    return type(space).__name__ == "Box" and hasattr(space, "low") and hasattr(space, "high")


def check_spaces(path: str | os.PathLike, policy: SB3Policy, env) -> None:
    """``ValueError`` naming ``path`` when the model's observation or action space does not fit
    ``env``'s: both must be Boxes of the env's shapes, the action Box with the env's bounds (SB3
    scales its actions to the Box it trained with)."""
    obs_env, act_env = env.observation_space, env.action_space
    obs_m, act_m = policy.observation_space, policy.action_space
    if not _box(obs_m) or obs_m.shape != obs_env.shape:
        raise ValueError(f"{path}: the Stable-Baselines3 model takes observations {obs_m}, the env gives "
                         f"{obs_env}: it was trained on another env or another lidar (n_rays); "
                         "test it on the map it trained on")
    if not _box(act_m) or act_m.shape != act_env.shape:
        raise ValueError(f"{path}: the Stable-Baselines3 model gives actions {act_m}, the env takes {act_env}")
    if not (np.allclose(act_m.low, act_env.low) and np.allclose(act_m.high, act_env.high)):
        raise ValueError(f"{path}: the Stable-Baselines3 model's actions are scaled to {act_m}, the env takes "
                         f"{act_env}: its actions would mean something else here")

