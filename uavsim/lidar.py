"""The pursuer's range sensor: ``n_rays`` Pymunk rays of length ``r_cap`` (SPEC "Lidar").

Rays are ``space.segment_query_first`` (or the same Chipmunk function called directly, see
``uavsim.world.RAW_QUERIES``) with radius 0 (a fat ray can miss shapes, Chipmunk
issue #138) and a ``ShapeFilter`` that matches obstacles only, or obstacles and arena walls
when ``detect_walls``. A ray returns the distance to the first surface it meets, exactly
``r_cap`` when it meets none, and 0 when it starts inside an obstacle (Pymunk reports alpha 0).
"""
from __future__ import annotations

import math

from .params import LidarParams
from .world import OBSTACLE_AND_WALL_FILTER, OBSTACLE_FILTER, Clearance, World


def ray_offsets(params: LidarParams) -> tuple[float, ...]:
    """Ray angles relative to the heading, radians, ray 1 first.

    360 deg (D): evenly around, ray i (1-based) at ``(i - 1 - n // 2) 2 pi / n``, so for 9 rays
    ray 5 points along the heading. Less than 360 deg: evenly over ``[-fov/2, +fov/2]``.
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

    def __init__(self, world: World, params: LidarParams, pursuer_speed_max: float, pursuer_radius: float,
                 raw: bool | None = None) -> None:
        self.world = world
        self.range = float(params.range)
        self.offsets = ray_offsets(params)
        self.n_rays = len(self.offsets)
        self.detect_walls = bool(params.detect_walls)
        self.filter = OBSTACLE_AND_WALL_FILTER if self.detect_walls else OBSTACLE_FILTER
        self._ray = world.ray_caster(self.filter, raw)
        self._raw = world.raw_ray_query(self.filter) if raw is not False else None
        self._offset_cs = tuple((math.cos(o), math.sin(o)) for o in self.offsets)
        self._no_hit = [self.range] * self.n_rays
        # The clearance bound also serves the pursuer's swept collision check, whose need is
        # v' + radius; refresh far enough to cover both and a few steps of travel.
        self.clearance = Clearance(world, max(self.range, pursuer_speed_max + pursuer_radius) + 10.0)

    def cast(self, x: float, y: float, theta: float) -> list[float]:
        """Cast every ray from (x, y) with heading ``theta`` (no shortcuts)."""
        r = self.range
        c, s = r * math.cos(theta), r * math.sin(theta)
        start = (x, y)
        out = []
        # ray direction = heading rotated by the offset: (c cos o - s sin o, s cos o + c sin o)
        if self._raw is not None:  # the same Chipmunk call as Space.segment_query_first, inlined
            query, cp_space, cp_filter, info, _ = self._raw
            for co, so in self._offset_cs:  # the returned shape pointer is falsy when NULL (no hit)
                out.append(info.alpha * r if query(cp_space, start, (x + c * co - s * so, y + s * co + c * so),
                                                   0.0, cp_filter, info) else r)
            return out
        ray = self._ray
        for co, so in self._offset_cs:
            alpha = ray(start, (x + c * co - s * so, y + s * co + c * so))
            out.append(r if alpha < 0.0 else alpha * r)
        return out

    def scan(self, x: float, y: float, theta: float) -> list[float]:
        """Ray distances at the pose; skips casting when no surface can be within range.

        Relies on ``clearance`` being current at (x, y) (the caller refreshes it after each
        move): when every obstacle surface is at least ``r_cap`` away, every ray reads exactly
        ``r_cap``, which is what casting would return.
        """
        if self.clearance.bound < self.range:
            return self.cast(x, y, theta)
        if self.detect_walls and min(x, y, self.world.width - x, self.world.height - y) <= self.range:
            return self.cast(x, y, theta)
        return list(self._no_hit)
