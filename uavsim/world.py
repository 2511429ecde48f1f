"""The Pymunk world: static obstacle circles, the arena walls, and the two kinematic UAVs.

The world builds the space and steps it; it keeps no episode logic and no positions of its own:
each UAV entity of ``uavsim.dynamics`` drives its body (through ``uavsim.chipmunk.Body``) and
reads its position back from it. Contacts and obstacle look-ups are answered here by Pymunk's
public API; the swept path check, lidar rays and distance queries by ``uavsim.chipmunk``.

Filter categories (every shape gets explicit ones: a shape left at Pymunk's
default filter belongs to *all* categories and would be seen by an obstacle-only ray):

- obstacle (category OBSTACLE, default mask): collides in effect with the pursuer and the probe.
- wall (WALL, default mask): no UAV's mask includes WALL; lidar rays see walls only with
  ``detect_walls``.
- pursuer (PURSUER, mask OBSTACLE): contacts with obstacles only.
- evader (EVADER, mask 0): contacts with nothing (it avoids obstacles by Eq. 9).
- swept probe (PROBE, mask OBSTACLE).
"""
from __future__ import annotations

import numpy as np
import pymunk
from pymunk import ShapeFilter

from . import chipmunk
from .geometry import obstacles_array

CAT_PURSUER = 0b00001
CAT_EVADER = 0b00010
CAT_OBSTACLE = 0b00100
CAT_WALL = 0b01000
CAT_PROBE = 0b10000

CT_PURSUER = 1
CT_OBSTACLE = 2

OBSTACLE_FILTER = ShapeFilter(mask=CAT_OBSTACLE)
"""Queries that must see obstacles only (never a UAV, never a wall)."""
OBSTACLE_AND_WALL_FILTER = ShapeFilter(mask=CAT_OBSTACLE | CAT_WALL)


def _on_pursuer_hits_obstacle(arbiter: pymunk.Arbiter, space: pymunk.Space, data: dict) -> None:
    """``begin`` callback (module level so the space stays picklable): flag the contact."""
    data["pursuer_hit"] = True


class World:
    """A Pymunk space holding one obstacle layout and the pursuer and evader bodies.

    Build a new ``World`` only when the obstacle layout changes; between episodes on the same
    layout the entities teleport their bodies.
    """

    def __init__(self, obstacles: np.ndarray, width: float, height: float,
                 pursuer_radius: float, evader_radius: float, fast: bool | None = None) -> None:
        self.obstacles = obstacles_array(obstacles)
        self.width = float(width)
        self.height = float(height)
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        static = space.static_body

        shapes = []
        for x, y, r in self.obstacles.tolist():  # list order = insertion order (determinism)
            c = pymunk.Circle(static, r, offset=(x, y))
            c.filter = ShapeFilter(categories=CAT_OBSTACLE)
            c.collision_type = CT_OBSTACLE
            c.xyr = (x, y, r)  # plain floats: no Vec2d per lookup
            shapes.append(c)
        w, h = self.width, self.height
        for a, b in (((0.0, 0.0), (w, 0.0)), ((w, 0.0), (w, h)), ((w, h), (0.0, h)), ((0.0, h), (0.0, 0.0))):
            seg = pymunk.Segment(static, a, b, 0.0)
            seg.filter = ShapeFilter(categories=CAT_WALL)  # the pursuer's mask excludes walls
            shapes.append(seg)
        space.add(*shapes)

        self.pursuer_body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.pursuer_shape = pymunk.Circle(self.pursuer_body, float(pursuer_radius))
        self.pursuer_shape.filter = ShapeFilter(categories=CAT_PURSUER, mask=CAT_OBSTACLE)
        self.pursuer_shape.collision_type = CT_PURSUER
        self.evader_body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.evader_shape = pymunk.Circle(self.evader_body, float(evader_radius))
        self.evader_shape.filter = ShapeFilter(categories=CAT_EVADER, mask=0)
        space.add(self.pursuer_body, self.pursuer_shape, self.evader_body, self.evader_shape)

        # The swept probe: a fat segment on a body that is never added to the space
        # (a shape without a body makes shape_query return [] or segfault; notes section 1.3).
        self._probe_body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self._probe = pymunk.Segment(self._probe_body, (0.0, 0.0), (1.0, 0.0), float(pursuer_radius))
        self._probe.filter = ShapeFilter(categories=CAT_PROBE, mask=CAT_OBSTACLE)
        self._swept = chipmunk.SweptProbe(space, self._probe, fast)

        self.contact = {"pursuer_hit": False}
        space.on_collision(CT_PURSUER, CT_OBSTACLE, begin=_on_pursuer_hits_obstacle, data=self.contact)
        self.space = space

    def step(self) -> bool:
        """Move both bodies one time unit at their velocities (kinematic bodies: position +=
        velocity * 1.0, exactly); True if the pursuer's disk began touching an obstacle
        (reported by the Pymunk ``begin`` handler)."""
        self.contact["pursuer_hit"] = False
        self.space.step(1.0)
        return self.contact["pursuer_hit"]

    def swept_hit(self, x0: float, y0: float, x1: float, y1: float) -> bool:
        """Whether the capsule of pursuer radius around the segment p0 -> p1 touches an obstacle."""
        return self._swept.hits(x0, y0, x1, y1)

    def obstacles_near(self, x: float, y: float, reach: float) -> list[tuple[float, float, float]]:
        """(cx, cy, r) of the obstacles whose bounding box meets the square of half-size
        ``reach`` around (x, y): a superset of those whose surface is within ``reach``."""
        bb = pymunk.BB(x - reach, y - reach, x + reach, y + reach)
        return [shape.xyr for shape in self.space.bb_query(bb, OBSTACLE_FILTER)]
