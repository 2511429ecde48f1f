"""A planning pursuer that knows the whole map: an upper bound for what any policy can catch.

The learned agents see nine rays of 15 units; this controller sees every obstacle of the
episode and the evader's exact position. It plans on the pursuer's free space (its centre at
least ``radius + margin`` from every obstacle surface and ``wall_margin`` inside the arena),
replans towards the evader every few steps, and flies through ``env.step`` with the same
actions in [-1, 1]^2 as any policy, so Eq. 7's speed and turn limits hold. Where it fails,
no policy can be expected to catch; where it succeeds and an agent fails, the agent is short.

The free space is a grid of ``resolution``-unit cells, 8-connected; an edge between two free
cells exists only when the straight segment between them keeps ``radius + margin`` from
every obstacle (an exact segment-to-circle test), so a path on the graph is a path the
pursuer's disk can fly. A gap narrower than the grid can resolve counts as shut: the graph
may miss a passage, never invent one. Paths come from one Dijkstra from the evader's cell
(``scipy.sparse.csgraph``), whose predecessor tree leads every cell towards the evader.

Two grids: the flight plans on 1-unit cells with ``margin`` to spare; when that grid does not
connect the pursuer to the evader, the episode goes on, from then on, on a fine grid (half-unit
cells, 0.05 to spare), the one ``spawn_regions`` (the map feasibility check) asks, so a gap the
check calls open is one the planner tries.

Flight: the waypoint is the farthest node along the path (``lookahead`` nodes at most) that the
pursuer sees along a free segment, or the evader itself when the segment to it is free. The
turn is ``clip(error / dtheta_max, -1, 1)`` (error: heading to the waypoint minus heading);
the speed target is ``v_max`` when the turn completes in this step, ``turn_speed`` while it
does not, and zero when the next step's straight path would touch an obstacle.

Torch-free, like the rest of the simulator.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .geometry import obstacles_array, wrap_pi
from .params import Scenario

FINE_RESOLUTION = 0.5
"""Cell size of the fine grid: the feasibility check's and the planner's fallback."""
FINE_MARGIN = 0.05
"""What the fine grid keeps to spare beyond the pursuer's radius when flying."""
_DIRECTIONS = ((0, 1), (1, 0), (1, 1), (1, -1))
"""(dj, di) of the four edge directions from a cell; their opposites come from symmetry."""


@dataclass(frozen=True)
class FreeSpace:
    """The pursuer's free space on a grid: cell centres ``xs`` (nx), ``ys`` (ny), ``free[ny, nx]``
    and the undirected edge graph (CSR, ny * nx nodes, node = j * nx + i)."""

    xs: np.ndarray
    ys: np.ndarray
    free: np.ndarray
    graph: Any
    labels: np.ndarray
    """Connected component of each node (``scipy.sparse.csgraph.connected_components``); -1 where blocked."""

    def node(self, x: float, y: float) -> int:
        """The free node nearest to (x, y) (-1 when the grid has none)."""
        i = int(np.clip(np.searchsorted(self.xs, x) - 1, 0, len(self.xs) - 1))
        j = int(np.clip(np.searchsorted(self.ys, y) - 1, 0, len(self.ys) - 1))
        nx = len(self.xs)
        for reach in (1, 2, 4, 8, 16, 64, max(len(self.xs), len(self.ys))):
            j0, j1 = max(0, j - reach), min(len(self.ys), j + reach + 2)
            i0, i1 = max(0, i - reach), min(nx, i + reach + 2)
            window = self.free[j0:j1, i0:i1]
            if window.any():
                jj, ii = np.nonzero(window)
                d2 = (self.xs[i0 + ii] - x) ** 2 + (self.ys[j0 + jj] - y) ** 2
                k = int(np.argmin(d2))
                return (j0 + int(jj[k])) * nx + i0 + int(ii[k])
        return -1

    def point(self, node: int) -> tuple[float, float]:
        j, i = divmod(int(node), len(self.xs))
        return float(self.xs[i]), float(self.ys[j])


