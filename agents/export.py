"""A trained actor for use outside this package: ONNX (any runtime) or a Stable-Baselines3 zip.

    from agents.export import export_onnx, export_sb3
    export_onnx("runs/x/checkpoint.pt", "actor.onnx")   # also a Policy, an actor file, a model name
    export_sb3("runs/x/checkpoint.pt", "td3.zip")       # stable_baselines3.TD3.load("td3.zip")

**ONNX**: one input ``obs`` (batch, obs_dim) float32, one output ``action`` (batch, act_dim) in the
env's action units: exactly ``load_policy(...)(obs)`` (the tanh actor, then ``center + scale * a``
for the action Box), batch size free. The file's metadata (``metadata_props``) holds the algorithm,
the sizes and the action bounds. Needs ``onnx`` and, for torch's default (``torch.export``-based)
exporter, ``onnxscript``; without onnxscript, torch's older TorchScript exporter is used (it needs
``onnx`` only, and torch calls it deprecated).

**Stable-Baselines3**: a ``TD3`` model whose actor ``mu`` (and ``actor_target``) carry the actor's
weights, so ``TD3.load(path).predict(obs, deterministic=True)`` gives this package's actions (SB3's
actor ends in tanh and SB3 unscales [-1, 1] to the action Box, as ``Policy`` does). From a training
checkpoint the twin critics and their targets are mapped too (both packages feed the critic the
observation, then the action in [-1, 1]); from an actor file SB3's critics stay freshly initialised
(predicting needs none; fine-tuning starts them anew). The hyperparameters that have an SB3 name
(gamma, tau, batch size, policy delay, noises, learning rate) are carried over; MPTD3's experience
pools and gradient clipping have none: fine-tuning in SB3 is plain TD3. Give
``observation_space`` (the env's) so that ``TD3.load(path, env=env)`` accepts the env (SB3 compares
the spaces); by default it is an unbounded Box of the right size.
"""
from __future__ import annotations

import contextlib
import copy
import importlib.util
import io
import logging
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from agents.fileio import atomic_write_bytes

ONNX_INSTALL = "pip install onnx onnxscript (the dev extra has them)"
SB3_INSTALL = "pip install stable-baselines3 (the dev extra has it)"


class _EnvUnits(nn.Module):
    """actor(obs) mapped from [-1, 1] to the action Box, as ``agents.checkpoint.Policy`` does."""

    def __init__(self, actor: nn.Module, low: np.ndarray, high: np.ndarray) -> None:
        super().__init__()
        self.actor = actor
        low32, high32 = np.asarray(low, np.float32), np.asarray(high, np.float32)
        self.register_buffer("center", torch.from_numpy((high32 + low32) / 2))
        self.register_buffer("scale", torch.from_numpy((high32 - low32) / 2))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.center + self.scale * self.actor(obs)


def _policy_and_file(policy_or_checkpoint: Any) -> tuple[Any, dict[str, Any] | None]:
    """(policy, the file's dict or None) for a Policy, a path or a model name."""
    from agents.checkpoint import load_policy, read_file
    from agents.modelpath import resolve

    if isinstance(policy_or_checkpoint, (str, os.PathLike)):
        path = resolve(policy_or_checkpoint)
        return load_policy(path), read_file(path)
    if hasattr(policy_or_checkpoint, "actor") and hasattr(policy_or_checkpoint, "action_low"):
        return policy_or_checkpoint, None
    raise TypeError(f"expected a checkpoint or actor file, a model name or an agents Policy, got "
                    f"{type(policy_or_checkpoint).__name__}")


def _linears(module: nn.Module) -> list[nn.Linear]:
    return [m for m in module.modules() if isinstance(m, nn.Linear)]


def _sizes(policy: Any) -> tuple[int, int, list[int]]:
    layers = _linears(policy.actor)
    if not layers:
        raise ValueError("the policy's actor has no Linear layers")
    return layers[0].in_features, layers[-1].out_features, [m.out_features for m in layers[:-1]]


