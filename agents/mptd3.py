"""MPTD3 (Sec. 4): TD3 whose experience goes through temporary/success/failure pools.

Everything else is TD3's: the update is inherited unchanged; gradient clipping (g_clip = 0.5,
element-wise by default, ``grad_clip_mode: norm`` selectable) comes from ``MPTD3Config``'s
defaults, which TD3's update already honours.

The outcome reaches MPTD3 through ``end_episode(success, timeout)`` (see ``TD3.end_episode``):
success -> the temporary pool moves to the success pool; otherwise to the failure pool, a
timeout to the one ``config.timeout_pool`` names.
"""
from __future__ import annotations

from agents.buffers import ExperiencePools
from agents.config import MPTD3Config
from agents.td3 import TD3


class MPTD3(TD3):
    """TD3 + the three experience pools of Algorithm 1 (steps 3, 4, 13) + gradient clipping."""

    algo = "mptd3"
    config_class = MPTD3Config
    config: MPTD3Config

    def _make_replay(self) -> ExperiencePools:
        cfg = self.config
        return ExperiencePools(
            self.obs_dim, self.act_dim,
            temporary_size=cfg.temporary_pool_size,
            success_size=cfg.success_pool_size,
            failure_size=cfg.failure_pool_size,
            success_ratio=cfg.success_ratio,
            timeout_to_success=cfg.timeout_pool == "success",
        )