def free_space(obstacles: Any, width: float, height: float, clearance: float, *,
               resolution: float = 1.0, wall_margin: float = 1.0) -> FreeSpace:
    """The grid free space for a disk whose centre keeps ``clearance`` from every obstacle
    surface and ``wall_margin`` inside [0, width] x [0, height] (module docstring)."""
    from scipy import sparse
    from scipy.sparse.csgraph import connected_components

    obs = obstacles_array(obstacles)
    h = float(resolution)
    xs = np.arange(h / 2, width, h)
    ys = np.arange(h / 2, height, h)
    nx, ny = len(xs), len(ys)
    free = np.ones((ny, nx), dtype=bool)
    free &= ((xs >= wall_margin) & (xs <= width - wall_margin))[None, :]
    free &= ((ys >= wall_margin) & (ys <= height - wall_margin))[:, None]
    for x, y, r in obs:
        reach = r + clearance
        i0, i1 = np.searchsorted(xs, [x - reach, x + reach])
        j0, j1 = np.searchsorted(ys, [y - reach, y + reach])
        if i0 < i1 and j0 < j1:
            d2 = (xs[None, i0:i1] - x) ** 2 + (ys[j0:j1, None] - y) ** 2
            free[j0:j1, i0:i1] &= d2 >= reach * reach
    rows, cols, weights = [], [], []
    index = np.arange(ny * nx).reshape(ny, nx)
    for dj, di in _DIRECTIONS:
        # Edges from cell (j, i) to (j + dj, i + di), for the cells where both exist.
        js = slice(0, ny - dj) if dj >= 0 else slice(-dj, ny)
        is_ = slice(0, nx - di) if di >= 0 else slice(-di, nx)
        jt = slice(dj, ny) if dj >= 0 else slice(0, ny + dj)
        it = slice(di, nx) if di >= 0 else slice(0, nx + di)
        ok = free[js, is_] & free[jt, it]
        ex, ey = xs[is_], ys[js]
        dx, dy = di * h, dj * h
        for x, y, r in obs:
            reach = r + clearance
            i0, i1 = np.searchsorted(ex, [x - reach - h, x + reach + h])
            j0, j1 = np.searchsorted(ey, [y - reach - h, y + reach + h])
            if i0 >= i1 or j0 >= j1:
                continue
            px = ex[None, i0:i1] - x
            py = ey[j0:j1, None] - y
            t = np.clip(-(px * dx + py * dy) / (dx * dx + dy * dy), 0.0, 1.0)
            d2 = (px + t * dx) ** 2 + (py + t * dy) ** 2
            ok[j0:j1, i0:i1] &= d2 >= reach * reach
        a = index[js, is_][ok]
        b = index[jt, it][ok]
        rows.append(a)
        cols.append(b)
        weights.append(np.full(a.size, math.hypot(dx, dy)))
    graph = sparse.csr_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                              shape=(ny * nx, ny * nx))
    _, labels = connected_components(graph, directed=False)
    labels = np.where(free.ravel(), labels, -1)
    return FreeSpace(xs, ys, free, graph, labels)


