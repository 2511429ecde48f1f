"""Checkpoint files: atomic writes, safe loads (``torch.load(weights_only=True)``), one clear error.

A training checkpoint (``checkpoint.pt``) holds::

    format, format_version, kind="checkpoint", algo, config (dict), spaces (obs_dim, action bounds),
    run (the trainer's run config: env id, scenario, seed, ...), agent (networks, optimizers,
    RNG states, update count), progress (episode, total_steps, wall_time, ...), env_rng (the
    env's np_random state or None), versions (python, torch, numpy, gymnasium, uavsim),
    replay_file (name of the replay npz beside it or None), replay_id

The replay (``<stem>-replay-<replay_id>.npz`` beside it, numpy arrays only, read with
``allow_pickle=False``) is written first under a new name each save; the checkpoint names it, and
older replay files are deleted only after the new checkpoint is in place, so an interruption at
any point leaves a consistent pair. The npz also carries ``replay_id``, which is checked.
An actor file (``export_actor``) holds kind="actor", algo, config, spaces, run, actor, versions.

Any unreadable, truncated, foreign or architecture-mismatched file raises ``CheckpointError``
naming the file; loading builds fresh objects, so nothing is ever loaded partially.
"""
from __future__ import annotations

import contextlib
import io
import os
import platform
import secrets
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

from agents.config import config_to_dict, make_config
from agents.fileio import atomic_write, file_problem
from agents.protocols import Agent
from agents.registry import agent_class

FORMAT = "uavsim.agents"
FORMAT_VERSION = 1


class CheckpointError(ValueError):
    """A checkpoint or actor file that cannot be used: ``"<path>: <what is wrong>"``."""

    def __init__(self, path: str | os.PathLike, problem: str) -> None:
        super().__init__(f"{path}: {problem}")
        self.path = str(path)
        self.problem = problem


def package_versions() -> dict[str, str]:
    import gymnasium

    versions = {"python": platform.python_version(), "torch": str(torch.__version__),
                "numpy": str(np.__version__), "gymnasium": str(gymnasium.__version__)}
    try:  # the installed distribution's version, without importing it: agents never import uavsim
        from importlib.metadata import PackageNotFoundError, version

        versions["uavsim"] = version("uavsim")
    except PackageNotFoundError:  # agents do not need uavsim
        pass
    return versions


def _spaces(agent: Agent) -> dict[str, Any]:
    return {"obs_dim": agent.obs_dim, "act_dim": agent.act_dim,
            "action_low": agent.action_low.tolist(), "action_high": agent.action_high.tolist()}


def _boxes(spaces: dict[str, Any]):
    import gymnasium as gym

    obs = gym.spaces.Box(-np.inf, np.inf, (int(spaces["obs_dim"]),), np.float32)
    act = gym.spaces.Box(np.asarray(spaces["action_low"], np.float32), np.asarray(spaces["action_high"], np.float32))
    if act.shape != (int(spaces["act_dim"]),):
        raise ValueError(f"spaces: action bounds of shape {act.shape} for act_dim {spaces['act_dim']}")
    return obs, act


def save_checkpoint(path: str | os.PathLike, agent: Agent, *, progress: dict[str, Any] | None = None,
                    run: dict[str, Any] | None = None, env_rng: dict[str, Any] | None = None,
                    save_replay: bool = True) -> None:
    """Write ``path`` (and, with ``save_replay``, its compressed replay npz beside it), each atomically."""
    path = Path(path)
    replay_id = secrets.token_hex(8)
    replay_file = None
    if save_replay:
        # a new name per save: until the new checkpoint is in place the old pair stays intact
        replay_file = f"{path.stem}-replay-{replay_id}.npz"
        arrays = agent.replay.state_arrays()
        arrays["replay_id"] = np.array(replay_id)
        atomic_write(path.parent / replay_file, lambda f: np.savez_compressed(f, **arrays))
    payload = {
        "format": FORMAT, "format_version": FORMAT_VERSION, "kind": "checkpoint",
        "algo": agent.algo, "config": config_to_dict(agent.config), "spaces": _spaces(agent),
        "seed": agent.seed, "run": dict(run or {}), "agent": agent.state_dict(),
        "progress": dict(progress or {}), "env_rng": env_rng, "versions": package_versions(),
        "replay_file": replay_file, "replay_id": replay_id,
    }
    _write_torch(path, payload)
    for stale in path.parent.glob(f"{path.stem}-replay-*.npz"):
        if stale.name != replay_file:
            with contextlib.suppress(OSError):
                stale.unlink()


def _actor_payload(algo: str, config: dict[str, Any], spaces: dict[str, Any], run: dict[str, Any],
                   actor_state: dict[str, Any]) -> dict[str, Any]:
    return {"format": FORMAT, "format_version": FORMAT_VERSION, "kind": "actor", "algo": algo,
            "config": config, "spaces": spaces, "run": dict(run), "actor": actor_state,
            "versions": package_versions()}


