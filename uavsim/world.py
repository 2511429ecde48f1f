"""The Pymunk world: static obstacle circles, the arena walls, and the two kinematic UAVs.

Everything geometric the simulation asks (contacts, swept paths, distances to obstacle
surfaces, lidar rays) is answered by Pymunk here. The world keeps no episode logic: the env
and ``uavsim.dynamics`` decide where the bodies go; this module moves them and reports what
they touched.

Filter categories (every shape gets explicit ones, see the Pymunk notes: a shape left at the
default filter belongs to *all* categories and would be seen by an obstacle-only ray):

- obstacle (category OBSTACLE, default mask): collides in effect with the pursuer and the probe.
- wall (WALL, default mask): no UAV's mask includes WALL; lidar rays see walls only with
  ``detect_walls``.
- pursuer (PURSUER, mask OBSTACLE): contacts with obstacles only.
- evader (EVADER, mask 0): contacts with nothing (it avoids obstacles by Eq. 9).
- swept probe (PROBE, mask OBSTACLE).
"""
from __future__ import annotations

import math

import numpy as np
import pymunk
from pymunk import ShapeFilter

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

try:  # Pymunk's own cffi binding of Chipmunk, used by the fast query path below
    from pymunk._chipmunk import ffi as _ffi, lib as _lib
except ImportError:  # pragma: no cover - a Pymunk build without the cffi module layout
    _ffi = _lib = None

_CLEARANCE_EPS = 1e-7
"""Slack subtracted per move from a clearance bound, far above float rounding of positions."""


def _raw_queries_work() -> bool:
    """Whether Chipmunk's query functions can be called directly and agree with Pymunk's API."""
    if _lib is None or not all(hasattr(_lib, f) for f in ("cpSpaceSegmentQueryFirst", "cpSpacePointQueryNearest",
                                                           "cpBodySetVelocity")):
        return False
    try:
        space = pymunk.Space()
        c = pymunk.Circle(space.static_body, 2.0, offset=(10.0, 0.0))
        c.filter = ShapeFilter(categories=CAT_OBSTACLE)
        space.add(c)
        seg, pt = _ffi.new("cpSegmentQueryInfo *"), _ffi.new("cpPointQueryInfo *")
        for start, end in (((0.0, 0.0), (15.0, 0.0)), ((0.0, 0.0), (0.0, 15.0)), ((10.5, 0.0), (20.0, 3.0))):
            hit = space.segment_query_first(start, end, 0.0, OBSTACLE_FILTER)
            raw = _lib.cpSpaceSegmentQueryFirst(space._space, start, end, 0.0, OBSTACLE_FILTER, seg)
            if (hit is None) != (raw == _ffi.NULL) or (hit is not None and hit.alpha != seg.alpha):
                return False
            near = space.point_query_nearest(start, 15.0, OBSTACLE_FILTER)
            raw = _lib.cpSpacePointQueryNearest(space._space, start, 15.0, OBSTACLE_FILTER, pt)
            if (near is None) != (raw == _ffi.NULL) or (near is not None and near.distance != pt.distance):
                return False
        return True
    except Exception:  # pragma: no cover - any mismatch in the private layout: use the public API
        return False


RAW_QUERIES = _raw_queries_work()
"""Whether lidar rays and clearance queries call Chipmunk's ``cpSpaceSegmentQueryFirst`` /
``cpSpacePointQueryNearest`` (and velocities ``cpBodySetVelocity``) through Pymunk's own cffi
binding directly: the very functions Pymunk's methods call, same results, about 3.5x less
overhead per ray (``Space.segment_query_first`` also builds a ``SegmentQueryInfo`` with two
``Vec2d`` per call). Checked against the public API at import; if the binding's layout ever
changes this is False and the public API is used."""


def _on_pursuer_hits_obstacle(arbiter: pymunk.Arbiter, space: pymunk.Space, data: dict) -> None:
    """``begin`` callback (module level so the space stays picklable): flag the contact."""
    data["pursuer_hit"] = True


def obstacles_array(obstacles) -> np.ndarray:
    """(N, 3) float64 array x, y, r from an (N, 3) array or a sequence of ``params.Obstacle``."""
    if isinstance(obstacles, np.ndarray):
        arr = np.array(obstacles, dtype=np.float64).reshape(-1, 3)
    else:
        arr = np.array([(o.x, o.y, o.radius) for o in obstacles], dtype=np.float64).reshape(-1, 3)
    arr.flags.writeable = False
    return arr