@contextlib.contextmanager
def _quiet_exporter():
    """torch's exporter logs a line per torchvision op it skips and warns about its own internals."""
    logger = logging.getLogger("torch.onnx._internal.exporter._registration")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        logger.setLevel(level)


def export_onnx(policy_or_checkpoint: Any, path: str | os.PathLike, *, exporter: str = "auto") -> Path:
    """Write the deterministic policy as an ONNX model (see the module doc); returns ``path``.

    ``exporter``: "dynamo" (torch's ``torch.export``-based exporter, needs onnxscript), "torchscript"
    (the older one, needs onnx only) or "auto" (dynamo when onnxscript is installed).
    """
    if importlib.util.find_spec("onnx") is None:
        raise RuntimeError(f"ONNX export needs the onnx package: {ONNX_INSTALL}")
    import onnx

    if exporter not in ("auto", "dynamo", "torchscript"):
        raise ValueError(f"exporter: 'auto', 'dynamo' or 'torchscript', got {exporter!r}")
    dynamo = exporter == "dynamo" or (exporter == "auto" and importlib.util.find_spec("onnxscript") is not None)
    if exporter == "dynamo" and importlib.util.find_spec("onnxscript") is None:
        raise RuntimeError(f"the dynamo ONNX exporter needs onnxscript: {ONNX_INSTALL}")
    policy, _ = _policy_and_file(policy_or_checkpoint)
    obs_dim, act_dim, hidden = _sizes(policy)
    module = _EnvUnits(copy.deepcopy(policy.actor).float().eval(), policy.action_low, policy.action_high).eval()
    example = (torch.zeros(2, obs_dim),)
    names = {"input_names": ["obs"], "output_names": ["action"]}
    with _quiet_exporter():
        if dynamo:
            program = torch.onnx.export(module, example, dynamo=True, dynamic_shapes=({0: torch.export.Dim("batch")},),
                                        external_data=False, verbose=False, **names)
            proto = program.model_proto
        else:
            buffer = io.BytesIO()
            torch.onnx.export(module, example, buffer, dynamo=False, opset_version=17,
                              dynamic_axes={"obs": {0: "batch"}, "action": {0: "batch"}}, **names)
            proto = onnx.load_from_string(buffer.getvalue())
    meta = {"format": "agents actor: action = policy(obs) in env units", "algo": str(getattr(policy, "algo", "")),
            "obs_dim": str(obs_dim), "act_dim": str(act_dim), "hidden_sizes": ",".join(map(str, hidden)),
            "action_low": ",".join(f"{v:.9g}" for v in policy.action_low),
            "action_high": ",".join(f"{v:.9g}" for v in policy.action_high)}
    for key, value in meta.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.checker.check_model(proto)
    atomic_write_bytes(path, proto.SerializeToString())
    return Path(path)


def _spaces_env(observation_space: Any, action_space: Any):
    """A gymnasium env with these spaces and no dynamics: what SB3 needs to build a model."""
    import gymnasium as gym

    class SpacesOnly(gym.Env):
        def __init__(self) -> None:
            self.observation_space, self.action_space = observation_space, action_space

        def reset(self, *, seed=None, options=None):  # pragma: no cover - SB3 builds, never steps
            raise NotImplementedError("an env that only carries spaces")

        def step(self, action):  # pragma: no cover
            raise NotImplementedError("an env that only carries spaces")

    return SpacesOnly()


def _copy_mlp(target: nn.Module, weights: list[tuple[torch.Tensor, torch.Tensor]]) -> None:
    """Copy (W (out, in), b) pairs into the Linear layers of ``target``, in order."""
    layers = _linears(target)
    if len(layers) != len(weights):
        raise ValueError(f"layer count differs: SB3 net has {len(layers)}, the actor {len(weights)}")
    with torch.no_grad():
        for layer, (w, b) in zip(layers, weights):
            if layer.weight.shape != w.shape or layer.bias.shape != b.shape:
                raise ValueError(f"layer shape differs: SB3 {tuple(layer.weight.shape)}, ours {tuple(w.shape)}")
            layer.weight.copy_(w)
            layer.bias.copy_(b)


