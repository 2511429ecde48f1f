"""The fast path: every private Chipmunk call and every cache of the simulator, behind one switch.

Nothing here changes a result; it only changes how fast results come. Each tool has a plain
twin that uses Pymunk's public API and no cache, and a test runs whole episodes both ways and
requires bit-identical observations, rewards and info (``tests/test_chipmunk.py``).

The switch: ``FAST`` (from the environment variable ``UAVSIM_FAST``, default on; ``0``, ``false``,
``no`` or ``off`` turn it off). Objects read it when they are built (``fast=None``), the spawn
sampler on every call, so ``chipmunk.FAST = False`` before building an env is the plain path.

The tools: ``Body`` (velocity in, position out), ``RayFan`` (lidar rays), ``SweptProbe`` (the
swept collision check), ``Clearance`` (distance bounds that let rays and the probe be skipped
when nothing is near), ``NearbyObstacles`` (the evader's per-cell obstacle candidates) and
``spawn_grid`` / ``sample_in_order`` (a per-layout bucket grid for spawn sampling). Each class
says what its fast path saves; docs/BENCHMARK_ENV.md has the figures.

The direct calls go through Pymunk's own cffi binding of Chipmunk (the very functions Pymunk's
methods call). They are checked against the public API at import (``RAW_AVAILABLE``); if the
binding's layout ever changes, the public API is used even with ``FAST`` on.
"""
from __future__ import annotations

import math
import os

import numpy as np
import pymunk
from pymunk import ShapeFilter

FAST = os.environ.get("UAVSIM_FAST", "1").strip().lower() not in ("0", "false", "no", "off")
"""The one switch: caches and direct Chipmunk calls on (True) or the plain public-API path."""

try:
    from pymunk._chipmunk import ffi as _ffi, lib as _lib
except ImportError:  # pragma: no cover - a Pymunk build without the cffi module layout
    _ffi = _lib = None

_CLEARANCE_EPS = 1e-7
"""Slack subtracted per move from a clearance bound, far above float rounding of positions."""


def _raw_calls_work() -> bool:
    """Whether Chipmunk's functions can be called directly and agree with Pymunk's API."""
    names = ("cpSpaceSegmentQueryFirst", "cpSpacePointQueryNearest", "cpBodySetVelocity", "cpBodyGetPosition",
             "cpSpaceShapeQuery", "cpSegmentShapeSetEndpoints")
    if _lib is None or not all(hasattr(_lib, f) for f in names):
        return False
    try:
        space = pymunk.Space()
        c = pymunk.Circle(space.static_body, 2.0, offset=(10.0, 0.0))
        c.filter = ShapeFilter(categories=0b1)
        space.add(c)
        only = ShapeFilter(mask=0b1)
        seg, pt = _ffi.new("cpSegmentQueryInfo *"), _ffi.new("cpPointQueryInfo *")
        for start, end in (((0.0, 0.0), (15.0, 0.0)), ((0.0, 0.0), (0.0, 15.0)), ((10.5, 0.0), (20.0, 3.0))):
            hit = space.segment_query_first(start, end, 0.0, only)
            raw = _lib.cpSpaceSegmentQueryFirst(space._space, start, end, 0.0, only, seg)
            if (hit is None) != (raw == _ffi.NULL) or (hit is not None and hit.alpha != seg.alpha):
                return False
            near = space.point_query_nearest(start, 15.0, only)
            raw = _lib.cpSpacePointQueryNearest(space._space, start, 15.0, only, pt)
            if (near is None) != (raw == _ffi.NULL) or (near is not None and near.distance != pt.distance):
                return False
        probe = pymunk.Segment(pymunk.Body(body_type=pymunk.Body.KINEMATIC), (0.0, 0.0), (1.0, 0.0), 0.5)
        probe.filter = only
        for a, b in (((0.0, 0.0), (9.0, 0.0)), ((0.0, 0.0), (7.0, 0.0)), ((0.0, 3.0), (20.0, 3.0))):
            probe.unsafe_set_endpoints(a, b)
            public = bool(space.shape_query(probe))
            _lib.cpSegmentShapeSetEndpoints(probe._shape, a, b)
            if bool(_lib.cpSpaceShapeQuery(space._space, probe._shape, _ffi.NULL, _ffi.NULL)) != public:
                return False
        body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        body.position = (1.25, -3.5)
        _lib.cpBodySetVelocity(body._body, (0.5, 0.25))
        p = _lib.cpBodyGetPosition(body._body)
        return (p.x, p.y) == tuple(body.position) and tuple(body.velocity) == (0.5, 0.25)
    except Exception:  # pragma: no cover - any mismatch in the private layout: use the public API
        return False


