"""uavsim: UAV obstacle avoidance and target tracking by deep RL (MPTD3 reproduction).

Importing the package registers the Gymnasium envs::

    import gymnasium as gym, uavsim
    env = gym.make("uavsim/Pursuit-v0", scenario="simple", noise=True)  # any map
    env = gym.make("uavsim/Pursuit-simple-v0")  # a bundled map by id (also -complex-v0)

The map variants carry ``max_episode_steps`` in their spec (as highway-env's ids do), equal to
the map's own step limit: gym.make's TimeLimit then truncates at the very step where the env
truncates itself (outcome "timeout"), so an episode is the same as under ``uavsim/Pursuit-v0``.
To change the limit, pass both: ``gym.make(ID, max_steps=800, max_episode_steps=800)``.
"""
from __future__ import annotations

import json as _json
from pathlib import Path as _Path

import gymnasium as _gym

__version__ = "0.1.0"

ENV_ID = "uavsim/Pursuit-v0"
VARIANTS = ("simple", "complex")
"""Bundled maps registered as ``uavsim/Pursuit-<name>-v0``."""


def variant_id(name: str) -> str:
    return f"uavsim/Pursuit-{name}-v0"


def _map_max_steps(name: str) -> int:
    """The bundled map's episode.max_steps (read as plain JSON: importing uavsim stays cheap)."""
    from uavsim.params import EpisodeParams

    here = _Path(__file__).resolve().parent
    for folder in (here / "scenarios", here.parent / "scenarios"):
        try:
            data = _json.loads((folder / f"{name}.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        return int((data.get("episode") or {}).get("max_steps", EpisodeParams.max_steps))
    return int(EpisodeParams.max_steps)


if ENV_ID not in _gym.registry:
    # The env enforces its own step limit (outcome "timeout"), so no TimeLimit wrapper.
    _gym.register(id=ENV_ID, entry_point="uavsim.env:PursuitEnv", max_episode_steps=None)
for _name in VARIANTS:
    if variant_id(_name) not in _gym.registry:
        _gym.register(id=variant_id(_name), entry_point="uavsim.env:PursuitEnv", kwargs={"scenario": _name},
                      max_episode_steps=_map_max_steps(_name))

__all__ = ["ENV_ID", "VARIANTS", "__version__", "variant_id"]
