"""The scripted pursuer: a controller from the observation alone, no learning, no torch.

Used to look at a map before any training (``uavsim record --policy pursuit``) and as the
chaser that the reward diagnosis compares a trained agent with. It reads the observation
through ``uavsim.observation.ObservationLayout``.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .geometry import line_of_sight
from .lidar import ray_offsets
from .observation import ObservationLayout
from .params import Scenario


class PursuitPolicy:
    """Steer toward the evader, pushed away from what the lidar sees (a potential field), at
    full speed, braking when the way ahead is short.

    The turn is the direction of ``(cos alpha, sin alpha) - sum_i push_i (cos o_i, sin o_i)``
    relative to the heading (alpha: signed angle heading -> line of sight; o_i: ray offsets;
    ``push_i = avoid_gain (1 / max(d_i, 0.5) - 1 / r_cap)`` for a ray that hits at d_i < r_cap),
    as ``lambda_theta = clip(turn / dtheta_max, -1, 1)``. Throttle ``lambda_v`` is +1, or -1
    while the forward ray reads at most ``brake_fraction`` of the range.

    ``avoid_gain=0, brake_fraction=None`` is pure pursuit: ``lambda_theta =
    clip(alpha / dtheta_max, -1, 1)``, ``lambda_v = +1`` (no lead, no avoidance, no lidar).
    """

    def __init__(self, scenario: Scenario, avoid_gain: float = 15.0, brake_fraction: float | None = 0.4) -> None:
        self.layout = ObservationLayout.for_scenario(scenario)
        self.avoid_gain = float(avoid_gain)
        self.brake_fraction = brake_fraction
        self.dtheta_max = scenario.pursuer.dtheta_max
        self.r_cap = scenario.lidar.range
        self._offsets = np.asarray(ray_offsets(scenario.lidar), dtype=float)
        self._cos, self._sin = np.cos(self._offsets), np.sin(self._offsets)
        self._forward = int(np.argmin(np.abs(self._offsets)))

    @property
    def pure(self) -> bool:
        """Pure pursuit: the lidar plays no part."""
        return self.avoid_gain == 0.0 and self.brake_fraction is None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """The action ``[lambda_theta, lambda_v]`` (float32) for one observation."""
        alpha = float(obs[self.layout.alpha]) * np.pi
        return self.steer(alpha, None if self.pure else obs[self.layout.rays])

    def from_state(self, pursuer: Sequence[float], evader: Sequence[float], rays=None) -> np.ndarray:
        """The action from exact positions, ``info["pursuer"] = (x, y, v, theta)`` and
        ``info["evader"] = (x, y, vx, vy)`` (alpha in float64, not read back from float32),
        and optionally the observed ray entries d_i / r_cap."""
        alpha = line_of_sight(pursuer[0], pursuer[1], pursuer[3], evader[0], evader[1]).alpha
        return self.steer(alpha, rays)

    def steer(self, alpha: float, rays=None) -> np.ndarray:
        """The action from alpha (radians) and the ray entries d_i / r_cap (None: pure pursuit)."""
        if rays is None:
            throttle = 1.0
            turn = alpha
        else:
            r_cap = self.r_cap
            d = np.clip(np.asarray(rays, dtype=float), 0.0, 1.0) * r_cap
            push = np.where(d < r_cap, 1.0 / np.maximum(d, 0.5) - 1.0 / r_cap, 0.0) * self.avoid_gain
            gx = math.cos(alpha) - float(np.sum(push * self._cos))
            gy = math.sin(alpha) - float(np.sum(push * self._sin))
            turn = math.atan2(gy, gx)
            clear_ahead = self.brake_fraction is None or d[self._forward] > self.brake_fraction * r_cap
            throttle = 1.0 if clear_ahead else -1.0
        return np.array([np.clip(turn / self.dtheta_max, -1.0, 1.0), throttle], dtype=np.float32)


def pursuit_policy(scenario: Scenario, avoid_gain: float = 15.0) -> PursuitPolicy:
    """The scripted pursuer of ``uavsim record --policy pursuit`` (see ``PursuitPolicy``)."""
    return PursuitPolicy(scenario, avoid_gain=avoid_gain)


def pure_pursuit(scenario: Scenario) -> PursuitPolicy:
    """Pure pursuit: turn toward the evader's current position at full throttle."""
    return PursuitPolicy(scenario, avoid_gain=0.0, brake_fraction=None)