def export_actor(checkpoint: str | os.PathLike, path: str | os.PathLike) -> None:
    """Write a small actor-only file (config + actor weights) from a training checkpoint."""
    data = read_file(checkpoint)
    policy = load_policy(checkpoint)  # validates the actor against its architecture
    _write_torch(path, _actor_payload(data["algo"], data["config"], data["spaces"], data.get("run", {}),
                                      policy.actor.state_dict()))


def save_actor(path: str | os.PathLike, agent: Agent, *, run: dict[str, Any] | None = None,
               extra: dict[str, Any] | None = None) -> None:
    """Write the same actor-only file as ``export_actor``, from a live agent, atomically; ``extra``
    adds top-level keys (the eval callback records which evaluation made its best model)."""
    payload = _actor_payload(agent.algo, config_to_dict(agent.config), _spaces(agent), run or {},
                             agent.state_dict()["actor"])
    _write_torch(Path(path), {**payload, **(extra or {})})


def _write_torch(path: Path | str | os.PathLike, payload: dict[str, Any]) -> None:
    # serialised in memory first: torch's zip writer turns a full disk into "RuntimeError:
    # unexpected pos", a plain file write into an OSError that says ENOSPC
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    atomic_write(path, lambda f: f.write(buffer.getbuffer()))


MAX_FILE_BYTES = 1 << 30
"""A checkpoint or actor file larger than this (1 GiB), or whose zip records claim more, is
refused unread: a 256-256 MPTD3 checkpoint is about 2 MB, its replay lives in its own npz."""


def _torch_zip_problem(raw: bytes) -> str | None:
    """Why ``raw`` is no torch zip (``torch.save``'s format since torch 1.6) that ``torch.load``
    may read, or None: torch allocates what a record claims, so the claims are checked first."""
    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as z:
            claimed = sum(info.file_size for info in z.infolist())
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        return f"not a torch zip file ({exc})"
    if claimed > MAX_FILE_BYTES:
        return f"its records claim {claimed:,} bytes, over the {MAX_FILE_BYTES:,} accepted"
    return None


def _is_sb3_zip(raw: bytes) -> bool:
    if not raw.startswith(b"PK"):
        return False
    with contextlib.suppress(Exception):
        with zipfile.ZipFile(io.BytesIO(raw)) as z:
            names = set(z.namelist())
            return "data" in names and any(n.endswith("policy.pth") for n in names)
    return False


def _non_finite(state: dict[str, Any]) -> str | None:
    """The first tensor name in a state dict holding NaN or inf, or None."""
    for name, value in state.items():
        if isinstance(value, torch.Tensor) and value.is_floating_point() and not bool(torch.isfinite(value).all()):
            return name
    return None


def _check_finite(path: str | os.PathLike, networks: dict[str, Any]) -> None:
    for network, state in networks.items():
        bad = _non_finite(state) if isinstance(state, dict) else None
        if bad is not None:
            raise CheckpointError(path, f"{network} weights {bad!r} hold NaN or inf (training diverged?); "
                                        "refusing to use them")