RAW_AVAILABLE = _raw_calls_work()
"""Whether the direct Chipmunk calls agree with Pymunk's public API in this Pymunk build."""


def _fast(fast: bool | None) -> bool:
    return FAST if fast is None else bool(fast)


def _raw(fast: bool | None) -> bool:
    return _fast(fast) and RAW_AVAILABLE


class Body:
    """A kinematic Pymunk body driven by velocity: the one place that moves it and reads it.
    Fast: ``cpBodySetVelocity`` / ``cpBodyGetPosition`` directly, the velocity set only when it
    changed (the evader mostly keeps its own)."""

    __slots__ = ("body", "space", "_cp", "_v", "_set_velocity", "_get_position")

    def __init__(self, body: pymunk.Body, space: pymunk.Space, fast: bool | None = None) -> None:
        self.body, self.space = body, space
        self._cp = body._body if _raw(fast) else None
        self._v = (0.0, 0.0)
        if self._cp is not None:
            self._set_velocity, self._get_position = _lib.cpBodySetVelocity, _lib.cpBodyGetPosition

    def teleport(self, x: float, y: float) -> None:
        """Stop the body at (x, y), reindexed so that queries see it there at once."""
        self.body.velocity = self._v = (0.0, 0.0)
        self.body.position = (x, y)
        self.space.reindex_shapes_for_body(self.body)

    def set_velocity(self, velocity: tuple[float, float]) -> None:
        """The velocity (vx, vy) of the next ``space.step``."""
        if self._cp is None:
            self.body.velocity = velocity
        elif velocity != self._v:
            self._set_velocity(self._cp, velocity)
            self._v = velocity

    def position(self) -> tuple[float, float]:
        p = self.body.position if self._cp is None else self._get_position(self._cp)
        return p.x, p.y


class RayFan:
    """Radius-0 rays of one length from a point, at fixed angle offsets from a heading.

    ``cast`` returns each ray's distance to the first shape passing ``shape_filter`` (0 when
    the ray starts inside a shape) or exactly ``length`` when it meets none. Radius 0 because
    a fat ray can miss shapes (Chipmunk issue #138). Fast: ``cpSpaceSegmentQueryFirst``
    directly, without the ``SegmentQueryInfo`` and two ``Vec2d`` that
    ``Space.segment_query_first`` builds per ray (about 3.5x less overhead).
    """

    def __init__(self, space: pymunk.Space, shape_filter: ShapeFilter, offsets, length: float,
                 fast: bool | None = None) -> None:
        self.space, self.filter, self.length = space, shape_filter, float(length)
        self._cs = tuple((math.cos(o), math.sin(o)) for o in offsets)
        self._raw = None
        if _raw(fast):
            owner = _ffi.new("cpShapeFilter *", tuple(shape_filter))  # keeps owner[0] alive
            self._raw = (_lib.cpSpaceSegmentQueryFirst, space._space, owner[0],
                         _ffi.new("cpSegmentQueryInfo *"), owner)

    def cast(self, x: float, y: float, theta: float) -> list[float]:
        r = self.length
        c, s = r * math.cos(theta), r * math.sin(theta)
        start = (x, y)
        out = []
        # ray direction = heading rotated by the offset: (c cos o - s sin o, s cos o + c sin o)
        if self._raw is not None:
            query, cp_space, cp_filter, info, _ = self._raw
            for co, so in self._cs:  # the returned shape pointer is falsy when NULL (no hit)
                out.append(info.alpha * r if query(cp_space, start, (x + c * co - s * so, y + s * co + c * so),
                                                   0.0, cp_filter, info) else r)
            return out
        query, shape_filter = self.space.segment_query_first, self.filter
        for co, so in self._cs:
            hit = query(start, (x + c * co - s * so, y + s * co + c * so), 0.0, shape_filter)
            out.append(r if hit is None else hit.alpha * r)
        return out


class SweptProbe:
    """Whether a segment shape with radius (the capsule swept by a moving disk) overlaps any
    shape its filter admits. Fast: ``cpSpaceShapeQuery`` without a callback, which returns
    exactly that (no sensor shapes here); plain: ``Space.shape_query``, which also builds a
    ``ShapeQueryInfo`` with contact points per hit (about 10x the cost)."""

    def __init__(self, space: pymunk.Space, segment: pymunk.Segment, fast: bool | None = None) -> None:
        self.space, self.segment = space, segment
        self._raw = (_lib.cpSegmentShapeSetEndpoints, _lib.cpSpaceShapeQuery, space._space, segment._shape,
                     _ffi.NULL) if _raw(fast) else None

    def hits(self, x0: float, y0: float, x1: float, y1: float) -> bool:
        if self._raw is None:
            self.segment.unsafe_set_endpoints((x0, y0), (x1, y1))
            return bool(self.space.shape_query(self.segment))
        set_endpoints, query, cp_space, cp_shape, null = self._raw
        set_endpoints(cp_shape, (x0, y0), (x1, y1))
        return bool(query(cp_space, cp_shape, null, null))