def spawn_regions(obstacles: Any, width: float, height: float, radius: float, spawn_clearance: float, *,
                  resolution: float = FINE_RESOLUTION) -> tuple[int, float]:
    """(regions of the pursuer's free space that hold a possible spawn, share of the spawn cells
    in the largest of them): the feasibility question "can every start reach every other?"
    asked of the free space the planner flies (``free_space`` for a disk of ``radius``).

    A spawn (``spawn_clearance`` from every wall and obstacle surface, as the env samples them)
    can fall between cell centres, so a cell counts as a possible spawn when its clearance is
    at least ``spawn_clearance - resolution / sqrt 2``: clearance changes by at most the distance
    moved, so every spawnable point has such a cell within half a cell's diagonal, in its region.
    A pocket that only a tiny spawnable patch reaches is therefore never missed; a region can
    at worst be counted when its best point lies a fraction of a cell short of a spawn.
    """
    obs = obstacles_array(obstacles)
    space = free_space(obs, width, height, radius, resolution=resolution, wall_margin=0.0)
    need = spawn_clearance - resolution / math.sqrt(2.0)
    xs, ys = space.xs, space.ys
    spawn = (space.free & (np.minimum(ys, height - ys) >= need)[:, None]
             & (np.minimum(xs, width - xs) >= need)[None, :])
    for x, y, r in obs:
        # only the cells within r + need (one cell more) of a centre can lie closer than ``need`` to its surface
        i0, i1 = np.searchsorted(xs, [x - r - need - resolution, x + r + need + resolution])
        j0, j1 = np.searchsorted(ys, [y - r - need - resolution, y + r + need + resolution])
        if i0 < i1 and j0 < j1:
            spawn[j0:j1, i0:i1] &= np.hypot(xs[None, i0:i1] - x, ys[j0:j1, None] - y) - r >= need
    labels = space.labels.reshape(space.free.shape)[spawn]
    if labels.size == 0:
        return 0, 0.0
    counts = np.bincount(labels)
    counts = counts[counts > 0]
    return len(counts), float(counts.max() / labels.size)


def segment_gap(x0: float, y0: float, x1: float, y1: float, obstacles: np.ndarray) -> float:
    """The smallest distance from the segment (x0, y0)-(x1, y1) to an obstacle surface (inf: none)."""
    if len(obstacles) == 0:
        return math.inf
    dx, dy = x1 - x0, y1 - y0
    px = obstacles[:, 0] - x0
    py = obstacles[:, 1] - y0
    den = dx * dx + dy * dy
    t = np.clip((px * dx + py * dy) / den, 0.0, 1.0) if den > 0 else np.zeros(len(obstacles))
    d2 = (px - t * dx) ** 2 + (py - t * dy) ** 2
    return float(np.min(np.sqrt(d2) - obstacles[:, 2]))


def segment_clear(x0: float, y0: float, x1: float, y1: float, obstacles: np.ndarray, clearance: float) -> bool:
    """Whether the segment (x0, y0)-(x1, y1) keeps ``clearance`` from every obstacle surface."""
    return segment_gap(x0, y0, x1, y1, obstacles) >= clearance