class World:
    """A Pymunk space holding one obstacle layout and the pursuer and evader bodies.

    Build a new ``World`` only when the obstacle layout changes; between episodes on the same
    layout call ``place`` (teleport + ``reindex_shapes_for_body``).
    """

    def __init__(self, obstacles: np.ndarray, width: float, height: float,
                 pursuer_radius: float, evader_radius: float) -> None:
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

        self._evader_v = (0.0, 0.0)
        self.contact = {"pursuer_hit": False}
        space.on_collision(CT_PURSUER, CT_OBSTACLE, begin=_on_pursuer_hits_obstacle, data=self.contact)
        self.space = space
        self._raw = RAW_QUERIES
        self._keep: list = []
        if self._raw:
            self._cp_space = space._space
            self._cp_pursuer, self._cp_evader = self.pursuer_body._body, self.evader_body._body
            self._pq_info = _ffi.new("cpPointQueryInfo *")

    def place(self, pursuer_xy, evader_xy) -> None:
        """Teleport both bodies (episode start); reindex so queries see the new positions."""
        pb, eb = self.pursuer_body, self.evader_body
        pb.velocity = (0.0, 0.0)
        eb.velocity = self._evader_v = (0.0, 0.0)
        pb.position = (float(pursuer_xy[0]), float(pursuer_xy[1]))
        eb.position = (float(evader_xy[0]), float(evader_xy[1]))
        self.space.reindex_shapes_for_body(pb)
        self.space.reindex_shapes_for_body(eb)
        self.contact["pursuer_hit"] = False

    def move(self, pursuer_v: tuple[float, float], evader_v: tuple[float, float]) -> bool:
        """Move both bodies one time unit at the given velocities; True if the pursuer's disk
        began touching an obstacle (reported by the Pymunk ``begin`` handler)."""
        self.contact["pursuer_hit"] = False
        if self._raw:  # what the Body.velocity setter does, minus its Python layers
            _lib.cpBodySetVelocity(self._cp_pursuer, pursuer_v)
            if evader_v != self._evader_v:  # the evader mostly keeps its velocity
                _lib.cpBodySetVelocity(self._cp_evader, evader_v)
                self._evader_v = evader_v
        else:
            self.pursuer_body.velocity = pursuer_v
            self.evader_body.velocity = self._evader_v = evader_v
        self.space.step(1.0)  # kinematic bodies: position += velocity * 1.0, exactly
        return self.contact["pursuer_hit"]

    def swept_hit(self, x0: float, y0: float, x1: float, y1: float) -> bool:
        """Whether the capsule of pursuer radius around the segment p0 -> p1 touches an obstacle."""
        self._probe.unsafe_set_endpoints((x0, y0), (x1, y1))
        return bool(self.space.shape_query(self._probe))

    def nearest_surface(self, x: float, y: float, max_distance: float) -> float | None:
        """Distance from (x, y) to the nearest obstacle surface (negative inside one), or None
        when no obstacle surface lies within ``max_distance``."""
        if self._raw:
            hit = _lib.cpSpacePointQueryNearest(self._cp_space, (x, y), max_distance, OBSTACLE_FILTER, self._pq_info)
            return None if hit == _ffi.NULL else self._pq_info.distance
        info = self.space.point_query_nearest((x, y), max_distance, OBSTACLE_FILTER)
        return None if info is None else info.distance

    def ray_caster(self, shape_filter: ShapeFilter, raw: bool | None = None):
        """A function ``(start, end) -> alpha`` of the first shape passing ``shape_filter`` on
        the radius-0 segment start -> end (alpha in [0, 1]; 0 when starting inside a shape), or
        -1.0 when none is hit. ``raw`` (default ``RAW_QUERIES``) picks the direct Chipmunk call
        over ``Space.segment_query_first``; both return the same numbers."""
        raw_query = self.raw_ray_query(shape_filter) if (raw if raw is not None else self._raw) else None
        if raw_query is not None:
            query, cp_space, cp_filter, info, null = raw_query

            def cast(start, end):
                return -1.0 if query(cp_space, start, end, 0.0, cp_filter, info) == null else info.alpha
        else:
            query = self.space.segment_query_first

            def cast(start, end):
                hit = query(start, end, 0.0, shape_filter)
                return -1.0 if hit is None else hit.alpha
        return cast

    def raw_ray_query(self, shape_filter: ShapeFilter):
        """``(cpSpaceSegmentQueryFirst, cp_space, cp_filter, info, NULL)`` for inlining the
        direct Chipmunk ray call ``query(cp_space, start, end, 0.0, cp_filter, info) != NULL``
        (then the hit's alpha is ``info.alpha``); None when ``RAW_QUERIES`` is off."""
        if not self._raw:
            return None
        owner = _ffi.new("cpShapeFilter *", tuple(shape_filter))
        self._keep.append(owner)  # cp_filter below is a view into this allocation
        return (_lib.cpSpaceSegmentQueryFirst, self._cp_space, owner[0],
                _ffi.new("cpSegmentQueryInfo *"), _ffi.NULL)


    def obstacle_candidates(self, x: float, y: float, reach: float) -> list[tuple[float, float, float]]:
        """(cx, cy, r) of the obstacles whose bounding box meets the square of half-size
        ``reach`` around (x, y): a superset of those whose surface is within ``reach``."""
        bb = pymunk.BB(x - reach, y - reach, x + reach, y + reach)
        return [shape.xyr for shape in self.space.bb_query(bb, OBSTACLE_FILTER)]


class Clearance:
    """Bounds on the distance from a moving point to the nearest obstacle surface.

    After a Pymunk ``point_query_nearest`` both bounds equal the exact distance; every move of
    length ``s`` lowers ``bound`` and raises ``upper`` by ``s`` (triangle inequality). A caller
    that only needs to know whether the distance is below some threshold (the lidar range, the
    reach of a swept move) queries Pymunk only when the threshold lies between the bounds: on
    an open map most steps need no query at all, and no result changes.
    """

    __slots__ = ("world", "horizon", "bound", "upper")

    def __init__(self, world: World, horizon: float) -> None:
        self.world = world
        self.horizon = float(horizon)
        """Query radius: the lower bound after a refresh is at most this."""
        self.bound = -math.inf
        """Lower bound."""
        self.upper = math.inf
        """Upper bound."""

    def invalidate(self) -> None:
        self.bound, self.upper = -math.inf, math.inf

    def moved(self, distance: float) -> None:
        self.bound -= distance + _CLEARANCE_EPS
        self.upper += distance + _CLEARANCE_EPS

    def refresh(self, x: float, y: float) -> float:
        d = self.world.nearest_surface(x, y, self.horizon)
        if d is None:
            self.bound, self.upper = self.horizon - _CLEARANCE_EPS, math.inf
        else:
            self.bound = self.upper = d
        return self.bound
