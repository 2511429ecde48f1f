"""The pursuer's range sensor: ``n_rays`` rays of length ``r_cap`` (see docs/MODEL.md, "Lidar").

Rays have radius 0 (a fat ray can miss shapes, Chipmunk issue #138) and a filter that matches
obstacles only, or obstacles and arena walls when ``detect_walls``. A ray returns the distance
to the first surface it meets, exactly ``r_cap`` when it meets none, and 0 when it starts inside
an obstacle. The rays themselves are cast by ``uavsim.chipmunk.RayFan``.
"""
from __future__ import annotations

import math

from . import chipmunk
from .params import LidarParams
from .world import OBSTACLE_AND_WALL_FILTER, OBSTACLE_FILTER, World


def ray_offsets(params: LidarParams) -> tuple[float, ...]:
    """Ray angles relative to the heading, radians, ray 1 first.

    360 deg (our choice; the paper gives no layout): evenly around, ray i (1-based) at
    ``(i - 1 - n // 2) 2 pi / n``, so for 9 rays ray 5 points along the heading. Less than 360 deg: evenly over ``[-fov/2, +fov/2]``.
    """
    n = params.n_rays
    if params.fov_deg >= 360.0:
        step = 2.0 * math.pi / n
        return tuple((k - n // 2) * step for k in range(n))
    half = math.radians(params.fov_deg) / 2.0
    if n == 1:
        return (0.0,)
    return tuple(-half + k * (2.0 * half / (n - 1)) for k in range(n))


def forward_index(params: LidarParams) -> int:
    """0-based index of the ray along the heading (``d_v`` of the line reward): ray 5 of 9."""
    return params.n_rays // 2


class Lidar:
    """Casts the rays for one world; ``scan`` returns the true distances in world units."""

    def __init__(self, world: World, params: LidarParams, fast: bool | None = None) -> None:
        self.world = world
        self.range = float(params.range)
        self.offsets = ray_offsets(params)
        self.n_rays = len(self.offsets)
        self.detect_walls = bool(params.detect_walls)
        self.filter = OBSTACLE_AND_WALL_FILTER if self.detect_walls else OBSTACLE_FILTER
        self._fan = chipmunk.RayFan(world.space, self.filter, self.offsets, self.range, fast)
        self._no_hit = [self.range] * self.n_rays

    def cast(self, x: float, y: float, theta: float) -> list[float]:
        """Cast every ray from (x, y) with heading ``theta`` (no shortcuts)."""
        return self._fan.cast(x, y, theta)

    def scan(self, x: float, y: float, theta: float, clearance: chipmunk.Clearance | None = None) -> list[float]:
        """Ray distances at the pose; skips casting when ``clearance`` (current at (x, y))
        proves every obstacle surface at least ``r_cap`` away: then every ray reads exactly
        ``r_cap``, which is what casting would return."""
        if clearance is None or clearance.may_be_nearer(self.range):
            return self._fan.cast(x, y, theta)
        if self.detect_walls and min(x, y, self.world.width - x, self.world.height - y) <= self.range:
            return self._fan.cast(x, y, theta)
        return list(self._no_hit)
