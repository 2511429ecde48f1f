"""Start a new training run from a trained agent's networks (``uavsim train --init-from``).

Fine-tuning an actor alone fails fast: a fresh critic's first gradients undo what the actor
knew. So the source must hold the critics too: a training checkpoint (``checkpoint.pt`` of a run,
or the one a shipped model carries for fine-tuning), never an exported actor file.

What carries over: the actor, the twin critic and both targets (the networks the source was
trained with), so the first updates on the new task start from the source's value estimates.
What starts fresh: the replay (the new task's experience only), the optimizers' moments, the
exploration and sampling RNGs (seeded from the new run's seed), the update count. The new
agent's config must build the same networks (``hidden_sizes``) and its spaces must match the
source's; anything else in the config (learning rate, learning_starts, pools) is the new run's.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from agents.checkpoint import CheckpointError, read_file
from agents.protocols import Agent

NETWORKS = ("actor", "critic", "actor_target", "critic_target")
"""The parts of ``state_dict()`` a warm start copies."""
NETWORKS_FILE = "networks.pt"
"""What a shipped model that can be fine-tuned carries beside its actor (``export_networks``)."""
SOURCE_KINDS = ("checkpoint", "networks")
FINETUNE_DEFAULTS = {"warmup_actions": "policy", "learning_starts": 10_000, "bc_alpha": 2.5}
"""Agent settings a fine-tune starts with unless set otherwise: the warm-up flies the trained
agent (not uniform actions) for 10,000 steps before the first update, and the actor loss is
TD3+BC's, which holds the actor near the flights in the replay while it follows the critics.
Without them, the first updates on a new map's experience undo the policy (the capture and the
maps it knew lose 8-16 points, where with them they keep within a point: docs/RESULTS.md)."""


def export_networks(checkpoint: str | os.PathLike, path: str | os.PathLike) -> None:
    """Write the four networks of a training checkpoint (no optimizers, RNGs or replay) as a
    ``kind="networks"`` file, atomically: what a shipped model needs to be fine-tuned (half the
    checkpoint's size)."""
    import torch

    from agents.checkpoint import FORMAT, FORMAT_VERSION, package_versions
    from agents.fileio import atomic_write

    data = source_networks(checkpoint)
    payload = {"format": FORMAT, "format_version": FORMAT_VERSION, "kind": "networks", "algo": data["algo"],
               "config": data["config"], "spaces": data["spaces"], "run": data.get("run", {}),
               "agent": {k: data["agent"][k] for k in NETWORKS}, "progress": data.get("progress", {}),
               "versions": package_versions()}
    atomic_write(Path(path), lambda f: torch.save(payload, f))


def find_source(source: str | os.PathLike) -> Path:
    """The file to start from: a checkpoint or networks file as given, a run folder's
    ``checkpoint.pt``, or a model folder's ``networks.pt``; a model name's folder (``agents.modelpath``:
    ``UAVSIM_MODEL_PATH``, the shipped models). ``FileNotFoundError`` saying what was looked for."""
    from agents import modelpath

    path = Path(source)
    if path.is_file():
        return path
    if path.is_dir():
        for name in ("checkpoint.pt", NETWORKS_FILE):
            if (path / name).is_file():
                return path / name
        raise FileNotFoundError(f"--init-from {source}: the folder holds neither checkpoint.pt (a run) nor "
                                f"{NETWORKS_FILE} (a model that can be fine-tuned)")
    if modelpath.looks_like_name(str(source)):
        actor = modelpath.find_model(str(source))
        if actor is not None:
            networks = actor.parent / NETWORKS_FILE
            if networks.is_file():
                return networks
            tunable = [n for n in modelpath.model_names() if modelpath.find_model(n) is not None
                       and (modelpath.find_model(n).parent / NETWORKS_FILE).is_file()]
            raise FileNotFoundError(f"--init-from {source}: this model ships its actor only, no critics to fine-tune "
                                    f"with (models that can be fine-tuned: {', '.join(tunable) or 'none'}; or give a "
                                    "run folder)")
        raise FileNotFoundError(modelpath.unknown_model_message(str(source)))
    raise FileNotFoundError(f"--init-from {source}: no such file or folder")


def source_networks(path: str | os.PathLike) -> dict[str, Any]:
    """The file's dict, checked to hold every network a warm start needs (``CheckpointError``)."""
    path = Path(path)
    data = read_file(path)
    if data["kind"] not in SOURCE_KINDS:
        raise CheckpointError(path, f"is an {data['kind']} file: it holds the actor only, and fine-tuning needs the "
                                    "critics too; give the run's checkpoint.pt (or a shipped model that carries one)")
    state = data.get("agent")
    missing = [k for k in NETWORKS if not isinstance(state, dict) or not isinstance(state.get(k), dict)]
    if missing:
        raise CheckpointError(path, f"holds no {', '.join(missing)} to start from")
    return data


def init_from(agent: Agent, path: str | os.PathLike) -> dict[str, Any]:
    """Copy the networks of the checkpoint at ``path`` into the fresh ``agent`` (module docstring).

    Returns what a run records about its start: ``{"init_from": path, "algo", "episodes",
    "total_steps"}`` of the source. Raises ``CheckpointError`` naming the file when the source is
    not a checkpoint, was trained by another algorithm, or its networks or spaces do not fit.
    """
    path = Path(path)
    data = source_networks(path)
    if data["algo"] != agent.algo:
        raise CheckpointError(path, f"was trained by {data['algo']}, the new run is {agent.algo}: "
                                    f"use --algo {data['algo']}")
    spaces = data["spaces"]
    obs_dim = int(spaces.get("obs_dim", -1))
    if obs_dim != agent.obs_dim:
        raise CheckpointError(path, f"observes {obs_dim} entries, the new run's env {agent.obs_dim} (another n_rays?)")
    for key, mine in (("action_low", agent.action_low), ("action_high", agent.action_high)):
        theirs = np.asarray(spaces.get(key, []), dtype=np.float32)
        if theirs.shape != mine.shape or not np.allclose(theirs, mine):
            raise CheckpointError(path, f"{key} {theirs.tolist()} differs from the new run's {mine.tolist()}")
    state = data["agent"]
    for name in NETWORKS:
        bad = [k for k, v in state[name].items() if hasattr(v, "isfinite") and not bool(v.isfinite().all())]
        if bad:
            raise CheckpointError(path, f"{name}.{bad[0]} holds NaN or infinite weights: nothing to start from")
    for name in NETWORKS:
        try:
            getattr(agent, name).load_state_dict(state[name], strict=True)
        except RuntimeError as exc:
            first = str(exc).strip().splitlines()[0]
            raise CheckpointError(path, f"{name} does not fit the new run's networks (hidden_sizes "
                                        f"{data['config'].get('hidden_sizes')} in the source): {first[:200]}") from None
    progress = data.get("progress") or {}
    return {"init_from": str(path), "algo": data["algo"], "episodes": progress.get("episode"),
            "total_steps": progress.get("total_steps")}
