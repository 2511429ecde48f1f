"""Plane geometry shared by the simulator: angles, the obstacle array, the line of sight.

The one home of ``TWO_PI``, ``wrap_pi`` and ``obstacles_array`` in the project; import them
from here.
"""
from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

TWO_PI = 2.0 * math.pi


def wrap_pi(a: float) -> float:
    """An angle wrapped to [-pi, pi)."""
    return (a + math.pi) % TWO_PI - math.pi


def obstacles_array(obstacles: Any) -> np.ndarray:
    """The obstacles as a read-only (N, 3) float64 array of x, y, radius (N may be 0).

    ``obstacles`` is an array-like of rows (x, y, r), a sequence of objects with ``x``, ``y``,
    ``radius`` (``uavsim.params.Obstacle``), or a scenario (anything with an ``obstacles``
    attribute holding one of those). The result is always a fresh array.
    """
    if hasattr(obstacles, "obstacles") and not isinstance(obstacles, np.ndarray):
        obstacles = obstacles.obstacles
    if not isinstance(obstacles, np.ndarray):
        obstacles = list(obstacles)
        if obstacles and hasattr(obstacles[0], "radius"):
            obstacles = [(o.x, o.y, o.radius) for o in obstacles]
    arr = np.array(obstacles, dtype=np.float64).reshape(-1, 3)
    arr.flags.writeable = False
    return arr


class Sight(NamedTuple):
    """The evader as seen from the pursuer (Eq. 4-6)."""

    beta: float
    """Bearing of the evader from the pursuer, world frame, radians in [-pi, pi]."""
    distance: float
    """Pursuer-evader distance d_t."""
    alpha: float
    """Signed angle from the pursuer's heading to the line of sight (CCW positive), [-pi, pi)."""


_new_tuple = tuple.__new__


def line_of_sight(px: float, py: float, theta: float, ex: float, ey: float) -> Sight:
    """The ``Sight`` of an evader at (ex, ey) from a pursuer at (px, py) heading ``theta``."""
    dx, dy = ex - px, ey - py
    beta = math.atan2(dy, dx)
    # the same Sight as Sight(...), without the generated __new__'s extra Python call (once per step)
    return _new_tuple(Sight, (beta, math.hypot(dx, dy), wrap_pi(beta - theta)))