class Clearance:
    """Bounds on the distance from a moving point to the nearest shape passing a filter.

    After a point query both bounds equal the exact distance; a move of length ``s`` lowers
    ``bound`` and raises ``upper`` by ``s`` (triangle inequality). ``moved`` queries again only
    when one of the caller's thresholds lies between the bounds; ``may_be_nearer(d)`` /
    ``may_be_within(d)`` are False only when the distance is surely ``>= d`` / ``> d``. On the
    plain path (``fast`` off) nothing is tracked and both always answer True.
    """

    __slots__ = ("space", "filter", "horizon", "bound", "upper", "fast", "_raw", "_info")

    def __init__(self, space: pymunk.Space, shape_filter: ShapeFilter, horizon: float,
                 fast: bool | None = None) -> None:
        self.space, self.filter = space, shape_filter
        self.horizon = float(horizon)
        """Query radius: the lower bound after a query is at most this."""
        self.fast = _fast(fast)
        self._raw = _raw(fast)
        self._info = _ffi.new("cpPointQueryInfo *") if self._raw else None
        self.bound, self.upper = (-math.inf, math.inf) if self.fast else (-math.inf, -math.inf)

    def nearest_surface(self, x: float, y: float, max_distance: float) -> float | None:
        """Distance from (x, y) to the nearest shape's surface (negative inside one), or None
        when none lies within ``max_distance``."""
        if self._raw:
            hit = _lib.cpSpacePointQueryNearest(self.space._space, (x, y), max_distance, self.filter, self._info)
            return None if hit == _ffi.NULL else self._info.distance
        info = self.space.point_query_nearest((x, y), max_distance, self.filter)
        return None if info is None else info.distance

    def refresh(self, x: float, y: float) -> None:
        """Exact bounds at (x, y) (after a teleport)."""
        if self.fast:
            d = self.nearest_surface(x, y, self.horizon)
            if d is None:
                self.bound, self.upper = self.horizon - _CLEARANCE_EPS, math.inf
            else:
                self.bound = self.upper = d

    def moved(self, x: float, y: float, distance: float, threshold: float, other_threshold: float) -> None:
        """The point moved ``distance`` to (x, y): widen the bounds, query again if either
        threshold is left open (lies between them)."""
        if self.fast:
            bound = self.bound = self.bound - (distance + _CLEARANCE_EPS)
            upper = self.upper = self.upper + (distance + _CLEARANCE_EPS)
            if bound <= threshold <= upper or bound <= other_threshold <= upper:
                self.refresh(x, y)

    def may_be_nearer(self, d: float) -> bool:
        return self.bound < d

    def may_be_within(self, d: float) -> bool:
        return self.bound <= d