def _actor_weights(state: dict[str, torch.Tensor]) -> list[tuple[torch.Tensor, torch.Tensor]]:
    keys = sorted({k.rsplit(".", 1)[0] for k in state}, key=lambda k: int(k.split(".")[-1]))
    return [(state[f"{k}.weight"], state[f"{k}.bias"]) for k in keys]


def _critic_weights(state: dict[str, torch.Tensor], i: int) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """Critic ``i`` of an ``agents.networks.TwinCritic`` state: (in, out) stacked weights -> (out, in)."""
    n = len([k for k in state if k.startswith("weights.")])
    return [(state[f"weights.{k}"][i].T.contiguous(), state[f"biases.{k}"][i, 0]) for k in range(n)]


def export_sb3(policy_or_checkpoint: Any, path: str | os.PathLike, *, observation_space: Any = None) -> Path:
    """Write a Stable-Baselines3 ``TD3`` zip that predicts this policy's actions (see the module
    doc); returns ``path``. ``policy_or_checkpoint``: a checkpoint or actor file, a model name, or
    an ``agents`` Policy (then no critics)."""
    try:
        from stable_baselines3 import TD3
        from stable_baselines3.common.noise import NormalActionNoise
    except ImportError:
        raise RuntimeError(f"Stable-Baselines3 export needs stable-baselines3: {SB3_INSTALL}") from None
    import gymnasium as gym

    policy, data = _policy_and_file(policy_or_checkpoint)
    obs_dim, act_dim, hidden = _sizes(policy)
    action_space = gym.spaces.Box(np.asarray(policy.action_low, np.float32), np.asarray(policy.action_high, np.float32))
    if observation_space is None:
        observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
    if tuple(observation_space.shape) != (obs_dim,):
        raise ValueError(f"observation_space: shape {observation_space.shape}, the actor takes ({obs_dim},)")
    cfg = dict(getattr(policy, "config", None) or {})
    kwargs = {k: cfg[ours] for k, ours in (("gamma", "gamma"), ("tau", "tau"), ("batch_size", "batch_size"),
                                           ("policy_delay", "policy_delay"), ("target_policy_noise", "target_noise"),
                                           ("target_noise_clip", "target_noise_clip"),
                                           ("learning_rate", "learning_rate"), ("learning_starts", "learning_starts"))
              if ours in cfg}
    if cfg.get("exploration_noise"):
        kwargs["action_noise"] = NormalActionNoise(np.zeros(act_dim), np.full(act_dim, float(cfg["exploration_noise"])))
    model = TD3("MlpPolicy", _spaces_env(observation_space, action_space), policy_kwargs={"net_arch": hidden},
                device="cpu", buffer_size=1, verbose=0, **kwargs)
    model.buffer_size = int(cfg.get("buffer_size", 1_000_000))  # saved for fine-tuning; none allocated here
    actor = _actor_weights(policy.actor.state_dict())
    agent_state = data.get("agent") if data is not None and data.get("kind") == "checkpoint" else None
    target = _actor_weights(agent_state["actor_target"]) if agent_state and "actor_target" in agent_state else actor
    _copy_mlp(model.actor.mu, [(w.float(), b.float()) for w, b in actor])
    _copy_mlp(model.actor_target.mu, [(w.float(), b.float()) for w, b in target])
    if agent_state and "critic" in agent_state:
        for sb3_critic, key in ((model.critic, "critic"), (model.critic_target, "critic_target")):
            state = agent_state.get(key, agent_state["critic"])
            for i, q in enumerate(sb3_critic.q_networks):
                _copy_mlp(q, _critic_weights(state, i))
    buffer = io.BytesIO()
    model.save(buffer)
    atomic_write_bytes(path, buffer.getvalue())
    return Path(path)
