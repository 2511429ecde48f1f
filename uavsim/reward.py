"""The six reward terms of the paper (Eq. 10-17) as one pure function.

``reward = sum(terms.values())`` (Eq. 17). All six are computed on every step, the terminal
one included (our reading of the paper). Inputs are the post-step quantities: both UAVs have
moved, the lidar has been cast from the new pose, and ``outcome`` is already decided.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

from .params import RewardParams

_HALF_PI = math.pi / 2.0


def reward_terms(params: RewardParams, outcome: str | None, d_last: float, d_now: float,
                 alpha: float, lidar: Sequence[float], lidar_range: float, forward_ray: int,
                 speed: float) -> dict[str, float]:
    """The six terms by name, in ``uavsim.params.REWARD_TERMS`` order.

    outcome: this step's outcome (``"captured"``, ``"collision"``, ``"out_of_bounds"``,
      ``"timeout"``) or None. d_last, d_now: pursuer-evader distance before and after the
      step. alpha: signed angle heading -> line of sight, [-pi, pi]. lidar: the true ray
      distances (world units). forward_ray: index of the ray along the heading (d_v).
      speed: the pursuer's speed v_p after the step.
    """
    # Eq. 10
    if outcome == "captured":
        terminal = params.k_T
    elif outcome == "collision" or outcome == "out_of_bounds":
        terminal = -params.k_T
    else:
        terminal = 0.0
    # Eq. 11
    distance = params.k_D * (d_last - d_now)
    # Eq. 12, with |alpha| since our alpha is signed
    angle = (params.k_theta / math.pi) * (_HALF_PI - abs(alpha))
    # Eq. 13, 14: a ray reading 0 (inside an obstacle) gives the clipped minimum
    inv_range = 1.0 / lidar_range
    total = 0.0
    touching = False
    for d in lidar:
        if d <= 0.0:
            touching = True
            break
        total += 1.0 / d - inv_range
    obstacle = -params.r_clip if touching else max(-params.k_obs * total, -params.r_clip)
    # Eq. 15 (k_line: its own parameter, default k_theta)
    line = params.k_line * (lidar[forward_ray] - params.d_thr) / params.d_thr
    # Eq. 16
    speed_term = -params.k_V * (params.v_c - speed) if speed < params.v_c else 0.0
    return {"terminal": float(terminal), "distance": distance, "angle": angle,
            "obstacle": obstacle + 0.0, "line": line, "speed": speed_term}
