"""The one algorithm registry: the CLI's choices, config loading and checkpoint loading read it.

Entries name their agent and config classes as ``"module:Class"`` strings, imported on first
use, so ``algorithm_names()`` (the CLI's ``--algo`` choices) never imports torch.

A new algorithm is one new module (its config dataclass and an agent class following
``agents.protocols.Agent``) plus one line in ``ALGORITHMS`` (or ``register`` from outside).
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from agents.protocols import Agent


@dataclass(frozen=True)
class AlgorithmSpec:
    name: str
    agent: str
    """``"module:Class"`` of the agent (imports torch)."""
    config: str
    """``"module:Class"`` of its frozen config dataclass (torch-free)."""
    summary: str
    """One line for ``--help``."""


ALGORITHMS: dict[str, AlgorithmSpec] = {
    "td3": AlgorithmSpec("td3", "agents.td3:TD3", "agents.config:TD3Config",
                         "TD3 (Fujimoto et al. 2018): one replay pool, no gradient clipping"),
    "mptd3": AlgorithmSpec("mptd3", "agents.mptd3:MPTD3", "agents.config:MPTD3Config",
                           "MPTD3: TD3 + temporary/success/failure pools + gradient clipping"),
}


def register(spec: AlgorithmSpec) -> None:
    """Add an algorithm (e.g. from a plugin module); a name already taken raises ValueError."""
    if spec.name in ALGORITHMS:
        raise ValueError(f"algo: {spec.name!r} is already registered")
    ALGORITHMS[spec.name] = spec


def algorithm_names() -> tuple[str, ...]:
    """The registered names, sorted (the CLI's ``--algo`` choices)."""
    return tuple(sorted(ALGORITHMS))


def spec(algo: str) -> AlgorithmSpec:
    try:
        return ALGORITHMS[algo]
    except KeyError:
        raise ValueError(f"algo: must be one of {list(algorithm_names())}, got {algo!r}") from None


def _load(target: str) -> Any:
    module, _, name = target.partition(":")
    return getattr(importlib.import_module(module), name)


def config_class(algo: str) -> type:
    return _load(spec(algo).config)


def agent_class(algo: str) -> type[Agent]:
    return _load(spec(algo).agent)
