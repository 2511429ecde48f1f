"""What the renderer needs to draw one frame: a plain record of the simulation state.

The env builds a ``Snapshot`` after reset and after every step (``env.unwrapped.snapshot()``);
``uavsim.render.Renderer.draw`` turns it into pixels. Keeping this a plain record means the
renderer never touches Pymunk and the simulation never touches pygame.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Snapshot(NamedTuple):
    step: int
    """Steps taken since reset (0 right after reset)."""
    pursuer: tuple[float, float, float, float]
    """x, y, v, theta (world units, radians)."""
    evader: tuple[float, float, float, float]
    """x, y, vx, vy."""
    lidar: np.ndarray
    """(n_rays,) true ray distances in world units (range when nothing is hit)."""
    lidar_angles: np.ndarray
    """(n_rays,) absolute world angles of the rays, radians."""
    obstacles: np.ndarray
    """(N, 3) x, y, r of the current episode's obstacles."""
    pursuer_trail: np.ndarray
    """(k, 2) pursuer positions since reset, including the current one."""
    evader_trail: np.ndarray
    """(k, 2) evader positions since reset, including the current one."""
    distance: float
    """Pursuer-evader distance d_t."""
    outcome: str | None
    """One of uavsim.params.OUTCOMES once the episode has ended, else None."""
    reward: float | None
    """Reward of the last step (None after reset)."""
    waypoint: tuple[float, float] | None = None
    """The memory guide's waypoint (``uavsim.guide``), or None when the scenario has no guide."""
