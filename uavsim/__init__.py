"""uavsim: UAV obstacle avoidance and target tracking by deep RL (MPTD3 reproduction).

Importing the package registers the Gymnasium env ``uavsim/Pursuit-v0``::

    import gymnasium as gym, uavsim
    env = gym.make("uavsim/Pursuit-v0", scenario="simple", noise=True)
"""
from __future__ import annotations

import gymnasium as _gym

__version__ = "0.1.0"

ENV_ID = "uavsim/Pursuit-v0"

if ENV_ID not in _gym.registry:
    # The env enforces its own step limit (outcome "timeout"), so no TimeLimit wrapper.
    _gym.register(id=ENV_ID, entry_point="uavsim.env:PursuitEnv", max_episode_steps=None)

__all__ = ["ENV_ID", "__version__"]
