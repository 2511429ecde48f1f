"""Pursuer (Eq. 7) and evader (Eq. 8, 9) motion rules.

The functions here decide velocities; ``uavsim.world.World.move`` then moves the Pymunk bodies
by exactly those velocities for one time unit. States are plain slotted records of floats so
the env can keep them in step with the bodies without reading Pymunk back.
"""
from __future__ import annotations

import math

from .params import ArenaParams, EvaderParams, PursuerParams
from .world import World

TWO_PI = 2.0 * math.pi


class PursuerState:
    """x, y (world units), v (units per step), theta (radians, in [0, 2 pi))."""

    __slots__ = ("x", "y", "v", "theta")

    def __init__(self, x: float, y: float, v: float, theta: float) -> None:
        self.x, self.y, self.v, self.theta = x, y, v, theta


class EvaderState:
    """x, y (world units), vx, vy (units per step)."""

    __slots__ = ("x", "y", "vx", "vy")

    def __init__(self, x: float, y: float, vx: float, vy: float) -> None:
        self.x, self.y, self.vx, self.vy = x, y, vx, vy


def pursuer_command(state: PursuerState, lambda_theta: float, lambda_v: float,
                    params: PursuerParams) -> tuple[float, float]:
    """Eq. 7: update ``state.v`` and ``state.theta`` from an action in [-1, 1]^2 and return the
    velocity (v' cos theta', v' sin theta') that moves the pursuer this step."""
    v = state.v + lambda_v * params.dv_max
    v = 0.0 if v < 0.0 else (params.v_max if v > params.v_max else v)
    theta = (state.theta + lambda_theta * params.dtheta_max) % TWO_PI
    state.v = v
    state.theta = theta
    return v * math.cos(theta), v * math.sin(theta)