def read_file(path: str | os.PathLike) -> dict[str, Any]:
    """torch.load(weights_only=True) with every failure turned into a CheckpointError."""
    path = Path(path)
    problem = file_problem(path)
    if problem is not None:
        raise CheckpointError(path, f"cannot read: {problem}")
    try:
        size = path.stat().st_size
        with path.open("rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1) if size <= MAX_FILE_BYTES else b""  # a sparse 5 GB file: unread
    except OSError as exc:
        raise CheckpointError(path, f"cannot read: {exc.strerror or exc}") from None
    if size > MAX_FILE_BYTES or len(raw) > MAX_FILE_BYTES:
        raise CheckpointError(path, f"larger than {MAX_FILE_BYTES:,} bytes: not a checkpoint or actor file of "
                                    "this package")
    if _is_sb3_zip(raw):
        raise CheckpointError(path, "is a Stable-Baselines3 model zip, not a checkpoint or actor file of this "
                                    "package: load it with stable_baselines3 (TD3.load, SAC.load, PPO.load), "
                                    "or give it to uavsim evaluate / record / watch, which read such zips")
    problem = _torch_zip_problem(raw)
    if problem is not None:
        raise CheckpointError(path, f"not a readable checkpoint (truncated or corrupt?): {problem}")
    try:
        data = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except Exception as exc:  # truncated zip, random bytes, pickled code: all unreadable
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CheckpointError(path, f"not a readable checkpoint (truncated or corrupt?): {reason[:200]}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CheckpointError(path, f"not a {FORMAT} checkpoint or actor file")
    if data.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(path, f"format version {data.get('format_version')!r}, this code reads {FORMAT_VERSION}")
    for key in ("kind", "algo", "config", "spaces"):
        if key not in data:
            raise CheckpointError(path, f"missing {key!r}")
    return data


def _build_agent(path: str | os.PathLike, data: dict[str, Any]) -> Agent:
    try:
        config = make_config(data["algo"], data["config"])
        obs_space, act_space = _boxes(data["spaces"])
        return agent_class(data["algo"])(obs_space, act_space, config, seed=int(data.get("seed", 0)))
    except (ValueError, KeyError, TypeError) as exc:
        raise CheckpointError(path, f"invalid agent description: {exc}") from None


def load_checkpoint(path: str | os.PathLike, *, load_replay: bool = True) -> tuple[Agent, dict[str, Any]]:
    """A fresh agent restored from a training checkpoint (+ its replay), and the file's dict.

    Raises CheckpointError if anything does not fit; the returned agent is complete or not at all.
    """
    path = Path(path)
    data = read_file(path)
    if data["kind"] != "checkpoint":
        raise CheckpointError(path, f"is an {data['kind']} file, not a training checkpoint")
    agent = _build_agent(path, data)
    if isinstance(data.get("agent"), dict):
        _check_finite(path, {k: data["agent"].get(k) for k in ("actor", "critic", "actor_target", "critic_target")})
    try:
        agent.load_state_dict(data["agent"])
    except (RuntimeError, KeyError, ValueError, TypeError, IndexError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CheckpointError(path, f"weights do not match the architecture in its config: {first[:300]}") from None
    if load_replay and data.get("replay_file"):
        replay_path = path.parent / data["replay_file"]
        problem = file_problem(replay_path)
        if problem == "no such file":
            raise CheckpointError(replay_path, _missing_replay(path))
        if problem is not None:  # a directory, a FIFO (np.load would block on it), a symlink loop
            raise CheckpointError(replay_path, f"cannot read the replay file of {path.name}: {problem}")
        try:
            with np.load(replay_path, allow_pickle=False) as npz:
                arrays = {k: npz[k] for k in npz.files}
        except Exception as exc:
            raise CheckpointError(replay_path, f"not a readable replay file (truncated or corrupt?): {exc}") from None
        if str(arrays.get("replay_id", "")) != data["replay_id"]:
            raise CheckpointError(replay_path, f"belongs to another save than {path.name} (replay_id mismatch)")
        try:
            agent.replay.load_state_arrays(arrays)
        except (KeyError, ValueError) as exc:
            raise CheckpointError(replay_path, f"does not fit the agent: {exc}") from None
    return agent, data


def _missing_replay(path: Path) -> str:
    """What a missing replay file means and what can be done (a folder copied without it, say)."""
    others = sorted(p.name for p in path.parent.glob(f"{path.stem}-replay-*.npz"))
    beside = (f" ({', '.join(others)} beside it belong{'s' if len(others) == 1 else ''} to another save and cannot "
              "stand in)") if others else ""
    return (f"missing: resuming training from {path.name} needs this replay file (the transitions it learned "
            f"from), and it is not there{beside}. Copy it back from where the run folder came from to resume; "
            f"or start the run over in a new folder. The networks in {path.name} are intact: evaluating, "
            f"recording or exporting its policy does not need the replay (agents.load_policy, uavsim evaluate)")


class Policy:
    """The deterministic policy pi(o) of a trained actor: ``Policy(obs) -> action``.

    The action is in the env's action units (the trainer's Box; [-1, 1]^2 for the UAV env);
    ``obs`` may be one observation (obs_dim,) or a batch (N, obs_dim).
    """

    def __init__(self, actor: torch.nn.Module, action_low: np.ndarray, action_high: np.ndarray,
                 algo: str, config: dict[str, Any], run: dict[str, Any]) -> None:
        self.actor = actor.eval().requires_grad_(False)
        self.action_low = np.asarray(action_low, np.float32)
        self.action_high = np.asarray(action_high, np.float32)
        self.algo, self.config, self.run = algo, config, run

    @torch.inference_mode()
    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = torch.as_tensor(np.asarray(obs, np.float32))
        a = self.actor(x.unsqueeze(0) if x.ndim == 1 else x).numpy()
        a = (self.action_high + self.action_low) / 2 + (self.action_high - self.action_low) / 2 * a
        return a[0] if x.ndim == 1 else a


def load_policy(path: str | os.PathLike) -> Policy:
    """The deterministic policy of a training checkpoint or of an exported actor file, or of a
    model by name (``load_policy("mptd3-simple")``: a folder NAME/ with actor.pt on
    ``UAVSIM_MODEL_PATH`` or a registered model folder; ``agents.modelpath``)."""
    from agents.modelpath import resolve

    path = resolve(path)
    data = read_file(path)
    if data["kind"] == "checkpoint":
        state = data.get("agent", {}).get("actor") if isinstance(data.get("agent"), dict) else None
    elif data["kind"] == "actor":
        state = data.get("actor")
    else:
        raise CheckpointError(path, f"unknown file kind {data['kind']!r}")
    if state is None:
        raise CheckpointError(path, "holds no actor weights")
    _check_finite(path, {"actor": state})
    try:
        config = make_config(data["algo"], data["config"])
        spaces = data["spaces"]
        actor = agent_class(data["algo"]).policy_network(int(spaces["obs_dim"]), int(spaces["act_dim"]), config)
        actor.load_state_dict(state, strict=True)
    except (RuntimeError, ValueError, KeyError, TypeError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CheckpointError(path, f"actor weights do not match the architecture in its config: {first[:300]}") from None
    return Policy(actor, spaces["action_low"], spaces["action_high"], data["algo"], data["config"], data.get("run", {}))