class PlannerPolicy:
    """The planning pursuer (module docstring). Call ``reset(obstacles)`` at each episode's
    start (``env.unwrapped.obstacles``), then ``act(info)`` each step with the env's ``info``
    (``pursuer`` = (x, y, v, theta), ``evader`` = (x, y, vx, vy))."""

    def __init__(self, scenario: Scenario, *, resolution: float = 1.0, margin: float = 0.3,
                 replan_every: int = 5, lookahead: int = 40, turn_speed: float = 0.5) -> None:
        self.scenario = scenario
        self.resolution = float(resolution)
        self.margin = float(margin)
        self.replan_every = int(replan_every)
        self.lookahead = int(lookahead)
        self.turn_speed = float(turn_speed)
        pp = scenario.pursuer
        self.radius, self.v_max, self.dv_max, self.dtheta_max = pp.radius, pp.v_max, pp.dv_max, pp.dtheta_max
        self.width, self.height = scenario.arena.width, scenario.arena.height
        self.space: FreeSpace | None = None
        self._obstacles = np.zeros((0, 3))
        self._predecessors: np.ndarray | None = None
        self._since_plan = 0
        self._fine = False

    def reset(self, obstacles: Any) -> None:
        """Build the free space of this episode's obstacles."""
        self._obstacles = np.array(obstacles_array(obstacles))
        self.space = free_space(self._obstacles, self.width, self.height, self.radius + self.margin,
                                resolution=self.resolution, wall_margin=max(self.radius, self.resolution))
        self._fine = False
        self._predecessors = None
        self._since_plan = 0

    def _refine(self) -> None:
        """Go on with the fine grid (module docstring): the coarse one leaves the evader out of reach."""
        self.space = free_space(self._obstacles, self.width, self.height, self.radius + FINE_MARGIN,
                                resolution=FINE_RESOLUTION, wall_margin=0.5 * FINE_RESOLUTION)
        self._fine = True
        self._predecessors = None

    def reachable(self, pursuer_xy, evader_xy) -> bool:
        """Whether the grid connects the pursuer's cell to the evader's."""
        space = self._space()
        a, b = space.node(*pursuer_xy), space.node(*evader_xy)
        return a >= 0 and b >= 0 and space.labels[a] == space.labels[b]

    def _space(self) -> FreeSpace:
        if self.space is None:
            raise RuntimeError("PlannerPolicy.reset(obstacles) must be called before act()")
        return self.space

    def waypoint(self, info: dict[str, Any]) -> tuple[float, float]:
        """Where to fly next: the evader when the way to it is free, else along the planned path."""
        from scipy.sparse.csgraph import dijkstra

        space = self._space()
        px, py = float(info["pursuer"][0]), float(info["pursuer"][1])
        ex, ey = float(info["evader"][0]), float(info["evader"][1])
        clear = self.radius + self.margin
        if segment_clear(px, py, ex, ey, self._obstacles, clear):
            self._since_plan = self.replan_every  # replan as soon as the view closes
            return ex, ey
        if self._predecessors is None or self._since_plan >= self.replan_every:
            goal, start = space.node(ex, ey), space.node(px, py)
            if goal < 0 or start < 0 or space.labels[goal] != space.labels[start]:
                if not self._fine:
                    self._refine()
                    return self.waypoint(info)
                if goal < 0:
                    return ex, ey
            _, self._predecessors = dijkstra(space.graph, directed=False, indices=goal, return_predecessors=True)
            self._since_plan = 0
        self._since_plan += 1
        node = space.node(px, py)
        best = space.point(node) if node >= 0 else (ex, ey)
        sight = self.radius + (FINE_MARGIN if self._fine else self.margin / 2)
        for _ in range(self.lookahead):
            if node < 0:
                break
            nxt = int(self._predecessors[node])
            if nxt < 0:
                break
            node = nxt
            wx, wy = space.point(node)
            if segment_clear(px, py, wx, wy, self._obstacles, sight):
                best = (wx, wy)
        return best

    def act(self, info: dict[str, Any]) -> np.ndarray:
        """The action ``[lambda_theta, lambda_v]`` (float32) for this step."""
        px, py, v, theta = (float(a) for a in info["pursuer"][:4])
        wx, wy = self.waypoint(info)
        error = wrap_pi(math.atan2(wy - py, wx - px) - theta)
        lam_theta = float(np.clip(error / self.dtheta_max, -1.0, 1.0))
        turned = theta + lam_theta * self.dtheta_max
        target = self.v_max if abs(error) <= self.dtheta_max + 1e-9 else self.turn_speed
        lam_v = float(np.clip((target - v) / self.dv_max, -1.0, 1.0))
        # Brake as hard as needed when the next step's straight path would touch an obstacle
        # (the env's swept check: the disk along the whole step) or leave the arena.
        for _ in range(3):
            v_next = min(max(v + lam_v * self.dv_max, 0.0), self.v_max)
            nx, ny = px + v_next * math.cos(turned), py + v_next * math.sin(turned)
            inside = 0.0 <= nx <= self.width and 0.0 <= ny <= self.height
            if v_next == 0.0 or (inside and segment_gap(px, py, nx, ny, self._obstacles) > self.radius + 0.01):
                break
            lam_v = max(-1.0, lam_v - 1.0)
        return np.array([lam_theta, lam_v], dtype=np.float32)


def fly_episode(env: Any, planner: PlannerPolicy, seed: int | None = None) -> dict[str, Any]:
    """One episode of ``planner`` through ``env.step``: ``{"outcome", "steps", "return"}``."""
    obs, info = env.reset(seed=seed)
    planner.reset(env.unwrapped.obstacles)
    ret, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(planner.act(info))
        ret += float(reward)
        steps += 1
        if terminated or truncated:
            return {"outcome": info.get("outcome"), "steps": steps, "return": ret}