class EvaderMotion:
    """The evader's rule for one step: Eq. 8 at the walls, Eq. 9 near obstacles, and the
    invariant (D) that it never overlaps an obstacle nor leaves the arena.

    Per step:
    1. Eq. 8: a velocity component whose move would take the evader's disk (radius
       ``evader.radius``) past an arena edge flips sign.
    2. Eq. 9: if some obstacle surface is within ``sense_range`` (``|p - c| - r <= 15``) and the
       evader is not already moving away from it (``v . (c - p) > 0``), the velocity is redrawn
       by Eq. 9 (then step 1 again).
    3. Invariant: while the straight move p -> p + v would bring the evader's disk into contact
       with an obstacle, redraw by Eq. 9 (and step 1) again, at most ``max_redraws`` times; if
       every try fails the evader stays in place this step, keeping the last velocity drawn.
    All draws come from the generator passed to ``step`` (the env's ``np_random``).
    """

    def __init__(self, world: World, params: EvaderParams, arena: ArenaParams) -> None:
        self.world = world
        self.params = params
        self.radius = float(params.radius)
        self.x_lo, self.x_hi = self.radius, float(arena.width) - self.radius
        self.y_lo, self.y_hi = self.radius, float(arena.height) - self.radius
        self.sense_range = float(params.sense_range)
        self.vx_max, self.vy_max = float(params.vx_max), float(params.vy_max)
        self.speed_max = math.hypot(params.vx_max, params.vy_max)
        # Obstacles that matter this step: sensed ones, and any the move could touch.
        self.query_range = max(self.sense_range, self.speed_max + self.radius)
        self.reach = self.speed_max + self.radius
        """How close an obstacle surface must be for a move of at most speed_max to touch it."""
        # Candidates per grid cell: Pymunk bb_queries the first time the evader enters a cell,
        # reused while the layout (the World) lives.
        self._cells: dict[tuple[int, int], tuple[list, list]] = {}

    CELL = 5.0
    """Side of the candidate cache's grid cells, world units."""

    def reset(self) -> None:
        """Nothing to forget between episodes: the cache belongs to the obstacle layout."""

    def _candidates(self, x: float, y: float) -> tuple[list, list]:
        """For the cell of (x, y): ``(cx, cy, (sense_range + r)^2)`` of every obstacle that may
        be sensed from a point of the cell, and ``(cx, cy, r)`` of every obstacle a move of at
        most ``speed_max`` from there may touch (supersets, from the obstacles' bounding boxes)."""
        g = self.CELL
        key = (int(x // g), int(y // g))
        found = self._cells.get(key)
        if found is None:
            cx0, cy0 = (key[0] + 0.5) * g, (key[1] + 0.5) * g
            sense = self.sense_range
            sensed = [(cx, cy, (sense + r) * (sense + r))
                      for cx, cy, r in self.world.obstacle_candidates(cx0, cy0, 0.5 * g + sense)]
            touch = self.world.obstacle_candidates(cx0, cy0, 0.5 * g + self.reach)
            found = self._cells[key] = (sensed, touch)
        return found

    def _wall_flip(self, x: float, y: float, vx: float, vy: float) -> tuple[float, float]:
        """Eq. 8 at the arena edges."""
        nx = x + vx
        if nx < self.x_lo or nx > self.x_hi:
            vx = -vx
        ny = y + vy
        if ny < self.y_lo or ny > self.y_hi:
            vy = -vy
        return vx, vy

    def _redraw(self, vx: float, vy: float, rng) -> tuple[float, float]:
        """Eq. 9. ``lo + span * rng.random()`` is bit-identical to ``rng.uniform(lo, lo + span)``
        (NumPy computes uniform exactly so) at a quarter of the call cost."""
        vx_max, vy_max, random = self.vx_max, self.vy_max, rng.random
        vx = -vx_max + vx_max * random() if vx > 0 else vx_max * random()
        vy = -vy_max + vy_max * random() if vy > 0 else vy_max * random()
        return vx, vy

    def _blocked(self, x: float, y: float, vx: float, vy: float, near) -> bool:
        """Whether the move leaves the arena or its swept disk touches an obstacle in ``near``
        (``(cx, cy, r)`` tuples)."""
        nx, ny = x + vx, y + vy
        if nx < self.x_lo or nx > self.x_hi or ny < self.y_lo or ny > self.y_hi:
            return True
        ss = vx * vx + vy * vy
        r_e = self.radius
        for cx, cy, r in near:
            # closest point of the segment p -> p + v to the centre c
            t = ((cx - x) * vx + (cy - y) * vy) / ss if ss > 0.0 else 0.0
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            dx, dy = x + t * vx - cx, y + t * vy - cy
            reach = r + r_e
            if dx * dx + dy * dy <= reach * reach:
                return True
        return False

    def step(self, state: EvaderState, rng) -> tuple[float, float]:
        """Update ``state.vx, state.vy`` for this step and return the velocity to move by."""
        x, y = state.x, state.y
        vx, vy = self._wall_flip(x, y, state.vx, state.vy)
        sensed, close = self._candidates(x, y)
        if vx * vx + vy * vy > self.speed_max * self.speed_max:
            # a fixed start velocity beyond (v_ex_max, v_ey_max): look as far as it moves
            close = self.world.obstacle_candidates(x, y, math.sqrt(vx * vx + vy * vy) + self.radius)
        for cx, cy, s2 in sensed:
            dx, dy = cx - x, cy - y
            if vx * dx + vy * dy > 0.0 and dx * dx + dy * dy <= s2:
                # Eq. 9: an obstacle within sense range that the evader is not moving away from
                vx, vy = self._wall_flip(x, y, *self._redraw(vx, vy, rng))
                break
        tries = 0
        while self._blocked(x, y, vx, vy, close):
            if tries == self.params.max_redraws:
                state.vx, state.vy = vx, vy
                return 0.0, 0.0
            vx, vy = self._wall_flip(x, y, *self._redraw(vx, vy, rng))
            tries += 1
        state.vx, state.vy = vx, vy
        return vx, vy