class NearbyObstacles:
    """The obstacles near the evader: those it may sense and those a move may touch.

    ``around(x, y)`` -> ``(sensed, touch)``: ``(cx, cy, (sense_range + r)^2)`` of every obstacle
    whose surface may be within ``sense_range`` of (x, y), and ``(cx, cy, r)`` of every one within
    ``reach``: supersets, for the caller's exact tests (whose decisions do not depend on the
    order). Plain: two Pymunk bounding-box queries (``obstacles_near(x, y, half_size)``) at
    (x, y) on every call. Fast: per grid cell of side ``CELL``, found on the cell's first visit
    from a bucket index of the obstacle centres and kept while the layout lives.
    """

    CELL = 5.0
    """Side of the grid cells, world units."""
    _MARGIN = 1.0
    """Added to the plain path's query half-size: a larger superset changes no decision."""

    def __init__(self, obstacles: np.ndarray, obstacles_near, sense_range: float, reach: float,
                 fast: bool | None = None) -> None:
        self.obstacles_near = obstacles_near
        self.sense_range, self.reach = float(sense_range), float(reach)
        self.fast = _fast(fast)
        self._cells: dict[tuple[int, int], tuple[list, list]] = {}
        rows = np.asarray(obstacles, dtype=float).reshape(-1, 3).tolist()
        self._r_max = max((r for _, _, r in rows), default=0.0)
        scale = max((max(abs(v) for v in row) for row in rows), default=0.0) + self.sense_range + self.reach
        self._margin = 1e-6 * max(1.0, scale)
        """Added to the fast path's query half-size: dwarfs the rounding in the cell centre and
        in the callers' distance tests (~1e-15 relative), so the supersets hold."""
        self._side = max(10.0, 2.0 * self._r_max)
        self._buckets: dict[tuple[int, int], list] = {}
        for row in rows:
            self._buckets.setdefault((int(row[0] // self._side), int(row[1] // self._side)), []).append(tuple(row))

    def _bucketed(self, x: float, y: float, half: float) -> list[tuple[float, float, float]]:
        """(cx, cy, r) of the obstacles whose bounding box meets the square of half-size
        ``half`` around (x, y)."""
        side, buckets, out = self._side, self._buckets, []
        span = half + self._r_max
        for i in range(int((x - span) // side), int((x + span) // side) + 1):
            for j in range(int((y - span) // side), int((y + span) // side) + 1):
                for row in buckets.get((i, j), ()):
                    lim = half + row[2]
                    if abs(row[0] - x) <= lim and abs(row[1] - y) <= lim:
                        out.append(row)
        return out

    def _query(self, x: float, y: float, slack: float, near) -> tuple[list, list]:
        sense = self.sense_range
        sensed = [(cx, cy, (sense + r) * (sense + r)) for cx, cy, r in near(x, y, slack + sense)]
        return sensed, near(x, y, slack + self.reach)

    def around(self, x: float, y: float) -> tuple[list, list]:
        if not self.fast:
            return self._query(x, y, self._MARGIN, self.obstacles_near)
        g = self.CELL
        key = (int(x // g), int(y // g))
        found = self._cells.get(key)
        if found is None:
            found = self._cells[key] = self._query((key[0] + 0.5) * g, (key[1] + 0.5) * g, 0.5 * g + self._margin,
                                                   self._bucketed)
        return found


# ---------------------------------------------------------------------------- spawn bucket grid
GRID_CELLS = 64
"""The bucket grid has at most about GRID_CELLS x GRID_CELLS cells over the spawn area."""
GRID_CACHE_SIZE = 4
"""Layouts remembered (least recently used dropped); a grid is built for one seen twice."""


class _Entry:
    __slots__ = ("key", "layout", "grid", "array")

    def __init__(self, key: tuple, layout: bytes, array: np.ndarray) -> None:
        self.key, self.layout, self.grid, self.array = key, layout, None, array


_grid_cache: list[_Entry] = []  # most recently used first
_EMPTY_GRID = ([()], 0.0, 1)
"""No obstacles: one cell, empty, that every candidate lands in."""


def spawn_grid(obstacles: np.ndarray, c: float, area: tuple[float, float, float, float]):
    """The cached bucket grid (see ``build_grid``) for this exact layout (its bytes compared),
    clearance ``c`` and spawn area (lo x, lo y, hi x, hi y), built on the layout's second use;
    None on its first use, where the inputs are unusual, or with ``FAST`` off."""
    if not FAST:
        return None
    if not len(obstacles):
        return _EMPTY_GRID
    key = (obstacles.shape, c, area)
    # The same read-only array as last time (the env's layout) cannot have changed: skip
    # copying and comparing its bytes.
    same = [e for e in _grid_cache if e.array is obstacles and e.key == key] if not obstacles.flags.writeable else []
    layout = same[0].layout if same else obstacles.tobytes()
    for k, entry in enumerate(_grid_cache):
        if entry.key == key and entry.layout == layout:
            if k:
                _grid_cache.insert(0, _grid_cache.pop(k))
            if entry.grid is None:
                entry.grid = build_grid(obstacles, c, np.array(area[:2]), np.array(area[2:])) or False
            return entry.grid or None
    _grid_cache.insert(0, _Entry(key, layout, None if obstacles.flags.writeable else obstacles))
    del _grid_cache[GRID_CACHE_SIZE:]
    return None


def build_grid(obstacles: np.ndarray, c: float, lo: np.ndarray, hi: np.ndarray):
    """-> ``(cells, inv_h, ny)``, or None for unusual inputs (non-finite values, negative
    clearance, an empty or inverted spawn area, an empty layout).

    Cell ``(i, j)`` is the square ``[i h, (i + 1) h] x [j h, (j + 1) h]``, holding in
    ``cells[i * ny + j]`` the ``(x, y, (r + c) ** 2)`` of every obstacle whose centre is within
    ``r + c + margin`` of it; a candidate lands in cell ``int(xy * inv_h)`` (coordinates are
    >= c >= 0 and the grid has a spare row and column past ``hi``). ``margin`` (1e-6 of the
    coordinates' scale) dwarfs the rounding in the cell index and the distance test, so every
    obstacle left out of a cell passes ``d2 >= (r + c) ** 2`` there (see ``uavsim.scenario.spawn``).
    """
    if not (len(obstacles) and c >= 0 and np.all(np.isfinite(obstacles)) and np.all(np.isfinite(hi))
            and np.all(hi >= lo)):
        return None
    x, y = obstacles[:, 0], obstacles[:, 1]
    reach = obstacles[:, 2] + c
    h = float(max((hi - lo).max() / GRID_CELLS, np.median(reach) / 2, 1e-9 * max(1.0, hi.max())))
    inv_h = 1.0 / h
    shape = (hi * inv_h).astype(np.intp) + 2
    if shape[0] * shape[1] > 4 * GRID_CELLS ** 2:
        return None
    top = shape - 1
    scale = max(float(np.abs(obstacles).max()), float(hi.max()), 1.0)
    rm = reach + 1e-6 * scale
    # the cells of each obstacle's bounding box, all obstacles at once
    i0 = np.clip(np.floor((x - rm) / h), 0, top[0]).astype(np.intp)
    i1 = np.clip(np.floor((x + rm) / h), 0, top[0]).astype(np.intp)
    j0 = np.clip(np.floor((y - rm) / h), 0, top[1]).astype(np.intp)
    j1 = np.clip(np.floor((y + rm) / h), 0, top[1]).astype(np.intp)
    wy = j1 - j0 + 1
    count = (i1 - i0 + 1) * wy
    ob = np.repeat(np.arange(len(obstacles)), count)
    k = np.arange(len(ob)) - np.repeat(np.cumsum(count) - count, count)
    ci, cj = i0[ob] + k // wy[ob], j0[ob] + k % wy[ob]
    # keep the pairs whose inflated disk (plus margin) reaches the cell's square
    ox, oy = x[ob], y[ob]
    dx = np.maximum(0.0, np.maximum(ci * h - ox, ox - (ci + 1) * h))
    dy = np.maximum(0.0, np.maximum(cj * h - oy, oy - (cj + 1) * h))
    keep = dx * dx + dy * dy <= rm[ob] ** 2
    ny = int(shape[1])
    cell = (ci * ny + cj)[keep]
    order = np.argsort(cell, kind="stable")
    # rows created cell by cell, so that one cell's entries lie together in memory
    rows = np.column_stack([x[ob], y[ob], (reach ** 2)[ob]])[keep][order].tolist()
    ends = np.cumsum(np.bincount(cell, minlength=int(shape[0]) * ny)).tolist()
    cells = [tuple(map(tuple, rows[a:b])) for a, b in zip([0] + ends[:-1], ends)]
    return cells, inv_h, ny


def sample_in_order(grid, sep2, p_fixed, e_fixed, rng, low, high, batch: int, max_batches: int,
                    evader_batches: int):
    """The candidate stream and decisions of ``uavsim.scenario.spawn``'s all-obstacles sampler, each
    candidate tested on its own (Python floats: the same IEEE operations) against its grid
    cell's obstacles only, and only until the spawns are found. None when out of batches."""
    cells, inv_h, ny = grid
    ex, ey = (None, None) if e_fixed is None else (float(e_fixed[0]), float(e_fixed[1]))
    pursuer = None if p_fixed is None else (float(p_fixed[0]), float(p_fixed[1]))
    px, py = pursuer or (0.0, 0.0)
    since_pursuer = 0
    for _ in range(max_batches):
        for x, y in rng.uniform(low, high, size=(batch, 2)).tolist():
            if pursuer is not None:  # an evader candidate: far enough from the pursuer?
                if not (x - px) * (x - px) + (y - py) * (y - py) >= sep2:
                    continue
            elif ex is not None and not (x - ex) * (x - ex) + (y - ey) * (y - ey) >= sep2:
                continue
            for ox, oy, reach2 in cells[int(x * inv_h) * ny + int(y * inv_h)]:
                dx, dy = x - ox, y - oy
                if not dx * dx + dy * dy >= reach2:
                    break
            else:  # free
                if pursuer is not None:
                    return (np.array(pursuer) if p_fixed is None else p_fixed), np.array((x, y))
                pursuer, (px, py), since_pursuer = (x, y), (x, y), 0
                if e_fixed is not None:
                    return np.array(pursuer), e_fixed
        if pursuer is not None:
            since_pursuer += 1
            if p_fixed is None and since_pursuer >= evader_batches:
                pursuer = None
    return None
