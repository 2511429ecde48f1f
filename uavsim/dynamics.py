"""The two UAVs: each one entity holding its state, its motion rule and its Pymunk body.

``Pursuer`` moves by Eq. 7, ``Evader`` by Eq. 8 and 9 (``EvaderMotion``). An entity sets its
body's velocity before the world's physics step and reads its position back from the body
after it (``moved``): the body is the one place a position lives, nothing else computes it.
"""
from __future__ import annotations

import math

from . import chipmunk
from .geometry import TWO_PI
from .params import ArenaParams, EvaderParams, PursuerParams
from .world import OBSTACLE_FILTER, World


def pursuer_command(v: float, theta: float, lambda_theta: float, lambda_v: float,
                    params: PursuerParams) -> tuple[float, float]:
    """Eq. 7: the speed and heading after an action in [-1, 1]^2,
    ``v' = clip(v + lambda_v dv_max, 0, v_max)``, ``theta' = (theta + lambda_theta dtheta_max) mod 2 pi``."""
    v = v + lambda_v * params.dv_max
    v = 0.0 if v < 0.0 else (params.v_max if v > params.v_max else v)
    return v, (theta + lambda_theta * params.dtheta_max) % TWO_PI


class Pursuer:
    """The pursuer: x, y (world units, read from its body), v (units per step), theta (radians,
    in [0, 2 pi)), its body, and the ``Clearance`` from it to the nearest obstacle surface
    that lets the lidar and the swept collision check skip work when nothing is near."""

    __slots__ = ("params", "body", "clearance", "x", "y", "v", "theta", "_lidar_range")

    def __init__(self, params: PursuerParams, world: World, lidar_range: float, fast: bool | None = None) -> None:
        self.params = params
        self.body = chipmunk.Body(world.pursuer_body, world.space, fast)
        # One clearance serves the lidar (range) and the swept check (v' + radius); query far
        # enough to cover both and a few steps of travel.
        horizon = max(lidar_range, params.v_max + params.radius) + 10.0
        self.clearance = chipmunk.Clearance(world.space, OBSTACLE_FILTER, horizon, fast)
        self._lidar_range = float(lidar_range)
        self.x = self.y = self.v = self.theta = 0.0

    def place(self, x: float, y: float, v: float, theta: float) -> None:
        """Teleport to (x, y), at rest in the physics, with speed ``v`` and heading ``theta``."""
        self.body.teleport(x, y)
        self.x, self.y = self.body.position()
        self.v, self.theta = v, theta % TWO_PI
        self.clearance.refresh(self.x, self.y)

    def steer(self, lambda_theta: float, lambda_v: float) -> None:
        """Eq. 7: new speed and heading; the body moves ``v'`` along ``theta'`` in the next step."""
        v, theta = self.v, self.theta = pursuer_command(self.v, self.theta, lambda_theta, lambda_v, self.params)
        self.body.set_velocity((v * math.cos(theta), v * math.sin(theta)))

    def moved(self) -> None:
        """After the physics step: read the position, widen (or renew) the clearance bounds."""
        self.x, self.y = self.body.position()
        self.clearance.moved(self.x, self.y, self.v, self._lidar_range, self.v + self.params.radius)

    def state(self) -> tuple[float, float, float, float]:
        return self.x, self.y, self.v, self.theta


class Evader:
    """The evader: x, y (world units, read from its body), vx, vy (units per step: the
    velocity of Eq. 8 / 9, which it keeps even in a step where it stays in place)."""

    __slots__ = ("motion", "body", "x", "y", "vx", "vy")

    def __init__(self, params: EvaderParams, arena: ArenaParams, world: World, fast: bool | None = None) -> None:
        self.motion = EvaderMotion(world, params, arena, fast)
        self.body = chipmunk.Body(world.evader_body, world.space, fast)
        self.x = self.y = self.vx = self.vy = 0.0

    def place(self, x: float, y: float, vx: float, vy: float) -> None:
        self.body.teleport(x, y)
        self.x, self.y = self.body.position()
        self.vx, self.vy = vx, vy

    def steer(self, rng) -> tuple[float, float]:
        """Eq. 8, 9 (``EvaderMotion.step``): set and return the velocity of the next physics step."""
        move = self.motion.step(self, rng)
        self.body.set_velocity(move)
        return move

    def moved(self) -> None:
        self.x, self.y = self.body.position()

    def state(self) -> tuple[float, float, float, float]:
        return self.x, self.y, self.vx, self.vy


class EvaderMotion:
    """The evader's rule for one step: Eq. 8 at the walls, Eq. 9 near obstacles, and the
    invariant (ours, not the paper's) that it never overlaps an obstacle nor leaves the arena.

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

    def __init__(self, world: World, params: EvaderParams, arena: ArenaParams, fast: bool | None = None) -> None:
        self.world = world
        self.params = params
        self.radius = float(params.radius)
        self.x_lo, self.x_hi = self.radius, float(arena.width) - self.radius
        self.y_lo, self.y_hi = self.radius, float(arena.height) - self.radius
        self.sense_range = float(params.sense_range)
        self.vx_max, self.vy_max = float(params.vx_max), float(params.vy_max)
        self.speed_max = math.hypot(params.vx_max, params.vy_max)
        self.reach = self.speed_max + self.radius
        """How close an obstacle surface must be for a move of at most speed_max to touch it."""
        self.nearby = chipmunk.NearbyObstacles(world.obstacles, world.obstacles_near, self.sense_range, self.reach, fast)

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

    def step(self, state, rng) -> tuple[float, float]:
        """Update ``state.vx, state.vy`` (``state``: anything with x, y, vx, vy) for this step and
        return the velocity to move by."""
        x, y = state.x, state.y
        vx, vy = self._wall_flip(x, y, state.vx, state.vy)
        sensed, close = self.nearby.around(x, y)
        if vx * vx + vy * vy > self.speed_max * self.speed_max:
            # a fixed start velocity beyond (v_ex_max, v_ey_max): look as far as it moves
            close = self.world.obstacles_near(x, y, math.sqrt(vx * vx + vy * vy) + self.radius)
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
