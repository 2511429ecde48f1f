"""The free-space grid: does a valid random spawn (pair) exist on a layout? Decided on a grid."""
from __future__ import annotations

import math

import numpy as np

from uavsim import params as P

FEASIBILITY_GRID = 300
"""Grid points per axis (at most) of the free-space search that decides whether a valid spawn exists."""


def free_space_grid(obstacles: np.ndarray, arena: P.ArenaParams, clearance: float):
    """A grid over the spawn area [c, w-c] x [c, h-c]: -> (xs, ys, free[ny, nx] bool).

    A grid point is free when it is at least ``clearance`` from every obstacle surface, i.e.
    a valid spawn. Each obstacle clears only the cells of its bounding box (vectorised per
    obstacle), so 1000 obstacles cost milliseconds.
    """
    c = clearance
    span = max(arena.width - 2 * c, arena.height - 2 * c)
    step = span / (FEASIBILITY_GRID - 1)
    xs = np.linspace(c, arena.width - c, max(2, int(math.ceil((arena.width - 2 * c) / step)) + 1))
    ys = np.linspace(c, arena.height - c, max(2, int(math.ceil((arena.height - 2 * c) / step)) + 1))
    free = np.ones((len(ys), len(xs)), dtype=bool)
    for x, y, r in np.asarray(obstacles, dtype=float).reshape(-1, 3):
        reach = r + c
        i0, i1 = np.searchsorted(xs, [x - reach, x + reach])
        j0, j1 = np.searchsorted(ys, [y - reach, y + reach])
        if i0 >= i1 or j0 >= j1:
            continue
        d2 = (xs[None, i0:i1] - x) ** 2 + (ys[j0:j1, None] - y) ** 2
        free[j0:j1, i0:i1] &= d2 >= reach * reach
    return xs, ys, free


def free_space_extremes(obstacles: np.ndarray, arena: P.ArenaParams, clearance: float) -> np.ndarray:
    """The leftmost and rightmost free grid point of every grid row, (M, 2).

    Every vertex of the free points' convex hull is among them, so the farthest free point from
    any point, and the widest pair of free points, are found among these M <= 2 * rows points.
    """
    xs, ys, free = free_space_grid(obstacles, arena, clearance)
    rows = np.flatnonzero(free.any(axis=1))
    if len(rows) == 0:
        return np.zeros((0, 2))
    first = np.argmax(free[rows], axis=1)
    last = free.shape[1] - 1 - np.argmax(free[rows, ::-1], axis=1)
    pts_x = np.concatenate([xs[first], xs[last]])
    pts_y = np.concatenate([ys[rows], ys[rows]])
    return np.column_stack([pts_x, pts_y])
